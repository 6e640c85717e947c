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
tables get the average alone). See :data:`UNKNOWN_ASPECT_MODES` and ``docs/gestures.md`` for the measurement.

The shipped model (``handsyn/gestures/models/common.hsm``) is built by ``scripts/train_common.py`` from
permissively licensed data only; :func:`load_static_model` finds it by the name ``"common"``.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from handsyn.datasets.landmark_table import landmarks_array, table_dims
from handsyn.errors import InputError, ModelFileError
from handsyn.gestures.static_classifier import MODEL_KIND as STATIC_KIND
from handsyn.gestures.static_classifier import StaticGestureClassifier, landmark_batch
from handsyn.hand.aspect import apply_aspect, estimate_aspect
from handsyn.persist import export_estimator, import_estimator, load_model, save_model

__all__ = ["COMMON_LABELS", "UNKNOWN_ASPECT_MODES", "CommonGestureClassifier", "augment_landmarks", "common_features",
           "common_model_path", "load_static_model"]

COMMON_LABELS = ("none", "closed_fist", "open_palm", "pointing_up", "thumb_down", "thumb_up", "victory",
                 "i_love_you")
MODEL_KIND = "common-gesture-classifier"
MODEL_VERSION = 1
DEFAULT_ROTATION = 20.0
COMMON_ROTATIONS = {"none": 25.0, "closed_fist": 180.0, "open_palm": 110.0, "pointing_up": 25.0,
                    "thumb_down": 20.0, "thumb_up": 20.0, "victory": 50.0, "i_love_you": 50.0}
"""Rotation ranges of the shipped model: a fist is a fist at any angle; a raised index only near up (the thumb
classes get their +/-35 deg spread when they are derived, see ``scripts/train_common.py``)."""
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
    ndarray, shape (n, 35)
        Distances over the palm length (wrist to middle MCP): each fingertip and each finger base to the wrist,
        each fingertip to the palm centre (mean of the wrist and the four MCPs), the thumb tip to the index and
        pinky MCPs and to the index tip; then unit direction vectors (x, y) of the palm (wrist -> middle MCP), of
        each finger (base -> tip) and of the thumb's and index's last segments. Raw coordinates are left out on
        purpose: they fit one person's hand shape (measured in ``scripts/train_common.py``).
    """
    lm = _as_2d(landmarks)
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


def augment_landmarks(landmarks: np.ndarray, rng: np.random.Generator, aspect_range: tuple[float, float] = (0.5, 2.0),
                      rotation_deg: float | np.ndarray = 20.0, mirror: bool = True, jitter: float = 0.01
                      ) -> np.ndarray:
    """One random copy of each hand: mirrored (half of them), rotated in the image plane, x/y aspect changed.

    Parameters
    ----------
    landmarks : ndarray, shape (n, 21, 2|3)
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

    Returns
    -------
    ndarray, shape (n, 21, 2)
    """
    lm = _as_2d(landmarks)
    n = len(lm)
    rel = lm - lm[:, :1]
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


class CommonGestureClassifier(ClassifierMixin, BaseEstimator):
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

    Attributes
    ----------
    classes_ : ndarray of str
    pipeline_ : sklearn Pipeline (StandardScaler + MLPClassifier)
    """

    def __init__(self, n_augment: int = 4, aspect_range: tuple[float, float] = (0.7, 1.43),
                 rotation_deg: float | dict[str, float] = DEFAULT_ROTATION, hidden: int = 128, alpha: float = 0.1,
                 random_state: int = 0) -> None:
        self.n_augment = n_augment
        self.aspect_range = aspect_range
        self.rotation_deg = rotation_deg
        self.hidden = hidden
        self.alpha = alpha
        self.random_state = random_state

    def __sklearn_tags__(self) -> Any:
        tags = super().__sklearn_tags__()
        tags.input_tags.two_d_array = False
        tags.input_tags.three_d_array = True
        return tags

    def fit(self, landmarks: np.ndarray, y: Any) -> CommonGestureClassifier:
        """Fit on landmarks (n, 21, 2|3) with x and y in one unit, and their labels (n,)."""
        lm = _as_2d(landmarks)
        y = np.asarray(y).astype(str)
        if len(lm) != len(y):
            raise InputError(f"{len(lm)} landmark rows but {len(y)} labels")
        if len(np.unique(y)) < 2:
            raise InputError(f"need at least two gesture classes to train, got {sorted(set(y))}")
        rng = np.random.default_rng(self.random_state)
        rot = self.rotation_deg
        per_row = (np.array([float(rot.get(v, DEFAULT_ROTATION)) for v in y]) if isinstance(rot, dict)
                   else float(rot))
        xs, ys = [lm], [y]
        for _ in range(self.n_augment):
            xs.append(augment_landmarks(lm, rng, tuple(self.aspect_range), per_row))
            ys.append(y)
        X = common_features(np.concatenate(xs))
        mlp = MLPClassifier(hidden_layer_sizes=(self.hidden,), alpha=self.alpha, max_iter=120, early_stopping=False,
                            random_state=self.random_state)
        self.pipeline_: Pipeline = make_pipeline(StandardScaler(), mlp).fit(X, np.concatenate(ys))
        self.classes_ = np.asarray(self.pipeline_.classes_).astype(str)
        self.n_features_in_ = X.shape[1]
        return self

    def predict_proba(self, landmarks: np.ndarray, image_size: Any = None, unknown_aspect: str = "combined"
                      ) -> np.ndarray:
        """Class probabilities (n, n_classes) in :attr:`classes_` order.

        Parameters
        ----------
        landmarks : ndarray, shape (n, 21, 2|3)
            Image-normalised landmarks (or pixels when ``image_size`` is None and they are already in pixels).
        image_size : (width, height), optional
            Pixels; without it the aspect is handled as ``unknown_aspect`` says.
        unknown_aspect : {"combined", "average", "estimate"}
            Without the size: average the probabilities over :data:`TTA_ASPECTS` x/y factors, or scale x by each
            hand's aspect estimated from its palm (:func:`handsyn.hand.aspect.estimate_aspect`; needs z), or the
            mean of both (3-D landmarks; 2-D ones are averaged). See :data:`UNKNOWN_ASPECT_MODES`.
        """
        check_is_fitted(self, "pipeline_")
        if unknown_aspect not in UNKNOWN_ASPECT_MODES:
            raise InputError(f"unknown_aspect must be one of {UNKNOWN_ASPECT_MODES}, got {unknown_aspect!r}")
        if image_size is None and unknown_aspect != "average":
            lm3 = landmark_batch(landmarks, 2)
            if lm3.shape[-1] == 3:
                lm3 = landmark_batch(lm3, 3)
                est = self.pipeline_.predict_proba(common_features(apply_aspect(lm3, estimate_aspect(lm3))))
                if unknown_aspect == "estimate":
                    return est
                return 0.5 * (est + self.predict_proba(lm3, None, "average"))
            if unknown_aspect == "estimate":
                raise InputError("unknown_aspect='estimate' needs 3-D landmarks (x, y, z); this table has no z")
        lm = _as_2d(landmarks).copy()
        if image_size is not None:
            w = np.asarray(image_size[0], dtype=float)
            h = np.asarray(image_size[1], dtype=float)
            lm[..., 0] *= np.broadcast_to(w, lm.shape[:1])[:, None]
            lm[..., 1] *= np.broadcast_to(h, lm.shape[:1])[:, None]
            return self.pipeline_.predict_proba(common_features(lm))
        proba = np.zeros((len(lm), len(self.classes_)))
        for a in TTA_ASPECTS:
            scaled = lm.copy()
            scaled[..., 0] *= a
            proba += self.pipeline_.predict_proba(common_features(scaled))
        return proba / len(TTA_ASPECTS)

    def predict(self, landmarks: np.ndarray, image_size: Any = None, unknown_aspect: str = "combined"
                ) -> np.ndarray:
        """Predicted gesture per row, shape (n,) (arguments as :meth:`predict_proba`)."""
        return self.classes_[np.argmax(self.predict_proba(landmarks, image_size, unknown_aspect), axis=1)]

    def predict_table(self, df: pd.DataFrame, name: str = "table", unknown_aspect: str = "combined"
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Gesture and its probability for every row of a landmark table (uses the image size when present)."""
        lm = landmarks_array(df, table_dims(df, name), name)
        size = None
        if "image_width" in df.columns and "image_height" in df.columns:
            size = (df["image_width"].to_numpy(dtype=float), df["image_height"].to_numpy(dtype=float))
        proba = self.predict_proba(lm, size, unknown_aspect)
        best = np.argmax(proba, axis=1)
        return self.classes_[best], proba[np.arange(len(best)), best]

    def save(self, path: str | os.PathLike[str], provenance: dict[str, Any] | None = None) -> Path:
        """Write the model (pickle-free, atomic); ``provenance`` (JSON) records what it was trained on."""
        check_is_fitted(self, "pipeline_")
        spec, arrays = export_estimator(self.pipeline_, "pipeline")
        params = {"n_augment": self.n_augment, "aspect_range": list(self.aspect_range),
                  "rotation_deg": self.rotation_deg, "hidden": self.hidden, "alpha": self.alpha,
                  "random_state": self.random_state, "classes": [str(c) for c in self.classes_],
                  "tta_aspects": list(TTA_ASPECTS), "pipeline": spec, "provenance": provenance or {}}
        return save_model(path, MODEL_KIND, MODEL_VERSION, params, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> CommonGestureClassifier:
        """Read a model written by :meth:`save`."""
        m = load_model(path, kind=MODEL_KIND, supported_versions=(MODEL_VERSION,))
        p = m.params
        try:
            rot = p["rotation_deg"]
            rot = {str(k): float(v) for k, v in rot.items()} if isinstance(rot, dict) else float(rot)
            obj = cls(n_augment=int(p["n_augment"]), aspect_range=tuple(p["aspect_range"]), rotation_deg=rot,
                      hidden=int(p["hidden"]), alpha=float(p["alpha"]),
                      random_state=int(p["random_state"]))
            obj.pipeline_ = import_estimator(p["pipeline"], m.arrays, "pipeline")
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"{path}: corrupt common-gesture model ({exc!r})") from None
        obj.classes_ = np.asarray(obj.pipeline_.classes_).astype(str)
        obj.n_features_in_ = int(obj.pipeline_[0].n_features_in_)
        return obj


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
