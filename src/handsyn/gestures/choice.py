"""One static-gesture recogniser choice for every command: common (default), asl-rules, none or a model file.

:func:`gesture_recognizer` turns the value of ``--gestures`` (``handsyn run``, ``demo``, ``recognize``) into a
recogniser with one method for one hand of one frame, :meth:`~FrameGestureRecognizer.predict_one` ->
``(label, score)``, and one for many, :meth:`~FrameGestureRecognizer.predict` -> ``(labels, scores)``:

- ``common`` (:data:`DEFAULT_GESTURES`): the shipped everyday-gesture model
  (:mod:`handsyn.gestures.common_gesture_model`), one hand per frame as one compiled call
  (:func:`~handsyn.gestures._kernels.common_proba_kernel`);
- ``asl-rules``: the paper's finger-state rules (ASL letters and numbers), the compiled rule kernel per frame;
- ``none``: no recognition (:func:`gesture_recognizer` returns None);
- a model file written by ``handsyn train static`` (or a ``common``-kind file).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from handsyn.errors import InputError
from handsyn.gestures._kernels import FrameRuleRecognizer, common_proba_kernel, nearest_class_distance2
from handsyn.gestures.common_gesture_model import _FINGER_OPEN, CommonGestureClassifier, load_static_model
from handsyn.gestures.static_classifier import StaticGestureClassifier
from handsyn.gestures.static_openset import REJECT_LABEL, check_reject_confidence, check_reject_threshold
from handsyn.gestures.static_rules import StaticRuleRecognizer
from handsyn.hand_topology import N_LANDMARKS
from handsyn.jit import jit_enabled

__all__ = ["DEFAULT_GESTURES", "GESTURE_CHOICES", "GESTURES_HELP", "CommonFrameRecognizer",
           "FrameGestureRecognizer", "ModelFrameRecognizer", "RuleFrameRecognizer", "gesture_recognizer"]

DEFAULT_GESTURES = "common"
GESTURE_CHOICES = ("common", "asl-rules", "none")
"""The named choices of ``--gestures``; anything else must be a static-gesture model file."""
GESTURES_HELP = ("static gesture recogniser: common (default, the shipped everyday-gesture model: closed_fist, "
                 "open_palm, pointing_up, thumb_up, thumb_down, victory, i_love_you, none), asl-rules (the paper's "
                 "finger-state rules, ASL letters), none, or a model file from 'handsyn train static'")

ImageSize = Any  # (width, height) pixels: scalars, or arrays of shape (n,) for many hands


class FrameGestureRecognizer(Protocol):
    """What :func:`gesture_recognizer` returns."""

    name: str
    """The choice it was made from (``common``, ``asl-rules`` or the model file's path)."""

    def predict_one(self, image_landmarks: np.ndarray, image_size: tuple[float, float] | None = None,
                    handedness: str | None = None) -> tuple[str, float]:
        """Gesture and score in [0, 1] of one hand: ``image_landmarks`` (21, 3) image-normalised, ``image_size``
        (width, height) pixels."""
        ...

    def predict(self, landmarks: np.ndarray, image_size: ImageSize = None,
                handedness: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """Gestures (n,) str and scores (n,) of many hands (n, 21, 2|3)."""
        ...


class CommonFrameRecognizer:
    """The shipped ``common`` model (or a ``common``-kind file), one hand per frame compiled.

    Parameters
    ----------
    model : CommonGestureClassifier, optional
        Default: the shipped model.
    unknown_aspect : str or float
        How hands without an image size are read
        (:data:`handsyn.gestures.common_gesture_model.UNKNOWN_ASPECT_MODES` or a
        camera width/height).
    jit : bool, optional
        False: every frame through :meth:`CommonGestureClassifier.predict_proba` (the reference).
    name : str
    reject_threshold : float, optional
        Novelty above which a hand is ``none`` (default: the model's stored operating point; inf: never, and no
        stored confidence check either).
    reject_confidence : float, optional
        Largest class probability below which a hand is ``none``, in [0, 1] (default: the model's stored
        confidence threshold; 0: no confidence check).
    """

    def __init__(self, model: CommonGestureClassifier | None = None, unknown_aspect: str | float = "combined",
                 jit: bool | None = None, name: str = "common", reject_threshold: float | None = None,
                 reject_confidence: float | None = None) -> None:
        loaded = model if model is not None else load_static_model("common")
        assert isinstance(loaded, CommonGestureClassifier)
        self.model, self.unknown_aspect, self.name = loaded, unknown_aspect, name
        thr = check_reject_threshold(reject_threshold, "reject threshold")
        self.reject_threshold = loaded.reject_threshold_ if thr is None else thr
        self.reject_confidence = check_reject_confidence(reject_confidence, "reject confidence")
        self._min_conf = (self.reject_confidence if self.reject_confidence is not None
                          else float(getattr(loaded, "confidence_threshold_", 0.0)) if self.reject_threshold < np.inf
                          else 0.0)
        self.jit = jit_enabled(jit) and loaded.features == "distances"
        self.classes = [str(c) for c in loaded.classes_]
        scaler, mlp = loaded.pipeline_[0], loaded.pipeline_[-1]
        layers = len(getattr(mlp, "coefs_", ()))
        if layers != 2 or getattr(mlp, "activation", None) != "relu":
            self.jit = False        # the kernel is the shipped shape: one ReLU layer, softmax out
        if self.jit:
            c = np.ascontiguousarray
            self._args = (c(scaler.mean_, dtype=float), c(scaler.scale_, dtype=float),
                          c(mlp.coefs_[0], dtype=float), c(mlp.intercepts_[0], dtype=float),
                          c(mlp.coefs_[1], dtype=float), c(mlp.intercepts_[1], dtype=float),
                          self._index("closed_fist") if loaded.check_fingers else -1, self._index("none"),
                          float(_FINGER_OPEN))
            self._proba = np.empty(len(self.classes))
            self._z = np.empty(len(scaler.mean_))
            nov = loaded.novelty_
            # the open-set check of one hand without scikit-learn's per-call overhead: P = L L^T per class
            self._check = None if nov is None or not np.isfinite(self.reject_threshold) else (
                c(nov.means, dtype=float), c(np.linalg.cholesky(nov.precisions), dtype=float),
                float(self.reject_threshold) ** 2 * nov.means.shape[1])
            warm = np.full((N_LANDMARKS, 3), 0.5) + np.arange(3 * N_LANDMARKS).reshape(N_LANDMARKS, 3) * 1e-3
            self.predict_one(warm, (640, 480))

    def _refused_one(self) -> bool:
        """:meth:`CommonGestureClassifier.refused` of the hand whose standardised features the kernel just wrote
        (``self._z``): the nearest taught class beyond the threshold, compiled."""
        means, chol, limit = self._check
        return nearest_class_distance2(self._z, means, chol) > limit

    def _index(self, label: str) -> int:
        return self.classes.index(label) if label in self.classes else -1

    def predict_one(self, image_landmarks: np.ndarray, image_size: tuple[float, float] | None = None,
                    handedness: str | None = None) -> tuple[str, float]:
        """Gesture and its probability (``handedness`` is not needed: mirror images are the same gesture)."""
        if self.jit and image_size is not None:
            lm = np.ascontiguousarray(image_landmarks, dtype=float)
            if lm.shape == (N_LANDMARKS, 3):
                best = common_proba_kernel(lm, float(image_size[0]), float(image_size[1]), *self._args, self._proba,
                                           self._z)
                if best >= 0:
                    if self._proba[best] < self._min_conf or self._check is not None and self._refused_one():
                        none = self._index(REJECT_LABEL)
                        return REJECT_LABEL, float(self._proba[none]) if none >= 0 else 0.0
                    return self.classes[best], float(self._proba[best])
        names, score = self.predict(np.asarray(image_landmarks, dtype=float)[None], image_size)
        return str(names[0]), float(score[0])

    def predict(self, landmarks: np.ndarray, image_size: ImageSize = None,
                handedness: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """Gestures and probabilities of many hands (:meth:`CommonGestureClassifier.predict_with_score`; refused
        hands ``none``)."""
        return self.model.predict_with_score(landmarks, image_size, self.unknown_aspect, self.reject_threshold,
                                             self.reject_confidence)


class RuleFrameRecognizer:
    """The paper's finger-state rules (``asl-rules``): the compiled rule kernel per frame; the score is the
    fraction of cues that match (1 when every cue does; :meth:`StaticRuleRecognizer.predict_with_score`)."""

    name = "asl-rules"

    def __init__(self, jit: bool | None = None) -> None:
        self.rules = StaticRuleRecognizer()
        self._frame = FrameRuleRecognizer(self.rules, jit=jit)

    def predict_one(self, image_landmarks: np.ndarray, image_size: tuple[float, float] | None = None,
                    handedness: str | None = None) -> tuple[str, float]:
        return self._frame.predict_one_scored(image_landmarks, image_size)

    def predict(self, landmarks: np.ndarray, image_size: ImageSize = None,
                handedness: Any = None) -> tuple[np.ndarray, np.ndarray]:
        return self.rules.predict_with_score(landmarks, image_size)


class ModelFrameRecognizer:
    """A model from ``handsyn train static`` (its own labels; left hands mirrored by ``handedness``)."""

    def __init__(self, model: StaticGestureClassifier, name: str, reject_threshold: float | None = None,
                 reject_confidence: float | None = None) -> None:
        self.model, self.name = model, name
        self.reject_threshold = check_reject_threshold(reject_threshold, "reject threshold")
        self.reject_confidence = check_reject_confidence(reject_confidence, "reject confidence")

    def predict_one(self, image_landmarks: np.ndarray, image_size: tuple[float, float] | None = None,
                    handedness: str | None = None) -> tuple[str, float]:
        names, score = self.predict(np.asarray(image_landmarks, dtype=float)[None], image_size,
                                    None if handedness is None else [handedness])
        return str(names[0]), float(score[0])

    def predict(self, landmarks: np.ndarray, image_size: ImageSize = None,
                handedness: Any = None) -> tuple[np.ndarray, np.ndarray]:
        return self.model.predict_with_score(landmarks, handedness, image_size, self.reject_threshold,
                                             self.reject_confidence)


def gesture_recognizer(choice: str | os.PathLike[str] | None = DEFAULT_GESTURES, *, jit: bool | None = None,
                       unknown_aspect: str | float = "combined", option: str = "--gestures",
                       reject_threshold: float | None = None, reject_confidence: float | None = None
                       ) -> FrameGestureRecognizer | None:
    """The recogniser of a ``--gestures`` value (None for ``none``).

    Parameters
    ----------
    choice : {"common", "asl-rules", "none"}, path, or None
        None is the default, ``common``.
    jit : bool, optional
        Compiled per-frame kernels (default: yes unless ``HANDSYN_NO_JIT``).
    unknown_aspect : str or float
        The common model's handling of hands without an image size.
    option : str
        The option named in errors.
    reject_threshold : float, optional
        Overrides a model's stored open-set operating point (novelty above it: ``none``; inf: never refuse).
    reject_confidence : float, optional
        Overrides a model's stored confidence threshold (largest class probability below it: ``none``; in [0, 1],
        0: no confidence check); the rules have none (an :class:`InputError` when given with ``asl-rules``).

    Raises
    ------
    InputError
        Neither a named choice nor an existing file; :class:`~handsyn.errors.ModelFileError` for a file that is
        not a static-gesture model.
    """
    text = DEFAULT_GESTURES if choice is None else str(choice)
    if text == "none":
        return None
    if text == "common":
        return CommonFrameRecognizer(unknown_aspect=unknown_aspect, jit=jit, reject_threshold=reject_threshold,
                                     reject_confidence=reject_confidence)
    if text == "asl-rules":
        if reject_confidence is not None:
            raise InputError("reject confidence: the asl-rules recogniser has no confidence check")
        return RuleFrameRecognizer(jit=jit)
    if not text.strip() or not Path(text).is_file():
        shown = text if len(text) <= 80 else text[:79] + "…"
        raise InputError(f"{option} {shown!r}: not one of {', '.join(GESTURE_CHOICES)} and no such model file "
                         "(a model from 'handsyn train static')")
    model = load_static_model(text)
    if isinstance(model, CommonGestureClassifier):
        return CommonFrameRecognizer(model, unknown_aspect=unknown_aspect, jit=jit, name=text,
                                     reject_threshold=reject_threshold, reject_confidence=reject_confidence)
    return ModelFrameRecognizer(model, text, reject_threshold, reject_confidence)
