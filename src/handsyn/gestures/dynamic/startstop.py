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
from sklearn.utils.validation import check_is_fitted

from handsyn.errors import InputError, excerpt
from handsyn.estimators import ShapedInputMixin
from handsyn.gestures.dynamic.features import static_features
from handsyn.persist.declared import (Array, Param, Schema, Value, any_of, flag, json_object, load_declared, number,
                                     save_declared, text)

__all__ = ["START", "STOP", "StartStopSVM", "STARTSTOP_KIND", "STARTSTOP_SCHEMA"]

START = "start"
STOP = "stop"
STARTSTOP_KIND = "start-stop-svm"


class StartStopSVM(ShapedInputMixin, ClassifierMixin, BaseEstimator):
    """RBF SVM telling the left hand's "start" pose from anything else ("stop").

    A binary scikit-learn classifier: ``y`` holds two labels. The start label is ``classes_[1]`` (scikit-learn's
    positive class, where :meth:`decision_function` > 0): the label ``"start"`` (any case), ``True`` or ``1`` when
    one of the two is such, else the larger of the two as scikit-learn orders them.

    Parameters
    ----------
    C : float
    gamma : float, "scale" or "auto"
        RBF width, as in :class:`sklearn.svm.SVC` (``"scale"`` = 1 / (n_features * var(Z)) on the standardised
        features Z, ``"auto"`` = 1 / n_features).
    standardize : bool
        Standardise features before the kernel (mean and scale stored with the model).

    Attributes
    ----------
    classes_ : ndarray, shape (2,)
        The two training labels, the start pose's second.
    support_vectors_ : ndarray (n_sv, F)
    dual_coef_ : ndarray (n_sv,)
    intercept_ : float
    gamma_ : float
        The RBF width used (``gamma`` resolved on the training data).
    mean_, scale_ : ndarray (F,)
    n_features_in_ : int
    """

    _input_name = "start/stop features"
    _binary_only = True  # start versus stop

    def __init__(self, C: float = 10.0, gamma: float | str = "scale", standardize: bool = True):
        self.C = C
        self.gamma = gamma
        self.standardize = standardize

    def _input_hint(self, message: str, reset: bool) -> str:
        # a feature count that does not match says which landmarks the model expects
        if reset or "features" not in message:
            return ""
        return f" ({'3-D' if self.n_features_in_ == 15 else '2-D'} landmarks were used to train it)"

    @staticmethod
    def features(landmarks: np.ndarray) -> np.ndarray:
        """F1-F4 of left-hand landmarks (..., 21, 2|3): (..., 15) for 3-D, (..., 9) for 2-D."""
        return static_features(landmarks)

    def _resolve_gamma(self, Z: np.ndarray) -> float:
        # the same rule as SVC's, computed here from the public parameter and the (standardised) data
        if isinstance(self.gamma, str):
            if self.gamma == "scale":
                var = float(Z.var())
                return 1.0 / (Z.shape[1] * var) if var > 0 else 1.0
            if self.gamma == "auto":
                return 1.0 / Z.shape[1]
            raise InputError(f"gamma: must be a positive number, 'scale' or 'auto', got {self.gamma!r}")
        if isinstance(self.gamma, bool) or not isinstance(self.gamma, (int, float, np.number)) \
                or not np.isfinite(self.gamma) or self.gamma <= 0:
            raise InputError(f"gamma: must be a positive number, 'scale' or 'auto', got {self.gamma!r}")
        return float(self.gamma)

    @staticmethod
    def _order_classes(classes: np.ndarray) -> np.ndarray:
        start = [i for i, c in enumerate(classes) if str(c).lower() in (START, "true", "1")]
        return classes[::-1].copy() if start == [0] else classes

    def fit(self, X: np.ndarray, y: Sequence[Any]) -> "StartStopSVM":
        """Fit on features (n, F) and two labels, the start pose's (``"start"``, True or 1) and the other's."""
        from sklearn.svm import SVC

        X, y = self._validate_shaped(X, y, what="start/stop training data", classes=True, dtype=float)
        classes = np.unique(y)
        if len(classes) != 2:
            # scikit-learn's wording for a binary-only classifier given more classes
            hint = "Only binary classification is supported; label every other pose 'stop'" if len(classes) > 2 \
                else "label the start pose 'start' and every other pose 'stop'"
            raise InputError(f"start/stop training needs samples of exactly two classes, got {len(classes)} "
                             f"class{'es' if len(classes) != 1 else ''} {classes.tolist()[:10]}. {hint}")
        self.classes_ = self._order_classes(classes)
        yb = (y == self.classes_[1]).astype(int)
        self.mean_ = X.mean(0) if self.standardize else np.zeros(X.shape[1])
        sd = X.std(0) if self.standardize else np.ones(X.shape[1])
        self.scale_ = np.where(sd > 1e-9, sd, 1.0)
        Z = (X - self.mean_) / self.scale_
        self.gamma_ = self._resolve_gamma(Z)
        svc = SVC(C=self.C, kernel="rbf", gamma=self.gamma_).fit(Z, yb)
        self.support_vectors_ = svc.support_vectors_.copy()
        self.dual_coef_ = svc.dual_coef_[0].copy()
        self.intercept_ = float(svc.intercept_[0])
        return self

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        """Signed distance-like score (n,); > 0 means start (``classes_[1]``)."""
        check_is_fitted(self, "support_vectors_")
        X = self._validate_shaped(X, reset=False, dtype=float)
        Z = (X - self.mean_) / self.scale_
        d2 = (Z * Z).sum(1)[:, None] - 2 * Z @ self.support_vectors_.T + \
            (self.support_vectors_ ** 2).sum(1)[None, :]
        return np.exp(-self.gamma_ * np.maximum(d2, 0.0)) @ self.dual_coef_ + self.intercept_

    def predict(self, X: np.ndarray) -> np.ndarray:
        """The start label (``classes_[1]``) or the other one per sample, shape (n,)."""
        check_is_fitted(self, "support_vectors_")
        return self.classes_[(self.decision_function(X) > 0).astype(int)]

    def is_start(self, landmarks: np.ndarray) -> bool:
        """Whether one left hand's landmarks (21, 2|3) show the start pose."""
        return bool(self.decision_function(self.features(landmarks)[None])[0] > 0)

    def save(self, path: str | os.PathLike[str], metadata: dict[str, Any] | None = None) -> Path:
        """Write the model file (kind ``start-stop-svm`` v1, see :data:`STARTSTOP_SCHEMA`; atomic, no pickle)."""
        check_is_fitted(self, "support_vectors_")
        return save_declared(self, path, STARTSTOP_SCHEMA, metadata=dict(metadata or {}))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "StartStopSVM":
        """Read a model file written by :meth:`save`; a bad one raises ModelFileError naming file and key."""
        return load_declared(path, STARTSTOP_SCHEMA)


def _two_labels(v: Any) -> np.ndarray:
    if not (isinstance(v, list) and len(v) == 2 and len(set(map(str, v))) == 2
            and all(isinstance(c, (str, int)) for c in v)):
        raise ValueError(f"must list the two class labels (stop, start), got {excerpt(v)}")
    return np.asarray(v)


def _finish(m: StartStopSVM) -> None:
    sv = m.support_vectors_
    if len(sv) == 0 or m.dual_coef_.shape != (len(sv),) or m.mean_.shape != (sv.shape[1],) \
            or m.scale_.shape != m.mean_.shape:
        raise ValueError(f"inconsistent array shapes (support_vectors {sv.shape}, dual_coef {m.dual_coef_.shape}, "
                         f"mean {m.mean_.shape}, scale {m.scale_.shape})")
    if not (m.scale_ > 0).all():
        raise ValueError("array 'scale' must be positive")
    m.n_features_in_ = sv.shape[1]


#: The start/stop model file: hyper-parameters, the resolved RBF width and intercept, the two labels (files
#: before "classes" are stop/start), the support vectors and the standardisation.
STARTSTOP_SCHEMA = Schema(StartStopSVM, STARTSTOP_KIND, 1, (
    Param("C", number(positive=True)),
    Param("gamma", any_of(text("scale", "auto"), number(positive=True))),
    Param("standardize", flag()),
    Value("intercept_", number()),
    Value("gamma_", number(positive=True), key="gamma_value"),
    Value("classes_", _two_labels, default=np.array([STOP, START])),
    Value(None, json_object(), key="metadata", default={}),
    Array("support_vectors_", "f", 2),
    Array("dual_coef_", "f", 1),
    Array("mean_", "f", 1),
    Array("scale_", "f", 1),
), finish=_finish)
