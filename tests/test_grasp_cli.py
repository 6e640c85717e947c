"""``handsyn emg calibrate`` and ``handsyn emg grasp --sim`` on real EMG slices (tests/fixtures/emg, Participant 1
of the 3DC dataset): the stored calibration, V(t) never in raw units, the contact grasp with its numbers and a
rendered frame, a stream that stops, and the live LSL path."""
from __future__ import annotations

import threading
import time
import uuid
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pandas as pd
import pytest
from conftest import one_error_line

from handsyn.cli.main import main
from handsyn.emg.grasp import EmgCalibration
from handsyn.emg.readers import read_3dc_file
from handsyn.errors import InputError, ModelFileError
from handsyn.persist import save_model

FIX = Path(__file__).parent / "fixtures"
EMG = FIX / "emg" / "3dc"
REST, MVC = EMG / "train" / "3dc_EMG_gesture_0_0.txt", EMG / "train" / "3dc_EMG_gesture_0_7.txt"
MVC2 = EMG / "train" / "3dc_EMG_gesture_1_7.txt"


def _write_3dc(path: Path, *slices: Path) -> Path:
    """Real slices end to end, in the armband's own format (a 0.5 s slice alone is too short for a 1 Hz envelope)."""
    data = np.vstack([read_3dc_file(s).data for s in slices])
    path.write_text("\n".join(",".join(str(int(v)) for v in row) for row in data) + "\n")
    return path


@pytest.fixture
def calibration(tmp_path, monkeypatch) -> Path:
    """A calibration from the train cycles (rest; power grips of cycles 0 and 1, 2 s), stored where 'emg grasp'
    looks by default."""
    path = tmp_path / "cal" / "emg_calibration.hsm"
    monkeypatch.setenv("HANDSYN_EMG_CALIBRATION", str(path))
    mvc = _write_3dc(tmp_path / "3dc_EMG_gesture_9_7.txt", MVC, MVC2, MVC, MVC2)
    assert main(["emg", "calibrate", "--rest", str(REST), "--max", str(mvc)]) == 0
    return path


def _grip_file(tmp_path: Path, seconds: int = 3) -> Path:
    """The held-out test cycle: rest (0.5 s) then its power grip held for ``seconds`` s."""
    test = EMG / "test"
    return _write_3dc(tmp_path / "3dc_EMG_gesture_0_7.txt", test / "3dc_EMG_gesture_0_0.txt",
                      *[test / "3dc_EMG_gesture_0_7.txt"] * (2 * seconds))


def test_calibration_round_trips_and_sets_v_to_1_at_the_mvc(calibration, tmp_path):
    cal = EmgCalibration.load(calibration)
    mvc_rec = read_3dc_file(tmp_path / "3dc_EMG_gesture_9_7.txt")
    mvc = EmgCalibration.from_recordings(read_3dc_file(REST), mvc_rec)
    np.testing.assert_array_equal(cal.threshold, mvc.threshold)
    np.testing.assert_array_equal(cal.scale, mvc.scale)
    assert cal.rate_hz == 1000.0 and cal.n_channels == 10 and cal.sources["mvc"] == [mvc_rec.source]
    from handsyn.emg import linear_envelope
    v = cal.rest_threshold().activation(linear_envelope(mvc_rec))
    assert 0.7 < np.percentile(v, 95) < 1.3                         # the MVC itself reads about 1
    with pytest.raises(InputError, match="8 channels at 200 Hz, but the calibration was made on 10 channels"):
        cal.check(8, 200.0, "myo")


@pytest.mark.parametrize("key, value, message", [
    ("threshold", np.array([1.0, np.nan]), ".*threshold.* NaN"),
    ("threshold", np.array([1.0, -1.0]), "threshold: must be finite envelope values >= 0"),
    ("scale", np.array([1.0, -2.0]), "scale: must be finite values > 0"),
    ("used", np.array([False, False]), "used: must be booleans"),
])
def test_a_bad_stored_calibration_names_file_and_key(tmp_path, key, value, message):
    arrays = {"threshold": np.array([1.0, 2.0]), "scale": np.array([3.0, 4.0]), "used": np.array([True, True])}
    arrays[key] = value
    p = save_model(tmp_path / "bad.hsm", "emg-grasp-calibration", 1,
                   {"rate_hz": 1000.0, "k": 3.0, "envelope": {"highpass_hz": 30, "lowpass_hz": 1, "order": 4}},
                   arrays)
    with pytest.raises(ModelFileError, match=f"{p}: {message}"):
        EmgCalibration.load(p)


def test_grasp_reads_the_stored_calibration_by_default(calibration, tmp_path, capsys):
    out = tmp_path / "q.csv"
    assert main(["emg", "grasp", str(_grip_file(tmp_path)), "-o", str(out)]) == 0
    cap = capsys.readouterr()
    assert f"x the MVC of {calibration}" in cap.out and "warning" not in cap.err
    v = pd.read_csv(out)["activation"]
    assert 0.3 < v.iloc[-500:].median() < 2.0                        # normalised: the grip reads near its MVC


def test_grasp_sim_closes_the_hand_on_the_object_and_measures_the_grip(calibration, tmp_path, capsys):
    out, png = tmp_path / "sim.csv", tmp_path / "grip.png"
    assert main(["emg", "grasp", str(_grip_file(tmp_path)), "--sim", "--release", "1.5", "--render", str(png),
                 "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "capsule" in text and "(held)" in text and "time to grip" in text
    df = pd.read_csv(out)
    assert list(df.columns[:6]) == ["time_s", "activation", "force_n", "penetration_mm", "slip_mm", "contacts"]
    held = df[df["time_s"] > 1.6]
    assert held["force_n"].min() > 2 and held["slip_mm"].max() < 1.0 and df["penetration_mm"].max() < 1.0
    img = iio.imread(png)
    assert img.shape == (640, 640, 3)
    blue = (img[..., 2].astype(int) - img[..., 0] > 80)              # the object is in view, behind the fingers
    assert 0.01 < blue.mean() < 0.5


def test_grasp_sim_when_the_emg_stops_holds_then_relaxes(calibration, tmp_path):
    out = tmp_path / "sim.csv"
    assert main(["emg", "grasp", str(_grip_file(tmp_path, 5)), "--sim", "--release", "1.5", "--emg-stops", "2.0",
                 "-o", str(out)]) == 0
    df = pd.read_csv(out)
    assert {"emg_hold", "emg_relax"} <= set(df["state"])
    assert (df.loc[df["state"] == "emg_hold", "force_n"] > 2).all()   # held through a moment's drop-out
    last = df.iloc[-1]
    assert last["activation"] < 0.1                                   # relaxing: no squeeze on a lost command


def test_grasp_refuses_mixed_or_missing_sources(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("HANDSYN_EMG_CALIBRATION", str(tmp_path / "none.hsm"))
    g = str(_grip_file(tmp_path))
    out = str(tmp_path / "a.csv")
    assert main(["emg", "grasp", g, "--calibration", str(REST), "--rest", str(REST), "-o", out]) == 2
    assert "not both" in one_error_line(capsys)
    assert main(["emg", "grasp", g, "--max", str(MVC), "-o", str(tmp_path / "a.csv")]) == 2
    assert "--max needs --rest" in one_error_line(capsys)
    assert main(["emg", "grasp", "-o", str(tmp_path / "a.csv")]) == 2
    assert "give an EMG file, or --lsl-name" in one_error_line(capsys)
    assert main(["emg", "grasp", g, "--calibration", str(REST), "-o", str(tmp_path / "a.csv")]) == 2
    assert "not a handsyn model" in one_error_line(capsys) or "model file" in capsys.readouterr().err


def test_live_lsl_grasp_grips_then_holds_and_relaxes_when_the_stream_stops(calibration, tmp_path, capsys):
    pytest.importorskip("pylsl", reason="pylsl (LSL) is not installed: pip install 'handsyn[lsl]'")
    grip = _grip_file(tmp_path)
    sid = f"handsyn-grasp-{uuid.uuid4().hex}"
    codes = []
    sender = threading.Thread(target=lambda: codes.append(main(
        ["emg", "replay", str(grip), "--source-id", sid, "--wait", "20"])))   # real time: 3.5 s, then it stops
    sender.start()
    out = tmp_path / "live.csv"
    try:
        t0 = time.monotonic()
        # the replay starts 1 s after the receiver appears (emg.REPLAY_SETTLE_S: the hand holds, then relaxes,
        # until the first sample) and streams 3.5 s (0.5 s rest, then the grip); the object is let go at 2.5 s,
        # once the grip is on; then the stale stream holds 0.5 s and relaxes: 7.5 s leave room for all of it
        assert main(["emg", "grasp", "--lsl-source-id", sid, "--sim", "--release", "2.5", "--seconds", "7.5",
                     "-o", str(out)]) == 0
        assert time.monotonic() - t0 < 20
    finally:
        sender.join(30)
    assert codes == [0]
    df = pd.read_csv(out)
    states = list(dict.fromkeys(df["state"]))                          # in order of first appearance
    assert states[:1] == ["live"] and "emg_hold" in states and "emg_relax" in states
    gripping = df[(df["state"] == "live") & (df["time_s"] > 2.6)]
    assert len(gripping) > 50                                           # a second of live grip after the release
    assert gripping["force_n"].max() > 2 and gripping["slip_mm"].max() < 1.0
    assert "samples live" in capsys.readouterr().out
