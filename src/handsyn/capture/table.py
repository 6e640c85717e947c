"""Hand observations -> the landmark table (one row per hand per frame)."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from handsyn.capture.observation import HandObservation
from handsyn.datasets.landmark_table import coord_columns, landmarks_to_frame, world_columns
from handsyn.hand_topology import N_LANDMARKS

__all__ = ["observations_to_table", "CAPTURE_METADATA_COLUMNS"]

# metadata columns a capture writes, in order, with their dtypes
CAPTURE_METADATA_COLUMNS: dict[str, str] = {
    "source": "object", "frame": "int64", "timestamp_ms": "float64", "hand": "int64", "handedness": "object",
    "handedness_score": "float64", "image_width": "int64", "image_height": "int64",
}


def observations_to_table(observations: Sequence[HandObservation]) -> pd.DataFrame:
    """Build the landmark table of a list of observations.

    Parameters
    ----------
    observations : sequence of HandObservation
        In any order; rows keep that order.

    Returns
    -------
    DataFrame
        Columns ``source, frame, timestamp_ms, hand, handedness, handedness_score, image_width, image_height``,
        ``x0,y0,z0 .. x20,y20,z20`` (image) and ``wx0 .. wz20`` (world, metres); zero rows (same columns) for
        an empty list.
    """
    obs = list(observations)
    if not obs:
        cols = {c: pd.Series(dtype=t) for c, t in CAPTURE_METADATA_COLUMNS.items()}
        cols.update({c: pd.Series(dtype="float64") for c in coord_columns(3) + world_columns()})
        return pd.DataFrame(cols)
    meta = pd.DataFrame({c: pd.Series([getattr(o, c) for o in obs], dtype=t)
                         for c, t in CAPTURE_METADATA_COLUMNS.items()})
    lm = np.stack([o.landmarks for o in obs]).reshape(len(obs), N_LANDMARKS, 3)
    world = np.stack([o.world_landmarks for o in obs]).reshape(len(obs), N_LANDMARKS, 3)
    return landmarks_to_frame(lm, world=world, metadata=meta)
