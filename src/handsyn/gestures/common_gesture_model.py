"""The ``common`` everyday-gesture model: MediaPipe's canned gesture names, robust to an unknown image aspect.

Labels (exactly MediaPipe's canned set, lower case): ``none, closed_fist, open_palm, pointing_up, thumb_down,
thumb_up, victory, i_love_you``. :class:`CommonGestureClassifier` reads 2-D landmarks (image-normalised or
already in pixels; z is not used by the classifier, so 2-D tables work and cameras' differing z scales do not
matter) and keeps the image's up direction: a thumb pointing up and one pointing down are different gestures, so
rotation is *not* normalised away. Mirror images are the same gesture (left and right hands need no handedness
column).

Robust to the image aspect: tables of raw image-normalised landmarks often come without the image size, so x and
y are in different units. The model is trained on landmarks whose x was rescaled by random factors (0.7-1.43x,
see :func:`augment_landmarks`) and, when a table has no ``image_width``/``image_height``, it takes the mean of two
answers: its class probabilities averaged over :data:`TTA_ASPECTS` (width/height factors 0.6-1.67), and those at
the aspect estimated from the hand's own palm (:func:`handsyn.hand.aspect.estimate_aspect`, 3-D landmarks; 2-D
tables get the average alone). When the camera's width/height is known but the table has no image size, pass it
as ``unknown_aspect`` (a number; ``--aspect W:H`` on the command line, :func:`parse_aspect`). See
:data:`UNKNOWN_ASPECT_MODES` and ``docs/gestures.md`` for the measurement.

Viewpoint: the shipped model's training data holds the signer's fists seen from every side and open palms tilted
out of the image plane (copies turned in 3-D, ``scripts/train_common.py``, ``VIEWS``: on held-out people fists
66.5 -> 74.4 %, open palms 93.1 -> 97.3 %). Two more options, measured and off by default -- finger-shape features
that a turn of the hand out of the image plane changes little (:func:`finger_shape_features`, ``features="shape"``)
and out-of-plane turns of every augmented copy (:func:`tilt_landmarks`, ``tilt_deg``); on held-out other people
both lost to the default (``scripts/train_common.py --compare``).

Open set: a hand unlike every taught class (its novelty in the standardised feature space above the threshold
calibrated on training people held out in inner folds, :mod:`handsyn.gestures.static_openset`), or one the
classifier is unsure of (its largest probability below the confidence threshold, calibrated on the same inner
folds by classifiers fitted without the held-out person), is named ``none``, as the catch-all class;
``reject_threshold`` (``--reject-threshold``) overrides the stored distance threshold (``inf``: no refusal at all),
``reject_confidence`` (``--reject-confidence``) the stored confidence threshold (0: no confidence check; given with
``reject_threshold=inf``, the confidence check alone).

The shipped model (``handsyn/gestures/models/common.hsm``) is built by ``scripts/train_common.py`` from
permissively licensed data only; :func:`load_static_model` finds it by the name ``"common"``.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from handsyn.datasets.landmark_table import landmarks_array, table_dims
from handsyn.errors import InputError, ModelFileError, excerpt
from handsyn.estimators import ShapedInputMixin
from handsyn.gestures.static_classifier import MODEL_KIND as STATIC_KIND
from handsyn.gestures.static_classifier import StaticGestureClassifier, landmark_batch
from handsyn.gestures.static_openset import (DEFAULT_ACCEPT, DEFAULT_CONFIDENCE_ACCEPT, REJECT_LABEL, NoveltyModel,
                                             calibration_folds, check_reject_confidence, check_reject_threshold,
                                             confidence_threshold, fit_novelty)
from handsyn.hand.aspect import Z_GAIN, estimate_aspect
from handsyn.hand.finger_states import FingerStateThresholds, extension_ratios
from handsyn.persist import load_model
from handsyn.persist.declared import (KIND_VERSION, Array, Estimator, Param, Schema, Value, json_object, list_of,
                                     load_declared, names, number, save_declared, text)

__all__ = ["COMMON_FEATURES", "COMMON_LABELS", "COMMON_SCHEMA", "COMMON_ROTATIONS", "COMMON_TILT", "FEATURE_SETS",
           "UNKNOWN_ASPECT_MODES", "CommonGestureClassifier", "augment_landmarks", "common_features",
           "common_model_path", "finger_check", "finger_shape_features", "gesture_features", "load_static_model",
           "parse_aspect", "tilt_landmarks", "yaw_pitch_rotation"]

COMMON_LABELS = ("none", "closed_fist", "open_palm", "pointing_up", "thumb_down", "thumb_up", "victory",
                 "i_love_you")
MODEL_KIND = "common-gesture-classifier"
MODEL_VERSION = 3
"""Version 2 adds the open-set rejection (``novelty``), version 3 the confidence check (``confidence``);
version-1 files still load and never refuse a hand, version-2 files refuse by the distance alone."""
DEFAULT_ROTATION = 20.0
COMMON_ROTATIONS = {"none": 25.0, "closed_fist": 180.0, "open_palm": 110.0, "pointing_up": 25.0,
                    "thumb_down": 20.0, "thumb_up": 20.0, "victory": 50.0, "i_love_you": 50.0}
"""Rotation ranges of the shipped model: a fist is a fist at any angle; a raised index only near up (the thumb
classes get their +/-35 deg spread when they are derived, see ``scripts/train_common.py``)."""
COMMON_FEATURES = "distances"
"""Feature set of the shipped model (:data:`FEATURE_SETS`), chosen by ``scripts/train_common.py --compare``."""
COMMON_TILT = 0.0
"""Out-of-plane turn (+/- degrees) of the shipped model's augmented 3-D training rows (see ``--compare``)."""
TTA_ASPECTS = (0.6, 0.78, 1.0, 1.28, 1.67)
"""x/y scale factors averaged over when the image aspect is unknown (log-spaced about 1)."""
UNKNOWN_ASPECT_MODES = ("combined", "average", "estimate")
"""What :meth:`CommonGestureClassifier.predict_proba` does without the image size: ``average`` the probabilities
over :data:`TTA_ASPECTS`; ``estimate`` each hand's aspect from its palm (3-D landmarks); ``combined`` (the default)
the mean of the two, for 3-D landmarks (2-D ones get ``average``). Chosen by ``scripts/train_common.py --evaluate``:
averaging fails photos of cameras far from square, the estimate fails palms seen edge-on."""

_TIPS = (4, 8, 12, 16, 20)
_BASES = (2, 5, 9, 13, 17)
_DIRECTIONS = ((0, 9), (2, 4), (5, 8), (9, 12), (13, 16), (17, 20), (3, 4), (6, 8))


def _as_2d(landmarks: np.ndarray) -> np.ndarray:
    return landmark_batch(landmarks, 2)[..., :2]


def common_features(landmarks: np.ndarray) -> np.ndarray:
    """Orientation-keeping, scale-free 2-D features of a hand.

    Parameters
    ----------
    landmarks : ndarray, shape (n, 21, 2|3)
        Landmarks with x and y in one unit (pixels, or image-normalised with a guessed aspect); y points down.

    Returns
    -------
    ndarray, shape (n, 34)
        Distances over the palm length (wrist to middle MCP): each fingertip and each finger base to the wrist,
        each fingertip to the palm centre (mean of the wrist and the four MCPs), the thumb tip to the index and
        pinky MCPs and to the index tip; then unit direction vectors (x, y) of the palm (wrist -> middle MCP), of
        each finger (base -> tip) and of the thumb's and index's last segments. Raw coordinates are left out on
        purpose: they fit one person's hand shape (measured in ``scripts/train_common.py``).
    """
    return _distance_features(_as_2d(landmarks))


def _distance_features(lm: np.ndarray) -> np.ndarray:
    """:func:`common_features` of checked finite landmarks (n, 21, 2)."""
    rel = lm - lm[:, :1]
    palm = np.linalg.norm(rel[:, 9], axis=1, keepdims=True)
    palm = np.where(palm > 0, palm, 1.0)
    centre = rel[:, [0, 5, 9, 13, 17]].mean(axis=1, keepdims=True)
    tips = np.linalg.norm(rel[:, _TIPS], axis=2) / palm
    bases = np.linalg.norm(rel[:, _BASES], axis=2) / palm
    to_centre = np.linalg.norm(rel[:, _TIPS] - centre, axis=2) / palm
    thumb = np.stack([np.linalg.norm(rel[:, 4] - rel[:, j], axis=1) for j in (5, 17, 8)], axis=1) / palm
    dirs = []
    for a, b in _DIRECTIONS:
        v = lm[:, b] - lm[:, a]
        n = np.linalg.norm(v, axis=1, keepdims=True)
        dirs.append(v / np.where(n > 0, n, 1.0))
    return np.hstack([tips, bases, to_centre, thumb, *dirs])


_FINGER_OPEN = FingerStateThresholds().finger_open
_CURLED_LABELS = ("closed_fist",)
"""Labels a hand with all four fingers open (:func:`finger_check`) cannot have."""


def finger_check(landmarks: np.ndarray, proba: np.ndarray, classes: np.ndarray) -> np.ndarray:
    """Probabilities that agree with the finger states: a hand whose index, middle, ring and pinky are all open
    (extension ratio |tip - wrist| / |MCP - wrist| >= 1.5, the finger states of ``handsyn recognize``) is not a
    closed fist.

    The model reads a flat hand foreshortened over a surface (woman_hands.jpg: fingers 0.7 palm lengths long in
    the image) as a fist; the finger states, which compare each finger with its own MCP, still say open.
    The fist's probability is moved to the other classes in proportion (to ``none`` if it had it all).

    Parameters
    ----------
    landmarks : ndarray, shape (n, 21, 2|3)
        x and y in one unit, as the classifier read them.
    proba : ndarray, shape (n, n_classes)
    classes : ndarray of str, shape (n_classes,)

    Returns
    -------
    ndarray, shape (n, n_classes)
        ``proba`` itself when no row changes, else a corrected copy.
    """
    cols = [i for i, c in enumerate(classes) if c in _CURLED_LABELS]
    if not cols or len(proba) == 0:
        return proba
    with np.errstate(invalid="ignore"):
        open4 = np.all(extension_ratios(landmarks[..., :2])[:, 1:] >= _FINGER_OPEN, axis=1)
    if not open4.any():
        return proba
    out = np.array(proba, dtype=float)
    p = out[open4]
    p[:, cols] = 0.0
    total = p.sum(axis=1, keepdims=True)
    empty = total[:, 0] <= 0
    if empty.any():
        none = np.flatnonzero(np.asarray(classes) == "none")
        p[np.ix_(empty, none if len(none) else np.arange(p.shape[1]))] = 1.0
        total = p.sum(axis=1, keepdims=True)
    out[open4] = p / total
    return out


_CHAINS = ((1, 2, 3, 4), (5, 6, 7, 8), (9, 10, 11, 12), (13, 14, 15, 16), (17, 18, 19, 20))
"""Each finger's joints from its base (thumb CMC, finger MCPs) to its tip."""
FEATURE_SETS = ("distances", "shape")
"""``distances``: :func:`common_features` alone (34); ``shape``: those plus :func:`finger_shape_features` (30)."""
_N_FEATURES = {"distances": 34, "shape": 64}


def finger_shape_features(landmarks: np.ndarray) -> np.ndarray:
    """How straight each finger is, in ways a turn of the hand out of the image plane changes little.

    A straight finger projects to a straight line from any viewpoint; only its length shrinks. So per finger
    (thumb first) these are ratios and cosines, not lengths: the chord over the chain length (base to tip over the
    sum of its three segments, 1 when straight), the cosines of the three bends (wrist/base -> first segment, and
    between consecutive segments), the tip's distance to the wrist over the middle joint's (< 1 when curled), and
    the chord of the last two segments over their length.

    Parameters
    ----------
    landmarks : ndarray, shape (n, 21, 2|3)
        x and y in one unit.

    Returns
    -------
    ndarray, shape (n, 30)
        5 chord ratios, 15 bend cosines (5 fingers x 3), 5 tip/middle-joint distance ratios to the wrist, 5 chord
        ratios of the last two segments (thumb MCP or finger PIP to the tip).
    """
    return _shape_features(_as_2d(landmarks))


def _shape_features(lm: np.ndarray) -> np.ndarray:
    """:func:`finger_shape_features` of checked finite landmarks (n, 21, 2)."""

    def unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = np.linalg.norm(v, axis=-1, keepdims=True)
        return v / np.where(n > 0, n, 1.0), n[..., 0]

    chord, bends, fold, tip2 = [], [], [], []
    for b, p, d, t in _CHAINS:
        segs = [lm[:, p] - lm[:, b], lm[:, d] - lm[:, p], lm[:, t] - lm[:, d]]
        units, lengths = zip(*(unit(v) for v in segs))
        total = np.maximum(lengths[0] + lengths[1] + lengths[2], 1e-12)
        chord.append(np.linalg.norm(lm[:, t] - lm[:, b], axis=1) / total)
        root, _ = unit(lm[:, b] - lm[:, 0])
        for u, v in ((root, units[0]), (units[0], units[1]), (units[1], units[2])):
            bends.append(np.sum(u * v, axis=1))
        fold.append(np.linalg.norm(lm[:, t] - lm[:, 0], axis=1)
                    / np.maximum(np.linalg.norm(lm[:, p] - lm[:, 0], axis=1), 1e-12))
        tip2.append(np.linalg.norm(lm[:, t] - lm[:, p], axis=1) / np.maximum(lengths[1] + lengths[2], 1e-12))
    return np.column_stack([*chord, *bends, *fold, *tip2])


def gesture_features(landmarks: np.ndarray, features: str = "distances") -> np.ndarray:
    """The classifier's input features of a feature set in :data:`FEATURE_SETS`, shape (n, 34 | 64)."""
    if features not in FEATURE_SETS:
        raise InputError(f"features must be one of {FEATURE_SETS}, got {features!r}")
    return _features(_as_2d(landmarks), features)


def _features(lm: np.ndarray, features: str) -> np.ndarray:
    """:func:`gesture_features` of checked finite landmarks (n, 21, 2) and a known feature set."""
    if features == "distances":
        return _distance_features(lm)
    return np.hstack([_distance_features(lm), _shape_features(lm)])


def tilt_landmarks(landmarks: np.ndarray, yaw_deg: np.ndarray, pitch_deg: np.ndarray,
                   z_gain: float = Z_GAIN) -> np.ndarray:
    """Turn 3-D hands out of the image plane about the wrist, then project: (n, 21, 2), wrist-relative.

    The hand turns by ``yaw`` about the image's vertical axis, then by ``pitch`` about its horizontal axis (as the
    same hand seen by a camera further left/right or above/below). Neither moves a direction that was up in the
    image to anything but up (shortened), so thumbs-up and pointing-up keep their meaning within +/-90 deg.

    Parameters
    ----------
    landmarks : ndarray, shape (n, 21, 3)
        x, y and MediaPipe's image z, x and y in one unit; z is multiplied by ``z_gain`` to put it on x's scale
        (:data:`handsyn.hand.aspect.Z_GAIN`).
    yaw_deg, pitch_deg : ndarray, shape (n,)
        Angles in degrees.

    Returns
    -------
    ndarray, shape (n, 21, 2)
    """
    lm = np.asarray(landmarks, dtype=float)
    rel = lm - lm[:, :1]
    rel = rel * np.array([1.0, 1.0, z_gain])
    R = yaw_pitch_rotation(np.radians(yaw_deg), np.radians(pitch_deg))
    return np.einsum("nij,nkj->nki", R, rel)[..., :2]


def yaw_pitch_rotation(yaw_rad: np.ndarray, pitch_rad: np.ndarray) -> np.ndarray:
    """Rotations (n, 3, 3): ``yaw`` (rad, (n,)) about the image's vertical axis, then ``pitch`` (rad, (n,)) about
    its horizontal axis, as :func:`tilt_landmarks` turns a hand."""
    ca, sa, cb, sb = np.cos(yaw_rad), np.sin(yaw_rad), np.cos(pitch_rad), np.sin(pitch_rad)
    zero, one = np.zeros_like(ca), np.ones_like(ca)
    yaw = np.stack([np.stack([ca, zero, sa], -1), np.stack([zero, one, zero], -1),
                    np.stack([-sa, zero, ca], -1)], -2)
    pitch = np.stack([np.stack([one, zero, zero], -1), np.stack([zero, cb, -sb], -1),
                      np.stack([zero, sb, cb], -1)], -2)
    return pitch @ yaw


def augment_landmarks(landmarks: np.ndarray, rng: np.random.Generator, aspect_range: tuple[float, float] = (0.5, 2.0),
                      rotation_deg: float | np.ndarray = 20.0, mirror: bool = True, jitter: float = 0.01,
                      tilt_deg: float = 0.0) -> np.ndarray:
    """One random copy of each hand: turned out of the image plane, mirrored (half of them), rotated in the image
    plane, x/y aspect changed.

    Parameters
    ----------
    landmarks : ndarray, shape (n, 21, 2|3)
        x and y in one unit; z (MediaPipe's image z) is only used to turn the hand, and a row whose z is not
        finite (a 2-D source padded with NaN) is not turned.
    rng : numpy Generator
    aspect_range : (low, high)
        x is multiplied by a log-uniform factor in this range (an unknown camera aspect).
    rotation_deg : float or ndarray of shape (n,)
        Uniform in-plane rotation within +/- this many degrees (per hand: small where the direction is part of the
        gesture, as for pointing up, large where it is not, as for a fist).
    mirror : bool
        Flip x for a random half of the hands (a left hand is the same gesture).
    jitter : float
        Gaussian noise on every coordinate, as a fraction of the hand's size.
    tilt_deg : float
        Out-of-plane turn (:func:`tilt_landmarks`), yaw and pitch each uniform within +/- this many degrees, for
        3-D rows (0: none).

    Returns
    -------
    ndarray, shape (n, 21, 2)
    """
    batch = landmark_batch(landmarks, 2)
    n = len(batch)
    rel = batch[..., :2] - batch[:, :1, :2]
    if tilt_deg > 0:
        yaw = rng.uniform(-tilt_deg, tilt_deg, n)
        pitch = rng.uniform(-tilt_deg, tilt_deg, n)
        if batch.shape[-1] == 3:
            ok = np.isfinite(batch[..., 2]).all(axis=1)
            rel[ok] = tilt_landmarks(batch[ok], yaw[ok], pitch[ok])
    size = np.max(np.abs(rel), axis=(1, 2))[:, None, None]
    if mirror:
        flip = rng.random(n) < 0.5
        rel[flip, :, 0] *= -1
    th = np.radians(rng.uniform(-1.0, 1.0, n) * np.broadcast_to(np.asarray(rotation_deg, dtype=float), (n,)))
    c, s = np.cos(th), np.sin(th)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (n, 2, 2)
    rel = np.einsum("nij,nkj->nki", rot, rel)
    aspect = np.exp(rng.uniform(np.log(aspect_range[0]), np.log(aspect_range[1]), n))
    rel[:, :, 0] *= aspect[:, None]
    rel += rng.normal(0.0, jitter, rel.shape) * size
    return rel


def parse_aspect(text: str) -> str | float:
    """An aspect option as given on the command line: a mode of :data:`UNKNOWN_ASPECT_MODES`, or a camera's
    width/height as ``W:H`` (``16:9``) or one positive number (``1.78``).

    Raises
    ------
    InputError
        Anything else, naming the accepted forms.
    """
    t = str(text).strip()
    if t in UNKNOWN_ASPECT_MODES:
        return t
    parts = t.split(":")
    try:
        if len(parts) == 2:
            w, h = float(parts[0]), float(parts[1])
            value = w / h if h != 0 else float("nan")
        elif len(parts) == 1:
            w = h = value = float(parts[0])
        else:
            raise ValueError(t)
    except ValueError:
        value = w = h = float("nan")
    if not (np.isfinite(value) and value > 0 and w > 0 and h > 0):
        raise InputError(f"aspect must be one of {', '.join(UNKNOWN_ASPECT_MODES)}, or the camera's width:height "
                         f"(e.g. 16:9) or width/height as one positive number; got {text!r}")
    return float(value)


def _fixed_aspect(mode: str | float) -> float | None:
    """``mode`` as a known width/height (None for the modes of :data:`UNKNOWN_ASPECT_MODES`); checked."""
    if isinstance(mode, str):
        if mode not in UNKNOWN_ASPECT_MODES:
            raise InputError(f"unknown_aspect must be one of {UNKNOWN_ASPECT_MODES} or a positive width/height, "
                             f"got {mode!r}")
        return None
    if isinstance(mode, (bool, np.bool_)) or not isinstance(mode, (int, float, np.integer, np.floating)):
        raise InputError(f"unknown_aspect must be one of {UNKNOWN_ASPECT_MODES} or a positive width/height, "
                         f"got {mode!r}")
    value = float(mode)
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"unknown_aspect as a width/height must be a positive finite number, got {mode!r}")
    return value


class CommonGestureClassifier(ShapedInputMixin, ClassifierMixin, BaseEstimator):
    """Everyday static gestures from 21 landmarks, trained with aspect, rotation and mirror augmentation.

    Parameters
    ----------
    n_augment : int
        Random augmented copies of every training hand (:func:`augment_landmarks`); the originals are kept too.
    aspect_range : (float, float)
        Range of the random x/y aspect factor.
    rotation_deg : float or dict of str to float
        Range (+/-) of the random in-plane rotation, one for all labels or per label (labels not named get
        :data:`DEFAULT_ROTATION`).
    hidden : int
        Width of the MLP's hidden layer.
    alpha : float
        L2 penalty of the MLP.
    random_state : int
        Seed of the augmentation and of the MLP.
    features : {"distances", "shape"}
        Feature set (:data:`FEATURE_SETS`, :func:`gesture_features`).
    tilt_deg : float
        Out-of-plane turn of the augmented copies of 3-D training rows (yaw and pitch within +/- this, degrees;
        :func:`augment_landmarks`).
    check_fingers : bool
        Predictions agree with the finger states (:func:`finger_check`: four open fingers are not a fist); a
        rule at prediction time, not saved in the model file (on by default when loaded).
    reject_accept : float
        Open-set rejection (:mod:`handsyn.gestures.static_openset`): the novelty threshold keeps this fraction of
        the hands of training people held out in inner folds (``groups`` in :meth:`fit`). A hand above it is
        predicted ``none``.
    confidence_accept : float or None
        The confidence threshold keeps this fraction of the held-out hands of the same inner folds, each scored by
        a classifier fitted without its person (one extra fit per fold); a hand whose largest probability is below
        it is predicted ``none``. None: no confidence check (and no extra fits).

    Attributes
    ----------
    classes_ : ndarray of str
    pipeline_ : sklearn Pipeline (StandardScaler + MLPClassifier)
    novelty_ : NoveltyModel or None
        Class statistics in the standardised feature space and the calibrated threshold (None: a version-1 file).
    reject_threshold_ : float
        The stored operating point (``inf``: never refuse).
    confidence_threshold_ : float
        Largest class probability below which a hand is refused (0: never; version-1/2 files).
    """

    _input_kind = "landmarks"

    def __init__(self, n_augment: int = 4, aspect_range: tuple[float, float] = (0.7, 1.43),
                 rotation_deg: float | dict[str, float] = DEFAULT_ROTATION, hidden: int = 128, alpha: float = 0.1,
                 random_state: int = 0, features: str = "distances", tilt_deg: float = 0.0,
                 check_fingers: bool = True, reject_accept: float = DEFAULT_ACCEPT,
                 confidence_accept: float | None = DEFAULT_CONFIDENCE_ACCEPT) -> None:
        self.n_augment = n_augment
        self.aspect_range = aspect_range
        self.rotation_deg = rotation_deg
        self.hidden = hidden
        self.alpha = alpha
        self.random_state = random_state
        self.features = features
        self.tilt_deg = tilt_deg
        self.check_fingers = check_fingers
        self.reject_accept = reject_accept
        self.confidence_accept = confidence_accept

    def fit(self, landmarks: np.ndarray, y: Any, groups: Any = None) -> CommonGestureClassifier:
        """Fit on landmarks (n, 21, 2|3) or flat rows (n, 42|63) with x and y in one unit, and their labels (n,).

        z, where given, is used only to turn the augmented copies (``tilt_deg``); NaN z marks a 2-D row.
        ``groups`` (n,): the person / recording of each row; the rejection threshold is calibrated leaving one
        group out at a time (without groups: each label's later rows).
        """
        if self.features not in FEATURE_SETS:
            raise InputError(f"features must be one of {FEATURE_SETS}, got {self.features!r}")
        lm = landmark_batch(landmarks, 2)
        y = np.asarray(y).astype(str)
        if len(lm) != len(y):
            raise InputError(f"{len(lm)} landmark rows but {len(y)} labels")
        if len(np.unique(y)) < 2:
            raise InputError(f"need at least two gesture classes to train, got {sorted(set(y))}")
        if groups is not None:
            groups = np.asarray(groups).astype(str)
            if groups.shape != (len(y),):
                raise InputError(f"groups must have one value per row ({len(y)}), got shape {groups.shape}")
        self.pipeline_, X, Y = self._fit_pipeline(lm, y)
        self.classes_ = np.asarray(self.pipeline_.classes_).astype(str)
        self.n_features_in_ = X.shape[1]
        self.novelty_: NoveltyModel | None = fit_novelty(
            self.pipeline_[0].transform(X), Y, np.tile(np.arange(len(y)), self.n_augment + 1),
            groups, accept=float(self.reject_accept))
        self.reject_threshold_ = float(self.novelty_.threshold)
        self.confidence_threshold_, self.confidence_calibration_ = 0.0, {"reason": "confidence_accept is None"}
        if self.confidence_accept is not None:
            self.confidence_threshold_, self.confidence_calibration_ = self._calibrate_confidence(lm, y, groups)
        return self

    def _fit_pipeline(self, lm: np.ndarray, y: np.ndarray) -> tuple[Pipeline, np.ndarray, np.ndarray]:
        """The standardised MLP fitted on checked landmarks (n, 21, 2|3) and their augmented copies, and the
        feature rows (originals first, then each copy) and labels it was fitted on."""
        rng = np.random.default_rng(self.random_state)
        rot = self.rotation_deg
        per_row = (np.array([float(rot.get(v, DEFAULT_ROTATION)) for v in y]) if isinstance(rot, dict)
                   else float(rot))
        xs, ys = [lm[..., :2]], [y]
        for _ in range(self.n_augment):
            xs.append(augment_landmarks(lm, rng, tuple(self.aspect_range), per_row, tilt_deg=float(self.tilt_deg)))
            ys.append(y)
        X = _features(np.concatenate(xs), self.features)
        mlp = MLPClassifier(hidden_layer_sizes=(self.hidden,), alpha=self.alpha, max_iter=120, early_stopping=False,
                            random_state=self.random_state)
        Y = np.concatenate(ys)
        return make_pipeline(StandardScaler(), mlp).fit(X, Y), X, Y

    def _calibrate_confidence(self, lm: np.ndarray, y: np.ndarray, groups: np.ndarray | None
                              ) -> tuple[float, dict[str, Any]]:
        """The confidence threshold from inner folds (:func:`calibration_folds`): each held-out part's hands of
        classes the inner fit saw, scored by a pipeline fitted without that part."""
        folds, how = calibration_folds(y, groups)
        held: list[np.ndarray] = []
        for tr, te in folds:
            te = te[np.isin(y[te], y[tr])]
            if len(te) == 0 or len(np.unique(y[tr])) < 2:
                continue
            inner = clone(self).set_params(confidence_accept=None)
            inner.pipeline_, _, _ = inner._fit_pipeline(lm[tr], y[tr])
            inner.classes_ = np.asarray(inner.pipeline_.classes_).astype(str)
            held.append(inner._proba_at(lm[te], 1.0).max(axis=1))
        thr, cal = confidence_threshold(held, float(self.confidence_accept))
        return thr, {**cal, "folds": how}

    def _proba_at(self, lm: np.ndarray, aspect: float | np.ndarray = 1.0) -> np.ndarray:
        """Probabilities of checked landmarks (n, 21, 2|3) with x multiplied by ``aspect`` (one or one per hand)."""
        scaled = np.array(lm[..., :2], dtype=float)
        scaled[..., 0] *= np.broadcast_to(np.asarray(aspect, dtype=float), scaled.shape[:1])[:, None]
        proba = self.pipeline_.predict_proba(_features(scaled, self.features))
        return finger_check(scaled, proba, self.classes_) if self.check_fingers else proba

    def _novelty_at(self, lm: np.ndarray, aspect: float | np.ndarray = 1.0) -> np.ndarray:
        """Novelty (n,) of checked landmarks with x multiplied by ``aspect`` (inf-free zeros without statistics)."""
        if self.novelty_ is None:
            return np.zeros(len(lm))
        scaled = np.array(lm[..., :2], dtype=float)
        scaled[..., 0] *= np.broadcast_to(np.asarray(aspect, dtype=float), scaled.shape[:1])[:, None]
        return self.novelty_.score(self.pipeline_[0].transform(_features(scaled, self.features)))

    def _proba_average(self, lm: np.ndarray) -> np.ndarray:
        return sum(self._proba_at(lm, a) for a in TTA_ASPECTS) / len(TTA_ASPECTS)

    def _dispatch(self, landmarks: np.ndarray, image_size: Any, unknown_aspect: str | float, at: Any, pool: Any,
                  width: int) -> np.ndarray:
        """``at(lm, aspect)`` at the aspect(s) the arguments call for, ``pool`` combining several (the unknown
        aspect: :data:`TTA_ASPECTS`, and the palm estimate for 3-D landmarks)."""
        fixed = _fixed_aspect(unknown_aspect)
        needs_z = image_size is None and fixed is None and unknown_aspect != "average"
        lm = landmark_batch(landmarks, 3 if needs_z else 2)
        if len(lm) == 0:                     # no hands: no rows (scikit-learn refuses an empty matrix)
            return np.empty((0, width)) if width else np.empty(0)
        if image_size is not None:
            w = np.broadcast_to(np.asarray(image_size[0], dtype=float), lm.shape[:1])
            h = np.broadcast_to(np.asarray(image_size[1], dtype=float), lm.shape[:1])
            return at(lm[..., :2] * np.stack([w, h], -1)[:, None, :])
        if fixed is not None:
            return at(lm, fixed)
        if needs_z and lm.shape[-1] == 3:
            est = at(lm, estimate_aspect(lm))
            if unknown_aspect == "estimate":
                return est
            return pool([est, pool([at(lm, a) for a in TTA_ASPECTS])])
        if unknown_aspect == "estimate":
            raise InputError("unknown_aspect='estimate' needs 3-D landmarks (x, y, z); this table has no z")
        return pool([at(lm, a) for a in TTA_ASPECTS])

    def predict_proba(self, landmarks: np.ndarray, image_size: Any = None, unknown_aspect: str | float = "combined"
                      ) -> np.ndarray:
        """Class probabilities (n, n_classes) in :attr:`classes_` order.

        Parameters
        ----------
        landmarks : ndarray, shape (n, 21, 2|3) or flat rows (n, 42|63)
            Image-normalised landmarks (or pixels when ``image_size`` is None and they are already in pixels).
        image_size : (width, height), optional
            Pixels (one pair, or arrays of shape (n,)); without it the aspect is handled as ``unknown_aspect`` says.
        unknown_aspect : {"combined", "average", "estimate"} or float
            Without the size: average the probabilities over :data:`TTA_ASPECTS` x/y factors, or scale x by each
            hand's aspect estimated from its palm (:func:`handsyn.hand.aspect.estimate_aspect`; needs z), or the
            mean of both (3-D landmarks; 2-D ones are averaged), or a known camera width/height (a positive
            number, e.g. 16 / 9; see :func:`parse_aspect`). See :data:`UNKNOWN_ASPECT_MODES`.
        """
        check_is_fitted(self, "pipeline_")
        return self._dispatch(landmarks, image_size, unknown_aspect, self._proba_at,
                              lambda xs: sum(xs) / len(xs), len(self.classes_))

    def novelty(self, landmarks: np.ndarray, image_size: Any = None, unknown_aspect: str | float = "combined"
                ) -> np.ndarray:
        """How far each hand is from every taught class, shape (n,) (:mod:`handsyn.gestures.static_openset`;
        arguments as :meth:`predict_proba`; an unknown aspect takes the least novel of the aspects tried).
        Zeros for a version-1 model file, which has no class statistics."""
        check_is_fitted(self, "pipeline_")
        return self._dispatch(landmarks, image_size, unknown_aspect, self._novelty_at,
                              lambda xs: np.minimum.reduce(xs), 0)

    def confidence(self, landmarks: np.ndarray, image_size: Any = None, unknown_aspect: str | float = "combined"
                   ) -> np.ndarray:
        """The classifier's largest class probability per hand, shape (n,) (arguments as :meth:`predict_proba`; an
        unknown aspect takes the most confident of the aspects tried, as :meth:`novelty` the least novel: averaging
        over wrong aspects would make every photo of an unusual camera look doubtful)."""
        check_is_fitted(self, "pipeline_")
        return self._dispatch(landmarks, image_size, unknown_aspect,
                              lambda lm, aspect=1.0: self._proba_at(lm, aspect).max(axis=1),
                              lambda xs: np.maximum.reduce(xs), 0)

    def refused(self, landmarks: np.ndarray, image_size: Any = None, unknown_aspect: str | float = "combined",
                reject_threshold: float | None = None, reject_confidence: float | None = None) -> np.ndarray:
        """Boolean (n,): hands above the novelty threshold (``reject_threshold``, default the stored one) or below
        the confidence threshold (``reject_confidence`` in [0, 1], default :attr:`confidence_threshold_`; 0: no
        confidence check); ``reject_threshold=inf`` turns the distance check off, and the stored confidence check
        with it (a ``reject_confidence`` given still applies)."""
        return self._refused(landmarks, None, image_size, unknown_aspect, reject_threshold, reject_confidence)

    def _refused(self, landmarks: np.ndarray, proba: np.ndarray | None, image_size: Any, unknown_aspect: str | float,
                 reject_threshold: float | None, reject_confidence: float | None = None) -> np.ndarray:
        """:meth:`refused`, reusing ``proba`` (:meth:`predict_proba` of the same arguments) where given."""
        thr = check_reject_threshold(reject_threshold)
        thr = self.reject_threshold_ if thr is None else thr
        given = check_reject_confidence(reject_confidence)
        check_is_fitted(self, "pipeline_")
        n = len(landmark_batch(landmarks, 2))
        if thr == float("inf") and given is None:
            return np.zeros(n, bool)
        off = np.zeros(n, bool)
        conf = float(getattr(self, "confidence_threshold_", 0.0)) if given is None else given
        if conf > 0:
            one_aspect = image_size is not None or _fixed_aspect(unknown_aspect) is not None
            best = (proba.max(axis=1) if proba is not None and one_aspect
                    else self.confidence(landmarks, image_size, unknown_aspect))
            off |= best < conf
        if self.novelty_ is not None and np.isfinite(thr):
            off |= self.novelty(landmarks, image_size, unknown_aspect) > thr
        return off

    def predict(self, landmarks: np.ndarray, image_size: Any = None, unknown_aspect: str | float = "combined",
                reject_threshold: float | None = None, reject_confidence: float | None = None) -> np.ndarray:
        """Predicted gesture per row, shape (n,) (arguments as :meth:`predict_proba`): ``none`` where the hand is
        refused as like no taught class (``reject_threshold`` overrides the stored threshold, ``inf``: never;
        ``reject_confidence`` the stored confidence threshold, :meth:`refused`)."""
        return self.predict_with_score(landmarks, image_size, unknown_aspect, reject_threshold, reject_confidence)[0]

    def predict_with_score(self, landmarks: np.ndarray, image_size: Any = None,
                             unknown_aspect: str | float = "combined", reject_threshold: float | None = None,
                             reject_confidence: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Gesture (n,) and its probability (n,), refused hands (:meth:`refused`) ``none`` with the probability of
        ``none``."""
        proba = self.predict_proba(landmarks, image_size, unknown_aspect)  # first: NotFittedError before fit
        best = np.argmax(proba, axis=1)
        names = self.classes_[best].astype(object)
        score = proba[np.arange(len(best)), best]
        off = self._refused(landmarks, proba, image_size, unknown_aspect, reject_threshold, reject_confidence)
        if off.any():
            none = np.flatnonzero(self.classes_ == REJECT_LABEL)
            names[off] = REJECT_LABEL
            score = np.where(off, proba[:, none[0]] if len(none) else 0.0, score)
        return names.astype(str), score

    def predict_table(self, df: pd.DataFrame, name: str = "table", unknown_aspect: str | float = "combined",
                      reject_threshold: float | None = None, reject_confidence: float | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Gesture and its probability for every row of a landmark table (refused hands ``none``).

        The table's ``image_width``/``image_height`` are used when it has both; otherwise ``unknown_aspect``
        (a mode of :data:`UNKNOWN_ASPECT_MODES` or a camera width/height) says how the aspect is handled.
        """
        lm = landmarks_array(df, table_dims(df, name), name)
        size = None
        if "image_width" in df.columns and "image_height" in df.columns:
            size = (df["image_width"].to_numpy(dtype=float), df["image_height"].to_numpy(dtype=float))
        return self.predict_with_score(lm, size, unknown_aspect, reject_threshold, reject_confidence)

    def save(self, path: str | os.PathLike[str], provenance: dict[str, Any] | None = None) -> Path:
        """Write the model (pickle-free, atomic; layout :data:`COMMON_SCHEMA`); ``provenance`` (JSON) records
        what it was trained on."""
        check_is_fitted(self, "pipeline_")
        novelty: dict[str, Any] = {}
        if self.novelty_ is not None:
            params, arrays = self.novelty_.export()
            novelty = {"novelty": params, **arrays}
        confidence = {"threshold": float(getattr(self, "confidence_threshold_", 0.0)),
                      "calibration": dict(getattr(self, "confidence_calibration_", {}))}
        return save_declared(self, path, COMMON_SCHEMA, classes=[str(c) for c in self.classes_],
                             tta_aspects=list(TTA_ASPECTS), provenance=dict(provenance or {}), confidence=confidence,
                             **novelty)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> CommonGestureClassifier:
        """Read a model written by :meth:`save` (kind versions 1, 2 and 3)."""
        return load_declared(path, COMMON_SCHEMA)


def _aspect_range(v: Any) -> tuple[float, float]:
    pos = number(positive=True)
    if not isinstance(v, list) or len(v) != 2:
        raise ValueError(f"must be [low, high] aspect ratios, got {excerpt(v)}")
    lo, hi = pos(v[0]), pos(v[1])
    if lo > hi:
        raise ValueError(f"must be [low, high] aspect ratios with low <= high, got {excerpt(v)}")
    return lo, hi


def _rotation(v: Any) -> float | dict[str, float]:
    deg = number(low=0)
    if isinstance(v, dict):
        try:
            return {str(k): deg(x) for k, x in v.items()}
        except ValueError as exc:
            raise ValueError(f"each class's range {exc}") from None
    return deg(v)


def _accept(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < 1:
        raise ValueError(f"must be a fraction in (0, 1), got {excerpt(v)}")
    return float(v)


def _optional_accept(v: Any) -> float | None:
    return None if v is None else _accept(v)


def _confidence(v: Any) -> tuple[float, dict[str, Any]]:
    """The stored confidence check: ``{"threshold": t in [0, 1), "calibration": {...}}``."""
    if not isinstance(v, dict) or not isinstance(v.get("calibration", {}), dict):
        raise ValueError(f"must be an object with a threshold and a calibration, got {excerpt(v)}")
    t = v.get("threshold")
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not 0 <= t < 1:
        raise ValueError(f"threshold must be a probability in [0, 1), got {excerpt(t)}")
    return float(t), dict(v.get("calibration", {}))


def _build_common(v: dict[str, Any]) -> CommonGestureClassifier:
    """The classifier from a model file's checked values (kind version 1: no open-set rejection)."""
    obj = CommonGestureClassifier(n_augment=v["n_augment"], aspect_range=v["aspect_range"],
                                  rotation_deg=v["rotation_deg"], hidden=v["hidden"], alpha=v["alpha"],
                                  random_state=v["random_state"], features=v["features"], tilt_deg=v["tilt_deg"])
    obj.pipeline_ = v["pipeline_"]
    obj.classes_ = np.asarray(obj.pipeline_.classes_).astype(str)
    if v["classes"] is not None and v["classes"] != obj.classes_.tolist():
        raise ValueError(f"'classes' {excerpt(v['classes'])} are not the classifier's "
                         f"{excerpt(obj.classes_.tolist())}")
    try:
        obj.n_features_in_ = int(obj.pipeline_[0].n_features_in_)
    except (AttributeError, IndexError, TypeError) as exc:
        raise ValueError(f"the stored pipeline's first step has no n_features_in_ ({exc})") from None
    expected = _N_FEATURES.get(obj.features)
    if expected != obj.n_features_in_:
        raise ModelFileError(f"feature set {obj.features!r} ({expected} features; known: {', '.join(FEATURE_SETS)}) "
                             f"does not match the model's {obj.n_features_in_} inputs")
    obj.novelty_, obj.reject_threshold_ = None, float("inf")
    if v[KIND_VERSION] >= 2:
        for key in ("reject_accept", "novelty", "novelty_means", "novelty_precisions"):
            if v[key] is None:
                raise ModelFileError(f"corrupt common-gesture model ('{key}' is missing)" if "_" not in key
                                     else f"no array {key!r} (a version-2 {MODEL_KIND} model holds it)")
        obj.reject_accept = v["reject_accept"]
        arrays = {k: v[k] for k in ("novelty_means", "novelty_precisions")}
        try:
            obj.novelty_ = NoveltyModel.restore(v["novelty"], arrays, obj.n_features_in_, obj.classes_, "")
        except ModelFileError as exc:   # named without the file (""): load_declared puts it in front
            raise ModelFileError(str(exc).removeprefix(": ")) from None
        obj.reject_threshold_ = obj.novelty_.threshold
    obj.confidence_accept = None
    obj.confidence_threshold_, obj.confidence_calibration_ = 0.0, {"reason": f"a version-{v[KIND_VERSION]} file"}
    if v[KIND_VERSION] >= 3:
        if v["confidence"] is None:
            raise ModelFileError("corrupt common-gesture model ('confidence' is missing)")
        obj.confidence_accept = v["confidence_accept"]
        obj.confidence_threshold_, obj.confidence_calibration_ = v["confidence"]
    return obj


#: The common-gesture model file (kind ``common-gesture-classifier``; version 2 adds the open-set
#: ``reject_accept`` and ``novelty``, version 3 ``confidence_accept`` and ``confidence``): the training parameters
#: (``check_fingers`` is not stored: a loaded model checks fingers), the classes, the test-time aspects it was made
#: for, the provenance, the standardised MLP, the novelty model (its JSON and two arrays) and the confidence
#: threshold with its calibration. The shipped ``models/common.hsm`` is such a file.
COMMON_SCHEMA = Schema(CommonGestureClassifier, MODEL_KIND, MODEL_VERSION, (
    Param("n_augment", number(integer=True, low=0)),
    Param("aspect_range", _aspect_range),
    Param("rotation_deg", _rotation),
    Param("hidden", number(integer=True, positive=True)),
    Param("alpha", number(low=0)),
    Param("random_state", number(integer=True)),
    Param("features", text(), default="distances"),
    Param("tilt_deg", number(), default=0.0),
    Param("reject_accept", _accept, default=None),
    Param("confidence_accept", _optional_accept, default=None),
    Value(None, names(), key="classes", default=None),
    Value(None, list_of(number(positive=True)), key="tta_aspects", default=None),
    Value(None, json_object(), key="provenance", default={}),
    Value(None, json_object(), key="novelty", default=None),
    Value(None, _confidence, key="confidence", default=None),
    Array(None, "f", 2, key="novelty_means", default=None),
    Array(None, "f", 3, key="novelty_precisions", default=None),
    Estimator("pipeline_", key="pipeline"),
), versions=(1, 2, MODEL_VERSION), build=_build_common, label="corrupt common-gesture model")


def common_model_path() -> Path:
    """Path of the shipped ``common`` model file."""
    return Path(__file__).resolve().parent / "models" / "common.hsm"


def load_static_model(model: str | os.PathLike[str]) -> CommonGestureClassifier | StaticGestureClassifier:
    """A static-gesture model by name (``"common"``, the shipped model) or by path (either kind of model file)."""
    if str(model) == "common":
        path = common_model_path()
        if not path.is_file():
            raise InputError(f"{path}: the shipped 'common' model is missing; reinstall handsyn")
        return CommonGestureClassifier.load(path)
    kind = load_model(model).kind
    if kind == MODEL_KIND:
        return CommonGestureClassifier.load(model)
    if kind == STATIC_KIND:
        return StaticGestureClassifier.load(model)
    raise ModelFileError(f"{model}: a {kind!r} model is not a static-gesture model "
                         f"(expected {MODEL_KIND!r} or {STATIC_KIND!r})")
