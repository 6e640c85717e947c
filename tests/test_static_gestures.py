"""Static gestures: the finger-state rule table and the learned classifier, on real landmarks."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import shared_path
from handsyn.datasets import (landmarks_array, read_any_landmark_table, read_asl_letters, read_kazuhito_keypoints,
                              read_landmark_table, temporal_block_split)
from handsyn.errors import InputError, ModelFileError
from handsyn.gestures import StaticGestureClassifier, StaticRuleRecognizer, load_rules, recognize_rules
from handsyn.gestures.evaluation import confusion_table, plot_confusion, rule_accuracy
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
    tr, te = temporal_block_split(asl)
    assert asl.iloc[tr].groupby("label")["frame"].max().lt(asl.iloc[te].groupby("label")["frame"].min()).all()
    clf = StaticGestureClassifier().fit_table(asl.iloc[tr])
    pred, score = clf.predict_table(asl.iloc[te])
    acc = np.mean(pred == asl["label"].to_numpy()[te])
    assert acc > 0.9, acc  # measured 0.951 (benchmarks/bench_static.py)
    assert ((score > 0) & (score <= 1)).all()
    table = confusion_table(asl["label"].to_numpy()[te], pred)
    assert table.to_numpy().sum() == len(te)
    png = plot_confusion(table, tmp_path / "cm.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the saved model predicts exactly the same
    clf.save(tmp_path / "m.hsm")
    again = StaticGestureClassifier.load(tmp_path / "m.hsm")
    assert np.array_equal(again.predict_table(asl.iloc[te])[0], pred)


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
    assert np.mean(accs) > 0.98


@pytest.mark.parametrize("model", ["mlp", "logreg", "knn", "lda"])
def test_every_model_round_trips_without_pickle(model: str, tmp_path: Path) -> None:
    df = read_landmark_table(FIX / "asl_letters_sample.csv")
    clf = StaticGestureClassifier(model=model).fit_table(df)
    path = clf.save(tmp_path / "m.hsm")
    again = StaticGestureClassifier.load(path)
    assert np.allclose(again.predict_proba(landmarks_array(df)), clf.predict_proba(landmarks_array(df)))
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
    with pytest.raises(InputError, match="NaN or infinite values \\(first at row 3\\)"):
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
