"""Where each digit points, in the palm frame: the person's side of the mimicry measure (issue 10).

The palm frame is the one :func:`handsyn.hand.wrist_frame` builds: y from the wrist to the middle MCP, z the palm
normal ``(index MCP - wrist) x (side MCP - wrist)`` made orthogonal to y, x = y x z. The side knuckle is the
pinky MCP (17) by default; a four-finger robot compares against the ring MCP (13), so the frame is built from the
same knuckles on both hands. A digit's direction is the unit vector from its base (MCP) to its tip.
"""
from __future__ import annotations

import numpy as np

from handsyn.hand_topology import FINGERS, FINGERTIPS, MCP
from handsyn.landmark_checks import check_landmarks

__all__ = ["DIGIT_BASES", "palm_axes", "finger_directions"]

DIGIT_BASES: dict[str, int] = dict(MCP)
"""Landmark each digit's direction starts at: the MCP (the thumb's too: its metacarpal rarely shows its roll)."""


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.stack([u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1],
                     u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2],
                     u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]], axis=-1)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.sqrt((v * v).sum(axis=-1, keepdims=True))
    return v / np.where(n > 0, n, np.nan)


def palm_axes(origin: np.ndarray, index: np.ndarray, middle: np.ndarray, side: np.ndarray) -> np.ndarray:
    """Palm axes (..., 3, 3), columns x, y, z, from the wrist, index, middle and side knuckle points (..., 3).

    The same construction as :func:`handsyn.robots.palm_frame` (which robots use), vectorised over frames.
    """
    y = _unit(middle - origin)
    n = _cross(index - origin, side - origin)
    z = _unit(n - (n * y).sum(axis=-1, keepdims=True) * y)
    return np.stack([_cross(y, z), y, z], axis=-1)


def finger_directions(landmarks: np.ndarray, side: int = 17, fingers: tuple[str, ...] = FINGERS) -> np.ndarray:
    """Unit base->tip direction of each digit in the palm frame.

    Parameters
    ----------
    landmarks : ndarray (..., 21, 3)
        Isotropic 3-D landmarks (world metres preferred). Mirror a left hand first when comparing it with a
        right robot (:func:`handsyn.hand.mirror`, or ``x -> -x``).
    side : int
        Landmark of the side knuckle of the palm frame (17 pinky MCP, or 13 ring MCP).
    fingers : tuple of str
        Digits to return, from :data:`handsyn.hand.FINGERS`.

    Returns
    -------
    ndarray (..., len(fingers), 3)
        Unit vectors, palm-frame coordinates (x across the palm towards the index, y towards the fingers,
        z out of the palm for a right hand). NaN where the palm or a digit is degenerate.
    """
    lm = check_landmarks(landmarks, name="finger_directions (3-D landmarks)", dims=(3,), lead="...", flat=True)
    R = palm_axes(lm[..., 0, :], lm[..., 5, :], lm[..., 9, :], lm[..., side, :])
    tips = [FINGERTIPS[f] for f in fingers]
    bases = [DIGIT_BASES[f] for f in fingers]
    d = _unit(lm[..., tips, :] - lm[..., bases, :])            # (..., n, 3) landmark frame
    return d @ R                                               # rows: d . x, d . y, d . z
