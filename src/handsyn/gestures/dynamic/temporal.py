"""A stronger, non-HMM recogniser: fixed-length temporal descriptors + a scikit-learn classifier.

Every feature sequence (T, F) is resampled to ``n_resample`` frames by linear interpolation in time; the
descriptor concatenates ``n_keyframes`` evenly spaced resampled frames, the per-feature mean, standard deviation,
minimum and maximum over time, and a temporal pyramid (1, 2 and 4 segments) of mean velocities plus the mean
absolute velocity. A :class:`~sklearn.preprocessing.StandardScaler` and a shrinkage linear discriminant (default;
Ledoit-Wolf covariance, chosen by measurement on SHREC'17, docs/dynamic.md), logistic regression, an MLP, or the
ensemble ``"lda+mlp"`` (normalised geometric mean of the LDA's and the MLP's probabilities, both on the same
standardised descriptors) classify it. Saved without pickle: the LDA as its scaler and linear decision arrays
(probabilities are the softmax of the decision function, exactly as scikit-learn computes them), the others
through :func:`handsyn.persist.export_estimator`.
"""
from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.exceptions import ConvergenceWarning
from sklearn.linear_model import LogisticRegression
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from handsyn.errors import InputError, excerpt
from handsyn.estimators import ShapedInputMixin
from handsyn.gestures.dynamic.decision import DEFAULT_MARGIN, MarginRuleMixin
from handsyn.gestures.dynamic.hmm_classifier import check_feature_sequences
from handsyn.gestures.dynamic.lda import shrinkage_lda
from handsyn.persist import export_estimator, import_estimator

__all__ = ["resample_sequence", "descriptor_length", "temporal_descriptor", "TemporalFeatureClassifier"]


def resample_sequence(x: np.ndarray, n: int) -> np.ndarray:
    """Resample a sequence (T, F) to (n, F) by linear interpolation over normalised time."""
    x = np.asarray(x, dtype=float)
    if len(x) == 1:
        return np.repeat(x, n, axis=0)
    src = np.linspace(0.0, 1.0, len(x))
    dst = np.linspace(0.0, 1.0, n)
    i = np.clip(np.searchsorted(src, dst, side="right") - 1, 0, len(x) - 2)
    w = ((dst - src[i]) / (src[i + 1] - src[i]))[:, None]
    return x[i] * (1 - w) + x[i + 1] * w


def descriptor_length(n_features: int, n_keyframes: int = 8, duration: bool = False) -> int:
    """Length of :func:`temporal_descriptor` for ``n_features`` values per frame."""
    return (n_keyframes + 12) * n_features + int(duration)


def temporal_descriptor(x: np.ndarray, n_resample: int = 32, n_keyframes: int = 8, duration: bool = False
                        ) -> np.ndarray:
    """Fixed-length descriptor of one feature sequence (T, F): shape ((n_keyframes + 12) * F + duration,).

    With ``duration`` the last value is ``log(T)``, the length in frames that the resampling to ``n_resample``
    frames hides (a tap is shorter than a swipe).
    """
    r = resample_sequence(x, n_resample)
    key = r[np.linspace(0, n_resample - 1, n_keyframes).round().astype(int)]
    v = np.diff(r, axis=0) * n_resample
    pyramid = [seg.mean(0) for parts in (1, 2, 4) for seg in np.array_split(v, parts)]
    extra = [np.log([float(len(x))])] if duration else []
    return np.concatenate([key.ravel(), r.mean(0), r.std(0), r.min(0), r.max(0), *pyramid, np.abs(v).mean(0),
                           *extra])


class TemporalFeatureClassifier(ShapedInputMixin, MarginRuleMixin, ClassifierMixin, BaseEstimator):
    """Temporal descriptors + StandardScaler + MLP (default) or logistic regression.

    Parameters
    ----------
    n_resample, n_keyframes, duration : int, int, bool
        See :func:`temporal_descriptor`.
    classifier : {"lda", "logreg", "mlp", "lda+mlp"}
    hidden_layer_sizes : tuple of int
        MLP hidden layers.
    alpha : float
        L2 penalty (MLP) or inverse of ``C`` (logistic regression); unused by the LDA (shrinkage is automatic).
    max_iter : int
    margin : float
        Garbage margin for :meth:`predict_with_garbage`.
    random_state : int

    Attributes
    ----------
    classes_ : ndarray of str (M,)
    pipeline_ : sklearn.pipeline.Pipeline
    n_features_in_ : int
        Features per frame.
    """

    _input_kind = "sequences"  # a list of (frames, features) sequences

    def __init__(self, n_resample: int = 32, n_keyframes: int = 8, classifier: str = "lda",
                 hidden_layer_sizes: tuple[int, ...] = (256,), alpha: float = 1e-2, max_iter: int = 400,
                 margin: float = DEFAULT_MARGIN, random_state: int = 0, duration: bool = False):
        self.n_resample = n_resample
        self.n_keyframes = n_keyframes
        self.classifier = classifier
        self.hidden_layer_sizes = hidden_layer_sizes
        self.alpha = alpha
        self.max_iter = max_iter
        self.margin = margin
        self.random_state = random_state
        self.duration = duration

    min_frames = 2

    def descriptors(self, X: Sequence[np.ndarray], n_features: int | None = None) -> np.ndarray:
        """Descriptors of feature sequences, shape (n, D)."""
        X = check_feature_sequences(X, n_features, self.min_frames)
        return np.stack([temporal_descriptor(x, self.n_resample, self.n_keyframes, self.duration) for x in X])

    def _make(self) -> Any:
        """The scikit-learn pipeline of the ``"logreg"`` and ``"mlp"`` classifiers."""
        if self.classifier == "mlp":
            clf = MLPClassifier(hidden_layer_sizes=tuple(self.hidden_layer_sizes), alpha=self.alpha,
                                max_iter=self.max_iter, early_stopping=False, random_state=self.random_state)
        elif self.classifier == "logreg":
            clf = LogisticRegression(C=1.0 / self.alpha, max_iter=self.max_iter)
        else:
            raise InputError(f"unknown classifier {self.classifier!r}; use 'lda', 'logreg', 'mlp' or 'lda+mlp'")
        return Pipeline([("scale", StandardScaler()), ("clf", clf)])

    def fit(self, X: Sequence[np.ndarray], y: Sequence[Any]) -> "TemporalFeatureClassifier":
        """Fit from feature sequences (list of (T_i, F)) and labels (n,)."""
        X = check_feature_sequences(X, None, self.min_frames)
        F = X[0].shape[1]
        D = self.descriptors(X, F)
        y = np.asarray([str(v) for v in y])
        if len(y) != len(D):
            raise InputError(f"{len(D)} sequences but {len(y)} labels")
        if self.classifier in ("lda", "lda+mlp"):
            # the shrinkage LDA of scikit-learn (lsqr, Ledoit-Wolf), solved in sample space (handsyn...lda)
            sc = StandardScaler().fit(D)
            scale = np.where(sc.scale_ > 0, sc.scale_, 1.0)
            self.scale_mean_, self.scale_scale_ = sc.mean_, scale
            self.classes_, self.coef_, self.intercept_ = shrinkage_lda((D - sc.mean_) / scale, y)
            self.classes_ = np.asarray(self.classes_, dtype=str)
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                self.pipeline_ = self._make().fit(D, y)
            self.classes_ = np.asarray(self.pipeline_.classes_, dtype=str)
        self.n_features_in_ = F
        if self.classifier == "lda+mlp":
            mlp = MLPClassifier(hidden_layer_sizes=tuple(self.hidden_layer_sizes), alpha=self.alpha,
                                max_iter=self.max_iter, early_stopping=False, random_state=self.random_state)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                self.mlp_ = mlp.fit((D - self.scale_mean_) / self.scale_scale_, y)
            if not np.array_equal(np.asarray(self.mlp_.classes_, dtype=str), self.classes_):
                raise InputError("internal: LDA and MLP class orders differ")  # both sort the labels
        return self

    def predict_proba(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Class probabilities (n, M) in :attr:`classes_` order."""
        check_is_fitted(self, "classes_")
        D = self.descriptors(X, self.n_features_in_)
        if self.classifier not in ("lda", "lda+mlp"):
            return self.pipeline_.predict_proba(D)
        Ds = (D - self.scale_mean_) / self.scale_scale_
        z = Ds @ self.coef_.T + self.intercept_
        if z.shape[1] == 1:  # two classes: one decision column, P(second class) = expit(z)
            z = np.hstack([np.zeros_like(z), z])
        z -= z.max(1, keepdims=True)
        if self.classifier == "lda+mlp":
            # geometric mean of the two members: average their log-probabilities, renormalise
            log_lda = z - np.log(np.exp(z).sum(1, keepdims=True))
            log_mlp = np.log(np.clip(self.mlp_.predict_proba(Ds), 1e-12, None))
            z = 0.5 * (log_lda + log_mlp)
            z -= z.max(1, keepdims=True)
        p = np.exp(z)
        return p / p.sum(1, keepdims=True)

    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """JSON parameters and arrays (via :func:`handsyn.persist.export_estimator`)."""
        params = {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.get_params().items()}
        if not self.duration:
            del params["duration"]   # files without a duration read as before it existed
        base = {"params": params, "n_features_in": int(self.n_features_in_), "classes": self.classes_.tolist()}
        if self.classifier in ("lda", "lda+mlp"):
            arrays = {"lda.scale_mean": self.scale_mean_, "lda.scale_scale": self.scale_scale_,
                      "lda.coef": self.coef_, "lda.intercept": self.intercept_}
            if self.classifier == "lda":
                return base, arrays
            spec, mlp_arrays = export_estimator(self.mlp_, prefix="mlp")
            return {**base, "mlp": spec}, {**arrays, **mlp_arrays}
        spec, arrays = export_estimator(self.pipeline_, prefix="pipe")
        return {**base, "pipeline": spec}, arrays

    @classmethod
    def from_state(cls, spec: dict[str, Any], arrays: dict[str, np.ndarray]) -> "TemporalFeatureClassifier":
        p = dict(spec["params"])
        p["hidden_layer_sizes"] = tuple(p.get("hidden_layer_sizes", (256,)))
        for key, hi in (("n_resample", 4096), ("n_keyframes", 4096)):
            v = p.get(key, 8)
            if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= hi:
                raise ValueError(f"{key} must be an integer in 1..{hi}, got {excerpt(v)}")
        if p.get("n_resample", 32) < max(2, p.get("n_keyframes", 8)):
            raise ValueError("n_resample must be >= 2 and >= n_keyframes")
        if not isinstance(p.get("duration", False), bool):
            raise ValueError(f"duration must be true or false, got {excerpt(p.get('duration'))}")
        if p.get("classifier", "lda") not in ("lda", "logreg", "mlp", "lda+mlp"):
            raise ValueError(f"unknown classifier {excerpt(p.get('classifier'))}")
        self = cls(**p)
        F = spec["n_features_in"]
        if not isinstance(F, int) or isinstance(F, bool) or not 1 <= F <= 100_000:
            raise ValueError(f"n_features_in must be a positive integer, got {excerpt(F)}")
        self.n_features_in_ = F
        D = descriptor_length(F, self.n_keyframes, self.duration)
        if self.classifier in ("lda", "lda+mlp"):
            self.classes_ = np.asarray(spec["classes"], dtype=str)
            self.scale_mean_ = np.asarray(arrays["lda.scale_mean"], dtype=float)
            self.scale_scale_ = np.asarray(arrays["lda.scale_scale"], dtype=float)
            self.coef_ = np.asarray(arrays["lda.coef"], dtype=float)
            self.intercept_ = np.asarray(arrays["lda.intercept"], dtype=float)
            n_out = len(self.classes_) if len(self.classes_) > 2 else 1
            if len(self.classes_) < 2 or len(set(self.classes_)) != len(self.classes_) or \
                    self.scale_mean_.shape != (D,) or self.scale_scale_.shape != (D,) or \
                    not (self.scale_scale_ > 0).all() or \
                    self.coef_.shape != (n_out, D) or self.intercept_.shape != (n_out,):
                raise ValueError("inconsistent LDA array shapes")
            if self.classifier == "lda+mlp":
                self.mlp_ = import_estimator(spec["mlp"], arrays, prefix="mlp", classifier=True)
                if not np.array_equal(np.asarray(self.mlp_.classes_, dtype=str), self.classes_) or \
                        self.mlp_.n_features_in_ != len(self.scale_mean_):
                    raise ValueError("ensemble members disagree on classes or descriptor size")
            return self
        self.pipeline_ = import_estimator(spec["pipeline"], arrays, prefix="pipe", classifier=True)
        self.classes_ = np.asarray(self.pipeline_.classes_, dtype=str)
        if getattr(self.pipeline_, "n_features_in_", D) != D:
            raise ValueError(f"the classifier expects {self.pipeline_.n_features_in_} descriptor values, "
                             f"{F} features per frame give {D}")
        return self
