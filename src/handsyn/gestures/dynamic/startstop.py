"""Static start/stop recogniser of the left hand (thesis Ch. 4.2.1, 4.3): an RBF-kernel SVM on F1-F4.

Trained with :class:`sklearn.svm.SVC`; the fitted state kept is only the support vectors, dual coefficients,
intercept and gamma, and the decision function ``f(x) = sum_i a_i exp(-gamma |s_i - x|^2) + b`` is evaluated with
NumPy (no pickle, and identical to ``SVC.decision_function``). ``f > 0`` means "start".
"""
from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from handsyn.errors import InputError, ModelFileError, excerpt, finite_float, shorten
from handsyn.gestures.dynamic.features import static_features

__all__ = ["START", "STOP", "StartStopSVM", "STARTSTOP_KIND"]

START = "start"
STOP = "stop"
STARTSTOP_KIND = "start-stop-svm"


class StartStopSVM(ClassifierMixin, BaseEstimator):
    """RBF SVM telling the left hand's "start" pose from anything else ("stop").

    Parameters
    ----------
    C : float
    gamma : float or "scale"
        RBF width, as in :class:`sklearn.svm.SVC` (``"scale"`` = 1 / (n_features * var(X))).
    standardize : bool
        Standardise features before the kernel (mean and scale stored with the model).

    Attributes
    ----------
    support_vectors_ : ndarray (n_sv, F)
    dual_coef_ : ndarray (n_sv,)
    intercept_ : float
    gamma_ : float
    mean_, scale_ : ndarray (F,)
    n_features_in_ : int
    """

    def __init__(self, C: float = 10.0, gamma: float | str = "scale", standardize: bool = True):
        self.C = C
        self.gamma = gamma
        self.standardize = standardize

    classes_ = np.array([STOP, START])

    @staticmethod
    def features(landmarks: np.ndarray) -> np.ndarray:
        """F1-F4 of left-hand landmarks (..., 21, 2|3): (..., 15) for 3-D, (..., 9) for 2-D."""
        return static_features(landmarks)

    def fit(self, X: np.ndarray, y: Sequence[Any]) -> "StartStopSVM":
        """Fit on features (n, F) and labels, ``"start"`` (or True / 1) versus anything else."""
        from sklearn.svm import SVC

        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or not np.isfinite(X).all():
            raise InputError(f"start/stop features must be a finite (n, features) array, got shape {X.shape}")
        yb = np.array([str(v).lower() in (START, "true", "1") for v in y])
        if len(yb) != len(X):
            raise InputError(f"{len(X)} samples but {len(yb)} labels")
        if yb.all() or not yb.any():
            raise InputError("start/stop training needs both 'start' and other ('stop') samples")
        self.mean_ = X.mean(0) if self.standardize else np.zeros(X.shape[1])
        sd = X.std(0) if self.standardize else np.ones(X.shape[1])
        self.scale_ = np.where(sd > 1e-9, sd, 1.0)
        Z = (X - self.mean_) / self.scale_
        svc = SVC(C=self.C, kernel="rbf", gamma=self.gamma).fit(Z, yb.astype(int))
        self.support_vectors_ = svc.support_vectors_.copy()
        self.dual_coef_ = svc.dual_coef_[0].copy()
        self.intercept_ = float(svc.intercept_[0])
        self.gamma_ = float(svc._gamma)
        self.n_features_in_ = X.shape[1]
        return self

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        """Signed distance-like score (n,); > 0 means start."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if X.shape[1] != self.n_features_in_:
            raise InputError(f"start/stop model expects {self.n_features_in_} features, got {X.shape[1]} "
                             f"({'3-D' if self.n_features_in_ == 15 else '2-D'} landmarks were used to train it)")
        Z = (X - self.mean_) / self.scale_
        d2 = (Z * Z).sum(1)[:, None] - 2 * Z @ self.support_vectors_.T + \
            (self.support_vectors_ ** 2).sum(1)[None, :]
        return np.exp(-self.gamma_ * np.maximum(d2, 0.0)) @ self.dual_coef_ + self.intercept_

    def predict(self, X: np.ndarray) -> np.ndarray:
        """``"start"`` or ``"stop"`` per sample."""
        return np.where(self.decision_function(X) > 0, START, STOP)

    def is_start(self, landmarks: np.ndarray) -> bool:
        """Whether one left hand's landmarks (21, 2|3) show the start pose."""
        return bool(self.decision_function(self.features(landmarks)[None])[0] > 0)

    def save(self, path: str | os.PathLike[str], metadata: dict[str, Any] | None = None) -> Path:
        from handsyn.persist import save_model

        return save_model(path, STARTSTOP_KIND, 1,
                          {"C": self.C, "gamma": self.gamma, "standardize": self.standardize,
                           "intercept": self.intercept_, "gamma_value": self.gamma_, "metadata": metadata or {}},
                          {"support_vectors": self.support_vectors_, "dual_coef": self.dual_coef_,
                           "mean": self.mean_, "scale": self.scale_})

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "StartStopSVM":
        from handsyn.persist import load_model

        lm = load_model(path, kind=STARTSTOP_KIND, supported_versions=(1,))
        p = lm.params
        for key in ("C", "intercept", "gamma_value"):
            if finite_float(p.get(key)) is None:
                raise ModelFileError(f"{path}: corrupt start/stop model ({key!r} must be a finite number, got "
                                     f"{excerpt(p.get(key))})")
        if not isinstance(p.get("standardize"), bool) or not (p["C"] > 0 and p["gamma_value"] > 0):
            raise ModelFileError(f"{path}: corrupt start/stop model ('standardize' must be true or false, "
                                 "'C' and 'gamma_value' positive)")
        if not (isinstance(p.get("gamma"), str) or finite_float(p.get("gamma")) is not None):
            raise ModelFileError(f"{path}: corrupt start/stop model ('gamma' is {excerpt(p.get('gamma'))})")
        try:
            self = cls(C=float(p["C"]), gamma=p["gamma"], standardize=p["standardize"])
            self.intercept_ = float(p["intercept"])
            self.gamma_ = float(p["gamma_value"])
            self.support_vectors_ = np.asarray(lm.arrays["support_vectors"], dtype=float)
            self.dual_coef_ = np.asarray(lm.arrays["dual_coef"], dtype=float).ravel()
            self.mean_ = np.asarray(lm.arrays["mean"], dtype=float)
            self.scale_ = np.asarray(lm.arrays["scale"], dtype=float)
        except (KeyError, ValueError, TypeError) as exc:
            raise ModelFileError(f"{path}: corrupt start/stop model ({type(exc).__name__}: "
                                 f"{shorten(str(exc))})") from None
        if self.support_vectors_.ndim != 2 or len(self.support_vectors_) == 0 or \
                len(self.dual_coef_) != len(self.support_vectors_) or \
                self.mean_.shape != (self.support_vectors_.shape[1],) or self.scale_.shape != self.mean_.shape \
                or not (self.scale_ > 0).all():
            raise ModelFileError(f"{path}: corrupt start/stop model (inconsistent array shapes)")
        self.n_features_in_ = self.support_vectors_.shape[1]
        return self

