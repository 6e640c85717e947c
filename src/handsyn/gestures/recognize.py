"""Recognise static gestures for every row of a landmark table: the ``common`` model (default), a trained model,
or the paper's finger-state rules (one choice, :func:`handsyn.gestures.choice.gesture_recognizer`)."""
from __future__ import annotations

import os

import numpy as np
import pandas as pd

from handsyn.datasets.landmark_table import landmarks_array, validate_landmark_table
from handsyn.errors import InputError
from handsyn.gestures.choice import CommonFrameRecognizer, FrameGestureRecognizer, gesture_recognizer
from handsyn.gestures.common_gesture_model import CommonGestureClassifier
from handsyn.gestures.static_classifier import StaticGestureClassifier
from handsyn.gestures.static_rules import StaticRuleRecognizer

__all__ = ["RULE_SETS", "recognize_table"]

RULE_SETS = ("asl",)
"""Named rule sets: ``asl``, the paper's 33 finger-state rules (ASL letters and numbers)."""


def recognize_table(df: pd.DataFrame,
                    model: str | os.PathLike[str] | StaticGestureClassifier | CommonGestureClassifier
                    | FrameGestureRecognizer | None = "common",
                    name: str = "table", rules: str | None = None, aspect: str | float = "combined",
                    reject_threshold: float | None = None, reject_confidence: float | None = None) -> pd.DataFrame:
    """Gesture per row of a landmark table.

    Parameters
    ----------
    df : DataFrame
        Landmark table. With ``image_width``/``image_height`` columns the hand's true aspect is used; without
        them the ``common`` model averages over likely aspects.
    model : "common", "asl-rules", path, fitted classifier, recogniser or None
        A ``--gestures`` value (:func:`handsyn.gestures.choice.gesture_recognizer`): ``"common"`` (default): the
        shipped everyday-gesture model (none, closed_fist, open_palm, pointing_up, thumb_down, thumb_up, victory,
        i_love_you); ``"asl-rules"``: the rules; a model file from ``handsyn train static`` (or a ``common``
        kind file); or a fitted classifier or recogniser object; ``None``: the rules.
    rules : {"asl"} or None
        Use the named finger-state rules instead of a model (``"asl"``: the paper's 33 rules).
    aspect : str or float
        The common model's handling of an unknown image aspect (a mode of
        :data:`handsyn.gestures.common_gesture_model.UNKNOWN_ASPECT_MODES`, or a known camera width/height); other
        models and the rules ignore it.
    reject_threshold : float, optional
        Overrides a model's stored open-set operating point (a hand more novel is ``none``; inf: never refuse;
        a model given as a recogniser object keeps its own).
    reject_confidence : float, optional
        Overrides a model's stored confidence threshold (a hand whose largest class probability is below it is
        ``none``; in [0, 1], 0: no confidence check; a recogniser object keeps its own).

    Returns
    -------
    DataFrame
        The metadata columns present (``source, frame, timestamp_ms, hand, handedness``) plus ``gesture``,
        ``score`` and the finger states ``thumb, index, middle, ring, pinky`` (closed, half, open).
    """
    if rules is not None and rules not in RULE_SETS:
        raise InputError(f"unknown rule set {rules!r}; known: {', '.join(RULE_SETS)}")
    validate_landmark_table(df, name)
    keep = [c for c in ("source", "frame", "timestamp_ms", "hand", "handedness") if c in df.columns]
    out = df[keep].copy().reset_index(drop=True)
    rec = StaticRuleRecognizer()
    size = None
    if "image_width" in df.columns and "image_height" in df.columns:
        size = (df["image_width"].to_numpy(float), df["image_height"].to_numpy(float))
    lm = landmarks_array(df, name=name)
    clf: object = model
    if rules is not None or model is None:
        clf = "asl-rules"
    if isinstance(clf, (str, os.PathLike)):
        if str(clf) == "none":
            raise InputError("gestures 'none': recognising a table needs a recogniser (common, asl-rules or a "
                             "model file)")
        clf = gesture_recognizer(clf, unknown_aspect=aspect, reject_threshold=reject_threshold,
                                 reject_confidence=reject_confidence)
    thr, conf = reject_threshold, reject_confidence
    if isinstance(clf, CommonFrameRecognizer):
        clf, thr, conf = clf.model, clf.reject_threshold, clf.reject_confidence
    if isinstance(clf, CommonGestureClassifier):
        names, score = clf.predict_table(df, name=name, unknown_aspect=aspect, reject_threshold=thr,
                                         reject_confidence=conf)
    elif isinstance(clf, StaticGestureClassifier):
        names, score = clf.predict_table(df, name=name, reject_threshold=thr, reject_confidence=conf)
    elif hasattr(clf, "model") and isinstance(clf.model, StaticGestureClassifier):   # a model file's recogniser
        names, score = clf.model.predict_table(df, name=name, reject_threshold=getattr(clf, "reject_threshold", None),
                                               reject_confidence=getattr(clf, "reject_confidence", None))
    else:                                                                             # the rules, or another
        names, score = clf.predict(lm, size)
    out["gesture"] = names
    out["score"] = np.round(score, 4)
    cues = rec.cues(lm, image_size=size)
    labels = np.array(["closed", "half", "open"])
    for i, f in enumerate(("thumb", "index", "middle", "ring", "pinky")):
        out[f] = labels[cues[:, i]]
    return out
