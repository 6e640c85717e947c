"""A learned static-gesture classifier on normalised landmarks (scikit-learn estimator conventions).

Features are :func:`handsyn.hand.normalize_landmarks` flattened: wrist-relative, divided by the largest absolute
coordinate, left hands optionally mirrored onto right hands. That is the normalisation of Kazuhito's
``keypoint.csv``, so tables already normalised that way and raw MediaPipe tables share one feature space. A model
trained on 2-D landmarks predicts on 3-D tables from their x, y. The ``landmarks+angles`` feature set adds the
joint angles of that hand (:func:`static_features`).

The default (``model="lda-shrinkage"``, ``feature_set="landmarks+angles"``) was chosen by measurement on splits by
time (``benchmarks/bench_static.py``, results in ``docs/gestures.md``). Models are saved with
:mod:`handsyn.persist` (no pickle).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.linear_model import LogisticRegression
from sklearn.neighbors import KNeighborsClassifier
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from handsyn.datasets.landmark_table import landmarks_array, table_dims
from handsyn.errors import InputError, ModelFileError, excerpt, shorten
from handsyn.estimators import ShapedInputMixin
from handsyn.evaluation import time_block_splits
from handsyn.hand.angles import abduction_angles, check_landmark_batch, flexion_angles
from handsyn.hand.normalize import normalize_landmarks
from handsyn.hand_topology import N_LANDMARKS
from handsyn.landmark_checks import check_finite_frames
from handsyn.persist.declared import (KIND_VERSION, REQUIRED, Array, Estimator, Param, Schema, Value, flag,
                                     json_object, load_declared, names, save_declared, text)
from handsyn.blas_threads import small_matrix_threads
from handsyn.gestures.static_openset import (DEFAULT_ACCEPT, REJECT_LABEL, NoveltyModel, check_reject_confidence,
                                             check_reject_threshold,
                                             fit_novelty)

__all__ = ["AUTO_CANDIDATES", "FEATURE_SETS", "MODELS", "STATIC_SCHEMA", "StaticGestureClassifier", "select_model", "static_features",
           "table_features_input", "table_time_order"]

MODEL_KIND = "static-gesture-classifier"
MODEL_VERSION = 3
"""Version 2 adds the ``feature_set`` parameter; version 3 the open-set rejection (``novelty``). Older files
still load (they never refuse a hand)."""
MODELS = ("auto", "mlp", "logreg", "knn", "lda", "lda-shrinkage")
AUTO_CANDIDATES = ("lda-shrinkage", "mlp")
"""What ``model="auto"`` chooses between, in order of preference on a tie."""
AUTO_TRAIN_FRACTION, AUTO_GAP_FRACTION = 0.75, 0.05
"""``model="auto"``'s inner split by time: each label's first 75 % of training rows fit, the last 20 % score."""
FEATURE_SETS = ("landmarks", "landmarks+angles")
DEFAULT_MODEL, DEFAULT_FEATURES = "lda-shrinkage", "landmarks+angles"
"""``landmarks``: normalised coordinates (21 x dims); ``landmarks+angles``: those plus the 15 flexion and 4
abduction angles (radians) of the normalised hand, in-plane for 2-D landmarks."""


def _make_model(name: str, random_state: int | None) -> Pipeline:
    if name == "mlp":
        est: Any = MLPClassifier(hidden_layer_sizes=(128,), alpha=0.1, max_iter=600,
                                 random_state=random_state)
    elif name == "logreg":
        est = LogisticRegression(C=10.0, max_iter=2000)
    elif name == "knn":
        est = KNeighborsClassifier(n_neighbors=5)
    elif name == "lda":
        est = LinearDiscriminantAnalysis()
    elif name == "lda-shrinkage":  # Ledoit-Wolf shrinkage of the pooled covariance
        est = LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto")
    else:
        raise InputError(f"unknown model {name!r}; choose one of {', '.join(MODELS)}")
    return make_pipeline(StandardScaler(), est)


def table_features_input(df: pd.DataFrame, dims: int | None = None, name: str = "table"
                         ) -> tuple[np.ndarray, np.ndarray | None, tuple[np.ndarray, np.ndarray] | None]:
    """Landmarks, handedness and image size of a landmark table, ready for :class:`StaticGestureClassifier`.

    Returns
    -------
    landmarks : ndarray, shape (n, 21, dims)
    handedness : ndarray of str, shape (n,), or None
    image_size : (width, height) arrays of shape (n,), or None
    """
    d = table_dims(df, name) if dims is None else dims
    lm = landmarks_array(df, d, name)
    hand = df["handedness"].astype(str).to_numpy() if "handedness" in df.columns else None
    size = None
    if "image_width" in df.columns and "image_height" in df.columns:
        size = (df["image_width"].to_numpy(dtype=float), df["image_height"].to_numpy(dtype=float))
    return lm, hand, size


def select_model(X: np.ndarray, y: np.ndarray, order: np.ndarray, random_state: int | None = 0,
                 candidates: tuple[str, ...] = AUTO_CANDIDATES) -> tuple[str, dict[str, Any]]:
    """Choose a classifier by its accuracy on the later rows of each label (what ``model="auto"`` does).

    Parameters
    ----------
    X : ndarray, shape (n, n_features)
        Feature rows (:func:`static_features`).
    y : ndarray of str, shape (n,)
    order : ndarray, shape (n,)
        Time order of the rows (frame index, timestamp or row number): each label's first
        :data:`AUTO_TRAIN_FRACTION` fit the candidates, the last rows after a :data:`AUTO_GAP_FRACTION` gap score
        them. Neighbouring frames are near copies, so a random split would reward memorising.
    candidates : tuple of str
        Model names (:data:`MODELS`, not ``auto``); a tie goes to the earlier one.

    Returns
    -------
    name : str
        The winner.
    report : dict
        ``scores`` (accuracy per candidate, or None where it could not be fitted) and ``n_fit``/``n_scored`` rows;
        or ``reason`` when the table is too small to hold rows out (then the first candidate that fits all rows).
    """
    [(tr, te)] = time_block_splits(y, order, AUTO_TRAIN_FRACTION, AUTO_GAP_FRACTION)
    scores: dict[str, float | None] = {}
    if len(te) and len(tr) and set(y[te]) <= set(y[tr]) and len(np.unique(y[tr])) >= 2:
        for name in candidates:
            try:
                with small_matrix_threads():
                    pipe = _make_model(name, random_state).fit(X[tr], y[tr])
                scores[name] = float(np.mean(pipe.predict(X[te]) == y[te]))
            except ValueError:  # e.g. the LDA on too few rows
                scores[name] = None
    fitted = {k: v for k, v in scores.items() if v is not None}
    if fitted:
        best = max(fitted.values())
        return next(k for k in candidates if fitted.get(k) == best), \
            {"scores": scores, "n_fit": int(len(tr)), "n_scored": int(len(te))}
    return candidates[0] if len(y) > len(np.unique(y)) else candidates[-1], \
        {"reason": f"too few rows per label to hold the later ones out ({len(y)} rows)"}


def static_features(normalised: np.ndarray, feature_set: str = "landmarks") -> np.ndarray:
    """Feature rows of normalised landmarks (:func:`handsyn.hand.normalize_landmarks`).

    Parameters
    ----------
    normalised : ndarray, shape (n, 21, d), d = 2 or 3
        Wrist-relative, max-abs scaled landmarks (left hands already mirrored where wanted).
    feature_set : str
        One of :data:`FEATURE_SETS`.

    Returns
    -------
    ndarray, shape (n, 21 * d) or (n, 21 * d + 19)
        The flattened coordinates, then (``landmarks+angles``) the flexion angles of
        :data:`handsyn.hand.FLEXION_JOINTS` and the abduction angles of :data:`handsyn.hand.ABDUCTION_PAIRS`, in
        radians. The angles are invariant to translation, rotation and scale, so they carry the finger states
        however the hand is held.
    """
    if feature_set not in FEATURE_SETS:
        raise InputError(f"unknown feature set {feature_set!r}; choose one of {', '.join(FEATURE_SETS)}")
    flat = normalised.reshape(len(normalised), -1)
    if feature_set == "landmarks":
        return flat
    with np.errstate(invalid="ignore", divide="ignore"):
        angles = np.concatenate([flexion_angles(normalised), abduction_angles(normalised)], axis=-1)
    # a degenerate hand (coincident knuckles: no palm plane) has no abduction angle: 0, as for a closed spread
    return np.concatenate([flat, np.nan_to_num(np.radians(angles), nan=0.0)], axis=1)


def table_time_order(df: pd.DataFrame) -> np.ndarray:
    """Rank of each row in time: by ``source`` then ``timestamp_ms`` or ``frame`` where present, else row order.

    Returns
    -------
    ndarray of int, shape (n,)
    """
    keys = [c for c in ("source", "timestamp_ms", "frame") if c in df.columns]
    if not keys:
        return np.arange(len(df))
    return np.argsort(np.lexsort([df[c].to_numpy() for c in reversed(keys)]), kind="stable")


def landmark_batch(landmarks: np.ndarray, n_coords: int | None = None) -> np.ndarray:
    """Landmarks as a batch (n, 21, 2|3): one hand (21, 2|3) gains the batch axis; flat table rows (n, 42|63)
    (:func:`~handsyn.hand.angles.check_landmarks`) are reshaped.

    The first ``n_coords`` coordinates (all when None) must be finite; the InputError names the first bad row.
    """
    lm = check_landmark_batch(landmarks)
    check_finite_frames(lm, unit="row", coords=n_coords)
    return lm


class StaticGestureClassifier(ShapedInputMixin, ClassifierMixin, BaseEstimator):
    """Classify static hand gestures from 21 landmarks.

    Parameters
    ----------
    model : {"auto", "mlp", "logreg", "knn", "lda", "lda-shrinkage"}
        The classifier after standardisation. ``lda-shrinkage`` (the default): LDA with a Ledoit-Wolf shrunk
        covariance. ``auto`` fits each of :data:`AUTO_CANDIDATES` on the earlier training rows of every label,
        keeps the one most accurate on the later rows (:func:`select_model`) and refits it on all rows.
    feature_set : {"landmarks", "landmarks+angles"}
        Features of :func:`static_features` (default ``landmarks+angles``).
    mirror_left : bool
        Mirror left hands onto right hands (needs ``handedness`` at fit and predict time).
    random_state : int or None
        Seed of the MLP.
    reject_accept : float
        Open-set rejection (:mod:`handsyn.gestures.static_openset`): the novelty threshold keeps this fraction of
        the held-out hands of inner folds (one ``source`` / group left out; without groups each label's later
        rows). A hand above it is predicted ``none``.

    Attributes
    ----------
    classes_ : ndarray of str, shape (n_classes,)
    dims_ : int
        Landmark dimensionality the model was trained on (2 or 3).
    pipeline_ : sklearn.pipeline.Pipeline
        The fitted scaler + classifier.
    model_ : str
        The classifier fitted (``model``, or the one ``auto`` chose).
    selection_ : dict
        How ``auto`` chose (:func:`select_model`'s report); empty for a named model.
    novelty_ : NoveltyModel or None
        Class statistics in the standardised feature space and the calibrated threshold (None: an older file).
    reject_threshold_ : float
        The stored operating point (``inf``: never refuse).
    """

    _input_kind = "landmarks"  # flat rows (n, 42|63) are accepted too, but no other feature matrix

    def __init__(self, model: str = DEFAULT_MODEL, feature_set: str = DEFAULT_FEATURES, mirror_left: bool = True,
                 random_state: int | None = 0, reject_accept: float = DEFAULT_ACCEPT) -> None:
        self.model = model
        self.feature_set = feature_set
        self.mirror_left = mirror_left
        self.random_state = random_state
        self.reject_accept = reject_accept

    def _features(self, landmarks: np.ndarray, handedness: Any = None, image_size: Any = None) -> np.ndarray:
        lm = landmark_batch(landmarks)
        if hasattr(self, "dims_"):
            if lm.shape[-1] < self.dims_:
                raise InputError(f"model was trained on {self.dims_}-D landmarks; got {lm.shape[-1]}-D")
            lm = lm[..., : self.dims_]
        norm = normalize_landmarks(lm, mirror_left=self.mirror_left, handedness=handedness, image_size=image_size)
        return static_features(norm, self.feature_set)

    def fit(self, landmarks: np.ndarray, y: Any, handedness: Any = None, image_size: Any = None,
            order: Any = None, groups: Any = None) -> StaticGestureClassifier:
        """Fit on landmarks.

        Parameters
        ----------
        landmarks : ndarray, shape (n, 21, 2|3) or flat rows (n, 42|63)
            Image-normalised or Kazuhito-normalised landmarks.
        y : array-like of str, shape (n,)
            Gesture labels.
        handedness : array-like of str, shape (n,), optional
        image_size : (width, height), optional
            Pixels, scalars or arrays of shape (n,).
        order : array-like, shape (n,), optional
            Time order of the rows (default: row order); ``model="auto"`` holds out each label's later rows.
        groups : array-like, shape (n,), optional
            Person / recording of each row: the rejection threshold is calibrated leaving one out at a time.
        """
        y = np.asarray(y).astype(str)
        lm = check_landmark_batch(landmarks)
        if len(lm) == 0:
            raise InputError("cannot train on an empty table")
        if len(lm) != len(y):
            raise InputError(f"{len(lm)} landmark rows but {len(y)} labels")
        if len(np.unique(y)) < 2:
            raise InputError(f"need at least two gesture classes to train, got {sorted(set(y))}")
        order = np.arange(len(y)) if order is None else np.asarray(order)
        if order.shape != (len(y),):
            raise InputError(f"order must have one value per row ({len(y)}), got shape {order.shape}")
        for attr in ("dims_",):
            if hasattr(self, attr):
                delattr(self, attr)
        X = self._features(lm, handedness, image_size)
        self.dims_ = int(lm.shape[-1])
        if self.model == "auto":
            self.model_, self.selection_ = select_model(X, y, order, self.random_state)
        else:
            self.model_, self.selection_ = self.model, {}
        try:
            with small_matrix_threads():  # small matrices: one BLAS thread is faster (handsyn.blas_threads)
                self.pipeline_ = _make_model(self.model_, self.random_state).fit(X, y)
        except ValueError as exc:  # e.g. the LDA on as many rows as classes
            raise InputError(f"cannot train the {self.model_} model on {len(y)} rows of {len(np.unique(y))} "
                             f"classes: {exc}") from None
        self.classes_ = self.pipeline_.classes_
        self.n_features_in_ = X.shape[1]
        if groups is not None:
            groups = np.asarray(groups).astype(str)
            if groups.shape != (len(y),):
                raise InputError(f"groups must have one value per row ({len(y)}), got shape {groups.shape}")
        self.novelty_: NoveltyModel | None = fit_novelty(self.pipeline_[0].transform(X), y, None, groups, order,
                                                         accept=float(self.reject_accept))
        self.reject_threshold_ = float(self.novelty_.threshold)
        return self

    def predict_proba(self, landmarks: np.ndarray, handedness: Any = None, image_size: Any = None) -> np.ndarray:
        """Class probabilities, shape (n, n_classes), columns in :attr:`classes_` order."""
        check_is_fitted(self, "pipeline_")
        if len(landmark_batch(landmarks)) == 0:   # no hands: no rows (scikit-learn refuses an empty matrix)
            return np.empty((0, len(self.classes_)))
        return self.pipeline_.predict_proba(self._features(landmarks, handedness, image_size))

    def novelty(self, landmarks: np.ndarray, handedness: Any = None, image_size: Any = None) -> np.ndarray:
        """How far each hand is from every taught class, shape (n,) (:mod:`handsyn.gestures.static_openset`);
        zeros for an older model file."""
        check_is_fitted(self, "pipeline_")
        if self.novelty_ is None:
            return np.zeros(len(landmark_batch(landmarks)))
        if len(landmark_batch(landmarks)) == 0:
            return np.empty(0)
        return self.novelty_.score(self.pipeline_[0].transform(self._features(landmarks, handedness, image_size)))

    def predict_with_score(self, landmarks: np.ndarray, handedness: Any = None, image_size: Any = None,
                           reject_threshold: float | None = None, reject_confidence: float | None = None
                           ) -> tuple[np.ndarray, np.ndarray]:
        """Gesture (n,) and its probability (n,); hands above the novelty threshold (``reject_threshold``,
        default the stored one; ``inf``: never), or whose probability is below ``reject_confidence`` (in [0, 1];
        this model stores no confidence check, so by default none), are ``none`` with score 0 (or the probability
        of a ``none`` class)."""
        thr = check_reject_threshold(reject_threshold)
        conf = check_reject_confidence(reject_confidence) or 0.0
        proba = self.predict_proba(landmarks, handedness, image_size)
        best = np.argmax(proba, axis=1)
        names = np.asarray(self.classes_)[best].astype(object)
        score = proba[np.arange(len(best)), best]
        thr = self.reject_threshold_ if thr is None else thr
        if (self.novelty_ is not None and np.isfinite(thr) or conf > 0) and len(best):
            off = score < conf
            if self.novelty_ is not None and np.isfinite(thr):
                off |= self.novelty(landmarks, handedness, image_size) > thr
            none = np.flatnonzero(np.asarray(self.classes_) == REJECT_LABEL)
            names[off] = REJECT_LABEL
            score = np.where(off, proba[:, none[0]] if len(none) else 0.0, score)
        return names.astype(str), score

    def predict(self, landmarks: np.ndarray, handedness: Any = None, image_size: Any = None,
                reject_threshold: float | None = None, reject_confidence: float | None = None) -> np.ndarray:
        """Predicted gesture per row, shape (n,): ``none`` for a hand like no taught class."""
        return self.predict_with_score(landmarks, handedness, image_size, reject_threshold, reject_confidence)[0]

    # -- tables -----------------------------------------------------------------------------------------------
    def fit_table(self, df: pd.DataFrame, label_col: str = "label", name: str = "table") -> StaticGestureClassifier:
        """Fit on a landmark table whose ``label_col`` holds the gesture names."""
        if label_col not in df.columns:
            raise InputError(f"{name}: no label column {label_col!r} (columns: {', '.join(map(str, df.columns[:8]))}"
                             f"{' ...' if len(df.columns) > 8 else ''})")
        lm, hand, size = table_features_input(df, None, name)
        groups = df["source"].astype(str).to_numpy() if "source" in df.columns else None
        return self.fit(lm, df[label_col].astype(str).to_numpy(), hand, size, order=table_time_order(df),
                        groups=groups)

    def predict_table(self, df: pd.DataFrame, name: str = "table", reject_threshold: float | None = None,
                      reject_confidence: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Predicted gesture and its probability for every row of a landmark table (row order kept; refused
        hands ``none``)."""
        check_is_fitted(self, "pipeline_")
        have = table_dims(df, name)
        if have < self.dims_:
            raise InputError(f"{name}: model was trained on {self.dims_}-D landmarks but the table is {have}-D")
        lm, hand, size = table_features_input(df, self.dims_, name)
        return self.predict_with_score(lm, hand, size, reject_threshold, reject_confidence)

    # -- persistence ------------------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the fitted model to a pickle-free model file (atomic; layout :data:`STATIC_SCHEMA`)."""
        check_is_fitted(self, "pipeline_")
        described = ("normalize_landmarks(wrist-relative, max-abs scaled), flattened x,y[,z] per landmark"
                     + (", then 15 flexion + 4 abduction angles (rad)" if self.feature_set == "landmarks+angles"
                        else ""))
        novelty: dict[str, Any] = {}
        if self.novelty_ is not None:
            params, arrays = self.novelty_.export()
            novelty = {"novelty": params, **arrays}
        return save_declared(self, path, STATIC_SCHEMA, classes=[str(c) for c in self.classes_],
                             features=described, **novelty)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> StaticGestureClassifier:
        """Read a model written by :meth:`save` (kind versions 1-3)."""
        return load_declared(path, STATIC_SCHEMA)


def _static_words(key: str, value: Any, problem: str) -> str:
    """The hand-written loader's words for a bad parameter, kept."""
    return (f"corrupt static-gesture model (parameter {key!r} is "
            f"{'missing' if value is REQUIRED else excerpt(value)})")


def _seed(v: Any) -> Any:
    if v is not None and (isinstance(v, bool) or not isinstance(v, int)):
        raise ValueError("must be an integer or null")
    return v


def _dims(v: Any) -> int:
    if isinstance(v, bool) or v not in (2, 3):
        raise ValueError("must be 2 or 3")
    return int(v)


def _accept(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < 1:
        raise ValueError("must be a fraction in (0, 1)")
    return float(v)


def _build_static(v: dict[str, Any]) -> StaticGestureClassifier:
    """The classifier from a model file's checked values (kind version 1: no feature set, chosen model or
    selection; before 3: no open-set rejection), with the cross-field checks and one neutral prediction."""
    try:
        return _rebuild_static(v)
    except ModelFileError as exc:   # the checks below name no file (""): load_declared puts it in front
        raise ModelFileError(str(exc).removeprefix(": ")) from None


def _rebuild_static(v: dict[str, Any]) -> StaticGestureClassifier:
    version = v[KIND_VERSION]
    chosen = v["model_"] if v["model_"] is not None or version > 1 else v["model"]
    if chosen is None:
        raise ModelFileError(_static_words("chosen_model", REQUIRED, ""))
    if chosen not in MODELS or chosen == "auto" or (chosen != v["model"] and v["model"] != "auto"):
        raise ModelFileError(_static_words("chosen_model", chosen, ""))
    obj = StaticGestureClassifier(model=v["model"], feature_set=v["feature_set"], mirror_left=v["mirror_left"],
                                  random_state=v["random_state"])
    obj.pipeline_ = v["pipeline_"]
    obj.dims_ = v["dims_"]
    obj.model_, obj.selection_ = chosen, v["selection_"]
    obj.classes_ = np.asarray(obj.pipeline_.classes_).astype(str)
    if v["classes"] is not None and v["classes"] != obj.classes_.tolist():
        raise ModelFileError(f"corrupt static-gesture model (parameter 'classes' is {excerpt(v['classes'])}, its "
                             f"classifier's classes are {excerpt(obj.classes_.tolist())})")
    obj.n_features_in_ = _n_features(obj.dims_, obj.feature_set)
    _self_check(obj, "")
    obj.novelty_, obj.reject_threshold_ = None, float("inf")
    if version >= 3:
        for key in ("reject_accept", "novelty"):
            if v[key] is None:
                raise ModelFileError(_static_words(key, REQUIRED, ""))
        obj.reject_accept = v["reject_accept"]
        arrays = {k: v[k] for k in ("novelty_means", "novelty_precisions")}
        for k, a in arrays.items():
            if a is None:
                raise ModelFileError(f"no array {k!r} (a version-3 {MODEL_KIND} model holds it)")
        obj.novelty_ = NoveltyModel.restore(v["novelty"], arrays, obj.n_features_in_, obj.classes_, "")
        obj.reject_threshold_ = obj.novelty_.threshold
    return obj


#: The static-gesture model file (kind ``static-gesture-classifier``; version 2 adds ``feature_set``,
#: ``chosen_model`` and ``selection``, 3 the open-set ``reject_accept`` and ``novelty``): constructor parameters,
#: the chosen model and the selection record, the landmark dimension, the classes, a description of the
#: features, the standardised classifier pipeline and the novelty model (its JSON and two arrays).
STATIC_SCHEMA = Schema(StaticGestureClassifier, MODEL_KIND, MODEL_VERSION, (
    Param("model", text(*MODELS)),
    Param("feature_set", text(*FEATURE_SETS), default="landmarks"),
    Param("mirror_left", flag()),
    Param("random_state", _seed),
    Param("reject_accept", _accept, default=None),
    Value("model_", text(), key="chosen_model", default=None),
    Value("selection_", json_object(), key="selection", default={}),
    Value("dims_", _dims, key="dims"),
    Value(None, names(), key="classes", default=None),
    Value(None, text(), key="features", default=""),
    Value(None, json_object(), key="novelty", default=None),
    Array(None, "f", 2, key="novelty_means", default=None),
    Array(None, "f", 3, key="novelty_precisions", default=None),
    Estimator("pipeline_", key="pipeline", classifier=True),
), versions=(1, 2, MODEL_VERSION), build=_build_static, label="corrupt static-gesture model", words=_static_words)


def _n_features(dims: int, feature_set: str) -> int:
    """Width of :func:`static_features` for ``dims``-D landmarks."""
    return N_LANDMARKS * dims + (19 if feature_set == "landmarks+angles" else 0)


def _self_check(obj: StaticGestureClassifier, path: str | os.PathLike[str]) -> None:
    """One prediction on a neutral input: a model whose arrays do not fit together fails here, at load time."""
    if getattr(obj.pipeline_, "n_features_in_", obj.n_features_in_) != obj.n_features_in_:
        raise ModelFileError(f"{path}: corrupt static-gesture model (its classifier expects "
                             f"{obj.pipeline_.n_features_in_} features, {obj.dims_}-D landmarks give "
                             f"{obj.n_features_in_})")
    try:
        with np.errstate(all="ignore"):
            proba = obj.pipeline_.predict_proba(np.zeros((1, obj.n_features_in_)))
    except (ValueError, TypeError, IndexError, AttributeError, KeyError) as exc:
        raise ModelFileError(f"{path}: corrupt static-gesture model ({type(exc).__name__}: "
                             f"{shorten(str(exc))})") from None
    if proba.shape != (1, len(obj.classes_)) or not np.isfinite(proba).all():
        raise ModelFileError(f"{path}: corrupt static-gesture model (its probabilities have shape {proba.shape} "
                             f"for {len(obj.classes_)} classes, or are not finite)")
