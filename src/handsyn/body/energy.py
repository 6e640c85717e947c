"""The energy-based LMNN classifier (Weinberger & Saul 2009, section 3.5 / Eq. 16) and kNN with a learned metric.

A test point x_t is given, in turn, each candidate label c; its k target neighbours are then its k nearest training
points of class c, and the energy is the LMNN loss the training set would have with x_t added under that label:

    E(c) = (1 - mu) sum_{j~>t} D_tj                                   (pull to its own targets)
         + mu sum_{j~>t} sum_{l: y_l != c} [1 + D_tj - D_tl]_+       (training impostors of x_t)
         + mu sum_{i: y_i != c} sum_{j~>i} [1 + D_ij - D_it]_+       (x_t as an impostor of training points)

and the prediction is ``argmin_c E(c)``. Distances are in the LMNN space; the training points' own target
distances D_ij are those of the fitted LMNN.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.decomposition import PCA
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import Pipeline
from sklearn.utils.validation import check_is_fitted

from handsyn.errors import InputError
from handsyn.estimators import ShapedInputMixin
from handsyn.body.lmnn import LMNN, squared_distances

__all__ = ["EnergyClassifier", "metric_knn", "DISTANCES"]

DISTANCES: tuple[str, ...] = ("euclidean", "pca", "lda", "lmnn")


def metric_knn(distance: str, k: int = 3, n_pca: int = 10, n_lda: int = 6, **lmnn_params: Any) -> Pipeline:
    """kNN (k = 3) with one of the paper's distances: Euclidean, PCA (10 components), LDA (6) or LMNN.

    PCA and LDA components are capped by what the training data allow at fit time (see :class:`_Capped`).
    """
    if distance == "euclidean":
        steps: list[tuple[str, Any]] = []
    elif distance == "pca":
        steps = [("map", _Capped(PCA(n_components=n_pca)))]
    elif distance == "lda":
        steps = [("map", _Capped(LinearDiscriminantAnalysis(n_components=n_lda)))]
    elif distance == "lmnn":
        steps = [("map", LMNN(k=k, **lmnn_params))]
    else:
        raise InputError(f"unknown distance {distance!r}; use {', '.join(DISTANCES)}")
    return Pipeline([*steps, ("knn", KNeighborsClassifier(n_neighbors=k))])


class _Capped(BaseEstimator):
    """A PCA or LDA whose ``n_components`` is lowered to what the training set allows."""

    def __init__(self, est: Any = None):
        self.est = est

    def fit(self, X: np.ndarray, y: np.ndarray) -> "_Capped":
        e = clone(self.est)
        n_classes = len(np.unique(y))
        cap = min(X.shape[1], len(X) - 1) if isinstance(e, PCA) else min(X.shape[1], n_classes - 1)
        e.set_params(n_components=min(e.n_components, cap))
        self.est_ = e.fit(X, y)
        return self

    def transform(self, X: np.ndarray) -> np.ndarray:
        return self.est_.transform(X)

    def fit_transform(self, X: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.fit(X, y).transform(X)


class EnergyClassifier(ShapedInputMixin, ClassifierMixin, BaseEstimator):
    """Energy-based classification with an LMNN metric.

    Parameters
    ----------
    k : int
        Target neighbours (3).
    mu : float
        Push weight (0.5), used in training and in the energy.
    n_components, init, max_iter : see :class:`~handsyn.body.lmnn.LMNN`.

    Attributes
    ----------
    lmnn_ : LMNN
    classes_ : ndarray of str (C,)
    train_z_ : ndarray (n, d_out)
        Training points in the LMNN space.
    train_y_ : ndarray of int (n,)
        Their class codes.
    train_target_d_ : ndarray (n, k)
        Squared LMNN distance of each training point to its target neighbours.
    n_iter_ : int
        L-BFGS iterations of the LMNN fit.
    n_features_in_ : int
    """

    _input_name = "energy classifier"

    def __init__(self, k: int = 3, mu: float = 0.5, n_components: int | None = None, init: str = "pca",
                 max_iter: int = 200):
        self.k = k
        self.mu = mu
        self.n_components = n_components
        self.init = init
        self.max_iter = max_iter

    def fit(self, X: np.ndarray, y: np.ndarray) -> "EnergyClassifier":
        """Fit LMNN on (n, d) features and labels, and keep the training set for the energies."""
        X, y = self._validate_shaped(X, y, classes=True, dtype=np.float64, ensure_min_samples=2)
        self.classes_, codes = np.unique(np.asarray(y), return_inverse=True)
        self.lmnn_ = LMNN(k=self.k, mu=self.mu, n_components=self.n_components, init=self.init,
                          max_iter=self.max_iter).fit(X, codes)
        self._set_training(self.lmnn_.transform(X), codes, self.lmnn_.targets_)
        self.n_iter_ = self.lmnn_.n_iter_
        return self

    def _set_training(self, Z: np.ndarray, codes: np.ndarray, targets: np.ndarray) -> None:
        self.train_z_ = np.asarray(Z, dtype=float)
        self.train_y_ = np.asarray(codes, dtype=int)
        self.train_target_d_ = ((self.train_z_[:, None, :] - self.train_z_[targets]) ** 2).sum(-1)   # (n, k)

    def energies(self, X: np.ndarray) -> np.ndarray:
        """Energy of each candidate class, shape (m, C); lower is better."""
        check_is_fitted(self, "train_z_")
        X = self._validate_shaped(X, reset=False, dtype=np.float64)
        Zt = self.lmnn_.transform(X)
        Dt = squared_distances(Zt, self.train_z_)                  # (m, n)
        mu, C = self.mu, len(self.classes_)
        E = np.empty((len(X), C))
        # third term, for all classes at once: x_t inside the margin of training point i's targets
        h3 = np.maximum(1.0 + self.train_target_d_[None, :, :] - Dt[:, :, None], 0.0).sum(2)   # (m, n)
        onehot = self.train_y_[:, None] == np.arange(C)[None, :]                               # (n, C)
        E3 = h3 @ (~onehot).astype(float)
        for c in range(C):
            own = Dt[:, onehot[:, c]]
            kk = min(self.k, own.shape[1])
            d_t = np.sort(np.partition(own, kk - 1, axis=1)[:, :kk], axis=1)                # (m, kk)
            other = Dt[:, ~onehot[:, c]]                                                      # (m, n_o)
            push = np.maximum(1.0 + d_t[:, :, None] - other[:, None, :], 0.0).sum((1, 2))
            E[:, c] = (1.0 - mu) * d_t.sum(1) + mu * push
        return E + mu * E3

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        """Negative energies (m, C); higher is better. Two classes: ``E(c0) - E(c1)`` (m,), > 0 for ``classes_[1]``
        (scikit-learn's binary convention)."""
        E = self.energies(X)
        return E[:, 0] - E[:, 1] if E.shape[1] == 2 else -E

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        """Softmax of the negative energies (m, C): a confidence, not a calibrated probability."""
        z = -self.energies(X)
        z -= z.max(1, keepdims=True)
        p = np.exp(z)
        return p / p.sum(1, keepdims=True)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Class of minimum energy (m,)."""
        E = self.energies(X)
        return self.classes_[np.argmin(E, axis=1)]
