"""Recognise static gestures for every row of a landmark table, by the finger-state rules or a trained model."""
from __future__ import annotations

import os

import numpy as np
import pandas as pd

from handsyn.datasets.landmark_table import landmarks_array, validate_landmark_table
from handsyn.gestures.static_classifier import StaticGestureClassifier
from handsyn.gestures.static_rules import StaticRuleRecognizer

__all__ = ["recognize_table"]


def recognize_table(df: pd.DataFrame, model: str | os.PathLike[str] | StaticGestureClassifier | None = None,
                    name: str = "table") -> pd.DataFrame:
    """Gesture per row of a landmark table.

    Parameters
    ----------
    df : DataFrame
        Landmark table. With ``image_width``/``image_height`` columns the rules see the hand's true aspect.
    model : path, StaticGestureClassifier or None
        A trained classifier; ``None`` uses the paper's finger-state rules.

    Returns
    -------
    DataFrame
        The metadata columns present (``source, frame, timestamp_ms, hand, handedness``) plus ``gesture``,
        ``score`` and, for the rules, ``thumb, index, middle, ring, pinky`` finger states.
    """
    validate_landmark_table(df, name)
    keep = [c for c in ("source", "frame", "timestamp_ms", "hand", "handedness") if c in df.columns]
    out = df[keep].copy().reset_index(drop=True)
    if model is None:
        rec = StaticRuleRecognizer()
        size = None
        if "image_width" in df.columns and "image_height" in df.columns:
            size = (df["image_width"].to_numpy(float), df["image_height"].to_numpy(float))
        lm = landmarks_array(df, name=name)
        names, score = rec.predict_with_score(lm, image_size=size)
        cues = rec.cues(lm, image_size=size)
        out["gesture"] = names
        out["score"] = np.round(score, 4)
        labels = np.array(["closed", "half", "open"])
        for i, f in enumerate(("thumb", "index", "middle", "ring", "pinky")):
            out[f] = labels[cues[:, i]]
    else:
        clf = model if isinstance(model, StaticGestureClassifier) else StaticGestureClassifier.load(model)
        pred, score = clf.predict_table(df, name=name)
        out["gesture"] = pred
        out["score"] = np.round(score, 4)
    return out
