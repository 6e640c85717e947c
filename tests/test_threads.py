"""One BLAS thread while fitting small-matrix models (handsyn.blas_threads), and the HANDSYN_BLAS_THREADS override."""
from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import threadpool_info

from handsyn.errors import InputError
from handsyn.gestures.static_classifier import StaticGestureClassifier
from handsyn.blas_threads import fit_blas_threads, small_matrix_threads


def _blas_threads() -> list[int]:
    return [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]


def test_default_is_one_thread_and_env_overrides(monkeypatch):
    monkeypatch.delenv("HANDSYN_BLAS_THREADS", raising=False)
    assert fit_blas_threads() == 1
    monkeypatch.setenv("HANDSYN_BLAS_THREADS", "3")
    assert fit_blas_threads() == 3
    monkeypatch.setenv("HANDSYN_BLAS_THREADS", "0")
    assert fit_blas_threads() is None
    for bad in ("two", "-1"):
        monkeypatch.setenv("HANDSYN_BLAS_THREADS", bad)
        with pytest.raises(InputError, match="HANDSYN_BLAS_THREADS"):
            fit_blas_threads()


def test_limit_holds_inside_and_is_restored(monkeypatch):
    monkeypatch.delenv("HANDSYN_BLAS_THREADS", raising=False)
    before = _blas_threads()
    if not before:
        pytest.skip("no BLAS thread pool visible to threadpoolctl")
    with small_matrix_threads():
        assert set(_blas_threads()) == {1}
    assert _blas_threads() == before


def test_static_fit_runs_under_the_limit(monkeypatch):
    """The limit wraps the real fit: the MLP sees one BLAS thread, and learns a separable problem."""
    monkeypatch.delenv("HANDSYN_BLAS_THREADS", raising=False)
    seen: list[list[int]] = []
    import sklearn.neural_network._multilayer_perceptron as mlp_mod
    real = mlp_mod.MLPClassifier.fit

    def spy(self, X, y):
        seen.append(_blas_threads())
        return real(self, X, y)

    monkeypatch.setattr(mlp_mod.MLPClassifier, "fit", spy)
    rng = np.random.default_rng(0)
    base = rng.uniform(0.3, 0.7, (21, 2))
    a = base + rng.normal(0, 0.004, (40, 21, 2))
    b = base[::-1] + rng.normal(0, 0.004, (40, 21, 2))
    clf = StaticGestureClassifier(model="mlp").fit(np.concatenate([a, b]), ["a"] * 40 + ["b"] * 40)
    assert seen and all(set(s) <= {1} for s in seen)
    assert (clf.predict(np.concatenate([a, b])) == np.array(["a"] * 40 + ["b"] * 40)).mean() > 0.95
