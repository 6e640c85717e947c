"""A new session of the same person: the reaction delay to cue labels, per-session re-centring and the unlabelled
session adaptation of the EMG recogniser (real Myo and 3DC recordings)."""
from __future__ import annotations

import copy
import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import rewrite_model_file, shared_path

from handsyn.emg.labelling import estimate_label_delay, window_labels
from handsyn.emg.readers import list_emg_files, read_3dc_file, read_myo_file
from handsyn.emg.recognizer import EmgGestureClassifier, EmgWindowStream, SessionAdaptingStream, _lda_scores
from handsyn.errors import InputError, ModelFileError

FIX = Path(__file__).parent / "fixtures" / "emg"
CUED = FIX / "myo_cued" / "3.txt"     # 20 s of participant 10101: rest / radial deviation, cue every 5 s


def _recs(folder: Path) -> list:
    return [read_3dc_file(i.path) for i in list_emg_files(folder, "3dc")]



def test_the_reaction_delay_is_measured_from_the_emg_and_follows_a_moved_cue():
    rec = read_myo_file(CUED)
    d = estimate_label_delay([rec])
    assert 450 <= d <= 750                        # this person moves ~0.6 s after the cue (5 ms a sample)
    for k in (20, 40):                            # the cue given k samples earlier: the delay grows by k samples
        lab = np.concatenate([rec.sample_labels[k:], np.full(k, rec.sample_labels[-1])])
        moved = dataclasses.replace(rec, sample_labels=lab)
        assert estimate_label_delay([moved]) == pytest.approx(d + 5 * k, abs=10)
    rest_only = dataclasses.replace(rec, sample_labels=np.zeros_like(rec.sample_labels))
    assert estimate_label_delay([rest_only]) == 0.0          # no cue change: no timing
    with pytest.raises(InputError, match="max_ms must be in"):
        estimate_label_delay([rec], max_ms=5000)


def test_window_labels_read_the_cue_delay_samples_before_the_window_end():
    lab = np.array([0] * 10 + [3] * 10)
    starts = np.array([0, 4, 8, 12])
    y, steady = window_labels(lab, starts, 4, 0)
    assert y.tolist() == [0, 0, 3, 3] and steady.tolist() == [True, True, False, True]
    y, steady = window_labels(lab, starts, 4, 3)          # the person follows 3 samples late
    assert y.tolist() == [0, 0, 0, 3] and steady.tolist() == [True, True, True, False]


def test_training_labels_follow_the_delay_and_leave_transitions_out():
    rec = read_myo_file(CUED)
    auto = EmgGestureClassifier().fit([rec])
    assert 450 <= auto.label_delay_ <= 750
    fixed = EmgGestureClassifier(label_delay_ms=100.0).fit([rec])
    assert fixed.label_delay_ == 100.0
    old = EmgGestureClassifier(label_delay_ms=0.0, skip_transitions=False, recenter=False).fit([rec])
    assert old.label_delay_ == 0.0
    with pytest.raises(InputError, match="label_delay_ms must be a number of ms or 'auto'"):
        EmgGestureClassifier(label_delay_ms="soon").fit([rec])
    with pytest.raises(InputError, match=r"label_delay_ms must be 'auto' or a number of ms in \[0, 1500\]"):
        EmgGestureClassifier(label_delay_ms=-5.0).fit([rec])
    threedc = EmgGestureClassifier().fit(_recs(FIX / "3dc" / "train"))
    assert threedc.label_delay_ == 0.0            # files labelled as a whole carry no cue timing


@pytest.mark.parametrize("model", ["lda", "slda"])
def test_lda_scores_of_the_trained_means_are_sklearns(model):
    clf = EmgGestureClassifier(model=model).fit(_recs(FIX / "3dc" / "train"))
    est = clf.pipeline_.steps[-1][1]
    coef, icpt = _lda_scores(est, est.means_)
    np.testing.assert_allclose(coef, est.coef_, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(icpt, est.intercept_, rtol=1e-8, atol=1e-8)


def test_one_training_session_is_not_changed_by_recentring():
    train, test = _recs(FIX / "3dc" / "train"), _recs(FIX / "3dc" / "test")
    a = EmgGestureClassifier().fit(train)
    b = EmgGestureClassifier(recenter=False).fit(train)
    for r in test:
        np.testing.assert_allclose(a.predict_recording(r)[2], b.predict_recording(r)[2], rtol=1e-6)
    # two sessions: each on its own mean
    c = EmgGestureClassifier().fit(train, sessions=[r.cycle for r in train])
    F = np.concatenate([c.recording_features(r)[0] for r in train])
    np.testing.assert_allclose(c.feature_center_, F.mean(axis=0), rtol=1e-9, atol=1e-9)
    with pytest.raises(InputError, match="6 recordings but 2 session names"):
        EmgGestureClassifier().fit(train, sessions=[0, 1])


def test_adapt_session_recentres_moves_the_class_means_and_survives_save_load(tmp_path):
    train, test = _recs(FIX / "3dc" / "train"), _recs(FIX / "3dc" / "test")
    # a new session where every channel reads 3 times larger and the armband sits 2 electrodes round
    moved = [dataclasses.replace(r, data=3.0 * np.roll(r.data, 2, axis=1)) for r in test]
    clf = EmgGestureClassifier(adapt_prior=None).fit(train)
    before = clf.score(moved)
    clf.adapt_session(moved)
    assert clf.channel_shift == 2 and clf.class_means_ is None
    F = np.concatenate([clf.recording_features(r)[0] for r in moved])
    np.testing.assert_allclose(clf.feature_center_, F.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(clf.predict_proba_features(F), clf.pipeline_.predict_proba(F - clf.feature_center_),
                               rtol=1e-9, atol=1e-12)
    assert clf.score(moved) > before + 0.3
    em = EmgGestureClassifier().fit(train).adapt_session(moved)
    assert em.class_means_.shape == (3, em.n_features_in_) and em.score(moved) >= 0.95
    est = em.pipeline_.steps[-1][1]
    assert not np.allclose(em.class_means_, est.means_)
    stream = EmgWindowStream(em)                              # the live path uses the adapted model
    np.testing.assert_allclose([o[2] for o in stream.push(moved[1].data)], em.predict_recording(moved[1])[2],
                               rtol=1e-9)
    path = em.save(tmp_path / "adapted.hsm")
    back = EmgGestureClassifier.load(path)
    np.testing.assert_allclose(back.class_means_, em.class_means_)
    for r in moved:
        np.testing.assert_allclose(back.predict_recording(r)[2], em.predict_recording(r)[2], rtol=1e-12)
    # not adapted: an empty class_means array, read back as None
    plain = EmgGestureClassifier.load(EmgGestureClassifier().fit(train).save(tmp_path / "plain.hsm"))
    assert plain.class_means_ is None and plain.recenter and plain.adapt_prior == 10.0
    cases = [
        (dict(edit_arrays=lambda a: a.update(class_means=np.zeros((2, 3)))), r"class_means must be \(3, 115\)"),
        (dict(edit_arrays=lambda a: a.update(class_means=np.full((3, 115), np.nan))), "'class_means' holds NaN"),
        (dict(edit_arrays=lambda a: a.update(feature_center=np.zeros(7))), "feature_center must be 115 finite"),
        (dict(edit_manifest=lambda m: m["params"].update(label_delay_used_ms=9000.0)), "label_delay 9000.0 ms"),
        (dict(edit_manifest=lambda m: m["params"].update(recenter="yes")), "recenter"),
        (dict(edit_manifest=lambda m: m["params"].update(adapt_prior=-1)), "adapt_prior"),
    ]
    for i, (edit, message) in enumerate(cases):
        bad = rewrite_model_file(path, tmp_path / f"bad{i}.hsm", **edit)
        with pytest.raises(ModelFileError, match=f"bad{i}.hsm.*{message}"):
            EmgGestureClassifier.load(bad)
    with pytest.raises(InputError, match="adapt_prior must be a number of windows"):
        EmgGestureClassifier(adapt_prior=-1.0).fit(train).adapt_session(moved)


def test_a_version_2_model_file_loads_as_a_model_without_delay_or_recentring(tmp_path):
    train, test = _recs(FIX / "3dc" / "train"), _recs(FIX / "3dc" / "test")
    clf = EmgGestureClassifier(label_delay_ms=0.0, skip_transitions=False, recenter=False,
                               adapt_prior=None).fit(train)

    def as_v2(m):
        m["kind_version"] = 2
        for k in ("label_delay_ms", "skip_transitions", "recenter", "adapt_prior", "label_delay_used_ms"):
            del m["params"][k]

    def arrays_v2(a):
        del a["feature_center"], a["class_means"]

    old = EmgGestureClassifier.load(rewrite_model_file(clf.save(tmp_path / "v3.hsm"), tmp_path / "v2.hsm",
                                             edit_manifest=as_v2, edit_arrays=arrays_v2))
    assert old.label_delay_ == 0.0 and not old.recenter and old.class_means_ is None
    np.testing.assert_array_equal(old.feature_center_, np.zeros(old.n_features_in_))
    for r in test:
        np.testing.assert_allclose(old.predict_recording(r)[2], clf.predict_recording(r)[2], rtol=1e-12)


def _myo(person: str, session: str) -> list:
    root = shared_path("emg_myo", "_readings_right_hand")
    return [read_myo_file(i.path) for i in list_emg_files(root / f"{person}-{session}", "myo")]


# Floors below the minimum over participants that benchmarks/bench_emg_sessions.py measures (docs/emg.md)
FLOOR_MYO_STEADY = 0.94       # measured 0.964 (12345): windows >= 1 s after a cue, raw labels
FLOOR_MYO_DELAYED = 0.89      # measured 0.907: labels delayed by the person's delay from sessions 1-2


@pytest.mark.shared_data
@pytest.mark.slow
def test_real_myo_session_3_adapted_from_10_s_of_unlabelled_emg_per_file():
    steady, delayed, old_raw, new_raw = {}, {}, {}, {}
    for person in ("10000", "10101", "12345"):
        train, test = _myo(person, "1") + _myo(person, "2"), _myo(person, "3")
        head = [dataclasses.replace(r, data=r.data[:2000], sample_labels=None) for r in test]   # labels unread
        clf = EmgGestureClassifier().fit(train).adapt_session(head)
        old = EmgGestureClassifier(label_delay_ms=0.0, skip_transitions=False, recenter=False).fit(train)
        d = int(round(clf.label_delay_ * clf.rate_hz_ / 1000.0))
        hits = {"steady": [0, 0], "delayed": [0, 0]}
        for r in test:
            starts, pred, _ = clf.predict_recording(r)
            lab = r.sample_labels
            y, _ = window_labels(lab, starts, clf.window_, d)
            hits["delayed"][0] += int((pred == y).sum())
            hits["delayed"][1] += len(y)
            change = np.flatnonzero(np.diff(lab) != 0) + 1
            idx = np.searchsorted(change, starts, side="right")
            seg0 = np.concatenate([[0], change])[idx]
            seg1 = np.concatenate([change, [len(lab)]])[idx]
            ok = (starts - seg0 >= 200) & (starts + clf.window_ <= seg1)
            raw = lab[starts + clf.window_ - 1]
            hits["steady"][0] += int((pred[ok] == raw[ok]).sum())
            hits["steady"][1] += int(ok.sum())
        steady[person] = hits["steady"][0] / hits["steady"][1]
        delayed[person] = hits["delayed"][0] / hits["delayed"][1]
        new_raw[person], old_raw[person] = clf.score(test), old.score(test)
    assert min(steady.values()) >= FLOOR_MYO_STEADY, steady
    assert min(delayed.values()) >= FLOOR_MYO_DELAYED, delayed
    assert min(new_raw.values()) >= min(old_raw.values()) + 0.02, (new_raw, old_raw)   # raw labels: 0.857 vs 0.824


def test_adapting_on_data_without_the_gestures_warns_naming_the_missing_classes():
    train, test = _recs(FIX / "3dc" / "train"), _recs(FIX / "3dc" / "test")
    with warnings.catch_warnings():
        warnings.simplefilter("error")                         # every gesture present: no warning
        EmgGestureClassifier().fit(train).adapt_session(test)
    rest = [r for r in test if r.label == 0]
    with pytest.warns(UserWarning, match=r"class\(es\) [0-9, ]+ are hardly seen in the 6 adaptation windows"):
        EmgGestureClassifier().fit(train).adapt_session(rest)   # rest only: re-centred, rest looks like a grip


def test_a_live_stream_adapts_on_its_first_samples_then_decides_as_the_adapted_model_offline():
    train, test = _recs(FIX / "3dc" / "train"), _recs(FIX / "3dc" / "test")
    moved = [dataclasses.replace(r, data=3.0 * np.roll(r.data, 2, axis=1)) for r in test]   # a new session
    clf = EmgGestureClassifier().fit(train)
    data = np.concatenate([r.data for r in moved] * 2)          # 1.5 s to adapt on, then the same 1.5 s again
    n = sum(r.n_samples for r in moved)
    whole = dataclasses.replace(moved[0], data=data, label=None, source="stream")
    live = SessionAdaptingStream(clf, n, source="test stream")
    rng = np.random.default_rng(0)
    decisions, i, before = [], 0, []
    while i < len(data):
        k = int(rng.integers(1, 400))
        out = live.push(data[i: i + k])
        if not live.adapted:
            before += out
        decisions += out
        i += k
    assert before == [] and live.adapted and live.adapt_windows == (n - clf.window_) // clf.step_ + 1 == 26
    assert clf.channel_shift == 0 and clf.class_means_ is None          # the caller's model is not changed
    offline = copy.deepcopy(clf).adapt_session([dataclasses.replace(whole, data=data[:n])])
    assert live.model.channel_shift == offline.channel_shift == 2
    starts, pred, score = offline.predict_recording(whole)
    after = starts + clf.window_ - 1 >= n                                  # windows that end after the adaptation
    assert [d[0] for d in decisions] == list(starts[after]) and [d[1] for d in decisions] == list(pred[after])
    np.testing.assert_allclose([d[2] for d in decisions], score[after], rtol=1e-9)
    truth = np.concatenate([np.full(r.n_samples, r.label) for r in moved] * 2)[starts[after] + clf.window_ - 1]
    as_trained = clf.predict_recording(whole)[1][after]
    assert np.mean(pred[after] == truth) >= np.mean(as_trained == truth) + 0.3   # measured 0.83 vs 0.33
    assert live.samples_seen == len(data) and live.samples_to_adapt == 0
    with pytest.raises(InputError, match="NaN or inf"):
        SessionAdaptingStream(clf, n).push(np.full((5, 10), np.nan))
    with pytest.raises(InputError, match=r"adapt_samples must be a whole number of samples >= one window \(250\)"):
        SessionAdaptingStream(clf, 100)
    with pytest.raises(InputError, match="needs a model trained with re-centring"):
        SessionAdaptingStream(EmgGestureClassifier(recenter=False).fit(train), n)
    rest = np.concatenate([r.data for r in moved if r.label == 0] * 2)
    with pytest.warns(UserWarning, match=r"class\(es\) [0-9, ]+ are hardly seen in the 6 adaptation windows"):
        SessionAdaptingStream(clf, 500).push(rest)
