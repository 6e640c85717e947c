"""The windowed EMG gesture recogniser: real 3DC recordings, live equivalence, persistence, bad input."""
from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import rewrite_model_file, shared_path
from sklearn.exceptions import NotFittedError

from handsyn.emg.readers import list_emg_files, read_3dc_file, read_myo_file
from handsyn.emg.recognizer import EmgGestureClassifier, EmgWindowStream
from handsyn.errors import InputError, ModelFileError

FIX = Path(__file__).parent / "fixtures" / "emg" / "3dc"


def _recs(folder: Path) -> list:
    return [read_3dc_file(i.path) for i in list_emg_files(folder, "3dc")]


@pytest.fixture(scope="module")
def fitted() -> EmgGestureClassifier:
    return EmgGestureClassifier().fit(_recs(FIX / "train"))


def test_held_out_cycle_of_real_emg_is_recognised(fitted):
    test = _recs(FIX / "test")
    assert list(fitted.classes_) == [0, 7, 8] and fitted.window_ == 250 and fitted.step_ == 50
    assert fitted.feature_set == "tdpsd+cov" and fitted.model_ == "slda"   # 18 windows a class: shrinkage
    assert fitted.n_features_in_ == 6 * 10 + 55
    for rec in test:
        starts, pred, score = fitted.predict_recording(rec)
        assert list(starts) == [0, 50, 100, 150, 200, 250]
        assert np.mean(pred == rec.label) >= 5 / 6, rec.source
        assert np.all((score > 0) & (score <= 1))
    assert fitted.score(test) >= 0.95


@pytest.mark.parametrize("model", ["lda", "slda", "logreg"])
def test_the_folded_linear_model_gives_sklearns_probabilities(model):
    recs = _recs(FIX / "train")
    for subset in (recs, [r for r in recs if r.label in (0, 7)]):      # 3 classes, and the binary case
        clf = EmgGestureClassifier(model=model).fit(subset)
        F, _ = clf.recording_features(_recs(FIX / "test")[1])
        np.testing.assert_allclose(clf.predict_proba_features(F),
                                   clf.pipeline_.predict_proba(F - clf.feature_center_), rtol=1e-9, atol=1e-12)


def test_windows_fed_live_in_odd_chunks_give_the_offline_decisions(fitted):
    rec = _recs(FIX / "test")[1]
    stream = EmgWindowStream(fitted)
    out = []
    for i in range(0, rec.n_samples, 37):
        out += stream.push(rec.data[i: i + 37])
    starts, pred, score = fitted.predict_recording(rec)
    assert [o[0] for o in out] == list(starts)
    assert [o[1] for o in out] == list(pred)
    np.testing.assert_allclose([o[2] for o in out], score, rtol=1e-9)


def test_save_load_round_trip_and_corrupt_models(fitted, tmp_path):
    path = fitted.save(tmp_path / "emg.hsm", metadata={"person": "P1"})
    back = EmgGestureClassifier.load(path)
    rec = _recs(FIX / "test")[0]
    np.testing.assert_array_equal(back.predict_recording(rec)[1], fitted.predict_recording(rec)[1])
    np.testing.assert_allclose(back.predict_recording(rec)[2], fitted.predict_recording(rec)[2], rtol=1e-12)
    assert back.metadata == {"person": "P1"} and back.rate_hz_ == 1000.0
    # a manifest whose channel count disagrees with the arrays is refused at load time
    bad = tmp_path / "bad.hsm"
    with zipfile.ZipFile(path) as zin, zipfile.ZipFile(bad, "w") as zout:
        manifest = json.loads(zin.read("manifest.json"))
        manifest["params"]["n_channels"] = 8
        manifest["params"]["channel_names"] = [f"e{i}" for i in range(8)]
        zout.writestr("manifest.json", json.dumps(manifest))
        zout.writestr("arrays.npz", zin.read("arrays.npz"))
    with pytest.raises(ModelFileError, match="bad.hsm: (EMG gesture model is inconsistent|channel_profile must be 8)"):
        EmgGestureClassifier.load(bad)
    (tmp_path / "junk.hsm").write_bytes(b"not a zip")
    with pytest.raises(ModelFileError, match="not a handsyn model file"):
        EmgGestureClassifier.load(tmp_path / "junk.hsm")



def test_stored_shift_profile_and_resolved_model_are_validated_on_load(fitted, tmp_path):
    clf = EmgGestureClassifier(channel_shift=3).fit(_recs(FIX / "train"))
    path = clf.save(tmp_path / "m.hsm")
    back = EmgGestureClassifier.load(path)
    assert back.channel_shift == 3 and back.model_ == "slda"
    np.testing.assert_allclose(back.channel_profile_, clf.channel_profile_)
    rec = _recs(FIX / "test")[0]
    np.testing.assert_array_equal(back.predict_recording(rec)[1], clf.predict_recording(rec)[1])

    def params(**kw):
        return lambda m: m["params"].update(kw)

    cases = [
        (params(channel_shift=10), "channel_shift 10 is not an integer in"),
        (params(channel_shift=True), "channel_shift True is not an integer"),
        (params(resolved_model="knn"), "resolved_model 'knn' does not fit model 'auto'"),
        (params(resolved_model="lda"), "resolved_model 'lda' but the stored pipeline's classifier"),
    ]
    for i, (edit, message) in enumerate(cases):
        bad = rewrite_model_file(path, tmp_path / f"bad{i}.hsm", edit_manifest=edit)
        with pytest.raises(ModelFileError, match=f"bad{i}.hsm: {message}"):
            EmgGestureClassifier.load(bad)
    bad = rewrite_model_file(path, tmp_path / "short.hsm", edit_arrays=lambda a: a.update(channel_profile=np.zeros(4)))
    with pytest.raises(ModelFileError, match=r"short.hsm: channel_profile must be 10 finite values"):
        EmgGestureClassifier.load(bad)
    bad = rewrite_model_file(path, tmp_path / "gone.hsm", edit_arrays=lambda a: a.pop("channel_profile"))
    with pytest.raises(ModelFileError, match="gone.hsm: channel_profile array is missing"):
        EmgGestureClassifier.load(bad)


def test_a_version_1_model_file_still_loads_without_alignment(tmp_path):
    clf = EmgGestureClassifier(feature_set="td4log+ar", model="lda", window_ms=200.0).fit(_recs(FIX / "train"))
    path = clf.save(tmp_path / "new.hsm")

    def as_v1(m):
        m["kind_version"] = 1
        for k in ("channel_shift", "resolved_model"):
            del m["params"][k]

    old = EmgGestureClassifier.load(rewrite_model_file(path, tmp_path / "v1.hsm", edit_manifest=as_v1,
                                             edit_arrays=lambda a: a.pop("channel_profile")))
    rec = _recs(FIX / "test")[0]
    np.testing.assert_array_equal(old.predict_recording(rec)[1], clf.predict_recording(rec)[1])
    assert old.model_ == "lda" and old.channel_shift == 0
    with pytest.raises(InputError, match="saved before model version 2"):
        old.estimate_channel_shift([rec])


def test_a_rotated_armband_is_found_and_undone_exactly(fitted):
    test = _recs(FIX / "test")
    ref = [fitted.predict_recording(r)[2] for r in test]
    clf = EmgGestureClassifier().fit(_recs(FIX / "train"))
    assert clf.estimate_channel_shift(test) == 0
    for k in (1, 4, 9):
        moved = [dataclasses.replace(r, data=np.roll(r.data, k, axis=1)) for r in test]  # channel c reads c - k
        clf.set_params(channel_shift=0)
        assert clf.align_channels(moved) == k
        for r, want in zip(moved, ref):
            np.testing.assert_allclose(clf.predict_recording(r)[2], want, rtol=1e-9)
        stream = EmgWindowStream(clf)                           # the live path reads the same shift
        live = [o[2] for o in stream.push(moved[1].data)]
        np.testing.assert_allclose(live, ref[1], rtol=1e-9)
    with pytest.raises(InputError, match="channel_shift must be an integer"):
        EmgGestureClassifier(channel_shift=1.5).fit(_recs(FIX / "train"))


def test_recordings_of_another_rate_or_channel_count_are_refused_by_name(fitted):
    rec = _recs(FIX / "test")[0]
    with pytest.raises(InputError, match=r"3dc_EMG_gesture_0_0.txt: sampled at 200 Hz but the model was trained "
                                         r"at 1000 Hz"):
        fitted.predict_recording(dataclasses.replace(rec, rate_hz=200.0))
    myo = read_myo_file(FIX.parent / "myo" / "7.txt")
    with pytest.raises(InputError, match=r"7.txt: (sampled at 200 Hz|8 EMG channels)"):
        fitted.predict_recording(myo)
    with pytest.raises(InputError, match="shorter than one 250 ms window"):
        fitted.predict_recording(dataclasses.replace(rec, data=rec.data[:150]))


def test_estimator_conventions_and_bad_parameters():
    with pytest.raises(NotFittedError):
        EmgGestureClassifier().predict_windows(np.zeros((1, 250, 10)))
    recs = _recs(FIX / "train")
    with pytest.raises(InputError, match="unknown EMG model 'svm'"):
        EmgGestureClassifier(model="svm").fit(recs)
    with pytest.raises(InputError, match="need at least two gesture classes"):
        EmgGestureClassifier().fit([r for r in recs if r.label == 7])
    with pytest.raises(InputError, match="2 recordings but 1 labels"):
        EmgGestureClassifier().fit(recs[:2], y=[0])


def test_myo_windows_are_labelled_by_their_last_sample():
    myo = read_myo_file(FIX.parent / "myo" / "7.txt")
    clf = EmgGestureClassifier(window_ms=200, step_ms=50, label_delay_ms=0.0).fit([myo])
    assert clf.window_ == 40 and clf.step_ == 10 and list(clf.classes_) == [0, 7]
    starts, pred, _ = clf.predict_recording(myo)
    truth = myo.sample_labels[starts + 39]
    assert np.mean(pred == truth) > 0.8


# Floors measured on the shared data (scripts/evaluate_emg.py --only 3dc myo calibration, docs/results/emg), each
# with a margin below the measured minimum over participants.
FLOOR_3DC_MIN = 0.89          # measured minimum 0.914 (Participant2); old default 0.880, TD4 floor 0.764
FLOOR_MYO_MIN = 0.80          # sessions 1-2 -> 3, measured minimum 0.824 (12345)
FLOOR_CALIBRATION_10S = 0.88  # 2.5 s of each gesture from each of the 4 train cycles: measured minimum 0.912


@pytest.mark.shared_data
@pytest.mark.slow
def test_real_3dc_every_participant_on_unseen_cycles_is_above_the_floor():
    accs, old = {}, {}
    for part in ("Participant1", "Participant2"):
        root = shared_path("emg_3dc", part)
        train, test = _recs(root / "train"), _recs(root / "test")
        accs[part] = EmgGestureClassifier().fit(train).score(test)
        old[part] = EmgGestureClassifier(feature_set="td4log+ar", model="lda", window_ms=200.0).fit(train).score(test)
    assert min(accs.values()) >= FLOOR_3DC_MIN, accs
    assert min(accs.values()) > min(old.values()) + 0.02, (accs, old)


@pytest.mark.shared_data
@pytest.mark.slow
def test_real_3dc_calibration_of_4_repetitions_of_2_5_s_per_gesture():
    accs = {}
    for part in ("Participant1", "Participant2"):
        root = shared_path("emg_3dc", part)
        short = [dataclasses.replace(r, data=r.data[:2500]) for r in _recs(root / "train")]   # 4 x 2.5 s
        clf = EmgGestureClassifier().fit(short)
        assert clf.model_ == "lda"                         # 4 x 46 windows a class >= 1.5 x 115 features
        accs[part] = clf.score(_recs(root / "test"))
    assert min(accs.values()) >= FLOOR_CALIBRATION_10S, accs


@pytest.mark.shared_data
@pytest.mark.slow
def test_real_myo_session_3_of_every_participant_and_a_rotated_armband():
    root = shared_path("emg_myo", "_readings_right_hand")
    accs = {}
    for person in ("10000", "10101", "12345"):
        def recs(session: str) -> list:
            return [read_myo_file(i.path) for i in list_emg_files(root / f"{person}-{session}", "myo")]
        clf = EmgGestureClassifier().fit(recs("1") + recs("2"))
        test = recs("3")
        accs[person] = clf.score(test)
        moved = [dataclasses.replace(r, data=np.roll(r.data, 2, axis=1)) for r in test]   # 90 degrees round
        head = [dataclasses.replace(r, data=r.data[:2000], sample_labels=r.sample_labels[:2000]) for r in moved]
        assert clf.score(moved) < accs[person] - 0.2                    # a rotation breaks the model ...
        assert clf.align_channels(head) == 2                            # ... 10 s of each file find it, unlabelled
        assert clf.score(moved) == pytest.approx(accs[person], abs=1e-12)
    assert min(accs.values()) >= FLOOR_MYO_MIN, accs


@pytest.mark.shared_data
@pytest.mark.slow
def test_real_3dc_participant_train_cycles_to_test_cycles_beats_the_lda_floor():
    root = shared_path("emg_3dc", "Participant1")
    train, test = _recs(root / "train"), _recs(root / "test")
    ours = EmgGestureClassifier().fit(train).score(test)
    floor = EmgGestureClassifier(feature_set="td4").fit(train).score(test)
    assert ours >= 0.90 and ours > floor + 0.02, (ours, floor)
