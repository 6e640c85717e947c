"""Pickle-free estimator state (handsyn.persist.sklearn_state): the LDA of every solver, shrinkage included."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from handsyn.datasets import landmarks_array, read_landmark_table
from handsyn.errors import ModelFileError
from handsyn.gestures.static_classifier import static_features
from handsyn.hand import normalize_landmarks
from handsyn.persist import export_estimator, import_estimator

FIX = Path(__file__).parent / "fixtures" / "static"


@pytest.fixture(scope="module")
def letters() -> tuple[np.ndarray, np.ndarray]:
    """Real landmark features (normalised landmarks + angles) of the ASL fixture, 26 letters x 3 frames."""
    df = read_landmark_table(FIX / "asl_letters_sample.csv")
    X = static_features(normalize_landmarks(landmarks_array(df)), "landmarks+angles")
    return X, df["label"].to_numpy().astype(str)


LDAS = [dict(solver="svd"), dict(solver="lsqr", shrinkage="auto"), dict(solver="lsqr", shrinkage=0.3),
        dict(solver="eigen", shrinkage="auto"), dict(solver="lsqr")]


@pytest.mark.parametrize("kw", LDAS, ids=lambda kw: "-".join(map(str, kw.values())))
def test_lda_of_every_solver_round_trips(letters, kw) -> None:
    X, y = letters
    pipe = make_pipeline(StandardScaler(), LinearDiscriminantAnalysis(**kw)).fit(X, y)
    spec, arrays = export_estimator(pipe, "p")
    assert spec["steps"][1]["params"]["solver"] == kw["solver"]
    if kw["solver"] == "lsqr":
        assert "p.1.covariance_" in arrays and "p.1.xbar_" not in arrays and "p.1.scalings_" not in arrays
    again = import_estimator(spec, arrays, "p", classifier=True)
    assert np.array_equal(again.predict_proba(X), pipe.predict_proba(X))
    assert np.array_equal(again.predict(X), pipe.predict(X))


def test_two_class_shrinkage_lda_round_trips(letters) -> None:
    X, y = letters
    two = np.isin(y, ["A", "B"])
    lda = LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto").fit(X[two], y[two])
    spec, arrays = export_estimator(lda, "l")
    assert arrays["l.coef_"].shape == (1, X.shape[1])
    assert np.array_equal(import_estimator(spec, arrays, "l").predict_proba(X), lda.predict_proba(X))


@pytest.fixture()
def shrunk(letters) -> tuple[dict, dict[str, np.ndarray]]:
    X, y = letters
    return export_estimator(LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto").fit(X, y), "l")


@pytest.mark.parametrize(("change", "message"), [
    (lambda a: a.update({"l.covariance_": a["l.covariance_"][:-1]}), "covariance_ has shape"),
    (lambda a: a.update({"l.means_": a["l.means_"][:, :-1]}), "means_ has shape"),
    (lambda a: a.update({"l.priors_": -a["l.priors_"]}), "priors_ must be positive"),
    (lambda a: a.update({"l.coef_": a["l.coef_"].astype(str)}), "coef_ has shape .* of numbers"),
    (lambda a: a.pop("l.covariance_"), "lacks array 'l.covariance_'"),
])
def test_damaged_shrinkage_lda_is_refused(shrunk, change, message) -> None:
    spec, arrays = shrunk
    arrays = dict(arrays)
    change(arrays)
    with pytest.raises(ModelFileError, match=message):
        import_estimator(spec, arrays, "l")


def test_solver_and_attributes_must_agree(shrunk) -> None:
    """An lsqr LDA's state described as an svd LDA (no xbar_) is refused, not half-rebuilt."""
    spec, arrays = shrunk
    spec = {**spec, "params": {**spec["params"], "solver": "svd", "shrinkage": None}}
    with pytest.raises(ModelFileError, match="learned attributes .*expected .*xbar_"):
        import_estimator(spec, arrays, "l")
    bad = {**spec, "params": {**spec["params"], "solver": "cholesky"}}
    with pytest.raises(ModelFileError, match="bad parameters for LinearDiscriminantAnalysis"):
        import_estimator(bad, arrays, "l")
