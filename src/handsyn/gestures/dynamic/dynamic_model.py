"""A complete dynamic gesture model: a feature extractor + a sequence classifier + label names, saved safely.

``DynamicGestureModel(method, features)`` takes raw sequences -- landmarks (T, 21, 3) for the landmark feature
kinds, fingertip trajectories (T, 2) for ``"trajectory"`` -- and is saved with :func:`handsyn.persist.save_model`
(kind ``"dynamic-gesture-model"``, version 1): JSON parameters and NumPy arrays only.

Methods (see docs/dynamic.md for the numbers behind the defaults):

``"hmm"``          the thesis pipeline: per-recording k-means + silhouette, histogram filter (9), compression, global
                   dictionary (KD-tree + threshold calibrated to 256 entries), one left-right discrete HMM per
                   gesture; continuous F1-F5 (landmarks) or discretised velocity + position (trajectories).
``"hmm-global"``   the same HMMs on a global k-means codebook of the richer ``"joints"`` features.
``"temporal"``     temporal descriptors (4 key frames, statistics, velocity pyramid, log duration) of the paths + key
                   joint distances + shrinkage LDA (landmarks), or logistic regression (trajectories)
                   (:class:`TemporalFeatureClassifier`).
``"temporal-logreg"`` descriptors (8 key frames) of the ``"joints"`` features + logistic regression.
``"temporal-ensemble"`` the same descriptors, shrinkage LDA and an MLP averaged (geometric mean of their
                   probabilities); LDA + MLP on position/velocity descriptors for trajectories.
``"trajectory"``   normalised paths (smoothed, idle ends trimmed, arc-length resampled, centred, scaled; plus time
                   share and log extent) + LDA + MLP, with a planar member for 2-D input
                   (:class:`TrajectoryPathClassifier`; the palm-centre path of landmark sequences).
``"net"``          a compact DD-Net-style temporal network on normalised poses (:mod:`.motion_net`); landmarks only;
                   trained and run with NumPy (PyTorch an optional trainer).
``"net-ensemble"`` the network and the temporal-ensemble's LDA + MLP, log-probabilities averaged.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from handsyn.errors import InputError, ModelFileError, excerpt, shorten
from handsyn.estimators import ShapedInputMixin
from handsyn.gestures.dynamic.decision import DEFAULT_MARGIN, GARBAGE, check_margin
from handsyn.gestures.dynamic.features import (joint_features, path_distance_features, path_features, sequence_features,
                                               trajectory_features)
from handsyn.gestures.dynamic.hmm_classifier import HMMGestureClassifier
from handsyn.gestures.dynamic.motion_net import MotionNetClassifier, NetEnsembleClassifier, pose_features
from handsyn.gestures.dynamic.temporal import TemporalFeatureClassifier
from handsyn.gestures.dynamic.trajectory_classifier import TrajectoryPathClassifier, palm_path, trajectory_positions
from handsyn.persist import load_model, save_model
from handsyn.blas_threads import small_matrix_threads

__all__ = ["MODEL_KIND", "MODEL_KIND_VERSION", "METHODS", "FEATURE_KINDS", "DynamicGestureModel",
           "load_dynamic_model", "featurize"]

MODEL_KIND = "dynamic-gesture-model"
MODEL_KIND_VERSION = 1

FEATURE_KINDS: dict[str, Callable[..., np.ndarray]] = {
    "f1f5-discrete": lambda x, name: sequence_features(x, discrete=True, name=name),
    "f1f5": lambda x, name: sequence_features(x, name=name),
    "joints": lambda x, name: joint_features(x, name=name),
    "paths": lambda x, name: path_features(x, name=name),
    "paths-distances": lambda x, name: path_distance_features(x, name=name),
    "trajectory": lambda x, name: trajectory_features(x, name=name),
    "pose": lambda x, name: pose_features(x, name=name),
    "trajectory-discrete": lambda x, name: trajectory_features(x, discrete=True, name=name),
    "trajectory-path": lambda x, name: trajectory_positions(x, name=name),   # raw positions, normalised later
    "palm-path": lambda x, name: palm_path(x, name=name),
}

# method -> (classifier factory (input_kind, **params), default landmark features, default trajectory features)
METHODS: dict[str, tuple[Callable[..., Any], str, str]] = {
    # thesis pipeline; measured (docs/dynamic.md): continuous F1-F5 with k = 4..12 per recording and a calibrated
    # 256-entry dictionary for landmark sequences; k = 2..8 for the 16-step fingertip windows
    "hmm": (lambda kind, **kw: HMMGestureClassifier(**{
        "quantizer": "per-sequence", "dictionary_threshold": "auto", "dictionary_size": 256,
        **({"k_min": 4, "k_max": 12} if kind == "landmarks" else {}), **kw}), "f1f5", "trajectory-discrete"),
    "hmm-global": (lambda kind, **kw: HMMGestureClassifier(
        **{"quantizer": "global", "compress_repeats": False, "filter_window": 1, "n_states": 8, "global_k": (64,),
           **kw}), "joints", "trajectory"),
    # measured (docs/dynamic.md): shrinkage LDA is best on 3-D landmark sequences, logistic regression on the
    # short 2-D fingertip trajectories
    "temporal": (lambda kind, **kw: TemporalFeatureClassifier(
        **{**({"classifier": "lda", "n_keyframes": 4, "duration": True} if kind == "landmarks" else
              {"classifier": "logreg", "alpha": 1.0}), **kw}),
        "paths-distances", "trajectory"),
    "temporal-logreg": (lambda kind, **kw: TemporalFeatureClassifier(classifier="logreg", alpha=1.0, **kw),
                        "joints", "trajectory"),
    # trajectories: LDA+MLP measured best subject-disjoint on SHREC'17 paths and on point_history
    # (benchmarks/bench_trajectory.py, docs/dynamic.md)
    "temporal-ensemble": (lambda kind, **kw: TemporalFeatureClassifier(
        **{**({"classifier": "lda+mlp", "alpha": 1.0, "hidden_layer_sizes": (256,), "max_iter": 300,
               "n_keyframes": 4, "duration": True}   # 4 key frames + log duration: measured, docs/dynamic.md
              if kind == "landmarks" else
              {"classifier": "lda+mlp", "alpha": 1.0, "hidden_layer_sizes": (256,), "max_iter": 400}), **kw}),
        "paths-distances", "trajectory"),
    # the trajectory-table default: normalised paths (trajectory_classifier.py), chosen subject-disjoint over clean
    # and stressed paths (benchmarks/bench_trajectory.py, docs/dynamic.md)
    "trajectory": (lambda kind, **kw: TrajectoryPathClassifier(**kw), "palm-path", "trajectory-path"),
    # the compact temporal network (trained and run with NumPy; PyTorch an optional backend)
    "net": (lambda kind, **kw: _landmarks_only(kind, "net", MotionNetClassifier, kw), "pose", "pose"),
    "net-ensemble": (lambda kind, **kw: _landmarks_only(kind, "net-ensemble", NetEnsembleClassifier, kw),
                     "pose", "pose"),
}
# the classifier class each method's model file holds
CLASSIFIER_CLASSES: dict[str, type] = {"net": MotionNetClassifier, "net-ensemble": NetEnsembleClassifier}


def _landmarks_only(kind: str, method: str, cls: type, params: dict[str, Any]) -> Any:
    if kind != "landmarks":
        raise InputError(f"the {method!r} method reads hand landmark sequences, not {kind} input; use "
                         f"'temporal-ensemble' for trajectories")
    return cls(**params)


def featurize(sequences: Sequence[np.ndarray], features: str, ids: Sequence[str] | None = None
              ) -> list[np.ndarray]:
    """Per-frame features of raw sequences with the named feature kind (see :data:`FEATURE_KINDS`)."""
    if features not in FEATURE_KINDS:
        raise InputError(f"unknown feature kind {features!r}; known: {', '.join(FEATURE_KINDS)}")
    fn = FEATURE_KINDS[features]
    names = list(ids) if ids is not None else [f"sequence {i}" for i in range(len(sequences))]
    return [fn(s, name=n) for s, n in zip(sequences, names)]


class DynamicGestureModel(ShapedInputMixin, BaseEstimator):
    """Feature extractor + sequence classifier for dynamic gestures.

    Follows scikit-learn's conventions (parameters are checked in :meth:`fit`, ``clone`` and ``get_params`` work),
    but :meth:`predict` returns labels *and* scores, and the input is a list of raw sequences.

    Parameters
    ----------
    method : {"hmm", "hmm-global", "temporal", "temporal-logreg", "temporal-ensemble", "trajectory", "net",
              "net-ensemble"}
    features : str, optional
        Feature kind; default the method's choice for ``input_kind``.
    input_kind : {"landmarks", "trajectory"}
        Raw input: landmark sequences (T, 21, 3) or fingertip trajectories (T, 2).
    margin : float
        Garbage margin (thesis: 0.10).
    classifier_params : dict, optional
        Extra hyper-parameters of the classifier.

    Attributes
    ----------
    classifier_ : HMMGestureClassifier, TemporalFeatureClassifier, MotionNetClassifier or NetEnsembleClassifier
    classes_ : ndarray of str
    features_ : str
        The feature kind used (``features`` or the method's default).
    """

    _input_kind = "sequences"  # a list of raw sequences (T, 21, 3) or (T, 2)

    def __init__(self, method: str = "temporal-ensemble", features: str | None = None,
                 input_kind: str = "landmarks", margin: float = DEFAULT_MARGIN,
                 classifier_params: dict[str, Any] | None = None):
        self.method = method
        self.features = features
        self.input_kind = input_kind
        self.margin = margin
        self.classifier_params = classifier_params

    def _resolved_features(self) -> str:
        """The feature kind of these parameters; raises :class:`InputError` on an unknown method or kind."""
        if self.method not in METHODS:
            raise InputError(f"unknown dynamic gesture method {excerpt(self.method)}; known: {', '.join(METHODS)}")
        if self.input_kind not in ("landmarks", "trajectory"):
            raise InputError(f"unknown input kind {self.input_kind!r}; use 'landmarks' or 'trajectory'")
        features = self.features or METHODS[self.method][1 if self.input_kind == "landmarks" else 2]
        if features not in FEATURE_KINDS:
            raise InputError(f"unknown feature kind {features!r}; known: {', '.join(FEATURE_KINDS)}")
        return features

    def _new_classifier(self) -> Any:
        return METHODS[self.method][0](self.input_kind, margin=self.margin, **(self.classifier_params or {}))

    @property
    def min_frames(self) -> int:
        """Fewest frames a sequence must have."""
        if hasattr(self, "classifier_"):
            return int(self.classifier_.min_frames)
        self._resolved_features()
        return int(self._new_classifier().min_frames)

    def _features(self, sequences: Sequence[np.ndarray], ids: Sequence[str] | None) -> list[np.ndarray]:
        names = list(ids) if ids is not None else [f"sequence {i}" for i in range(len(sequences))]
        for s, n in zip(sequences, names):
            if len(s) < self.min_frames:
                raise InputError(f"{n}: has {len(s)} frame(s), the {self.method!r} model needs at least "
                                 f"{self.min_frames}")
        return featurize(sequences, self.features_, names)

    def fit(self, sequences: Sequence[np.ndarray], labels: Sequence[Any], ids: Sequence[str] | None = None
            ) -> "DynamicGestureModel":
        """Fit on raw sequences and their labels (converted to str)."""
        self.features_ = self._resolved_features()
        check_margin(self.margin)   # before training: the saved model must load again
        if len(sequences) != len(labels):
            raise InputError(f"{len(sequences)} sequences but {len(labels)} labels")
        labels = [str(v) for v in labels]
        if GARBAGE in labels:
            raise InputError(f"{GARBAGE!r} is reserved for rejected sequences; rename that training label")
        if len(set(labels)) < 2:
            raise InputError(f"need at least 2 gesture classes to train, got {sorted(set(labels))}")
        with small_matrix_threads():  # small matrices: one BLAS thread is 3-4.6x faster (handsyn.blas_threads)
            X = self._features(sequences, ids)
            self.classifier_ = self._new_classifier().fit(X, labels)
        self.classes_ = self.classifier_.classes_
        return self

    def predict_proba(self, sequences: Sequence[np.ndarray], ids: Sequence[str] | None = None) -> np.ndarray:
        """Certainty of each gesture (n, M), columns in :attr:`classes_` order."""
        check_is_fitted(self, "classifier_")
        return self.classifier_.predict_proba(self._features(sequences, ids))

    def predict(self, sequences: Sequence[np.ndarray], ids: Sequence[str] | None = None,
                margin: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Labels (``"garbage"`` where the margin rule rejects; ``margin=0`` never rejects) and scores."""
        check_is_fitted(self, "classifier_")
        margin = self.margin if margin is None else check_margin(margin)   # before the features are computed
        labels, score, _ = self.classifier_.predict_with_garbage(self._features(sequences, ids), margin)
        return labels, score

    # -- persistence -------------------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str], metadata: dict[str, Any] | None = None) -> Path:
        """Write the model file (atomic, pickle-free)."""
        if not hasattr(self, "classifier_"):
            raise InputError("cannot save an unfitted dynamic gesture model; call fit first")
        spec, arrays = self.classifier_.to_state()
        params = {"method": self.method, "features": self.features_, "input_kind": self.input_kind,
                  "margin": self.margin, "classifier_params": self.classifier_params or {}, "classifier": spec,
                  "metadata": metadata or {}}
        return save_model(path, MODEL_KIND, MODEL_KIND_VERSION, params, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "DynamicGestureModel":
        """Read a model file written by :meth:`save`.

        Raises
        ------
        ModelFileError
            Not a dynamic gesture model, unsupported version, or inconsistent content.
        """
        lm = load_model(path, kind=MODEL_KIND, supported_versions=(MODEL_KIND_VERSION,))
        p = lm.params
        for key, types in (("method", str), ("features", str), ("input_kind", str), ("margin", (int, float)),
                           ("classifier", dict)):
            if not isinstance(p.get(key), types) or isinstance(p.get(key), bool):
                raise ModelFileError(f"{path}: corrupt dynamic gesture model (parameter {key!r} is "
                                     f"{excerpt(p.get(key)) if key in p else 'missing'})")
        for key in ("classifier_params", "metadata"):
            if not isinstance(p.get(key) or {}, dict):
                raise ModelFileError(f"{path}: corrupt dynamic gesture model ({key!r} must be an object)")
        spec = p["classifier"]   # the class names: at its top, or in each member of a net ensemble
        for part in (spec, spec.get("net"), spec.get("temporal")):
            if isinstance(part, dict) and "classes" in part:
                _check_class_names(part["classes"], path)
        try:
            self = cls(p["method"], p["features"], p["input_kind"], float(p["margin"]),
                       p.get("classifier_params") or {})
            check_margin(self.margin, "its margin")
            self.features_ = self._resolved_features()
            clf_cls = CLASSIFIER_CLASSES.get(self.method) or (
                TemporalFeatureClassifier if self.method.startswith("temporal") else
                TrajectoryPathClassifier if self.method == "trajectory" else HMMGestureClassifier)
            self.classifier_ = clf_cls.from_state(p["classifier"], lm.arrays)
        except ModelFileError as exc:
            raise ModelFileError(f"{path}: corrupt dynamic gesture model ({exc})") from None
        except InputError as exc:
            raise ModelFileError(f"{path}: {exc}") from None
        except (KeyError, ValueError, TypeError, IndexError, OverflowError) as exc:
            raise ModelFileError(f"{path}: corrupt dynamic gesture model ({type(exc).__name__}: "
                                 f"{shorten(str(exc))})") from None
        self.classes_ = self.classifier_.classes_
        self.metadata = dict(p.get("metadata") or {})
        _self_check(self.classifier_, path)
        return self


def _check_class_names(classes: Any, path: str | os.PathLike[str]) -> None:
    """The class names a model file stores: a list of 2 or more distinct strings (training writes nothing else);
    a number or an object would come out of ``predict-seq`` as a made-up label."""
    if not isinstance(classes, list) or len(classes) < 2:
        raise ModelFileError(f"{path}: corrupt dynamic gesture model (its classes must be a list of 2 or more "
                             f"names, got {excerpt(classes)})")
    for i, c in enumerate(classes):
        if not isinstance(c, str):
            raise ModelFileError(f"{path}: corrupt dynamic gesture model (class {i + 1} must be a name (a "
                                 f"string), got {excerpt(c)})")
    if len(set(classes)) != len(classes):
        raise ModelFileError(f"{path}: corrupt dynamic gesture model (its classes repeat a name: "
                             f"{excerpt(classes)})")


def _self_check(clf: Any, path: str | os.PathLike[str]) -> None:
    """Score one synthetic feature sequence: a model whose arrays do not fit together fails here, at load time."""
    n_features = getattr(clf, "n_features_in_", None) or len(clf.scaler_mean_)
    x = np.random.default_rng(0).normal(size=(max(int(clf.min_frames), 24), n_features))
    try:
        with np.errstate(all="ignore"):
            proba = clf.predict_proba([x])
    except (ValueError, TypeError, IndexError, KeyError, AttributeError, InputError) as exc:
        raise ModelFileError(f"{path}: corrupt dynamic gesture model ({type(exc).__name__}: "
                             f"{shorten(str(exc))})") from None
    if proba.shape != (1, len(clf.classes_)) or not np.isfinite(proba).all():
        raise ModelFileError(f"{path}: corrupt dynamic gesture model (its scores have shape {proba.shape} for "
                             f"{len(clf.classes_)} classes, or are not finite)")


def load_dynamic_model(path: str | os.PathLike[str]) -> DynamicGestureModel:
    """Shorthand for :meth:`DynamicGestureModel.load`."""
    return DynamicGestureModel.load(path)
