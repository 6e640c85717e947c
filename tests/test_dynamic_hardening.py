"""Issue 18, dynamic gestures: every bad input of the dynamic-gesture commands and readers ends in one clear error.

The command loop reports a frame source that fails (exit 2), option values are checked before any work (the garbage
margin by one rule everywhere), ``train startstop`` reads Kazuhito's ``keypoint.csv`` as shipped, trajectory tables,
SHREC'17 skeletons and point histories refuse absurd numbers and nested cells, and many short trajectories train
without an ``n x n`` solve. All on the bundled fixtures (the real Kazuhito file where ``../shared/data`` is present).
"""
from __future__ import annotations

import gzip
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import one_error_line, shared_path

from handsyn.cli.main import main
from handsyn.datasets.point_history import read_point_history
from handsyn.datasets.shrec17 import read_shrec17, read_skeleton_file
from handsyn.datasets.trajectory import read_trajectory_table, trajectories_from_frame
from handsyn.errors import InputError
from handsyn.gestures.dynamic import (DynamicGestureModel, GestureStateMachine, HMMGestureClassifier, StartStopSVM,
                                      StreamFrame, apply_margin, shrinkage_lda)

FIX = Path(__file__).parent / "fixtures"
SHREC = FIX / "shrec17"
KAZUHITO = FIX / "static" / "keypoint_sample.csv"


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """A 3-D start/stop SVM (closed vs open hands) and a landmark model (swipe right / left) from the fixture."""
    d = tmp_path_factory.mktemp("models")
    fist = np.concatenate([s.landmarks[-3:] for s in read_shrec17(SHREC, gestures=[1], fingers=[2])])
    open_ = np.concatenate([s.landmarks[-3:] for s in read_shrec17(SHREC, gestures=[3], fingers=[2])])
    ss = StartStopSVM().fit(StartStopSVM.features(np.concatenate([fist, open_])),
                            ["start"] * len(fist) + ["stop"] * len(open_))
    train = read_shrec17(SHREC, gestures=[7, 8])
    dyn = DynamicGestureModel("temporal").fit([s.landmarks for s in train],
                                              ["next" if s.gesture == 7 else "previous" for s in train])
    return ss.save(d / "ss.zip"), dyn.save(d / "dyn.zip"), fist, open_


# -- 1. command-loop: a frame source that fails is reported ---------------------------------------------------------
@pytest.mark.parametrize("source, says", [("/no/such/clip.mp4", "/no/such/clip.mp4: no such file"),
                                          ("9", "camera 9: cannot open")])
def test_command_loop_reports_a_missing_video_or_camera(models, source, says, capsys):
    ss, dyn, *_ = models
    rc = main(["command-loop", "--startstop", str(ss), "--model", str(dyn), "--source", source])
    assert rc == 2
    assert says in one_error_line(capsys)


def test_command_loop_reports_a_table_it_cannot_replay(models, tmp_path, capsys):
    ss, dyn, fist, _ = models
    from handsyn.datasets.landmark_table import landmarks_to_frame
    table = landmarks_to_frame(fist[:4], world=fist[:4]).assign(frame=range(4))   # no handedness column
    table.to_csv(tmp_path / "t.csv", index=False)
    rc = main(["command-loop", "--startstop", str(ss), "--model", str(dyn), "--table", str(tmp_path / "t.csv")])
    assert rc == 2
    assert "needs a 'handedness' column" in one_error_line(capsys)


# -- 2./3. option values: checked first, one rule for the margin -------------------------------------------------
@pytest.mark.parametrize("extra, says", [
    (["--method", "hmm", "--states", "-3"], "--states must be an integer in 1..50, got '-3'"),
    (["--method", "hmm", "--states", "0"], "--states must be an integer in 1..50, got '0'"),
    (["--method", "hmm", "--states", "1e9"], "--states must be an integer in 1..50"),
    (["--method", "temporal", "--states", "4"], "method 'temporal' has no HMM"),
    (["--margin", "5"], "--margin must be in [0, 1]"),
    (["--margin", "-0.1"], "--margin must be in [0, 1]"),
    (["--margin", "nan"], "--margin must be in [0, 1]"),
    (["--margin", "inf"], "--margin must be in [0, 1]"),
    (["--margin", "x"], "--margin must be a number in [0, 1], got 'x'"),
])
def test_train_dynamic_refuses_bad_option_values_and_writes_nothing(extra, says, tmp_path, capsys):
    out = tmp_path / "m.zip"
    rc = main(["train", "dynamic", "--data", str(SHREC), "--format", "shrec17", "-o", str(out), *extra])
    assert rc == 2
    assert says in one_error_line(capsys)
    assert not out.exists()


@pytest.mark.parametrize("command", ["predict-seq", "evaluate-seq"])
@pytest.mark.parametrize("margin", ["-1", "1.5", "nan"])
def test_predict_and_evaluate_refuse_a_margin_outside_0_1(models, command, margin, tmp_path, capsys):
    _, dyn, *_ = models
    argv = [command, str(dyn), str(SHREC), "--format", "shrec17", "--margin", margin]
    rc = main(argv + (["-o", str(tmp_path / "p.csv")] if command == "predict-seq" else []))
    assert rc == 2
    assert "--margin must be in [0, 1]" in one_error_line(capsys)


def test_margin_rule_is_the_same_in_the_estimator_and_the_model_file(models, tmp_path):
    from handsyn.gestures.dynamic.decision import check_margin
    train = read_shrec17(SHREC, gestures=[7, 8], subjects=[2, 3])
    X, y = [s.landmarks for s in train], [str(s.gesture) for s in train]
    for bad in (5.0, -1.0, float("nan"), "0.1", True):
        with pytest.raises(InputError, match="margin must be"):
            DynamicGestureModel("temporal", margin=bad).fit(X, y)
        with pytest.raises(InputError, match="margin must be"):
            apply_margin(np.array([[0.6, 0.4]]), np.array(["a", "b"]), bad)
    with pytest.raises(InputError, match="margin must be in"):
        DynamicGestureModel.load(models[1]).predict(X[:1], margin=-1)
    with pytest.raises(InputError, match="margin must be in"):
        GestureStateMachine(StartStopSVM.load(models[0]), DynamicGestureModel.load(models[1]), margin=2.0)
    assert check_margin(0) == 0.0 and check_margin(1) == 1.0
    # the edges are legal and round-trip: 0 never rejects, 1 rejects everything
    m = DynamicGestureModel("temporal", margin=1.0).fit(X, y)
    again = DynamicGestureModel.load(m.save(tmp_path / "m1.zip"))
    assert (again.predict(X)[0] == "garbage").all() and "garbage" not in again.predict(X, margin=0)[0]


def test_hmm_states_are_checked_by_the_estimator():
    train = read_shrec17(SHREC, gestures=[7, 8], subjects=[2, 3])
    for bad in (-3, 0, 51, 2.5):
        with pytest.raises(InputError, match=r"n_states must be an integer in 1\.\.50"):
            DynamicGestureModel("hmm", classifier_params={"n_states": bad}).fit(
                [s.landmarks for s in train], [str(s.gesture) for s in train])
    with pytest.raises(InputError, match="n_iter must be"):
        HMMGestureClassifier(n_iter=0).fit([np.random.default_rng(0).normal(size=(30, 3))] * 2, ["a", "b"])


@pytest.mark.parametrize("C", ["inf", "nan", "0", "-1", "1e300", "x"])
def test_train_startstop_refuses_a_bad_C(C, tmp_path, capsys):
    rc = main(["train", "startstop", "--data", str(KAZUHITO), "--start-label", "1", "-C", C,
               "-o", str(tmp_path / "ss.zip")])
    assert rc == 2
    assert "-C must be" in one_error_line(capsys)


# -- 4. train startstop reads Kazuhito's keypoint.csv as shipped -------------------------------------------------
def test_train_startstop_reads_the_kazuhito_fixture_and_the_loop_gives_it_2d_hands(models, tmp_path, capsys):
    out = tmp_path / "ss2d.zip"
    assert main(["train", "startstop", "--data", str(KAZUHITO), "--start-label", "1", "-o", str(out)]) == 0
    assert "from 46 samples" in capsys.readouterr().out
    ss2 = StartStopSVM.load(out)
    assert ss2.n_features_in_ == 9                       # F1, F2 of 2-D landmarks
    _, dyn, fist, open_ = models
    sm = GestureStateMachine(ss2, DynamicGestureModel.load(dyn))
    for i in range(6):                                   # 3-D hands: the 2-D model sees their x, y
        sm.step(StreamFrame(33.0 * i, fist[i], open_[i]))
    assert sm.stats.frames == 6 and sm.stats.skipped_frames == 0


def test_train_startstop_reads_the_real_kazuhito_keypoint_csv(tmp_path, capsys):
    data = shared_path("mediapipe_keypoints", "keypoint.csv")
    out = tmp_path / "ss.zip"
    assert main(["train", "startstop", "--data", str(data), "--start-label", "Close", "-o", str(out)]) == 0
    assert "from 4450 samples" in capsys.readouterr().out   # labels from keypoint_classifier_label.csv beside it
    assert StartStopSVM.load(out).n_features_in_ == 9


# -- 5. trajectory tables -----------------------------------------------------------------------------------------
def _table(n_seq: int = 6, n: int = 12) -> pd.DataFrame:
    rng = np.random.default_rng(0)
    rows = [dict(sequence=f"s{s}", label="right" if s % 2 else "left", t=0.03 * i,
                 x=(i if s % 2 else -i) + rng.normal(0, 0.1), y=rng.normal(0, 0.1))
            for s in range(n_seq) for i in range(n)]
    return pd.DataFrame(rows)


def test_trajectory_table_refuses_a_huge_value_with_its_row(tmp_path, capsys):
    df = _table()
    df.loc[5, "x"] = 1e200
    df.to_csv(tmp_path / "t.csv", index=False)
    with pytest.raises(InputError, match=r"column 'x' row 7 .* is 1e\+200, beyond \+-1e\+09"):
        read_trajectory_table(tmp_path / "t.csv")
    assert main(["train", "dynamic", "--data", str(tmp_path / "t.csv"), "--format", "trajectory",
                 "-o", str(tmp_path / "m.zip")]) == 2
    assert "row 7" in one_error_line(capsys)
    with pytest.raises(InputError, match=r"column 't' row 2 .* a time beyond"):
        trajectories_from_frame(_table().assign(t=1e15))


@pytest.mark.parametrize("column", ["x", "sequence", "label", "subject"])
@pytest.mark.parametrize("value", [[1.0, 2.0], {"a": 1.0}])
def test_trajectory_parquet_with_a_list_or_struct_column_is_a_clean_error(column, value, tmp_path, capsys):
    import pyarrow as pa
    import pyarrow.parquet as pq
    t = pa.Table.from_pandas(_table().assign(subject="p1"), preserve_index=False)
    i = t.schema.get_field_index(column)
    pq.write_table(t.set_column(i, column, pa.array([value] * t.num_rows)), tmp_path / "t.parquet")
    rc = main(["train", "dynamic", "--data", str(tmp_path / "t.parquet"), "--format", "trajectory",
               "-o", str(tmp_path / "m.zip")])
    assert rc == 2
    assert f"column {column!r} row 2" in one_error_line(capsys)


def test_many_two_sample_trajectories_group_in_order_and_train(tmp_path):
    n = 7680
    rng = np.random.default_rng(1)
    df = pd.DataFrame({"sequence": np.repeat(np.arange(n), 2)[::-1], "label": np.repeat(np.arange(n) % 2, 2)[::-1],
                       "t": np.tile([1.0, 0.0], n), "x": rng.normal(size=2 * n), "y": rng.normal(size=2 * n)})
    ts = trajectories_from_frame(df, normalize=False)
    assert ts.ids[:2] == [str(n - 1), str(n - 2)] and len(ts.trajectories) == n   # order of first appearance
    np.testing.assert_array_equal(ts.trajectories[0], df[["x", "y"]].to_numpy()[[1, 0]])   # ordered by t
    assert list(ts.labels[:2]) == [str((n - 1) % 2), str((n - 2) % 2)]


def test_shrinkage_lda_with_more_samples_than_features_matches_sklearn():
    from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
    rng = np.random.default_rng(0)
    # 40,000 samples: the n x n Gram / Woodbury system of the sample-space solution would need 12.8 GB each
    X = rng.normal(size=(40_000, 6)) * [1, 2, 3, 1, 1, 5]
    y = (X[:, 0] + 0.5 * X[:, 1] + rng.normal(size=len(X)) > 0).astype(int)
    classes, coef, intercept = shrinkage_lda(X, y)
    ref = LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto").fit(X, y)
    np.testing.assert_allclose(coef, ref.coef_, rtol=1e-6)
    np.testing.assert_allclose(intercept, ref.intercept_, rtol=1e-6, atol=1e-9)
    X3 = rng.normal(size=(20_000, 4))
    y3 = np.argmax(X3[:, :3], axis=1)
    _, coef3, _ = shrinkage_lda(X3, y3)
    np.testing.assert_allclose(coef3, LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto").fit(X3, y3).coef_,
                               rtol=1e-6)


def test_landmark_sequences_with_absurd_coordinates_are_refused_by_the_model():
    train = read_shrec17(SHREC, gestures=[7, 8], subjects=[2, 3])
    seqs = [s.landmarks.copy() for s in train]
    seqs[1][4, 2, 0] = 1e200
    with pytest.raises(InputError, match=r"sequence 1: landmark coordinate 1e\+200 in frame 4 is beyond"):
        DynamicGestureModel("temporal").fit(seqs, [str(s.gesture) for s in train])


# -- 6. SHREC'17: absurd coordinates rejected at read time, with file and line ------------------------------------
def _shrec_copy(tmp_path: Path) -> tuple[Path, Path]:
    root = tmp_path / "shrec"
    shutil.copytree(SHREC, root)
    return root, root / "gesture_7/finger_1/subject_2/essai_1/skeletons_world.txt.gz"


@pytest.mark.parametrize("value", ["1e308", "-1e300", "5e3"])
def test_shrec_reader_rejects_absurd_coordinates_with_file_and_line(value, tmp_path, capsys):
    root, skel = _shrec_copy(tmp_path)
    lines = gzip.decompress(skel.read_bytes()).decode().splitlines()
    fields = lines[2].split()
    fields[7] = value
    lines[2] = " ".join(fields)
    skel.write_bytes(gzip.compress(("\n".join(lines) + "\n").encode()))
    with pytest.raises(InputError, match=re.escape(f"{skel}: line 3: coordinate {float(value):.3g} m is not a hand "
                                                   "position")):
        read_skeleton_file(skel)
    assert main(["train", "dynamic", "--data", str(root), "--format", "shrec17", "--method", "temporal",
                 "-o", str(tmp_path / "m.zip")]) == 2
    assert f"{skel}: line 3: coordinate" in one_error_line(capsys)


def test_shrec_line_numbers_count_blank_lines(tmp_path):
    _, skel = _shrec_copy(tmp_path)
    lines = gzip.decompress(skel.read_bytes()).decode().splitlines()
    lines[3] = lines[3] + " 0.1"                         # 67 values on file line 5 after a blank line
    skel.write_bytes(gzip.compress(("\n".join(lines[:3] + [""] + lines[3:]) + "\n").encode()))
    with pytest.raises(InputError, match="line 5 has 67 values"):
        read_skeleton_file(skel)


# -- point_history ------------------------------------------------------------------------------------------------
def _history_line(cid: str, value: str = "0.1") -> str:
    return ",".join([cid] + [value] * 32)


@pytest.mark.parametrize("cid, says", [("50000", r"class id 50000; class ids are whole numbers >= 0 \(at most 9999\)"),
                                       ("1e300", r"class id 1e\+300")])
def test_point_history_refuses_absurd_class_ids(cid, says, tmp_path):
    p = tmp_path / "point_history.csv"
    p.write_text(_history_line("0") + "\n" + _history_line(cid) + "\n")
    with pytest.raises(InputError, match=says):
        read_point_history(p)


def test_point_history_refuses_huge_coordinates(tmp_path, capsys):
    p = tmp_path / "point_history.csv"
    p.write_text(_history_line("0") + "\n\n" + _history_line("1", "1e200") + "\n")
    with pytest.raises(InputError, match=r"row 3: coordinate 1e\+200 is beyond"):
        read_point_history(p)


# -- 7. help for every positional argument ------------------------------------------------------------------------
@pytest.mark.parametrize("command", ["predict-seq", "evaluate-seq"])
def test_positional_arguments_have_help(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = capsys.readouterr().out
    block = out.split("positional arguments:")[1].split("options:")[0]
    described = {ln.split()[0]: ln.split()[1:] for ln in block.splitlines() if ln.strip()}
    assert described.get("model") and described.get("path"), block


# -- 7. model files: class names are strings; a SHREC'17 model's label set agrees with its classes ----------------
def _rewrite_manifest(src: Path, dest: Path, edit) -> Path:
    import json
    import zipfile
    with zipfile.ZipFile(src) as z:
        members = {n: z.read(n) for n in z.namelist()}
    man = json.loads(members["manifest.json"])
    edit(man)
    members["manifest.json"] = json.dumps(man).encode()
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        for n, b in members.items():
            z.writestr(n, b)
    return dest


@pytest.fixture(scope="module")
def shrec_model(tmp_path_factory):
    d = tmp_path_factory.mktemp("shrec_model")
    assert main(["train", "dynamic", "--data", str(SHREC), "--format", "shrec17", "--method", "temporal",
                 "-o", str(d / "m.zip")]) == 0
    return d / "m.zip"


@pytest.mark.parametrize("value, says", [(5, "class 1 must be a name \\(a string\\), got 5"),
                                         ({"a": 1}, "class 1 must be a name"),
                                         (None, "class 1 must be a name")])
def test_a_model_file_with_a_class_that_is_not_a_name_is_refused(shrec_model, value, says, tmp_path, capsys):
    bad = _rewrite_manifest(shrec_model, tmp_path / "bad.zip",
                            lambda m: m["params"]["classifier"]["classes"].__setitem__(0, value))
    rc = main(["predict-seq", str(bad), str(SHREC), "--format", "shrec17", "-o", str(tmp_path / "p.csv")])
    assert rc == 2
    assert re.search(f"bad.zip: corrupt dynamic gesture model \\({says}", one_error_line(capsys))
    assert not (tmp_path / "p.csv").exists()


@pytest.mark.parametrize("classes, label_set, says", [
    (["1", "3", "5", "7", "20"], "shrec14", "says label set shrec14, but its class 20 is not a SHREC'17 class 1-14"),
    (["1", "3", "5", "7", "\u00b2"], "shrec14", "was not trained on SHREC'17 gesture numbers"),
])
def test_a_shrec_model_whose_label_set_disagrees_with_its_classes_is_refused(shrec_model, classes, label_set, says,
                                                                            tmp_path, capsys):
    def edit(m):
        m["params"]["classifier"]["classes"] = classes
        m["params"]["metadata"]["label_set"] = label_set
    bad = _rewrite_manifest(shrec_model, tmp_path / "bad.zip", edit)
    rc = main(["evaluate-seq", str(bad), str(SHREC), "--format", "shrec17", "--unknown-as-garbage"])
    assert rc == 2
    assert says in one_error_line(capsys)


# -- 8. trajectory tables: a column named twice or in the wrong case is not silently ignored ------------------------
@pytest.mark.parametrize("header, says", [
    ("sequence,label,t,x,y,label", "column 'label' appears more than once in the header"),
    ("sequence,label,x,x,y", "column 'x' appears more than once in the header"),
    ("sequence,label,T,x,y", "column 'T': the trajectory columns are named in lower case without spaces \\('t'\\)"),
    ("sequence,Label,t,x,y", "column 'Label': .* \\('label'\\)"),
])
def test_trajectory_csv_header_with_a_doubled_or_miscased_column_is_refused(header, says, tmp_path, capsys):
    df = _table()[["sequence", "label", "t", "x", "y"]]
    body = df.to_csv(index=False).split("\n", 1)[1]
    if header.count(",") == 5:   # one more column: its values
        body = "\n".join(ln + ",left" if ln else ln for ln in body.split("\n"))
    (tmp_path / "t.csv").write_text(header + "\n" + body)
    rc = main(["train", "dynamic", "--data", str(tmp_path / "t.csv"), "--format", "trajectory",
               "-o", str(tmp_path / "m.zip")])
    assert rc == 2
    assert re.search(says, one_error_line(capsys))
    assert not (tmp_path / "m.zip").exists()
