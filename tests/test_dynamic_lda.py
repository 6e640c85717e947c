"""shrinkage_lda (sample-space Woodbury solve) gives scikit-learn's LinearDiscriminantAnalysis(solver="lsqr",
shrinkage="auto") decision arrays, on real SHREC'17 descriptors (D > n, the case it is for) and on small cases."""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.covariance import ledoit_wolf_shrinkage as sk_lw
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.preprocessing import StandardScaler

from handsyn.datasets.shrec17 import read_shrec17
from handsyn.errors import InputError
from handsyn.gestures.dynamic.features import key_distances
from handsyn.gestures.dynamic.lda import ledoit_wolf_shrinkage, shrinkage_lda
from handsyn.gestures.dynamic.temporal import temporal_descriptor


def _sklearn(X, y):
    m = LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto").fit(X, y)
    return m.classes_, m.coef_, m.intercept_


def _assert_same(X, y):
    cl, coef, ic = shrinkage_lda(X, y)
    cl2, coef2, ic2 = _sklearn(X, y)
    np.testing.assert_array_equal(cl, cl2)
    assert coef.shape == coef2.shape and ic.shape == ic2.shape
    np.testing.assert_allclose(coef, coef2, rtol=1e-7, atol=1e-9 * np.abs(coef2).max())
    np.testing.assert_allclose(ic, ic2, rtol=1e-7, atol=1e-9 * np.abs(ic2).max())
    return coef, ic


def test_ledoit_wolf_from_the_gram_matrix_equals_sklearn():
    rng = np.random.default_rng(3)
    for n, d in ((30, 5), (12, 200), (200, 40)):
        z = rng.normal(size=(n, d)) * rng.uniform(0.1, 3, d)
        z -= z.mean(0)
        s, mu = ledoit_wolf_shrinkage(z)
        assert s == pytest.approx(sk_lw(z, assume_centered=True), rel=1e-10)
        assert mu == pytest.approx(np.trace(z.T @ z / n) / d, rel=1e-12)


def test_equals_sklearn_on_real_shrec_descriptors(shrec17_root):
    seqs = read_shrec17(shrec17_root)
    X = np.stack([temporal_descriptor(key_distances(s.landmarks), 32, 4) for s in seqs])
    X = StandardScaler().fit_transform(X)
    y = np.array([str(s.label14) for s in seqs])
    assert X.shape[1] > X.shape[0]          # more descriptor values than sequences
    coef, ic = _assert_same(X, y)
    z = X @ coef.T + ic
    assert np.mean(np.unique(y)[z.argmax(1)] == y) > 0.9   # training fit of a real model (measured 1.0)


def test_equals_sklearn_for_two_and_many_classes_and_constant_columns():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(60, 8))
    y = np.repeat(["a", "b", "c"], 20)
    X[y == "b", 0] += 2.0
    _assert_same(X, y)
    _assert_same(X[:40], y[:40])                # two classes: one decision column
    Xc = X.copy()
    Xc[:, 3] = 1.5                              # a constant column
    _assert_same(Xc, y)
    wide = rng.normal(size=(15, 300))           # D >> n
    _assert_same(wide, np.repeat(["p", "q", "r"], 5))


def test_bad_input():
    with pytest.raises(InputError, match="at least 2 classes"):
        shrinkage_lda(np.zeros((4, 2)), ["a"] * 4)
    with pytest.raises(InputError, match="one label per row"):
        shrinkage_lda(np.zeros((4, 2)), ["a", "b"])
