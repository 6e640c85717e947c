"""``handsyn train body``, ``predict-seq`` on body models and ``evaluate-body``."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from conftest import shared_path
from handsyn.cli.main import main
from handsyn.body.skeletons import read_skeleton_npz, write_skeleton_npz

FIXTURE = Path(__file__).parent / "fixtures" / "skeletons" / "msr3d_small.npz"


def test_train_and_predict_seq_on_skeleton_npz(tmp_path, capsys):
    s = read_skeleton_npz(FIXTURE)
    tr, te = s.subset(s.subjects <= 4), s.subset(s.subjects > 4)
    write_skeleton_npz(tmp_path / "train.npz", tr)
    write_skeleton_npz(tmp_path / "test.npz", te)
    model = tmp_path / "body.hsm"
    assert main(["train", "body", "--data", str(tmp_path / "train.npz"), "--format", "skeleton-npz",
                 "-o", str(model)]) == 0
    # the default method is auto: it prints its choice and the leave-one-subject-out scores of subjects 1-4
    out = capsys.readouterr().out
    assert "auto chose" in out and "leave one subject out, 4 subjects (4 folds): moving-pose" in out
    assert "temporal-lda" in out and "trained " in out
    assert main(["predict-seq", str(model), str(tmp_path / "test.npz"), "--format", "skeleton-npz",
                 "-o", str(tmp_path / "out.csv")]) == 0
    out = pd.read_csv(tmp_path / "out.csv")
    assert list(out.columns) == ["id", "predicted", "score", "novelty", "decision"]
    assert out["novelty"].between(0, 1).all() and set(out["decision"]) <= set(s.labels) | {"unknown"}
    assert list(out["id"]) == [f"seq{i:03d}" for i in range(len(te))]
    assert set(out["predicted"]) <= set(s.labels) and out["score"].between(0, 1).all()
    assert np.mean(out["predicted"].to_numpy() == te.labels) > 0.6  # subjects 5 and 6 are unseen
    # labels the model never saw: still one row per sequence, and a note naming them
    other = te.subset(np.arange(3))
    other.labels = np.array(["bow", "wave", "bow"])
    write_skeleton_npz(tmp_path / "other.npz", other)
    capsys.readouterr()
    assert main(["predict-seq", str(model), str(tmp_path / "other.npz"), "--format", "skeleton-npz",
                 "-o", str(tmp_path / "o2.csv")]) == 0
    assert "label(s) bow, wave" in capsys.readouterr().err and len(pd.read_csv(tmp_path / "o2.csv")) == 3
    assert main(["evaluate-body", "--data", str(tmp_path / "other.npz"), "--format", "skeleton-npz",
                 "--model", str(model)]) == 2
    assert "label(s) bow, wave are not classes of" in capsys.readouterr().err


def test_bad_skeleton_input_exits_2_naming_the_problem(tmp_path, capsys):
    s = read_skeleton_npz(FIXTURE)
    model = tmp_path / "body.hsm"
    assert main(["train", "body", "--data", str(FIXTURE), "--format", "skeleton-npz", "-o", str(model)]) == 0
    upper = [j for j in s.joints if "ankle" not in j]
    sub = s.subset(np.arange(2))
    sub.sequences = [q[:, [s.joints.index(j) for j in upper]] for q in sub.sequences]
    sub.joints = tuple(upper)
    write_skeleton_npz(tmp_path / "upper.npz", sub)
    capsys.readouterr()
    assert main(["predict-seq", str(model), str(tmp_path / "upper.npz"), "--format", "skeleton-npz",
                 "-o", str(tmp_path / "x.csv")]) == 2
    assert "needs joint(s) left_ankle, right_ankle" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()
    np.savez(tmp_path / "bad.npz", seq000=np.zeros((4, 19, 3)), joints=np.array(s.joints))
    assert main(["predict-seq", str(model), str(tmp_path / "bad.npz"), "--format", "skeleton-npz",
                 "-o", str(tmp_path / "x.csv")]) == 2
    assert "seq000 has 19 joints per frame but 'joints' names 20" in capsys.readouterr().err
    one = s.subset(np.arange(1))
    one.sequences = [one.sequences[0][:1]]
    write_skeleton_npz(tmp_path / "one.npz", one)
    assert main(["predict-seq", str(model), str(tmp_path / "one.npz"), "--format", "skeleton-npz",
                 "-o", str(tmp_path / "x.csv")]) == 2
    assert "seq000: 1 valid frame(s) (of 1)" in capsys.readouterr().err
    assert main(["train", "body", "--data", str(FIXTURE), "--format", "skeleton-npz", "--actions", "AS1",
                 "-o", str(model)]) == 2
    assert "--actions AS1 applies to --format msr3d only" in capsys.readouterr().err


def test_evaluate_body_writes_table2_and_table3(tmp_path, capsys):
    msr = shared_path("kinect_skeletons", "MSRAction3D")
    assert main(["evaluate-body", "--data", str(msr), "--format", "msr3d", "--samples-per-class", "4,8",
                 "--splits", "2", "-o", str(tmp_path)]) == 0
    t2, t3 = pd.read_csv(tmp_path / "table2.csv"), pd.read_csv(tmp_path / "table3.csv")
    assert set(t2["classifier"]) == {"KNN (Euclidean)", "KNN (PCA)", "KNN (LDA)", "KNN (LMNN)", "Energy (LMNN)"}
    assert sorted(set(t2["samples_per_class"])) == [4, 8] and (t2["mean"] > 100 / 12).all()  # above chance
    assert t2.loc[t2["classifier"] == "Energy (LMNN)", "paper_mean"].tolist() == [90.0, 94.31]
    assert (t3["ms_per_sample"] > 0).all() and (tmp_path / "table2.png").stat().st_size > 1000
    assert main(["evaluate-body", "--data", str(msr), "--format", "msr3d", "--samples-per-class", "4,x",
                 "-o", str(tmp_path)]) == 2
    assert "expected integers separated by commas" in capsys.readouterr().err


def test_pose_command_writes_camera_skeletons(tmp_path, capsys):
    from handsyn.body.pose import POSE_JOINTS

    photo = shared_path("hand_media", "thumbs_down.jpg")
    assert main(["pose", str(photo), "-o", str(tmp_path / "p.npz"), "--model", str(tmp_path / "none.task")]) == 2
    assert "pose landmarker model not found" in capsys.readouterr().err
    assert main(["pose", str(photo), "-o", str(tmp_path / "p.npz"), "--labels", "thumbs_down",
                 "--subject", "3"]) == 0
    s = read_skeleton_npz(tmp_path / "p.npz")
    assert s.joints == POSE_JOINTS and s.sequences[0].shape == (1, 20, 3) and list(s.labels) == ["thumbs_down"]
    assert list(s.subjects) == [3] and np.isfinite(s.sequences[0]).all()
    assert main(["pose", str(photo), "-o", str(tmp_path / "q.npz"), "--labels", "a,b"]) == 2
    assert "--labels gives 2 label(s) for 1 input(s)" in capsys.readouterr().err


def test_body_live_on_a_real_video(tmp_path, capsys):
    import json

    video = shared_path("hand_media", "samples_gesture_test_video.mp4")
    model = tmp_path / "body.hsm"
    # trained on Kinect skeletons; runs on camera skeletons because joints are matched by name
    assert main(["train", "body", "--data", str(FIXTURE), "--format", "skeleton-npz", "-o", str(model)]) == 0
    capsys.readouterr()
    assert main(["body-live", str(model), "--source", str(video), "--window", "20", "--hop", "10",
                 "--max-frames", "60"]) == 0
    out, err = capsys.readouterr()
    decisions = [json.loads(line) for line in out.splitlines()]
    summary = json.loads(err.strip().splitlines()[-1])
    assert summary["frames"] == 60 and summary["decisions"] == len(decisions) == 5   # at frames 20, 30, ..., 60
    assert all(d["label"] in {"bend", "hand_clap", "high_arm_wave"} and d["n_frames"] == 20 for d in decisions)
    assert summary["bad_frames"] == summary["no_person"] == 0
