"""``handsyn emg envelope|train|predict|grasp`` on real EMG slices, and bad input through the command line."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from handsyn.cli.main import main
from handsyn.emg import RestThreshold, linear_envelope
from handsyn.emg.readers import read_3dc_file

FIX = Path(__file__).parent / "fixtures" / "emg"
TRAIN, TEST = FIX / "3dc" / "train", FIX / "3dc" / "test"
REST, POWER = TRAIN / "3dc_EMG_gesture_0_0.txt", TEST / "3dc_EMG_gesture_0_7.txt"


def test_envelope_writes_time_channels_and_activation(tmp_path, capsys):
    out = tmp_path / "env.csv"
    assert main(["emg", "envelope", str(POWER), "--rest", str(REST), "-o", str(out)]) == 0
    df = pd.read_csv(out)
    assert list(df.columns) == ["time_s"] + [f"env_ch{i}" for i in range(1, 11)] + ["activation"]
    assert len(df) == 500 and df["time_s"].iloc[1] == pytest.approx(0.001)
    env = linear_envelope(read_3dc_file(POWER))
    np.testing.assert_allclose(df.iloc[:, 1:11].to_numpy(), env, rtol=1e-5, atol=1e-3)
    v = RestThreshold().fit(linear_envelope(read_3dc_file(REST))).activation(env)
    np.testing.assert_allclose(df["activation"], v, rtol=1e-5, atol=1e-3)
    assert "500 samples, 10 channels at 1000 Hz" in capsys.readouterr().out


def test_train_then_predict_one_row_per_window(tmp_path, capsys):
    model = tmp_path / "p1.hsm"
    assert main(["emg", "train", "--data", str(TRAIN), "--format", "3dc", "-o", str(model)]) == 0
    out = tmp_path / "pred.csv"
    assert main(["emg", "predict", str(model), str(TEST), "--format", "3dc", "-o", str(out)]) == 0
    df = pd.read_csv(out)
    assert list(df.columns) == ["file", "start", "predicted", "score"]
    assert len(df) == 3 * 6 and set(df["file"]) == {f"3dc_EMG_gesture_0_{k}.txt" for k in (0, 7, 8)}
    assert list(df.loc[df["file"] == "3dc_EMG_gesture_0_7.txt", "start"]) == [0, 50, 100, 150, 200, 250]
    truth = df["file"].str.extract(r"_(\d+)\.txt$")[0].astype(int)
    assert (df["predicted"] == truth).mean() >= 0.95
    printed = capsys.readouterr().out
    assert "accuracy against the file labels" in printed and "trained slda on tdpsd+cov features" in printed
    one = tmp_path / "one.csv"
    assert main(["emg", "predict", str(model), str(POWER), "--format", "3dc", "-o", str(one)]) == 0
    assert len(pd.read_csv(one)) == 6
    # the same session recorded with the armband rotated by 3 electrodes: --align finds it from the files
    rotated = tmp_path / "rotated"
    rotated.mkdir()
    for f in TEST.iterdir():
        rows = np.loadtxt(f, delimiter=",", dtype=np.int64)
        np.savetxt(rotated / f.name, np.roll(rows, 3, axis=1), fmt="%d", delimiter=",")
    aligned = tmp_path / "aligned.csv"
    assert main(["emg", "predict", str(model), str(rotated), "--format", "3dc", "--align", str(rotated),
                 "-o", str(aligned)]) == 0
    assert "rotated by 3 electrode(s)" in capsys.readouterr().out
    pd.testing.assert_frame_equal(pd.read_csv(aligned), df)


def test_grasp_writes_safe_robot_commands(tmp_path):
    out = tmp_path / "grasp.csv"
    assert main(["emg", "grasp", str(POWER), "--rest", str(REST), "--max", str(TRAIN / "3dc_EMG_gesture_0_7.txt"),
                 "--robot", "mitra", "-o", str(out)]) == 0
    df = pd.read_csv(out)
    assert list(df.columns[:2]) == ["time_s", "activation"] and len(df) == 500
    q = df.iloc[:, 2:].to_numpy()
    assert q.shape[1] == 5 and np.all(q >= -1e-9) and np.all(q <= 1.57 + 1e-9)
    assert df["activation"].median() > 0.3


def _bad(tmp_path: Path, name: str, transform) -> Path:
    data = read_3dc_file(POWER).data
    p = tmp_path / name
    lines = [",".join(str(int(v)) for v in row) for row in transform(data)]
    p.write_text("\n".join(lines) + "\n")
    return p


def test_bad_emg_files_give_one_line_errors_and_no_output(tmp_path, capsys):
    out = tmp_path / "never.csv"
    wrong = _bad(tmp_path, "3dc_EMG_gesture_0_7.txt", lambda d: d[:, :8])
    assert main(["emg", "envelope", str(wrong), "--format", "3dc", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("handsyn: error: ") and "3dc_EMG_gesture_0_7.txt: line 1 has 8 values, expected 10" in err
    assert main(["emg", "envelope", str(POWER), "--rate", "50", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "3dc_EMG_gesture_0_7.txt: high-pass cut-off 30 Hz is not below the Nyquist frequency 25 Hz" in err
    assert main(["emg", "envelope", str(POWER), "--lowpass", "600", "-o", str(out)]) == 2
    assert "low-pass cut-off 600 Hz is not below the Nyquist frequency 500 Hz" in capsys.readouterr().err
    flat = _bad(tmp_path, "flat.txt", lambda d: np.zeros_like(d))
    assert main(["emg", "envelope", str(flat), "-o", str(out)]) == 2
    assert "flat.txt: every EMG channel is flat" in capsys.readouterr().err
    assert not out.exists() and not list(tmp_path.glob(".never*"))
    assert main(["emg", "predict", str(POWER), str(TEST), "--format", "3dc", "-o", str(out)]) == 2
    assert "not a handsyn model file" in capsys.readouterr().err


def test_flat_or_saturated_channels_warn_and_still_give_a_result(tmp_path, capsys):
    def damage(d):
        d = d.copy()
        d[:, 3] = 0
        lim = np.percentile(np.abs(d[:, 7]), 70)
        d[:, 7] = np.clip(d[:, 7], -lim, lim)
        return d
    bad = _bad(tmp_path, "damaged.txt", damage)
    out = tmp_path / "env.csv"
    assert main(["emg", "envelope", str(bad), "--format", "3dc", "-o", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert any(e.startswith("handsyn: warning: ") and "damaged.txt: flat channel(s) ch4" in e for e in err)
    assert any("damaged.txt: saturated channel(s) ch8" in e for e in err)
    assert len(pd.read_csv(out)) == 500


def test_a_model_refuses_files_of_another_channel_count(tmp_path, capsys):
    model = tmp_path / "m.hsm"
    assert main(["emg", "train", "--data", str(TRAIN), "--format", "3dc", "-o", str(model)]) == 0
    myo = tmp_path / "myo"
    myo.mkdir()
    shutil.copy(FIX / "myo" / "7.txt", myo / "7.txt")
    assert main(["emg", "predict", str(model), str(myo), "--format", "myo", "-o", str(tmp_path / "o.csv")]) == 2
    assert "7.txt: sampled at 200 Hz but the model was trained at 1000 Hz" in capsys.readouterr().err
    myo_model = tmp_path / "myo.hsm"
    assert main(["emg", "train", "--data", str(myo), "--format", "myo", "-o", str(myo_model)]) == 0
    assert main(["emg", "predict", str(myo_model), str(myo), "--format", "myo", "-o", str(tmp_path / "m.csv")]) == 0
    assert "predicted 36 windows of 1 files; accuracy against the file labels" in capsys.readouterr().out
    assert main(["emg", "train", "--data", str(tmp_path / "none"), "--format", "3dc", "-o", str(model)]) == 2
    assert "EMG data folder not found" in capsys.readouterr().err


def test_train_with_a_label_delay_and_predict_adapted_to_an_unlabelled_session(tmp_path, capsys):
    cued = FIX / "myo_cued"
    model = tmp_path / "myo.hsm"
    assert main(["emg", "train", "--data", str(cued), "--format", "myo", "-o", str(model)]) == 0
    printed = capsys.readouterr().out
    delay = float(printed.split("label delay ")[1].split(" ms")[0])
    assert 450 <= delay <= 750                      # measured on the file's EMG (participant 10101)
    fixed = tmp_path / "fixed.hsm"
    assert main(["emg", "train", "--data", str(cued), "--format", "myo", "--label-delay", "0", "--no-recenter",
                 "-o", str(fixed)]) == 0
    assert "label delay 0 ms" in capsys.readouterr().out
    # the 3DC session, armband rotated by 3 electrodes and every channel twice as large: --adapt, unlabelled
    tdc = tmp_path / "p1.hsm"
    assert main(["emg", "train", "--data", str(TRAIN), "--format", "3dc", "-o", str(tdc)]) == 0
    moved = tmp_path / "moved"
    moved.mkdir()
    for f in TEST.iterdir():
        rows = np.loadtxt(f, delimiter=",", dtype=np.int64)
        np.savetxt(moved / f.name, 2 * np.roll(rows, 3, axis=1), fmt="%d", delimiter=",")
    out = tmp_path / "adapted.csv"
    assert main(["emg", "predict", str(tdc), str(moved), "--format", "3dc", "--adapt", str(moved),
                 "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "rotated by 3 electrode(s); features re-centred; class means adapted" in printed
    df = pd.read_csv(out)
    truth = df["file"].str.extract(r"_(\d+)\.txt$")[0].astype(int)
    assert (df["predicted"] == truth).mean() >= 0.95
    # emg adapt writes the adapted model: it predicts what --adapt predicted
    adapted = tmp_path / "adapted.hsm"
    assert main(["emg", "adapt", str(tdc), str(moved), "--format", "3dc", "-o", str(adapted)]) == 0
    again = tmp_path / "again.csv"
    assert main(["emg", "predict", str(adapted), str(moved), "--format", "3dc", "-o", str(again)]) == 0
    pd.testing.assert_frame_equal(pd.read_csv(again), df)
    capsys.readouterr()
    assert main(["emg", "predict", str(tdc), str(moved), "--format", "3dc", "--adapt", str(moved), "--align",
                 str(moved), "-o", str(out)]) == 2
    assert "give --align or --adapt, not both" in capsys.readouterr().err
    assert main(["emg", "predict", str(fixed), str(cued), "--format", "myo", "--adapt", str(cued),
                 "-o", str(out)]) == 2
    assert "trained without re-centring" in capsys.readouterr().err
    for bad, says in (("soon", "--label-delay must be a number of ms or 'auto', got 'soon'"),
                      ("5000", "--label-delay must be in [0, 1500] ms, got 5000")):
        assert main(["emg", "train", "--data", str(cued), "--format", "myo", "--label-delay", bad,
                     "-o", str(tmp_path / "x.hsm")]) == 2
        assert says in capsys.readouterr().err
