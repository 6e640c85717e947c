"""The trajectory table (``--format trajectory``): reader, errors, and train/predict on real SHREC'17 paths."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from conftest import shared_path

from handsyn.cli.main import main
from handsyn.datasets.point_history import read_point_history
from handsyn.datasets.shrec17 import SHREC_GESTURES, read_shrec17
from handsyn.datasets.trajectory import normalize_trajectory, read_trajectory_table, trajectories_from_frame
from handsyn.errors import InputError


def _shrec_palm_table(root, with_label: bool = True) -> pd.DataFrame:
    rows = []
    for s in read_shrec17(root):
        p = s.palm
        d = {"sequence": s.id, "subject": s.subject, "t": np.arange(len(p)) / 30.0,
             "x": p[:, 0], "y": p[:, 1], "z": p[:, 2]}
        if with_label:
            d["label"] = SHREC_GESTURES[s.gesture]
        rows.append(pd.DataFrame(d))
    return pd.concat(rows, ignore_index=True)


def test_reader_groups_orders_and_normalises():
    df = pd.DataFrame({"sequence": ["b", "a", "b", "a", "b"], "label": ["up", "left", "up", "left", "up"],
                       "t": [0.2, 0.1, 0.0, 0.0, 0.1], "x": [3.0, 0.0, 1.0, 2.0, 2.0], "y": [0, 0, 0, 0, 4.0]})
    ts = trajectories_from_frame(df)
    assert ts.ids == ["b", "a"] and list(ts.labels) == ["up", "left"] and ts.subjects is None
    # b ordered by t: (1,0), (2,4), (3,0) -> relative to the first sample
    np.testing.assert_allclose(ts.trajectories[0], [[0, 0], [1.0, 4.0], [2.0, 0]])
    np.testing.assert_allclose(ts.trajectories[1], [[0, 0], [-2.0, 0]])  # a: t 0 -> x 2, t 0.1 -> x 0
    np.testing.assert_array_equal(normalize_trajectory(np.ones((4, 3))), np.zeros((4, 3)))
    # unlabelled (predict time): labels None
    assert trajectories_from_frame(df.drop(columns="label")).labels is None


@pytest.mark.parametrize("change, message", [
    (lambda d: d.drop(columns="sequence"), r"lacks column\(s\) sequence"),
    (lambda d: d.assign(x=["1", "oops", "2", "3", "4"]), r"column 'x' row 3 .* is 'oops', not a finite number"),
    (lambda d: d.assign(y=[0, 0, np.nan, 0, 0]), r"column 'y' row 4 .* is empty or NaN, not a finite number"),
    (lambda d: d.assign(y=[0, 0, np.inf, 0, 0]), r"column 'y' row 4 .* is 'inf', not a finite number"),
    (lambda d: d.assign(label=["up", "left", "down", "left", "up"]), r"sequence 'b' mixes labels"),
    (lambda d: d.assign(label=["up", "left", None, "left", "up"]), r"column 'label' is empty on row 4"),
    (lambda d: d.iloc[[0, 1, 2, 4]], r"sequence 'a' has 1 sample"),
])
def test_reader_errors_name_the_problem(change, message):
    df = pd.DataFrame({"sequence": ["b", "a", "b", "a", "b"], "label": ["up", "left", "up", "left", "up"],
                       "x": [3.0, 0.0, 1.0, 2.0, 2.0], "y": [0, 0, 0, 0, 4.0]})
    with pytest.raises(InputError, match=message):
        trajectories_from_frame(change(df), "t.csv")


def test_read_file_errors(tmp_path):
    with pytest.raises(InputError, match="trajectory table not found"):
        read_trajectory_table(tmp_path / "nope.csv")
    (tmp_path / "t.txt").write_text("sequence,x,y\n")
    with pytest.raises(InputError, match="must be .csv or .parquet"):
        read_trajectory_table(tmp_path / "t.txt")


def test_train_and_predict_trajectory_table_cli(shrec17_root, tmp_path, capsys):
    table = _shrec_palm_table(shrec17_root)
    subjects = np.unique(table["subject"])
    test_subject = subjects[-1]
    train = table[table["subject"] != test_subject]
    test = table[table["subject"] == test_subject]
    train.to_csv(tmp_path / "train.csv", index=False)
    test.drop(columns="label").to_parquet(tmp_path / "test.parquet", index=False)
    model = tmp_path / "traj.zip"
    assert main(["train", "dynamic", "--data", str(tmp_path / "train.csv"), "--format", "trajectory",
                 "-o", str(model)]) == 0
    out = tmp_path / "pred.csv"
    assert main(["predict-seq", str(model), str(tmp_path / "test.parquet"), "--format", "trajectory",
                 "-o", str(out), "--margin", "0", "--threshold", "inf"]) == 0
    pred = pd.read_csv(out)
    assert list(pred.columns) == ["id", "predicted", "score"]
    truth = test.groupby("sequence", sort=False)["label"].first()
    assert list(pred["id"]) == list(truth.index)
    assert set(pred["predicted"]) <= set(train["label"])
    # palm paths of an unseen subject: swipes and rotations are told apart well above chance
    n_classes = train["label"].nunique()
    assert (pred["predicted"].to_numpy() == truth.to_numpy()).mean() > 2.0 / n_classes
    capsys.readouterr()
    # a history-format model is refused on a trajectory table, and the other way round
    assert main(["predict-seq", str(model), str(tmp_path / "test.parquet"), "--format", "history",
                 "-o", str(out)]) == 2
    assert "was trained on --format trajectory data, not history" in capsys.readouterr().err


def test_history_accepts_more_classes_and_names_bad_ids(tmp_path):
    src = shared_path("mediapipe_keypoints", "point_history.csv")
    rows = src.read_text().splitlines()[:40]
    fifth = ["4" + r[r.index(","):] for r in rows[:10]]
    (tmp_path / "ph.csv").write_text("\n".join(rows + fifth) + "\n")
    ph = read_point_history(tmp_path / "ph.csv")
    assert ph.class_names[-1] == "4" and (ph.labels[-10:] == "4").all()
    (tmp_path / "bad.csv").write_text("\n".join(rows[:3] + ["4.5" + rows[3][rows[3].index(","):]]) + "\n")
    with pytest.raises(InputError, match=r"row 4 has class id 4.5; class ids are whole numbers >= 0") as e:
        read_point_history(tmp_path / "bad.csv")
    assert "np.float64" not in str(e.value)
