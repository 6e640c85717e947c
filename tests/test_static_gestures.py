"""Static gestures: the finger-state rule table and the learned classifier, on real landmarks."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import shared_path
from handsyn.datasets import (landmarks_array, read_any_landmark_table, read_asl_letters, read_kazuhito_keypoints,
                              read_landmark_table)
from handsyn.errors import InputError, ModelFileError
from handsyn.gestures import StaticGestureClassifier, StaticRuleRecognizer, load_rules, recognize_rules
from handsyn.gestures.static_classifier import FEATURE_SETS, MODELS, select_model, static_features
from handsyn.evaluation import confusion_table, time_block_splits
from handsyn.gestures.evaluation import plot_confusion, rule_accuracy
from handsyn.hand import normalize_landmarks

FIX = Path(__file__).parent / "fixtures" / "static"


def test_rule_table_covers_24_letters_and_9_numbers() -> None:
    rules = load_rules()
    letters = [r.gesture for r in rules if r.kind == "letter"]
    numbers = [r.gesture for r in rules if r.kind == "number"]
    assert sorted(letters) == sorted(set("ABCDEFGHIKLMNOPQRSTUVWXY"))
    assert numbers == [str(i) for i in range(1, 10)]
    groups = StaticRuleRecognizer().ambiguous_groups()
    assert ["M", "N", "S", "T"] in groups and ["V", "2"] in groups


def test_rules_name_real_fixture_frames() -> None:
    df = read_landmark_table(FIX / "asl_letters_sample.csv")
    pred = np.array(StaticRuleRecognizer().predict(landmarks_array(df), image_size=(640, 480)))
    truth = df["label"].to_numpy()
    for letter in "ABDILWY":  # V: one of its three frames reads as D (middle finger half-open)
        assert (pred[truth == letter] == letter).all(), letter


def test_rules_mark_nan_frames_unknown() -> None:
    lm = np.full((2, 21, 3), np.nan)
    names, score = StaticRuleRecognizer().predict_with_score(lm)
    assert names.tolist() == ["unknown", "unknown"] and (score == 0).all()


def test_rules_predict_returns_an_ndarray_like_every_estimator() -> None:
    df = read_landmark_table(FIX / "asl_letters_sample.csv")
    lm = landmarks_array(df)
    pred = StaticRuleRecognizer().predict(lm, image_size=(640, 480))
    assert isinstance(pred, np.ndarray) and pred.shape == (len(df),) and pred.dtype.kind == "U"
    assert isinstance(recognize_rules(lm, image_size=(640, 480)), np.ndarray)
    # element-wise comparison with the labels works as for a scikit-learn classifier
    assert (pred == df["label"].to_numpy()).dtype == bool


@pytest.fixture(scope="module")
def asl() -> pd.DataFrame:
    return read_asl_letters(shared_path("asl_letters", "asl_letters.csv"))


@pytest.mark.shared_data
def test_classifier_on_later_block_of_asl_letters(asl: pd.DataFrame, tmp_path: Path) -> None:
    [(tr, te)] = time_block_splits(asl["label"], asl["frame"])
    assert asl.iloc[tr].groupby("label")["frame"].max().lt(asl.iloc[te].groupby("label")["frame"].min()).all()
    clf = StaticGestureClassifier().fit_table(asl.iloc[tr])
    assert (clf.model, clf.model_, clf.feature_set) == ("lda-shrinkage", "lda-shrinkage", "landmarks+angles")
    # the open-set check refuses some of this later block (measured 6.7 %: one signer, no groups, so the
    # threshold is calibrated on each label's later training rows); the closed-set accuracy is measured without it
    refused = np.mean(clf.predict_table(asl.iloc[te])[0] == "none")
    assert refused < 0.08, refused
    pred, score = clf.predict_table(asl.iloc[te], reject_threshold=np.inf)
    acc = np.mean(pred == asl["label"].to_numpy()[te])
    assert acc > 0.994, acc  # measured 0.9959 (benchmarks/bench_static.py)
    assert ((score > 0) & (score <= 1)).all()
    table = confusion_table(asl["label"].to_numpy()[te], pred)
    assert table.to_numpy().sum() == len(te)
    png = plot_confusion(table, tmp_path / "cm.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the saved model predicts exactly the same
    clf.save(tmp_path / "m.hsm")
    again = StaticGestureClassifier.load(tmp_path / "m.hsm")
    assert np.array_equal(again.predict_table(asl.iloc[te], reject_threshold=np.inf)[0], pred)


@pytest.mark.shared_data
def test_rules_accuracy_is_reported(asl: pd.DataFrame) -> None:
    letters = [r.gesture for r in load_rules() if r.kind == "letter"]
    res = rule_accuracy(StaticRuleRecognizer(gestures=letters), asl, image_size=(640, 480))
    assert res["n_letters"] == 24  # J and Z are motion letters
    assert 0.45 < res["exact"] <= res["group"] < 0.95  # measured about 0.53 exact, 0.66 by group
    assert ("C", "B") in [(a, b) for a, b, _ in res["confusions"][:6]]  # C's curve reads as open fingers


@pytest.mark.shared_data
def test_keypoint_csv_five_fold() -> None:
    from sklearn.model_selection import StratifiedKFold

    kp = read_kazuhito_keypoints(shared_path("mediapipe_keypoints", "keypoint.csv"))
    assert sorted(kp["label"].unique()) == ["Close", "Open", "Pointer"]
    accs = []
    for a, b in StratifiedKFold(5, shuffle=True, random_state=0).split(kp, kp["label"]):
        clf = StaticGestureClassifier().fit_table(kp.iloc[a])
        accs.append(np.mean(clf.predict_table(kp.iloc[b])[0] == kp["label"].to_numpy()[b]))
    # measured 0.972; the MLP gets 0.997 on these random folds, whose test frames have neighbours in training,
    # but not on the later block (test_keypoint_csv_later_block)
    assert np.mean(accs) > 0.965


@pytest.mark.shared_data
def test_keypoint_csv_later_block() -> None:
    """On each class's later frames (split by time), the default (shrinkage LDA) and auto beat the old default (the
    MLP on normalised landmarks); auto chooses the MLP on the angle features here."""
    kp = read_kazuhito_keypoints(shared_path("mediapipe_keypoints", "keypoint.csv"))
    [(tr, te)] = time_block_splits(kp["label"], kp["frame"])
    truth = kp["label"].to_numpy()[te]
    acc, chose = {}, {}
    for m, f in (("auto", "landmarks+angles"), ("lda-shrinkage", "landmarks+angles"), ("mlp", "landmarks")):
        clf = StaticGestureClassifier(model=m, feature_set=f).fit_table(kp.iloc[tr])
        acc[m], chose[m] = np.mean(clf.predict_table(kp.iloc[te])[0] == truth), clf.model_
    assert chose["auto"] == "mlp", chose
    assert acc["auto"] > acc["lda-shrinkage"] > acc["mlp"] + 0.02, acc  # measured 0.902, 0.885, 0.840


@pytest.mark.shared_data
def test_auto_chooses_on_each_labels_later_training_frames(asl: pd.DataFrame) -> None:
    [(tr, _)] = time_block_splits(asl["label"], asl["frame"])
    clf = StaticGestureClassifier(model="auto").fit_table(asl.iloc[tr])
    assert clf.model_ == "lda-shrinkage", clf.selection_
    scores = clf.selection_["scores"]
    assert scores["lda-shrinkage"] > scores["mlp"] > 0.95, scores  # measured 0.992, 0.983
    assert clf.selection_["n_fit"] + clf.selection_["n_scored"] < len(tr)  # a gap between the two


@pytest.mark.parametrize("features", FEATURE_SETS)
@pytest.mark.parametrize("model", MODELS)
def test_every_model_round_trips_without_pickle(model: str, features: str, tmp_path: Path) -> None:
    df = read_landmark_table(FIX / "asl_letters_sample.csv")
    clf = StaticGestureClassifier(model=model, feature_set=features).fit_table(df)
    assert clf.n_features_in_ == 63 + (19 if features == "landmarks+angles" else 0)
    path = clf.save(tmp_path / "m.hsm")
    again = StaticGestureClassifier.load(path)
    assert (again.model, again.model_, again.feature_set) == (model, clf.model_, features)
    assert again.selection_ == clf.selection_
    assert np.array_equal(again.predict_proba(landmarks_array(df)), clf.predict_proba(landmarks_array(df)))
    import zipfile

    with zipfile.ZipFile(path) as zf:
        assert sorted(zf.namelist()) == ["arrays.npz", "manifest.json"]


def test_two_d_model_predicts_three_d_table_and_kazuhito_space(tmp_path: Path) -> None:
    df3 = read_landmark_table(FIX / "asl_letters_sample.csv")
    df2 = df3.drop(columns=[f"z{i}" for i in range(21)])
    clf = StaticGestureClassifier(model="lda").fit_table(df2)
    assert clf.dims_ == 2
    assert np.array_equal(clf.predict_table(df3)[0], clf.predict_table(df2)[0])
    # a raw table and the same hands normalised the Kazuhito way share one feature space
    kaz = normalize_landmarks(landmarks_array(df2))
    assert np.array_equal(clf.predict(kaz), clf.predict(landmarks_array(df2)))
    model3 = StaticGestureClassifier(model="lda").fit_table(df3)
    with pytest.raises(InputError, match="trained on 3-D landmarks but the table is 2-D"):
        model3.predict_table(df2)


def test_training_errors() -> None:
    df = read_landmark_table(FIX / "asl_letters_sample.csv")
    with pytest.raises(InputError, match="no label column 'gesture'"):
        StaticGestureClassifier().fit_table(df, label_col="gesture")
    with pytest.raises(InputError, match="at least two gesture classes"):
        StaticGestureClassifier().fit_table(df[df.label == "A"])
    with pytest.raises(InputError, match="empty"):
        StaticGestureClassifier().fit(np.zeros((0, 21, 2)), [])
    lm = landmarks_array(df)
    lm[3, 4, 0] = np.nan
    with pytest.raises(InputError, match=r"landmarks: 1 of \d+ rows hold NaN or infinite values \(first: row 3\)"):
        StaticGestureClassifier(model="lda").fit(lm, df["label"])


def test_corrupt_and_foreign_model_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.hsm"
    bad.write_bytes(b"not a zip at all")
    with pytest.raises(ModelFileError, match="not a ZIP archive"):
        StaticGestureClassifier.load(bad)
    from handsyn.persist import save_model

    save_model(tmp_path / "other.hsm", "something-else", 1, {})
    with pytest.raises(ModelFileError, match="holds a 'something-else' model, expected 'static-gesture-classifier'"):
        StaticGestureClassifier.load(tmp_path / "other.hsm")
    save_model(tmp_path / "future.hsm", "static-gesture-classifier", 99, {})
    with pytest.raises(ModelFileError, match="version 99 is not supported"):
        StaticGestureClassifier.load(tmp_path / "future.hsm")


def test_version_one_model_files_still_load(tmp_path: Path) -> None:
    """A file written before feature sets and auto (kind version 1) loads as normalised landmarks only."""
    import json

    from _fuzz import write_zip, zip_members

    df = read_landmark_table(FIX / "asl_letters_sample.csv")
    clf = StaticGestureClassifier(model="lda", feature_set="landmarks").fit_table(df)
    members = zip_members(clf.save(tmp_path / "v2.hsm"))
    man = json.loads(members["manifest.json"])
    man["kind_version"] = 1
    for key in ("feature_set", "chosen_model", "selection"):
        del man["params"][key]
    (tmp_path / "v1.hsm").write_bytes(write_zip({**members, "manifest.json": json.dumps(man).encode()}))
    old = StaticGestureClassifier.load(tmp_path / "v1.hsm")
    assert (old.model, old.model_, old.feature_set) == ("lda", "lda", "landmarks")
    assert np.array_equal(old.predict(landmarks_array(df)), clf.predict(landmarks_array(df)))
    man["params"]["model"] = "auto"  # version 1 had no auto
    (tmp_path / "v1auto.hsm").write_bytes(write_zip({**members, "manifest.json": json.dumps(man).encode()}))
    with pytest.raises(ModelFileError, match="parameter 'chosen_model' is 'auto'"):
        StaticGestureClassifier.load(tmp_path / "v1auto.hsm")


def test_chosen_model_must_match_the_file(tmp_path: Path) -> None:
    import json

    from _fuzz import write_zip, zip_members

    df = read_landmark_table(FIX / "asl_letters_sample.csv")
    members = zip_members(StaticGestureClassifier(model="logreg").fit_table(df).save(tmp_path / "m.hsm"))
    man = json.loads(members["manifest.json"])
    man["params"]["chosen_model"] = "mlp"  # a named model cannot have chosen another
    (tmp_path / "bad.hsm").write_bytes(write_zip({**members, "manifest.json": json.dumps(man).encode()}))
    with pytest.raises(ModelFileError, match="bad.hsm: corrupt static-gesture model \\(parameter 'chosen_model'"):
        StaticGestureClassifier.load(tmp_path / "bad.hsm")


def test_angle_features_on_real_and_degenerate_hands() -> None:
    df = read_landmark_table(FIX / "asl_letters_sample.csv")
    norm = normalize_landmarks(landmarks_array(df))
    X = static_features(norm, "landmarks+angles")
    assert X.shape == (len(df), 63 + 19) and np.array_equal(X[:, :63], norm.reshape(len(df), -1))
    ang = np.degrees(X[:, 63:])
    assert (ang >= 0).all() and (ang <= 180).all()
    labels = df["label"].to_numpy()
    # index PIP (feature 4 of the flexion joints): straight in B, bent in A and S
    assert ang[labels == "B", 4].max() < 40 < ang[np.isin(labels, ["A", "S"]), 4].min()
    flat = static_features(np.zeros((2, 21, 3)), "landmarks+angles")  # no palm plane: angles 0, not NaN
    assert np.isfinite(flat).all()
    assert static_features(norm[..., :2], "landmarks+angles").shape == (len(df), 42 + 19)
    with pytest.raises(InputError, match="unknown feature set 'angles'"):
        static_features(norm, "angles")


def test_select_model_prefers_the_later_rows_winner() -> None:
    """On two letters that drift apart over time, the report names both candidates' scores on the later rows."""
    df = read_landmark_table(FIX / "asl_letters_sample.csv")
    rng = np.random.default_rng(0)
    lm = landmarks_array(df)
    pick = np.isin(df["label"].to_numpy(), ["A", "B", "L"])
    base, y = lm[pick], df["label"].to_numpy()[pick].astype(str)
    reps = np.concatenate([base + rng.normal(0, 0.004, base.shape) for _ in range(20)])
    yy, order = np.tile(y, 20), np.repeat(np.arange(20), len(y))
    X = static_features(normalize_landmarks(reps), "landmarks+angles")
    name, report = select_model(X, yy, order)
    assert name in ("lda-shrinkage", "mlp") and set(report["scores"]) == {"lda-shrinkage", "mlp"}
    assert report["n_fit"] == int(round(0.75 * 60)) * 3 and report["n_scored"] == 3 * (60 - int(round(0.8 * 60)))
    assert max(report["scores"].values()) > 0.9
    one_each = [list(yy).index(c) for c in ("A", "B", "L")]  # one row per label: nothing to hold out
    tiny, why = select_model(X[one_each], yy[one_each], order[one_each])
    assert tiny == "mlp" and "too few rows" in why["reason"]  # the LDA needs more rows than classes
