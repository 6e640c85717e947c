"""The windowed EMG gesture recogniser: real 3DC recordings, live equivalence, persistence, bad input."""
from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_path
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
    assert list(fitted.classes_) == [0, 7, 8] and fitted.window_ == 200 and fitted.step_ == 50
    for rec in test:
        starts, pred, score = fitted.predict_recording(rec)
        assert list(starts) == [0, 50, 100, 150, 200, 250, 300]
        assert np.mean(pred == rec.label) >= 6 / 7, rec.source
        assert np.all((score > 0) & (score <= 1))
    assert fitted.score(test) >= 0.95


@pytest.mark.parametrize("model", ["lda", "logreg"])
def test_the_folded_linear_model_gives_sklearns_probabilities(model):
    recs = _recs(FIX / "train")
    for subset in (recs, [r for r in recs if r.label in (0, 7)]):      # 3 classes, and the binary case
        clf = EmgGestureClassifier(model=model).fit(subset)
        F, _ = clf.recording_features(_recs(FIX / "test")[1])
        np.testing.assert_allclose(clf.predict_proba_features(F), clf.pipeline_.predict_proba(F),
                                   rtol=1e-9, atol=1e-12)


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
    with pytest.raises(ModelFileError, match="bad.hsm: EMG gesture model is inconsistent"):
        EmgGestureClassifier.load(bad)
    (tmp_path / "junk.hsm").write_bytes(b"not a zip")
    with pytest.raises(ModelFileError, match="not a handsyn model file"):
        EmgGestureClassifier.load(tmp_path / "junk.hsm")


def test_recordings_of_another_rate_or_channel_count_are_refused_by_name(fitted):
    rec = _recs(FIX / "test")[0]
    with pytest.raises(InputError, match=r"3dc_EMG_gesture_0_0.txt: sampled at 200 Hz but the model was trained "
                                         r"at 1000 Hz"):
        fitted.predict_recording(dataclasses.replace(rec, rate_hz=200.0))
    myo = read_myo_file(FIX.parent / "myo" / "7.txt")
    with pytest.raises(InputError, match=r"7.txt: (sampled at 200 Hz|8 EMG channels)"):
        fitted.predict_recording(myo)
    with pytest.raises(InputError, match="shorter than one 200 ms window"):
        fitted.predict_recording(dataclasses.replace(rec, data=rec.data[:150]))


def test_estimator_conventions_and_bad_parameters():
    with pytest.raises(NotFittedError):
        EmgGestureClassifier().predict_windows(np.zeros((1, 200, 10)))
    recs = _recs(FIX / "train")
    with pytest.raises(InputError, match="unknown EMG model 'svm'"):
        EmgGestureClassifier(model="svm").fit(recs)
    with pytest.raises(InputError, match="need at least two gesture classes"):
        EmgGestureClassifier().fit([r for r in recs if r.label == 7])
    with pytest.raises(InputError, match="2 recordings but 1 labels"):
        EmgGestureClassifier().fit(recs[:2], y=[0])


def test_myo_windows_are_labelled_by_their_last_sample():
    myo = read_myo_file(FIX.parent / "myo" / "7.txt")
    clf = EmgGestureClassifier(window_ms=200, step_ms=50).fit([myo])
    assert clf.window_ == 40 and clf.step_ == 10 and list(clf.classes_) == [0, 7]
    starts, pred, _ = clf.predict_recording(myo)
    truth = myo.sample_labels[starts + 39]
    assert np.mean(pred == truth) > 0.8


@pytest.mark.shared_data
@pytest.mark.slow
def test_real_3dc_participant_train_cycles_to_test_cycles_beats_the_lda_floor():
    root = shared_path("emg_3dc", "Participant1")
    train, test = _recs(root / "train"), _recs(root / "test")
    ours = EmgGestureClassifier().fit(train).score(test)
    floor = EmgGestureClassifier(feature_set="td4").fit(train).score(test)
    assert ours >= 0.90 and ours > floor + 0.02, (ours, floor)
