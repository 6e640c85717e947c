"""``handsyn train dynamic``, ``predict-seq`` and ``evaluate-seq`` on small real subsets (SHREC'17, point_history)."""
from __future__ import annotations

import pandas as pd
import pytest
from conftest import shared_path

from handsyn.cli.main import main


@pytest.fixture(scope="module")
def shrec_subset(tmp_path_factory, shrec17_root):
    """A SHREC'17-layout folder listing 3 gestures x 4 subjects (symlinks to the bundled real sequences)."""
    src = shrec17_root
    root = tmp_path_factory.mktemp("shrec")
    keep = []
    for line in (src / "train_gestures.txt").read_text().splitlines():
        g, f, s = (int(v) for v in line.split()[:3])
        if g in (5, 7, 8) and s in (2, 3, 4, 25):
            keep.append(line)
    (root / "train_gestures.txt").write_text("\n".join(keep) + "\n")
    for g in (5, 7, 8):
        (root / f"gesture_{g}").symlink_to(src / f"gesture_{g}")
    return root


def test_train_predict_evaluate_shrec(shrec_subset, tmp_path, capsys):
    model = tmp_path / "m.zip"
    assert main(["train", "dynamic", "--data", str(shrec_subset), "--format", "shrec17", "-o", str(model),
                 "--method", "temporal"]) == 0
    out = tmp_path / "pred.csv"
    assert main(["predict-seq", str(model), str(shrec_subset), "--format", "shrec17", "-o", str(out)]) == 0
    df = pd.read_csv(out, dtype={"predicted": str})
    assert list(df.columns) == ["id", "predicted", "score"]
    assert df["id"].str.fullmatch(r"gesture_\d+/finger_[12]/subject_\d+/essai_\d+").all()
    truth = df["id"].str.extract(r"gesture_(\d+)")[0]
    assert (df["predicted"] == truth).mean() > 0.9  # training data, sanity
    assert set(df["predicted"]) <= {"5", "7", "8", "garbage"}
    # 28 classes asked of a 14-class model: a clear error, exit 2
    assert main(["predict-seq", str(model), str(shrec_subset), "--format", "shrec17", "--classes", "28",
                 "-o", str(out)]) == 2
    assert "trained on the 14 SHREC'17 classes" in capsys.readouterr().err
    m28 = tmp_path / "m28.zip"
    assert main(["train", "dynamic", "--data", str(shrec_subset), "--format", "shrec17", "--classes", "28",
                 "-o", str(m28)]) == 0
    assert main(["predict-seq", str(m28), str(shrec_subset), "--format", "shrec17", "--classes", "28",
                 "-o", str(out)]) == 0
    assert set(pd.read_csv(out, dtype={"predicted": str})["predicted"]) <= {"9", "10", "13", "14", "15", "16",
                                                                          "garbage"}
    assert main(["predict-seq", str(m28), str(shrec_subset), "--format", "shrec17", "-o", str(out)]) == 0
    assert set(pd.read_csv(out, dtype={"predicted": str})["predicted"]) <= {"5", "7", "8", "garbage"}
    png = tmp_path / "c.png"
    assert main(["evaluate-seq", str(model), str(shrec_subset), "--format", "shrec17", "-o",
                 str(tmp_path / "c.csv"), "--png", str(png)]) == 0
    assert png.stat().st_size > 1000
    table = pd.read_csv(tmp_path / "c.csv", index_col=0)
    assert list(table.columns) == ["5", "7", "8", "garbage"]


def test_history_hmm_and_errors(tmp_path, capsys):
    src = shared_path("mediapipe_keypoints", "point_history.csv")
    rows = src.read_text().splitlines()
    sub = tmp_path / "point_history.csv"
    per = {}
    keep = [r for r in rows if per.setdefault(r.split(",")[0], []).append(r) or len(per[r.split(",")[0]]) <= 60]
    sub.write_text("\n".join(keep) + "\n")
    model = tmp_path / "h.zip"
    assert main(["train", "dynamic", "--data", str(sub), "--format", "history", "-o", str(model),
                 "--method", "hmm"]) == 0
    out = tmp_path / "p.csv"
    assert main(["predict-seq", str(model), str(sub), "--format", "history", "-o", str(out), "--margin", "0"]) == 0
    df = pd.read_csv(out)
    assert len(df) == 240 and set(df["predicted"]) <= {"Stop", "Clockwise", "Counter Clockwise", "Move"}
    capsys.readouterr()
    bad = tmp_path / "bad.csv"
    bad.write_text(keep[0] + "\n" + ",".join(keep[1].split(",")[:-2]) + "\n")
    assert main(["predict-seq", str(model), str(bad), "--format", "history", "-o", str(out)]) == 2
    assert "row 2 has 31 values, expected 33" in capsys.readouterr().err
    (tmp_path / "corrupt.zip").write_bytes(b"PK\x03\x04 not really a zip")
    assert main(["predict-seq", str(tmp_path / "corrupt.zip"), str(sub), "--format", "history",
                 "-o", str(out)]) == 2
    assert "not a handsyn model file" in capsys.readouterr().err
    assert main(["predict-seq", str(model), str(sub), "--format", "shrec17", "-o", str(out)]) == 2
    assert "was trained on --format history data, not shrec17" in capsys.readouterr().err
