"""Recognise static gestures for every row of a landmark table: the ``common`` model (default), a trained model,
or the paper's finger-state rules."""
from __future__ import annotations

import os

import numpy as np
import pandas as pd

from handsyn.datasets.landmark_table import landmarks_array, validate_landmark_table
from handsyn.errors import InputError
from handsyn.gestures.common import CommonGestureClassifier, load_static_model
from handsyn.gestures.static_classifier import StaticGestureClassifier
from handsyn.gestures.static_rules import StaticRuleRecognizer

__all__ = ["RULE_SETS", "recognize_table"]

RULE_SETS = ("asl",)
"""Named rule sets: ``asl``, the paper's 33 finger-state rules (ASL letters and numbers)."""


def recognize_table(df: pd.DataFrame,
                    model: str | os.PathLike[str] | StaticGestureClassifier | CommonGestureClassifier | None = "common",
                    name: str = "table", rules: str | None = None, aspect: str | float = "combined"
                    ) -> pd.DataFrame:
    """Gesture per row of a landmark table.

    Parameters
    ----------
    df : DataFrame
        Landmark table. With ``image_width``/``image_height`` columns the hand's true aspect is used; without
        them the ``common`` model averages over likely aspects.
    model : "common", path, fitted classifier or None
        ``"common"`` (default): the shipped everyday-gesture model (none, closed_fist, open_palm, pointing_up,
        thumb_down, thumb_up, victory, i_love_you); a model file from ``handsyn train static`` (or a ``common``
        kind file); ``None``: the rules.
    rules : {"asl"} or None
        Use the named finger-state rules instead of a model (``"asl"``: the paper's 33 rules).
    aspect : str or float
        The common model's handling of an unknown image aspect (a mode of
        :data:`handsyn.gestures.common.UNKNOWN_ASPECT_MODES`, or a known camera width/height); other models and the
        rules ignore it.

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
    if rules is not None or model is None:
        names, score = rec.predict_with_score(lm, image_size=size)
    else:
        clf = model if isinstance(model, (StaticGestureClassifier, CommonGestureClassifier)) \
            else load_static_model(model)
        names, score = (clf.predict_table(df, name=name, unknown_aspect=aspect)
                        if isinstance(clf, CommonGestureClassifier) else clf.predict_table(df, name=name))
    out["gesture"] = names
    out["score"] = np.round(score, 4)
    cues = rec.cues(lm, image_size=size)
    labels = np.array(["closed", "half", "open"])
    for i, f in enumerate(("thumb", "index", "middle", "ring", "pinky")):
        out[f] = labels[cues[:, i]]
    return out
