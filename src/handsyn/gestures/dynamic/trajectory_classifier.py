"""The default recogniser of trajectory tables: temporal descriptors of normalised paths, with a planar fallback.

Each raw trajectory (T, 2 | 3) becomes its normalised path (:func:`~.trajectory_path.normalize_path`: smoothed,
idle ends trimmed, 32 points by arc length, centred, divided by its bounding box; plus the time share), and one
extra column, the log of the raw path's extent (the largest side of its bounding box, in the table's unit): a
still hand ("Stop") is told from a small movement by its size, which the normalised path has removed. Size,
speed, position, duration, sampling rate and tremor change the normalised path little, so an unseen person's
gesture lands near the training ones (``benchmarks/bench_trajectory.py`` measures it, clean and stressed).

The per-point columns go through :class:`~.temporal.TemporalFeatureClassifier` (8 key frames, statistics,
velocity pyramid; shrinkage LDA + MLP by default). Trained on 3-D paths, the classifier also fits a planar member
on x, y alone, used when a table comes without ``z`` (a camera's image plane instead of a depth sensor).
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
from handsyn.gestures.dynamic.features import check_trajectory, palm_centre
from handsyn.gestures.dynamic.temporal import TemporalFeatureClassifier
from handsyn.gestures.dynamic.trajectory_path import DEFAULT_POINTS, normalize_path
from handsyn.landmark_checks import check_landmarks

__all__ = ["TrajectoryPathClassifier", "path_descriptor_columns", "trajectory_positions", "palm_path"]

_TINY = 1e-12


def trajectory_positions(x: np.ndarray, name: str = "trajectory") -> np.ndarray:
    """A raw trajectory (T, 2 | 3) as floats, checked (the ``"trajectory-path"`` feature kind)."""
    return check_trajectory(x, name)


def palm_path(x: np.ndarray, name: str = "sequence") -> np.ndarray:
    """The palm-centre path (T, 3) of a landmark sequence (T, 21, 3), for the ``"trajectory"`` method on landmarks."""
    a = check_landmarks(x, name=name, dims=(3,), lead="frames")
    return trajectory_positions(palm_centre(a), name)


def path_descriptor_columns(points: np.ndarray, n_points: int = DEFAULT_POINTS, idle_fraction: float = 0.1,
                            extent: bool = True, name: str = "trajectory") -> np.ndarray:
    """Per-point columns of one trajectory: normalised path, time share and (``extent``) log raw extent.

    Parameters
    ----------
    points : ndarray, shape (T, d)
    Returns
    -------
    ndarray, shape (n_points, d + 1 + extent)
    """
    path = normalize_path(points, n_points, idle_fraction, name=name)
    if not extent:
        return path
    size = float(np.ptp(np.asarray(points, dtype=float), axis=0).max())
    return np.column_stack([path, np.full(n_points, np.log(size + _TINY))])


class TrajectoryPathClassifier(ShapedInputMixin, MarginRuleMixin, ClassifierMixin, BaseEstimator):
    """Normalised-path descriptors + :class:`TemporalFeatureClassifier`; a planar member for tables without z.

    Parameters
    ----------
    n_points : int
        Points along each normalised path.
    idle_fraction : float
        Idle-end trimming threshold, fraction of the peak speed (0: no trimming).
    extent : bool
        Append the log raw extent (keeps "still" apart from "small").
    extent_jitter : float
        Training only: each path's log extent is shifted by a uniform random amount in +- this (default log 2),
        so the members rely on size only where it differs by more than a factor of 2 (a still hand vs a
        movement), not for a person who moves twice as big.
    planar : bool
        With 3-D training paths, also fit a member on x, y (used for 2-D input).
    classifier, hidden_layer_sizes, alpha, max_iter, random_state
        Of the :class:`TemporalFeatureClassifier` members.
    margin : float
        Garbage margin of :meth:`predict_with_garbage`.

    Attributes
    ----------
    classes_ : ndarray of str (M,)
    n_features_in_ : int
        Coordinates per sample of the training paths (2 or 3).
    members_ : dict of int -> TemporalFeatureClassifier
        One member per accepted input dimension.
    """

    _input_kind = "sequences"  # a list of (samples, 2 | 3) trajectories

    min_frames = 2

    def __init__(self, n_points: int = DEFAULT_POINTS, idle_fraction: float = 0.1, extent: bool = True,
                 extent_jitter: float = float(np.log(2.0)), planar: bool = True, classifier: str = "lda+mlp",
                 hidden_layer_sizes: tuple[int, ...] = (256,),
                 alpha: float = 1.0, max_iter: int = 400, margin: float = DEFAULT_MARGIN, random_state: int = 0):
        self.n_points = n_points
        self.idle_fraction = idle_fraction
        self.extent = extent
        self.extent_jitter = extent_jitter
        self.planar = planar
        self.classifier = classifier
        self.hidden_layer_sizes = hidden_layer_sizes
        self.alpha = alpha
        self.max_iter = max_iter
        self.margin = margin
        self.random_state = random_state

    def _dims(self, X: Sequence[np.ndarray]) -> tuple[list[np.ndarray], int]:
        if len(X) == 0:
            raise InputError("no trajectory given")
        P = [trajectory_positions(x, f"sequence {i}") for i, x in enumerate(X)]
        dims = {p.shape[1] for p in P}
        if len(dims) > 1:
            raise InputError(f"trajectories mix {' and '.join(map(str, sorted(dims)))} coordinates per sample")
        return P, dims.pop()

    def _columns(self, P: Sequence[np.ndarray], d: int) -> list[np.ndarray]:
        return [path_descriptor_columns(p[:, :d], self.n_points, self.idle_fraction, self.extent, f"sequence {i}")
                for i, p in enumerate(P)]

    def _training_columns(self, P: Sequence[np.ndarray], d: int) -> list[np.ndarray]:
        cols = self._columns(P, d)
        if self.extent and self.extent_jitter > 0:
            shift = np.random.default_rng(self.random_state).uniform(-self.extent_jitter, self.extent_jitter,
                                                                     len(cols))
            cols = [np.column_stack([c[:, :-1], c[:, -1] + s]) for c, s in zip(cols, shift)]
        return cols

    def _member(self) -> TemporalFeatureClassifier:
        return TemporalFeatureClassifier(n_resample=self.n_points, n_keyframes=8, classifier=self.classifier,
                                         hidden_layer_sizes=tuple(self.hidden_layer_sizes), alpha=self.alpha,
                                         max_iter=self.max_iter, margin=self.margin,
                                         random_state=self.random_state)

    def fit(self, X: Sequence[np.ndarray], y: Sequence[Any]) -> "TrajectoryPathClassifier":
        """Fit from raw trajectories (list of (T_i, d), d = 2 or 3, one d for all) and labels (n,)."""
        if not isinstance(self.n_points, int) or isinstance(self.n_points, bool) or not 8 <= self.n_points <= 1024:
            raise InputError(f"n_points must be an integer in 8..1024, got {excerpt(self.n_points)}")
        if not 0 <= float(self.idle_fraction) < 1:
            raise InputError(f"idle_fraction must be in [0, 1), got {excerpt(self.idle_fraction)}")
        P, d = self._dims(X)
        y = np.asarray([str(v) for v in y])
        if len(y) != len(P):
            raise InputError(f"{len(P)} trajectories but {len(y)} labels")
        if not 0 <= float(self.extent_jitter) <= 5:
            raise InputError(f"extent_jitter must be in [0, 5] (log units), got {excerpt(self.extent_jitter)}")
        dims = [d] + ([2] if d == 3 and self.planar else [])
        self.members_ = {k: self._member().fit(self._training_columns(P, k), y) for k in dims}
        self.classes_ = self.members_[d].classes_
        self.n_features_in_ = d
        return self

    def predict_proba(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Class probabilities (n, M) in :attr:`classes_` order; 2-D input uses the planar member."""
        check_is_fitted(self, "members_")
        P, d = self._dims(X)
        if d not in self.members_:
            raise InputError(f"the trajectories have {d} coordinates per sample; this model was trained on "
                             f"{self.n_features_in_}" + (" without a planar member" if d == 2 else ""))
        return self.members_[d].predict_proba(self._columns(P, d))

    # -- persistence (no pickle: each member's own arrays, prefixed) ---------------------------------------------
    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """JSON parameters and arrays."""
        params = {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.get_params().items()}
        spec: dict[str, Any] = {"params": params, "n_features_in": int(self.n_features_in_),
                                "classes": self.classes_.tolist(), "members": {}}
        arrays: dict[str, np.ndarray] = {}
        for d, m in self.members_.items():
            s, a = m.to_state()
            spec["members"][str(d)] = s
            arrays.update({f"d{d}.{k}": v for k, v in a.items()})
        return spec, arrays

    @classmethod
    def from_state(cls, spec: dict[str, Any], arrays: dict[str, np.ndarray]) -> "TrajectoryPathClassifier":
        p = dict(spec["params"])
        p["hidden_layer_sizes"] = tuple(p.get("hidden_layer_sizes", (256,)))
        n = p.get("n_points", DEFAULT_POINTS)
        if not isinstance(n, int) or isinstance(n, bool) or not 8 <= n <= 1024:
            raise ValueError(f"n_points must be an integer in 8..1024, got {excerpt(n)}")
        f = p.get("idle_fraction", 0.1)
        if not isinstance(f, (int, float)) or isinstance(f, bool) or not 0 <= f < 1:
            raise ValueError(f"idle_fraction must be in [0, 1), got {excerpt(f)}")
        j = p.get("extent_jitter", 0.0)
        if not isinstance(j, (int, float)) or isinstance(j, bool) or not 0 <= j <= 5:
            raise ValueError(f"extent_jitter must be in [0, 5], got {excerpt(j)}")
        for key in ("extent", "planar"):
            if not isinstance(p.get(key, True), bool):
                raise ValueError(f"{key} must be true or false, got {excerpt(p.get(key))}")
        self = cls(**p)
        d = spec["n_features_in"]
        if d not in (2, 3) or isinstance(d, bool):
            raise ValueError(f"n_features_in must be 2 or 3, got {excerpt(d)}")
        members = spec["members"]
        if not isinstance(members, dict) or str(d) not in members or not set(members) <= {"2", "3"}:
            raise ValueError(f"members must hold the {d}-D one (and at most a planar one), got {excerpt(members)}")
        self.members_ = {}
        for k, s in members.items():
            prefix = f"d{k}."
            m = TemporalFeatureClassifier.from_state(
                s, {a[len(prefix):]: v for a, v in arrays.items() if a.startswith(prefix)})
            if m.n_features_in_ != int(k) + 1 + self.extent or m.n_resample != self.n_points:
                raise ValueError(f"the {k}-D member expects {m.n_features_in_} columns per point, not "
                                 f"{int(k) + 1 + self.extent}")
            self.members_[int(k)] = m
        self.classes_ = np.asarray(spec["classes"], dtype=str)
        if any(not np.array_equal(m.classes_, self.classes_) for m in self.members_.values()):
            raise ValueError("the members disagree on the classes")
        self.n_features_in_ = d
        return self
