"""Normalised paths (``trajectory_path``) and the trajectory-table default method (``trajectory_classifier``).

On the bundled SHREC'17 fixture (palm paths of 4 subjects: Rotation CW, Swipe Right, Swipe Left; always present)
and on the full SHREC'17 training folder (skips without ../shared/data).
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from conftest import shared_path
from sklearn.base import clone

from handsyn.cli.main import main
from handsyn.datasets.shrec17 import SHREC_GESTURES, read_shrec17
from handsyn.errors import InputError
from handsyn.evaluation import fold_numbers, kfold_splits
from handsyn.gestures.dynamic import DynamicGestureModel
from handsyn.gestures.dynamic.trajectory_classifier import TrajectoryPathClassifier, path_descriptor_columns
from handsyn.gestures.dynamic.trajectory_path import normalize_path, resample_arclength, smooth_path, trim_idle

PATH_GESTURES = ("Rotation CW", "Swipe Right", "Swipe Left")


def _palm_paths(root):
    """Palm paths (T, 3) in metres, gesture names and subjects of every recording of a SHREC'17 folder."""
    seqs, labels, subjects = [], [], []
    for s in read_shrec17(root):
        seqs.append(np.asarray(s.palm, dtype=float))
        labels.append(SHREC_GESTURES[s.gesture])
        subjects.append(str(s.subject))
    return seqs, np.asarray(labels), np.asarray(subjects)


@pytest.fixture(scope="module")
def fixture_paths(shrec17_root):
    seqs, y, g = _palm_paths(shrec17_root)
    keep = np.isin(y, PATH_GESTURES)
    return [s for s, k in zip(seqs, keep) if k], y[keep], g[keep]


def _stretch(p, factor):
    n = int(round(len(p) * factor))
    src, dst = np.linspace(0, 1, len(p)), np.linspace(0, 1, n)
    return np.column_stack([np.interp(dst, src, p[:, j]) for j in range(p.shape[1])])


# -- the normalisation ------------------------------------------------------------------------------------------
def test_smooth_path_is_a_centred_moving_average():
    p = np.random.default_rng(0).normal(size=(30, 3))
    s = smooth_path(p, 5)
    for i in (0, 1, 2, 15, 28, 29):   # the window shrinks at the ends
        np.testing.assert_allclose(s[i], p[max(0, i - 2):i + 3].mean(0))
    np.testing.assert_array_equal(smooth_path(p, 1), p)


def test_resample_arclength_spacing_and_time():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 3.0]])       # length 4: 1 along x, 3 along y
    path, time = resample_arclength(p, 5)
    np.testing.assert_allclose(path, [[0, 0], [1, 0], [1, 1], [1, 2], [1, 3]])
    np.testing.assert_allclose(time, [0, 0.5, 2 / 3, 5 / 6, 1.0])   # the second half of the time covers y
    still, t = resample_arclength(np.ones((4, 3)), 6)
    np.testing.assert_array_equal(still, np.ones((6, 3)))
    np.testing.assert_allclose(t, np.linspace(0, 1, 6))


def test_trim_idle_removes_still_ends_of_a_real_path(fixture_paths):
    p = fixture_paths[0][0]
    rng = np.random.default_rng(1)
    extent = np.ptp(p, axis=0).max()
    pad = 25
    padded = np.vstack([p[:1] + rng.normal(0, 0.003 * extent, (pad, 3)), p,
                        p[-1:] + rng.normal(0, 0.003 * extent, (pad, 3))])
    trimmed = trim_idle(padded)
    assert len(trimmed) <= len(p) + 20, (len(trimmed), len(p))    # most of the 50 idle samples gone
    assert len(trim_idle(p)) >= 0.5 * len(p)                      # the movement itself stays
    np.testing.assert_array_equal(trim_idle(np.ones((10, 2))), np.ones((10, 2)))   # never moves: unchanged
    np.testing.assert_array_equal(trim_idle(padded, 0.0), padded)


def test_normalised_path_ignores_size_position_speed_and_idle_but_keeps_direction(fixture_paths):
    for p in fixture_paths[0][:6]:
        ref = normalize_path(p)
        assert ref.shape == (32, 4) and np.abs(ref[:, :3]).max() <= 1.0 + 1e-9
        np.testing.assert_allclose(normalize_path(2.5 * p + [1.0, -3.0, 0.2]), ref, atol=1e-9)   # size, position
        for factor in (0.5, 2.0):                                       # another sampling rate
            assert np.abs(normalize_path(_stretch(p, factor)) - ref).mean() < 0.1
        pad = np.vstack([np.repeat(p[:1], 20, 0), p, np.repeat(p[-1:], 20, 0)])
        assert np.abs(normalize_path(pad) - ref).mean() < 0.15           # idle ends
        mirrored = p * [-1.0, 1.0, 1.0]                                  # swipe right -> swipe left: not the same
        assert np.abs(normalize_path(mirrored)[:, 0] + ref[:, 0]).max() < 1e-9
        assert np.abs(normalize_path(p[::-1])[:, :3] - ref[:, :3]).mean() > 0.25  # nor is the reversed path


def test_normalize_path_errors_name_the_problem():
    with pytest.raises(InputError, match=r"seq 7: expected a trajectory of shape \(samples, 2\) or"):
        normalize_path(np.zeros((5, 4)), name="seq 7")
    with pytest.raises(InputError, match="has 1 sample"):
        normalize_path(np.zeros((1, 2)))
    with pytest.raises(InputError, match="NaN or infinite value in sample 2"):
        normalize_path(np.array([[0, 0], [1, 1], [np.nan, 0.0]]))


# -- the classifier ---------------------------------------------------------------------------------------------
def test_classifier_on_an_unseen_subject_keeps_direction_and_survives_stress(fixture_paths, tmp_path):
    seqs, y, g = fixture_paths
    test = g == "2"
    train_x = [s for s, t in zip(seqs, test) if not t]
    test_x = [s for s, t in zip(seqs, test) if t]
    clf = TrajectoryPathClassifier(classifier="lda")
    assert clf.fit(train_x, y[~test]) is clf
    assert sorted(clf.members_) == [2, 3] and clf.n_features_in_ == 3
    assert (clf.predict(test_x) == y[test]).all()
    # the unseen subject at half the sampling rate, and without z (the planar member)
    assert (clf.predict([_stretch(s, 0.5) for s in test_x]) == y[test]).all()
    assert (clf.predict([s[:, :2] for s in test_x]) == y[test]).mean() >= 5 / 6
    # without the log-extent column a model is blind to size: twice as big scores exactly the same
    blind = TrajectoryPathClassifier(classifier="lda", extent=False).fit(train_x, y[~test])
    np.testing.assert_allclose(blind.predict_proba([2.0 * s for s in test_x]), blind.predict_proba(test_x),
                               atol=1e-9)
    # swipes mirrored left-right become the other swipe (direction is kept, not normalised away)
    swipes = np.isin(y[test], ("Swipe Right", "Swipe Left"))
    mirrored = clf.predict([s * [-1.0, 1.0, 1.0] for s, w in zip(test_x, swipes) if w])
    flip = {"Swipe Right": "Swipe Left", "Swipe Left": "Swipe Right"}
    assert list(mirrored) == [flip[v] for v in y[test][swipes]]
    # clone is unfitted and refits to the same model
    again = clone(clf).fit(train_x, y[~test])
    np.testing.assert_allclose(again.predict_proba(test_x), clf.predict_proba(test_x))


def test_classifier_errors_and_saved_state(fixture_paths, tmp_path):
    seqs, y, _ = fixture_paths
    planar = TrajectoryPathClassifier(classifier="lda").fit([s[:, :2] for s in seqs], y)
    assert sorted(planar.members_) == [2]
    with pytest.raises(InputError, match="have 3 coordinates per sample; this model was trained on 2"):
        planar.predict_proba(seqs[:2])
    with pytest.raises(InputError, match="mix 2 and 3 coordinates"):
        planar.predict_proba([seqs[0][:, :2], seqs[1]])
    with pytest.raises(InputError, match="sequence 1: has 1 sample"):
        planar.predict_proba([seqs[0][:, :2], seqs[1][:1, :2]])
    with pytest.raises(InputError, match="n_points must be an integer in 8..1024"):
        TrajectoryPathClassifier(n_points=4).fit(seqs, y)
    no_planar = TrajectoryPathClassifier(classifier="lda", planar=False).fit(seqs, y)
    with pytest.raises(InputError, match="without a planar member"):
        no_planar.predict_proba([s[:, :2] for s in seqs])
    # state round trip, and a state whose member does not fit is refused
    spec, arrays = TrajectoryPathClassifier(classifier="lda").fit(seqs, y).to_state()
    back = TrajectoryPathClassifier.from_state(spec, arrays)
    np.testing.assert_allclose(back.predict_proba(seqs), TrajectoryPathClassifier(classifier="lda").fit(
        seqs, y).predict_proba(seqs))
    bad = {**spec, "params": {**spec["params"], "extent": False}}
    with pytest.raises(ValueError, match="member expects 5 columns per point, not 4"):
        TrajectoryPathClassifier.from_state(bad, arrays)
    with pytest.raises(ValueError, match="members must hold the 3-D one"):
        TrajectoryPathClassifier.from_state({**spec, "members": {"2": spec["members"]["2"]}}, arrays)


def test_descriptor_columns_carry_log_extent(fixture_paths):
    p = fixture_paths[0][0]
    cols = path_descriptor_columns(p)
    assert cols.shape == (32, 5)
    np.testing.assert_allclose(path_descriptor_columns(2 * p)[:, -1] - cols[:, -1], np.log(2.0))
    np.testing.assert_allclose(path_descriptor_columns(2 * p)[:, :4], cols[:, :4], atol=1e-9)


def test_cli_default_is_the_trajectory_method_and_a_2d_table_uses_the_planar_member(fixture_paths, tmp_path):
    seqs, y, g = fixture_paths
    rows = [pd.DataFrame({"sequence": f"s{i}", "label": y[i], "subject": g[i], "t": np.arange(len(p)) / 30.0,
                          "x": p[:, 0], "y": p[:, 1], "z": p[:, 2]}) for i, p in enumerate(seqs)]
    table = pd.concat(rows, ignore_index=True)
    held = table["subject"] == g[0]
    table[~held].to_csv(tmp_path / "train.csv", index=False)
    table[held].drop(columns=["label", "z"]).to_csv(tmp_path / "test_xy.csv", index=False)
    model = tmp_path / "m.hsm"
    assert main(["train", "dynamic", "--data", str(tmp_path / "train.csv"), "--format", "trajectory",
                 "-o", str(model)]) == 0
    loaded = DynamicGestureModel.load(model)
    assert loaded.method == "trajectory" and loaded.features_ == "trajectory-path"
    out = tmp_path / "pred.csv"
    assert main(["predict-seq", str(model), str(tmp_path / "test_xy.csv"), "--format", "trajectory", "-o", str(out),
                 "--margin", "0"]) == 0
    pred = pd.read_csv(out)
    truth = table[held].groupby("sequence", sort=False)["label"].first()
    assert list(pred["id"]) == list(truth.index)
    assert (pred["predicted"].to_numpy() == truth.to_numpy()).mean() >= 0.5   # 6 paths of an unseen subject, 3 classes


# -- real data: all 20 SHREC'17 subjects ------------------------------------------------------------------------
def test_subject_disjoint_accuracy_on_shrec17_paths_clean_and_stressed():
    root = shared_path("shrec17")
    seqs, y, g = _palm_paths(root)
    motion = np.isin(y, [SHREC_GESTURES[k] for k in range(5, 15)])
    seqs = [s for s, m in zip(seqs, motion) if m]
    y, g = y[motion], g[motion]
    fold = fold_numbers(kfold_splits(y, 5, groups=g), len(y))
    tr, te = np.flatnonzero(fold != 0), np.flatnonzero(fold == 0)
    assert not set(g[tr]) & set(g[te])
    model = DynamicGestureModel("trajectory", input_kind="trajectory", classifier_params={"classifier": "lda"})
    model.fit([seqs[i] for i in tr], y[tr])
    test_x = [seqs[i] for i in te]
    acc = {name: float(np.mean(model.predict(x, margin=0)[0] == y[te])) for name, x in {
        "clean": test_x, "x0.5": [0.5 * s for s in test_x], "time2": [_stretch(s, 2.0) for s in test_x],
        "xy": [s[:, :2] for s in test_x]}.items()}
    # 10 path gestures of unseen subjects (chance 10 %): the LDA member alone, one fold
    assert acc["clean"] > 0.75, acc
    assert min(acc.values()) > 0.70, acc
    assert abs(acc["x0.5"] - acc["clean"]) < 0.08 and abs(acc["time2"] - acc["clean"]) < 0.05, acc


def test_trajectory_method_on_landmark_sequences_reads_the_palm_path(shrec17_root, tmp_path):
    shrec = read_shrec17(shrec17_root)
    keep = [s for s in shrec if SHREC_GESTURES[s.gesture] in PATH_GESTURES]
    model = DynamicGestureModel("trajectory", classifier_params={"classifier": "lda"})
    model.fit([s.landmarks for s in keep], [SHREC_GESTURES[s.gesture] for s in keep])
    assert model.features_ == "palm-path" and model.classifier_.n_features_in_ == 3
    direct = TrajectoryPathClassifier(classifier="lda").fit([s.palm for s in keep],
                                                            [SHREC_GESTURES[s.gesture] for s in keep])
    np.testing.assert_allclose(model.predict_proba([s.landmarks for s in keep]),
                               direct.predict_proba([s.palm for s in keep]), atol=1e-9)
    model.save(tmp_path / "m.hsm")
    np.testing.assert_allclose(DynamicGestureModel.load(tmp_path / "m.hsm").predict_proba([keep[0].landmarks]),
                               model.predict_proba([keep[0].landmarks]))
    with pytest.raises(InputError, match=r"expected landmarks of shape \(frames, 21, 3\)"):
        model.predict_proba([keep[0].palm])
