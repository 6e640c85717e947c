"""Open-set rejection of static gestures (handsyn.gestures.static_openset): real hands, model files, overrides."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _fuzz import write_zip, zip_members
from _common_photos import PHOTOS, TRUTH, labelled_photos, shipped_common
from conftest import FIXTURES, shared_path

from handsyn.cli.main import main
from handsyn.datasets import landmarks_array, read_any_landmark_table, read_landmark_table
from handsyn.errors import InputError, ModelFileError
from handsyn.gestures.choice import gesture_recognizer
from handsyn.gestures.common_gesture_model import CommonGestureClassifier
from handsyn.gestures.recognize import recognize_table
from handsyn.gestures.static_classifier import StaticGestureClassifier
from handsyn.gestures.static_openset import (REJECT_LABEL, calibration_folds, check_reject_threshold,
                                             confidence_threshold, fit_novelty)

STATIC = FIXTURES / "static"
@pytest.fixture(scope="module")
def common() -> CommonGestureClassifier:
    return shipped_common()


@pytest.fixture(scope="module")
def photos() -> pd.DataFrame:
    return labelled_photos()


@pytest.fixture(scope="module")
def kazuhito() -> pd.DataFrame:
    """Kazuhito's keypoints (Open, Close, Pointer), every 100th row per class, as two 'recordings' by time."""
    df = read_any_landmark_table(STATIC / "keypoint_sample.csv")
    return df.assign(source=np.where(np.arange(len(df)) % 2 == 0, "even", "odd"))


@pytest.fixture(scope="module")
def video_table() -> pd.DataFrame:
    """The 621 real frames of the human-hand video fixture (image landmarks) as a landmark table: six recordings
    of about 100 frames, the first and second half of the video as two labels (real hands; file mechanics)."""
    img = np.load(FIXTURES / "human_hand_video_landmarks.npz")["image"].astype(float)
    cols = {f"{a}{j}": img[:, j, k] for j in range(21) for k, a in enumerate("xyz")}
    n = len(img)
    return pd.DataFrame({"source": [f"part{i // 104}" for i in range(n)], "frame": np.arange(n),
                         "label": np.where(np.arange(n) < n // 2, "first", "second"), **cols})


def test_shipped_model_stores_an_operating_point_from_held_out_people(common):
    cal = common.novelty_.calibration
    assert np.isfinite(common.reject_threshold_) and common.reject_threshold_ > 0
    assert cal["folds"].startswith("leave one of 4 groups out") and cal["n_folds"] == 4
    assert cal["accept"] == common.reject_accept


def test_shipped_model_keeps_known_photos_of_new_people(common, photos):
    """The photos (people never trained on) are named right and none is refused at the stored point."""
    pred = common.predict_table(photos)[0]
    assert list(pred) == [TRUTH[s] for s in photos["source"]]
    assert not common.refused(landmarks_array(photos), (photos["image_width"], photos["image_height"])).any()


@pytest.fixture(scope="module")
def kazuhito_full() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All of Kazuhito's keypoints (shared data) as the common labels, in two halves by time as two groups."""
    kp = pd.read_csv(shared_path("mediapipe_keypoints", "keypoint.csv"), header=None)
    cls = kp[0].to_numpy()
    half = np.where(np.arange(len(cls)) < len(cls) // 2, "first", "second")
    return (kp.iloc[:, 1:43].to_numpy(float).reshape(-1, 21, 2),
            np.array(["open_palm", "closed_fist", "pointing_up"])[cls], half)


@pytest.mark.parametrize("family", ["common", "static"])
def test_untaught_shape_of_a_new_person_is_refused(family, kazuhito_full, photos):
    """Taught Kazuhito's open palm, fist and pointer, the threshold keeping 95 % of held-out hands: the victory
    photo (another person, a shape never taught) is refused; the pointing-up photo and woman_hands.jpg's two open
    palms (other people, taught shapes) pass. (At the default 99 % the victory photo is named: pointing_up by the
    common model, closed_fist by the static one.)"""
    lm, y, groups = kazuhito_full
    clf = (CommonGestureClassifier(n_augment=1, hidden=32, reject_accept=0.95, confidence_accept=None)
           if family == "common"
           else StaticGestureClassifier(reject_accept=0.95))
    clf.fit(lm, y, groups=groups)
    assert clf.novelty_.calibration["folds"] == "leave one of 2 groups out"
    df = pd.read_csv(PHOTOS)
    pick = df[df["source"].isin(["hand_media/victory.jpg", "hand_media/pointing_up.jpg",
                                 "hand_media/woman_hands.jpg"])].reset_index(drop=True)
    size = (pick["image_width"].to_numpy(), pick["image_height"].to_numpy())
    hands = landmarks_array(pick)
    pred = (clf.predict(hands, size) if family == "common" else clf.predict(hands[..., :2], image_size=size))
    expected = {"hand_media/victory.jpg": REJECT_LABEL, "hand_media/pointing_up.jpg": "pointing_up",
                "hand_media/woman_hands.jpg": "open_palm"}
    assert list(pred) == [expected[s] for s in pick["source"]]
    nov = clf.novelty(hands, size) if family == "common" else clf.novelty(hands[..., :2], image_size=size)
    assert nov[pick["source"] == "hand_media/victory.jpg"].min() > clf.reject_threshold_ > nov[
        pick["source"] != "hand_media/victory.jpg"].max()


def test_static_classifier_refuses_more_untaught_than_taught_hands(kazuhito_full):
    """Taught only Open and Close (two halves of the recording as groups): about a tenth of his Pointer hands is
    refused at the stored point (measured 10.5 %), at most 1 % of Open and Close. The novelty alone does not refuse
    most of them: his Close holds fists with a raised thumb or finger (``benchmarks/bench_static_openset.py``)."""
    lm, y, groups = kazuhito_full
    taught = y != "pointing_up"
    clf = StaticGestureClassifier().fit(lm[taught], y[taught], groups=groups[taught])
    pred = clf.predict(lm)
    assert np.mean(pred[~taught] == REJECT_LABEL) >= 0.08
    assert np.mean(pred[taught] == REJECT_LABEL) <= 0.01
    assert np.mean(clf.predict(lm, reject_threshold=np.inf)[~taught] == REJECT_LABEL) == 0


def test_threshold_override(common, photos):
    lm, size = landmarks_array(photos), (photos["image_width"], photos["image_height"])
    nov = common.novelty(lm, size)
    assert nov.shape == (len(photos),) and (nov > 0).all()
    low = float(nov.min()) / 2
    assert (common.predict(lm, size, reject_threshold=low) == REJECT_LABEL).all()
    assert list(common.predict(lm, size, reject_threshold=np.inf)) == [TRUTH[s] for s in photos["source"]]
    rec = gesture_recognizer("common", reject_threshold=low)
    assert rec.predict_one(lm[0], (photos["image_width"][0], photos["image_height"][0]))[0] == REJECT_LABEL
    assert set(recognize_table(photos, "common", reject_threshold=low)["gesture"]) == {REJECT_LABEL}
    for bad in (0, -1, "x", True):
        with pytest.raises(InputError, match="reject_threshold must be a positive number"):
            common.predict(lm, size, reject_threshold=bad)
    assert check_reject_threshold("inf") == np.inf


def test_model_file_round_trip_keeps_the_operating_point(tmp_path, video_table):
    clf = StaticGestureClassifier().fit_table(video_table)
    assert clf.novelty_.calibration["folds"] == "leave one of 6 groups out" and np.isfinite(clf.reject_threshold_)
    back = StaticGestureClassifier.load(clf.save(tmp_path / "m.hsm"))
    assert back.reject_threshold_ == clf.reject_threshold_ and back.reject_accept == clf.reject_accept
    assert back.novelty_.calibration == clf.novelty_.calibration
    lm = landmarks_array(video_table)
    np.testing.assert_allclose(back.novelty(lm), clf.novelty(lm))
    assert np.array_equal(back.predict(lm), clf.predict(lm))
    assert np.array_equal(back.predict(lm, reject_threshold=1e-9), np.full(len(lm), REJECT_LABEL))


def test_too_few_held_out_hands_give_no_threshold(kazuhito):
    clf = StaticGestureClassifier().fit_table(kazuhito)
    assert clf.reject_threshold_ == np.inf
    assert clf.novelty_.calibration["reason"].startswith("only ")
    assert not (clf.predict(landmarks_array(kazuhito)) == REJECT_LABEL).any()


def test_common_model_file_round_trip(tmp_path, photos):
    asl = read_landmark_table(STATIC / "asl_letters_sample.csv")
    groups = np.arange(len(asl)) % 3
    clf = CommonGestureClassifier(n_augment=1, hidden=16).fit(landmarks_array(asl), asl["label"], groups=groups)
    assert clf.novelty_.calibration["folds"] == "leave one of 3 groups out"
    back = CommonGestureClassifier.load(clf.save(tmp_path / "c.hsm"))
    assert back.reject_threshold_ == clf.reject_threshold_
    lm = landmarks_array(photos)
    np.testing.assert_allclose(back.novelty(lm), clf.novelty(lm))


def _rewrite(path: Path, out: Path, change) -> Path:
    members = zip_members(path)
    man = json.loads(members["manifest.json"])
    change(man["params"])
    out.write_bytes(write_zip({**members, "manifest.json": json.dumps(man).encode()}))
    return out


@pytest.mark.parametrize("change, key", [
    (lambda p: p["novelty"].update(threshold=-1.0), "novelty.threshold"),
    (lambda p: p["novelty"].update(threshold="high"), "novelty.threshold"),
    (lambda p: p["novelty"].update(classes=["a"]), "novelty.classes"),
    (lambda p: p.pop("novelty"), "novelty"),
    (lambda p: p.update(reject_accept=2), "reject_accept"),
])
def test_corrupt_operating_point_is_a_model_file_error(tmp_path, video_table, change, key):
    good = StaticGestureClassifier().fit_table(video_table).save(tmp_path / "m.hsm")
    bad = _rewrite(good, tmp_path / "bad.hsm", change)
    with pytest.raises(ModelFileError, match=rf"bad\.hsm: corrupt .*'{key}'"):
        StaticGestureClassifier.load(bad)


def test_corrupt_novelty_arrays_are_a_model_file_error(tmp_path, video_table):
    import io

    good = StaticGestureClassifier().fit_table(video_table).save(tmp_path / "m.hsm")
    members = zip_members(good)
    arrays = dict(np.load(io.BytesIO(members["arrays.npz"])))
    arrays["novelty_means"] = arrays["novelty_means"][:, :3]
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    (tmp_path / "bad.hsm").write_bytes(write_zip({**members, "arrays.npz": buf.getvalue()}))
    with pytest.raises(ModelFileError, match=r"bad\.hsm: corrupt open-set rejection \('novelty_means'"):
        StaticGestureClassifier.load(tmp_path / "bad.hsm")


def test_calibration_folds_hold_out_whole_groups():
    y = np.array(list("aabbaabb"))
    folds, how = calibration_folds(y, np.array([0, 0, 0, 0, 1, 1, 1, 1]))
    assert how == "leave one of 2 groups out"
    assert [sorted(te) for _, te in folds] == [[0, 1, 2, 3], [4, 5, 6, 7]]
    _, how = calibration_folds(y, None)
    assert how == "each label's later rows held out"


def test_threshold_keeps_the_accepted_fraction_of_held_out_people():
    rng = np.random.default_rng(0)
    Z = np.concatenate([rng.normal(0, 1, (400, 3)), rng.normal(5, 1, (400, 3))])
    y = np.repeat(["a", "b"], 400)
    groups = np.tile(np.repeat([0, 1, 2, 3], 100), 2)
    nm = fit_novelty(Z, y, groups=groups, accept=0.9)
    assert abs(np.mean(nm.score(rng.normal(0, 1, (4000, 3))) <= nm.threshold) - 0.9) < 0.04
    assert (nm.score(np.full((5, 3), 20.0)) > nm.threshold).all()


def test_cli_train_static_reject_data_and_threshold_options(tmp_path, video_table, capsys):
    data = tmp_path / "hands.csv"
    video_table[video_table["frame"] % 3 > 0].to_csv(data, index=False)
    rej = tmp_path / "rej.csv"
    video_table[video_table["frame"] % 3 == 0].drop(columns=["label"]).iloc[::4].to_csv(rej, index=False)
    model = tmp_path / "m.hsm"
    assert main(["train", "static", "--data", str(data), "--reject-data", str(rej), "-o", str(model)]) == 0
    out = capsys.readouterr().out
    assert "refuses hands with novelty >" in out and "leave one of 6 groups out" in out
    clf = StaticGestureClassifier.load(model)
    assert list(clf.classes_) == ["first", REJECT_LABEL, "second"]
    pred = tmp_path / "p.csv"
    assert main(["predict", str(model), str(data), "--reject-threshold", "1e-9", "-o", str(pred)]) == 0
    assert set(pd.read_csv(pred)["predicted"]) == {REJECT_LABEL}
    assert main(["recognize", str(data), "--gestures", str(model), "--reject-threshold", "inf",
                 "-o", str(tmp_path / "r.csv")]) == 0
    assert (pd.read_csv(tmp_path / "r.csv")["gesture"] != REJECT_LABEL).mean() > 0.9
    assert main(["predict", str(model), str(data), "--reject-threshold", "-2", "-o", str(pred)]) != 0
    assert "must be a positive number" in capsys.readouterr().err


def test_shipped_model_refuses_few_known_hands_of_another_person(common):
    """Kazuhito's Open / Close / upward Pointer hands (shared data, trained on): the distance check refuses at most
    2 %; with the confidence check (issue 21 section 6: calibrated to keep 85 % of held-out people's hands) at most
    7 % (measured 5.2 %; the model before it 0.2 %)."""
    kp = pd.read_csv(shared_path("mediapipe_keypoints", "keypoint.csv"), header=None)
    lm = kp.iloc[:, 1:43].to_numpy(float).reshape(-1, 21, 2)
    v = lm[:, 8] - lm[:, 5]
    up = (kp[0].to_numpy() < 2) | (np.abs(np.degrees(np.arctan2(v[:, 0], -v[:, 1]))) <= 35)
    assert np.mean(common.novelty(lm[up], unknown_aspect=1.0) > common.reject_threshold_) <= 0.02
    assert np.mean(common.refused(lm[up], unknown_aspect=1.0)) <= 0.07


def test_compiled_per_frame_path_refuses_the_same_hands(common, photos):
    """``handsyn run``'s one-hand path (the compiled kernel and its compiled class distance) agrees with the model's
    batch ``refused`` at thresholds between the photos' own novelties."""
    lm = landmarks_array(photos)
    sizes = list(zip(photos["image_width"], photos["image_height"]))
    nov = np.sort(common.novelty(lm, (photos["image_width"], photos["image_height"])))
    for thr in (*((nov[:-1] + nov[1:]) / 2), common.reject_threshold_):
        rec = gesture_recognizer("common", reject_threshold=thr)
        assert not rec.jit or rec._check is not None
        got = [rec.predict_one(h, s)[0] == REJECT_LABEL for h, s in zip(lm, sizes)]
        want = common.refused(lm, (photos["image_width"], photos["image_height"]), reject_threshold=thr)
        assert got == list(want)
        assert sum(got) == int(np.sum(nov > thr))


def test_shipped_model_stores_a_confidence_threshold_from_held_out_people(common):
    cal = common.confidence_calibration_
    assert 0.3 < common.confidence_threshold_ < 1
    assert cal["folds"] == "leave one of 4 groups out" and cal["n_folds"] == 4 and cal["accept"] == 0.99
    assert common.confidence_accept == 0.99


def test_confidence_threshold_keeps_the_accepted_fraction_of_each_held_out_person():
    rng = np.random.default_rng(0)
    small, large = rng.uniform(0.0, 1.0, 100), rng.uniform(0.5, 1.0, 2000)   # two people, weighted equally
    thr, cal = confidence_threshold([small, large], accept=0.8)
    kept = 0.5 * np.mean(small >= thr) + 0.5 * np.mean(large >= thr)
    assert abs(kept - 0.8) < 0.01 and cal["held_out_rows"] == 2100 and cal["n_folds"] == 2
    thr, cal = confidence_threshold([small[:50]], accept=0.8)
    assert thr == 0.0 and cal["reason"].startswith("only 50 held-out hands")
    with pytest.raises(InputError, match="accept must be in"):
        confidence_threshold([small], accept=1.0)


def test_confidence_check_refuses_untaught_hands_of_a_new_person(kazuhito_full):
    """Taught Kazuhito's open palm and fist (two halves of his recording as the groups): the confidence check
    refuses far more of his untaught Pointer hands than of his taught hands (measured 33.3 % vs 0.7 %; the distance
    check 0.4 % vs 0.1 %), and a hand is
    refused exactly when it is below the confidence threshold or beyond the distance threshold."""
    lm, y, groups = kazuhito_full
    taught = y != "pointing_up"
    # at the strict level (0.85 of held-out hands kept; the default keeps 0.99, the distance check's rule)
    clf = CommonGestureClassifier(n_augment=1, hidden=32, confidence_accept=0.85).fit(lm[taught], y[taught],
                                                                                     groups=groups[taught])
    assert clf.confidence_calibration_["folds"] == "leave one of 2 groups out"
    off = clf.refused(lm, unknown_aspect=1.0)
    unsure = clf.predict_proba(lm, unknown_aspect=1.0).max(axis=1) < clf.confidence_threshold_
    far = clf.novelty(lm, unknown_aspect=1.0) > clf.reject_threshold_
    assert np.array_equal(off, unsure | far)
    assert np.mean(unsure[~taught]) >= 0.25 and np.mean(unsure[taught]) <= 0.02
    assert not clf.refused(lm, unknown_aspect=1.0, reject_threshold=np.inf).any()


def test_compiled_per_frame_path_applies_the_confidence_check(common):
    """``handsyn run``'s one-hand path refuses exactly the frames the batch model refuses, on the 621 frames of the
    human-hand video (another person), some of them by the confidence check alone."""
    npz = np.load(FIXTURES / "human_hand_video_landmarks.npz")
    lm, size = npz["image"].astype(float), (1280.0, 720.0)
    rec = gesture_recognizer("common")
    got = np.array([rec.predict_one(h, size)[0] for h in lm])
    want = common.predict(lm, size)
    assert list(got) == list(want)
    unsure = common.predict_proba(lm, size).max(axis=1) < common.confidence_threshold_
    assert unsure.any() and (want[unsure] == REJECT_LABEL).all()


def test_corrupt_confidence_is_a_model_file_error(tmp_path):
    from handsyn.gestures.common_gesture_model import common_model_path

    for bad_value in (1.5, "high", None):
        bad = _rewrite(common_model_path(), tmp_path / "bad.hsm",
                       lambda p: p["confidence"].update(threshold=bad_value))
        with pytest.raises(ModelFileError, match=r"bad\.hsm: .*confidence"):
            CommonGestureClassifier.load(bad)


def test_run_time_confidence_overrides_the_stored_threshold(common, photos, video_table):
    """``reject_confidence`` (``--reject-confidence``): the stored threshold by default, 0 turns the check off, a
    higher level refuses exactly the hands below it; the same in the batch model, the compiled per-frame path,
    tables and a ``train static`` model (which stores no confidence check)."""
    lm, size = landmarks_array(photos), (photos["image_width"], photos["image_height"])
    conf = common.confidence(lm, size)
    truth = [TRUTH[s] for s in photos["source"]]
    assert list(common.predict(lm, size)) == truth                              # every photo named at the stored point
    level = float(np.sort(conf)[:2].mean())                                     # between the two least sure photos
    strict = common.predict(lm, size, reject_confidence=level)
    assert list(strict) == [REJECT_LABEL if c < level else t for c, t in zip(conf, truth)]
    assert np.sum(strict == REJECT_LABEL) == 1
    assert set(recognize_table(photos, "common", reject_confidence=level)["gesture"]) == {REJECT_LABEL, *truth} \
        and list(recognize_table(photos, "common", reject_confidence=level)["gesture"]) == list(strict)
    # another person's video (621 frames): the stored check refuses 76 frames, without it 21 (the model's own
    # none), at 0.9 223
    npz = np.load(FIXTURES / "human_hand_video_landmarks.npz")
    v, vs = npz["image"].astype(float), (1280.0, 720.0)
    vconf, far = common.confidence(v, vs), common.novelty(v, vs) > common.reject_threshold_
    own_none = common.predict(v, vs, reject_threshold=np.inf) == REJECT_LABEL
    counts = {}
    for p in (None, 0.0, 0.9):
        got = common.predict(v, vs, reject_confidence=p)
        level = common.confidence_threshold_ if p is None else p
        assert np.array_equal(got == REJECT_LABEL, own_none | far | (vconf < level)), p
        rec = gesture_recognizer("common", reject_confidence=p)                   # handsyn run's one-hand path
        assert [rec.predict_one(h, vs)[0] for h in v] == list(got), p
        counts[p] = int(np.sum(got == REJECT_LABEL))
    assert counts[0.0] < counts[None] < counts[0.9], counts                     # measured 21 < 76 < 223
    only = common.predict(v, vs, reject_threshold=np.inf, reject_confidence=0.9)   # the confidence check alone
    assert np.array_equal(only == REJECT_LABEL, own_none | (vconf < 0.9))
    from handsyn.runtime.warmup import recognizer_twin
    rec = gesture_recognizer("common", reject_confidence=0.9)
    assert recognizer_twin(rec, jit=not rec.jit).reject_confidence == 0.9
    # a 'train static' model: no stored check, a run-time level refuses its unsure rows
    clf = StaticGestureClassifier().fit_table(video_table)
    names, score = clf.predict_table(video_table)
    sure, _ = clf.predict_table(video_table, reject_confidence=0.0)
    assert list(sure) == list(names)
    unsure, _ = clf.predict_table(video_table, reject_confidence=0.999)
    assert np.array_equal(unsure == REJECT_LABEL, (names == REJECT_LABEL) | (score < 0.999))
    assert 0 < np.sum(unsure == REJECT_LABEL) < len(video_table)
    for bad in (-0.1, 1.5, float("nan"), "x", True):
        with pytest.raises(InputError, match=r"reject_confidence must be a probability in \[0, 1\]"):
            common.predict(lm, size, reject_confidence=bad)
    with pytest.raises(InputError, match="asl-rules recogniser has no confidence check"):
        gesture_recognizer("asl-rules", reject_confidence=0.5)


def test_cli_reject_confidence_option(tmp_path, capsys):
    """``predict`` and ``recognize`` take --reject-confidence; a value outside [0, 1] is one clear error, in
    ``run`` too, before anything starts."""
    from conftest import one_error_line

    outs = {}
    for level in (None, "0", "0.995"):
        out = tmp_path / f"p{level}.csv"
        argv = ["predict", "common", str(PHOTOS), "-o", str(out)] + ([] if level is None else
                                                                     ["--reject-confidence", level])
        assert main(argv) == 0
        outs[level] = pd.read_csv(out)
        r = tmp_path / f"r{level}.csv"
        assert main(["recognize", str(PHOTOS), "-o", str(r)] + ([] if level is None else
                                                                 ["--reject-confidence", level])) == 0
        assert list(pd.read_csv(r)["gesture"]) == list(outs[level]["predicted"])
    n = {k: int((v["predicted"] == REJECT_LABEL).sum()) for k, v in outs.items()}
    assert n["0"] <= n[None] < n["0.995"], n
    capsys.readouterr()
    for argv in (["predict", "common", str(PHOTOS), "-o", str(tmp_path / "x.csv"), "--reject-confidence", "1.5"],
                 ["recognize", str(PHOTOS), "--reject-confidence", "-0.1"],
                 ["run", "--source", str(PHOTOS), "--reject-confidence", "nan"]):
        assert main(argv) == 2, argv
        assert "--reject-confidence must be a probability in [0, 1]" in one_error_line(capsys), argv
    assert main(["recognize", str(PHOTOS), "--gestures", "asl-rules", "--reject-confidence", "0.5"]) == 2
    assert "--reject-confidence: the asl-rules recogniser has no confidence check" in one_error_line(capsys)
