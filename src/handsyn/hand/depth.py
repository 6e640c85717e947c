"""MediaPipe's world-landmark depth, brought to the scale of the image plane.

MediaPipe's world landmarks (m) put a palm held flat to the camera half-curled: their z (depth, towards the
camera) is several times too deep for what the image shows. On the bundled video's open palm (frame 10) the index,
middle and ring bends (MCP + PIP) read 41, 72 and 48 degrees in world landmarks although the fingers are straight;
every mapping that reads angles or 3-D directions turns that into half-closed robot fingers. Scaling z by
:data:`DEPTH_GAIN` about the wrist keeps the image-plane shape (x, y) and the sign of every bend towards or away
from the camera, and removes the spurious depth.

:data:`DEPTH_GAIN` was chosen on the calibration hands only (``human_hand_video.mp4`` rows of
``tests/fixtures/robots/labelled_hands.csv``): the gain at which the robots' default commands agree best with the by-eye
labels (``scripts/mimicry.py --depth-gains``); the held-out video and photos are reported, not used.
"""
from __future__ import annotations

import numpy as np

__all__ = ["DEPTH_GAIN", "scale_depth"]

DEPTH_GAIN = 0.25
"""Factor on MediaPipe's world-landmark z (dimensionless)."""


def scale_depth(landmarks: np.ndarray, gain: float = DEPTH_GAIN) -> np.ndarray:
    """Landmarks (..., 21, 3) with z scaled by ``gain`` about the wrist's z (a new float array).

    ``gain`` 1 returns the landmarks unchanged (as floats); angles and directions do not depend on the wrist's
    own depth, so scaling about it only changes the hand's shape in depth.
    """
    lm = np.array(landmarks, dtype=float)
    if gain != 1.0:
        z0 = lm[..., :1, 2]
        lm[..., 2] = z0 + gain * (lm[..., 2] - z0)
    return lm

