"""A compact temporal network for landmark sequences (DD-Net style), its pure-NumPy forward pass and classifiers.

The network follows DD-Net (Yang et al. 2019, "Make Skeleton-based Action Recognition Model Smaller, Faster and
Better"): every sequence of normalised hand poses (:func:`pose_features`: landmarks relative to the mean palm
centre, in hand lengths) is resampled to ``n_frames`` frames; three 1-D convolution branches read the joint
collection distances (all 210 landmark pairs), the pose motion at stride 1 and at stride 2; their outputs are
concatenated and pass three blocks of two convolutions (2, 4 and 8 times ``filters`` channels, max-pooling between
them), a global max over time, optionally the log of the sequence length, two dense layers of 128 and a linear layer
to the class scores. Every convolution and dense layer is followed by batch normalisation and a leaky ReLU (0.2).

Training needs only NumPy (:mod:`.motion_net_numpy`, a hand-written backward pass, the default ``backend``);
PyTorch (the optional extra ``train-net``, :mod:`.motion_net_train`) is an optional backend of the same network.
Inference is NumPy either way: the trained weights are stored with batch normalisation folded into each layer
(``W' = W * g / sqrt(v + eps)``, ``b' = beta - m * g / sqrt(v + eps)``) and :func:`motion_net_forward` evaluates
them with NumPy. Model files hold only JSON parameters and arrays (:mod:`handsyn.persist`).

``NetEnsembleClassifier`` averages the network's log-probabilities with those of the temporal-descriptor ensemble
(shrinkage LDA + MLP, :class:`~handsyn.gestures.dynamic.temporal.TemporalFeatureClassifier`) on the same poses.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

from handsyn.errors import InputError, excerpt
from handsyn.estimators import ShapedInputMixin
from handsyn.gestures.dynamic.decision import DEFAULT_MARGIN, MarginRuleMixin
from handsyn.gestures.dynamic.features import check_sequence, hand_length, palm_centre, path_distance_features
from handsyn.gestures.dynamic.hmm_classifier import check_feature_sequences
from handsyn.gestures.dynamic.motion_net_numpy import train_motion_net_numpy
from handsyn.gestures.dynamic.motion_net_train import require_torch, train_motion_net
from handsyn.gestures.dynamic.temporal import TemporalFeatureClassifier, resample_sequence
from handsyn.hand_topology import N_LANDMARKS

__all__ = ["N_POSE_FEATURES", "pose_features", "net_inputs", "layer_shapes", "motion_net_forward",
           "MotionNetClassifier", "NetEnsembleClassifier"]

N_POSE_FEATURES = 3 * N_LANDMARKS
N_PAIRS = 210
N_PATH_DISTANCE_FEATURES = 101   # path_distance_features: F1-F5 (18) + paths (63) + key distances (20)
_PAIR_I, _PAIR_J = np.triu_indices(N_LANDMARKS, 1)
LEAK = 0.2
MAX_FILTERS = 1024
BACKENDS = ("numpy", "torch")


def pose_features(landmarks: np.ndarray, name: str = "sequence") -> np.ndarray:
    """Normalised hand poses per frame, shape (T, 63): the 21 landmarks relative to the sequence's mean palm centre,
    in hand lengths (median over the sequence), flattened x, y, z per landmark."""
    lm = check_sequence(landmarks, name)
    scale = float(np.median(hand_length(lm)))
    scale = scale if scale > 1e-12 else 1.0
    return ((lm - palm_centre(lm).mean(0)) / scale).reshape(len(lm), -1)


def net_inputs(poses: np.ndarray, n_frames: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """Resampled poses and their joint collection distances.

    Parameters
    ----------
    poses : ndarray (T, 63)
        :func:`pose_features` of one sequence.
    n_frames : int

    Returns
    -------
    pose : ndarray (n_frames, 21, 3)
    jcd : ndarray (n_frames, 210)
        Distance of every landmark pair (upper triangle, row-major), hand lengths.
    """
    p = resample_sequence(poses, n_frames).reshape(n_frames, N_LANDMARKS, 3)
    return p, np.linalg.norm(p[:, _PAIR_I] - p[:, _PAIR_J], axis=-1)


def _motion(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Slow (stride 1) and fast (stride 2) motion of poses (B, T, 21, 3): (B, T, 63) and (B, ceil(T / 2), 63),
    the first step zero."""
    f = pose.reshape(pose.shape[0], pose.shape[1], -1)
    slow = np.concatenate([np.zeros_like(f[:, :1]), np.diff(f, axis=1)], axis=1)
    g = f[:, ::2]
    fast = np.concatenate([np.zeros_like(g[:, :1]), np.diff(g, axis=1)], axis=1)
    return slow, fast


# (name, kernel size, input channels as a multiple of filters or a fixed count, output channels); "pool" marks a
# max-pooling by 2 after the layer
def layer_shapes(filters: int, n_classes: int, duration: bool) -> dict[str, tuple[int, ...]]:
    """Weight shapes of the folded network: convolutions (out, in, kernel), dense layers (out, in); biases (out,)
    are stored beside each as ``NAME.b``."""
    F = filters
    s: dict[str, tuple[int, ...]] = {}
    for branch, n_in in (("jcd", N_PAIRS), ("slow", N_POSE_FEATURES), ("fast", N_POSE_FEATURES)):
        s[f"{branch}.0"] = (2 * F, n_in, 1)
        s[f"{branch}.1"] = (F, 2 * F, 3)
        s[f"{branch}.2"] = (F, F, 1)
    for i, (o, n_in) in enumerate(((2 * F, 3 * F), (2 * F, 2 * F), (4 * F, 2 * F), (4 * F, 4 * F), (8 * F, 4 * F),
                                   (8 * F, 8 * F))):
        s[f"body.{i}"] = (o, n_in, 3)
    s["head.0"] = (128, 8 * F + int(duration))
    s["head.1"] = (128, 128)
    s["out"] = (n_classes, 128)
    return s


def _conv(x: np.ndarray, w: np.ndarray, b: np.ndarray) -> np.ndarray:
    """'Same' 1-D convolution (cross-correlation, as torch) of x (B, C, T) with w (O, C, K), plus bias, leaky ReLU."""
    o, c, k = w.shape
    T = x.shape[2]
    xt = x.transpose(0, 2, 1)                                                      # (B, T, C)
    if k > 1:
        xp = np.pad(xt, ((0, 0), (k // 2, k // 2), (0, 0)))
        cols = np.concatenate([xp[:, j:j + T] for j in range(k)], axis=2)          # (B, T, K * C)
        y = cols @ w.transpose(2, 1, 0).reshape(k * c, o)
    else:
        y = xt @ w[:, :, 0].T
    y += b
    return np.where(y > 0, y, LEAK * y).transpose(0, 2, 1)


def _pool(x: np.ndarray) -> np.ndarray:
    """Max-pooling by 2 over time (B, C, T) -> (B, C, T // 2), as torch's MaxPool1d(2)."""
    t = x.shape[2] // 2 * 2
    return x[:, :, :t].reshape(x.shape[0], x.shape[1], -1, 2).max(axis=3)


def motion_net_forward(weights: dict[str, np.ndarray], pose: np.ndarray, jcd: np.ndarray,
                       log_length: np.ndarray | None, stop_at: str | None = None) -> np.ndarray:
    """Class scores (logits) of the folded network, pure NumPy.

    Parameters
    ----------
    weights : dict
        ``NAME`` and ``NAME.b`` for every layer of :func:`layer_shapes`.
    pose : ndarray (B, T, 21, 3)
    jcd : ndarray (B, T, 210)
    log_length : ndarray (B,) or None
        log of each sequence's length in frames (networks trained with ``duration``).
    stop_at : {"head.0", "head.1"}, optional
        Return that dense layer's activations instead (B, width): the network's embedding of each sequence.

    Returns
    -------
    ndarray (B, M)
    """
    slow, fast = _motion(pose)
    outs = []
    for branch, x in (("jcd", jcd), ("slow", slow), ("fast", fast)):
        h = x.transpose(0, 2, 1)
        for i in range(3):
            h = _conv(h, weights[f"{branch}.{i}"], weights[f"{branch}.{i}.b"])
        outs.append(_pool(h) if branch != "fast" else h)
    h = np.concatenate(outs, axis=1)
    for i in range(6):
        h = _conv(h, weights[f"body.{i}"], weights[f"body.{i}.b"])
        if i in (1, 3):
            h = _pool(h)
    h = h.max(axis=2)
    if log_length is not None:
        h = np.concatenate([h, np.asarray(log_length, dtype=float)[:, None] - 4.0], axis=1)
    for name in ("head.0", "head.1"):
        h = h @ weights[name].T + weights[f"{name}.b"]
        h = np.where(h > 0, h, LEAK * h)
        if name == stop_at:
            return h
    if stop_at is not None:
        raise InputError(f"stop_at must be 'head.0' or 'head.1', got {excerpt(stop_at)}")
    return h @ weights["out"].T + weights["out.b"]


def _log_softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(1, keepdims=True)
    return z - np.log(np.exp(z).sum(1, keepdims=True))


def _check_int(p: dict[str, Any], key: str, lo: int, hi: int) -> int:
    v = p.get(key)
    if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
        raise ValueError(f"{key} must be an integer in {lo}..{hi}, got {excerpt(v)}")
    return v


class MotionNetClassifier(ShapedInputMixin, MarginRuleMixin, ClassifierMixin, BaseEstimator):
    """The compact temporal network on pose sequences (list of (T, 63) :func:`pose_features`).

    Parameters
    ----------
    n_frames : int
        Frames every sequence is resampled to.
    filters : int
        Width of the network (convolution channels 1, 2, 4 and 8 times it).
    duration : bool
        Give the network the log of the sequence length (hidden by the resampling).
    epochs, batch_size, learning_rate, weight_decay, label_smoothing : training (one-cycle AdamW schedule)
    augment : bool
        Random time crops and warps, rotations (15 degrees per axis), scaling (10 %) and jitter while training.
    backend : {"numpy", "torch"}
        The trainer: NumPy (:mod:`.motion_net_numpy`, core dependencies only) or PyTorch (the optional extra
        ``train-net``, :mod:`.motion_net_train`). Same network, schedule and augmentation; different random
        streams, so the two train different networks from one seed. Each is deterministic for a seed.
    n_threads : int
        BLAS (numpy) or PyTorch (torch) threads while training.
    margin : float
    random_state : int

    Attributes
    ----------
    classes_ : ndarray of str (M,)
    weights_ : dict of str -> ndarray
        The folded network (:func:`layer_shapes`).
    n_features_in_ : int
        63.
    """

    _input_kind = "sequences"  # a list of (frames, 63) pose sequences

    min_frames = 2

    def __init__(self, n_frames: int = 32, filters: int = 16, duration: bool = True, epochs: int = 60,
                 batch_size: int = 64, learning_rate: float = 2e-3, weight_decay: float = 1e-4,
                 label_smoothing: float = 0.1, augment: bool = True, backend: str = "numpy", n_threads: int = 1,
                 margin: float = DEFAULT_MARGIN, random_state: int = 0):
        self.n_frames = n_frames
        self.filters = filters
        self.duration = duration
        self.epochs = epochs
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.label_smoothing = label_smoothing
        self.augment = augment
        self.backend = backend
        self.n_threads = n_threads
        self.margin = margin
        self.random_state = random_state

    def _inputs(self, X: Sequence[np.ndarray], n_frames: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        pose, jcd = zip(*(net_inputs(x, n_frames) for x in X))
        return np.stack(pose), np.stack(jcd), np.log(np.array([float(len(x)) for x in X]))

    def fit(self, X: Sequence[np.ndarray], y: Sequence[Any]) -> "MotionNetClassifier":
        """Train on pose sequences and labels (``backend="torch"`` needs ``pip install 'handsyn[train-net]'``)."""
        if self.backend not in BACKENDS:
            raise InputError(f"unknown network backend {excerpt(self.backend)}; use one of {', '.join(BACKENDS)}")
        if self.backend == "torch":
            require_torch()
        X = check_feature_sequences(X, N_POSE_FEATURES, self.min_frames)
        y = np.asarray([str(v) for v in y])
        if len(y) != len(X):
            raise InputError(f"{len(X)} sequences but {len(y)} labels")
        if not 4 <= self.n_frames <= 1024 or not 1 <= self.filters <= MAX_FILTERS:
            raise InputError(f"n_frames must be in 4..1024 and filters in 1..{MAX_FILTERS}, got "
                             f"{self.n_frames} and {self.filters}")
        self.classes_ = np.unique(y)
        if len(self.classes_) < 2:
            raise InputError(f"need at least 2 gesture classes to train, got {self.classes_.tolist()}")
        pose, jcd, log_len = self._inputs(X, self.n_frames)
        pose2, jcd2, _ = self._inputs(X, 2 * self.n_frames)   # the source of the random time crops and warps
        trainer = train_motion_net if self.backend == "torch" else train_motion_net_numpy
        self.weights_ = trainer(
            pose, jcd, pose2, jcd2, log_len, np.searchsorted(self.classes_, y), len(self.classes_),
            filters=self.filters, duration=self.duration, epochs=self.epochs, batch_size=self.batch_size,
            learning_rate=self.learning_rate, weight_decay=self.weight_decay,
            label_smoothing=self.label_smoothing, augment=self.augment, n_threads=self.n_threads,
            seed=self.random_state)
        self.n_features_in_ = N_POSE_FEATURES
        return self

    def decision_function(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Class scores (n, M) of the network (logits)."""
        check_is_fitted(self, "weights_")
        X = check_feature_sequences(X, N_POSE_FEATURES, self.min_frames)
        pose, jcd, log_len = self._inputs(X, self.n_frames)
        return motion_net_forward(self.weights_, pose, jcd, log_len if self.duration else None)

    def predict_log_proba(self, X: Sequence[np.ndarray]) -> np.ndarray:
        return _log_softmax(self.decision_function(X))

    def predict_proba(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Class probabilities (n, M) in :attr:`classes_` order."""
        return np.exp(self.predict_log_proba(X))

    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """JSON parameters and the folded weights as arrays ``net.NAME``."""
        check_is_fitted(self, "weights_")
        spec = {"params": self.get_params(), "classes": self.classes_.tolist(),
                "n_features_in": N_POSE_FEATURES}
        return spec, {f"net.{k}": np.asarray(v, dtype=np.float64) for k, v in self.weights_.items()}

    @classmethod
    def from_state(cls, spec: dict[str, Any], arrays: dict[str, np.ndarray]) -> "MotionNetClassifier":
        """Rebuild from :meth:`to_state`; raises ValueError on any inconsistent parameter or array."""
        p = dict(spec["params"])
        unknown = set(p) - set(cls().get_params())
        if unknown:
            raise ValueError(f"unknown parameter(s) {sorted(unknown)}")
        _check_int(p, "n_frames", 4, 1024)
        _check_int(p, "filters", 1, MAX_FILTERS)
        if not isinstance(p.get("duration", True), bool):
            raise ValueError(f"duration must be true or false, got {excerpt(p.get('duration'))}")
        if p.get("backend", "numpy") not in BACKENDS:   # files written before the NumPy trainer have none
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {excerpt(p.get('backend'))}")
        self = cls(**p)
        classes = spec.get("classes")
        if not isinstance(classes, list) or len(classes) < 2 or len(set(map(str, classes))) != len(classes):
            raise ValueError(f"classes must be a list of at least 2 distinct labels, got {excerpt(classes)}")
        self.classes_ = np.asarray(classes, dtype=str)
        shapes = layer_shapes(self.filters, len(self.classes_), self.duration)
        expected = {f"net.{n}": s for n, s in shapes.items()} | {f"net.{n}.b": (s[0],) for n, s in shapes.items()}
        present = {k for k in arrays if k.startswith("net.")}
        if present != set(expected):
            missing, extra = sorted(set(expected) - present), sorted(present - set(expected))
            raise ValueError(f"network arrays do not match the architecture (missing {missing[:3]}, "
                             f"unexpected {extra[:3]})")
        self.weights_ = {}
        for key, shape in expected.items():
            a = np.asarray(arrays[key])
            if a.shape != shape or a.dtype.kind != "f" or not np.isfinite(a).all():
                raise ValueError(f"array {key} must be finite floats of shape {shape}, got {a.dtype} {a.shape}")
            self.weights_[key[4:]] = a.astype(float)
        self.n_features_in_ = N_POSE_FEATURES
        return self


class NetEnsembleClassifier(ShapedInputMixin, MarginRuleMixin, ClassifierMixin, BaseEstimator):
    """The network and the temporal-descriptor ensemble (shrinkage LDA + MLP on path + distance descriptors) on the
    same pose sequences; probabilities are their weighted geometric mean, renormalised.

    Parameters
    ----------
    net_weight : float
        Weight of the network's log-probabilities (the temporal ensemble gets ``1 - net_weight``). 0.8: chosen on
        SHREC'17 subject-disjoint folds, each test fold's weight from the other folds' out-of-fold accuracy (0.8 for
        9 of the 10 folds of 14 and 28 classes; ``benchmarks/bench_motion_net_train.py``): 96.1 / 92.9 % against
        95.5 / 91.7 % for the network alone and 95.5 / 91.0 % at 0.5.
    net_params, temporal_params : dict, optional
        Parameters of :class:`MotionNetClassifier` and :class:`TemporalFeatureClassifier` (default: the
        ``temporal-ensemble`` recipe for landmarks).
    margin : float

    Attributes
    ----------
    net_ : MotionNetClassifier
    temporal_ : TemporalFeatureClassifier
    classes_ : ndarray of str (M,)
    """

    _input_kind = "sequences"  # a list of (frames, 63) pose sequences

    min_frames = 2
    TEMPORAL_DEFAULTS = {"classifier": "lda+mlp", "alpha": 1.0, "hidden_layer_sizes": (256,), "max_iter": 300,
                         "n_keyframes": 4, "duration": True}

    def __init__(self, net_weight: float = 0.8, net_params: dict[str, Any] | None = None,
                 temporal_params: dict[str, Any] | None = None, margin: float = DEFAULT_MARGIN):
        self.net_weight = net_weight
        self.net_params = net_params
        self.temporal_params = temporal_params
        self.margin = margin

    @staticmethod
    def temporal_features(X: Sequence[np.ndarray]) -> list[np.ndarray]:
        """The temporal member's path + distance feature sequences (list of (T, 168)) of pose sequences (list of
        (T, 63)); invariant to the pose normalisation (translation, hand-length scale)."""
        return [path_distance_features(x.reshape(len(x), N_LANDMARKS, 3)) for x in X]

    def fit(self, X: Sequence[np.ndarray], y: Sequence[Any]) -> "NetEnsembleClassifier":
        """Fit both members on pose sequences (list of (T, 63)) and labels."""
        if not 0.0 <= self.net_weight <= 1.0:
            raise InputError(f"net_weight must be in [0, 1], got {self.net_weight}")
        if (self.net_params or {}).get("backend") == "torch":
            require_torch()   # before the temporal member's minutes of training
        X = check_feature_sequences(X, N_POSE_FEATURES, self.min_frames)
        self.temporal_ = TemporalFeatureClassifier(**{**self.TEMPORAL_DEFAULTS, **(self.temporal_params or {})})
        self.temporal_.fit(self.temporal_features(X), y)
        self.net_ = MotionNetClassifier(**(self.net_params or {})).fit(X, y)
        if not np.array_equal(self.net_.classes_, self.temporal_.classes_):
            raise InputError("internal: the ensemble members' class orders differ")  # both sort the labels
        self.classes_ = self.net_.classes_
        self.n_features_in_ = N_POSE_FEATURES
        return self

    def predict_proba(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Class probabilities (n, M) in :attr:`classes_` order."""
        return self.proba_and_net_logits(X)[0]

    def proba_and_net_logits(self, X: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`predict_proba` and the network's logits (n, M), from one pass of the network (the open-set
        energy reads the logits)."""
        check_is_fitted(self, "net_")
        X = check_feature_sequences(X, N_POSE_FEATURES, self.min_frames)
        log_t = np.log(np.clip(self.temporal_.predict_proba(self.temporal_features(X)), 1e-12, None))
        logits = self.net_.decision_function(X)
        z = self.net_weight * _log_softmax(logits) + (1 - self.net_weight) * log_t
        return np.exp(_log_softmax(z)), logits

    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        check_is_fitted(self, "net_")
        net_spec, net_arrays = self.net_.to_state()
        t_spec, t_arrays = self.temporal_.to_state()
        spec = {"net_weight": float(self.net_weight), "margin": float(self.margin), "net": net_spec,
                "temporal": t_spec}
        return spec, {**net_arrays, **{f"temporal.{k}": v for k, v in t_arrays.items()}}

    @classmethod
    def from_state(cls, spec: dict[str, Any], arrays: dict[str, np.ndarray]) -> "NetEnsembleClassifier":
        w = spec.get("net_weight")
        if not isinstance(w, (int, float)) or isinstance(w, bool) or not 0.0 <= w <= 1.0:
            raise ValueError(f"net_weight must be a number in [0, 1], got {excerpt(w)}")
        margin = spec.get("margin", DEFAULT_MARGIN)        # files written before the margin was stored
        if not isinstance(margin, (int, float)) or isinstance(margin, bool) or not np.isfinite(margin):
            raise ValueError(f"margin must be a finite number, got {excerpt(margin)}")
        self = cls(net_weight=float(w), margin=float(margin))
        self.net_ = MotionNetClassifier.from_state(spec["net"], {k: v for k, v in arrays.items()
                                                                 if k.startswith("net.")})
        self.temporal_ = TemporalFeatureClassifier.from_state(
            spec["temporal"], {k[len("temporal."):]: v for k, v in arrays.items() if k.startswith("temporal.")})
        if not np.array_equal(self.net_.classes_, self.temporal_.classes_):
            raise ValueError("the ensemble members disagree on the classes")
        if self.temporal_.n_features_in_ != N_PATH_DISTANCE_FEATURES:
            raise ValueError(f"the temporal member reads {self.temporal_.n_features_in_} features per frame, not "
                             f"the {N_PATH_DISTANCE_FEATURES} path + distance features")
        self.classes_ = self.net_.classes_
        self.n_features_in_ = N_POSE_FEATURES
        # the members' settings as loaded, so get_params() of a loaded model says how it was trained
        self.net_params = self.net_.get_params()
        self.temporal_params = self.temporal_.get_params()
        return self
