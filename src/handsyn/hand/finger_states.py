r"""Finger states (open / half-open / closed) from Euclidean distances to the wrist (Olikkal et al. 2024 §2.3.1).

For each finger, the extension ratio is

.. math:: r_f = \frac{\lVert p_{tip} - p_{wrist} \rVert}{\lVert p_{mcp} - p_{wrist} \rVert},

about 1.8-2 for a straight finger and below 1.2 for a finger curled into the palm; two thresholds split it into
closed / half-open / open. For the thumb, the paper's open/closed state uses the tip's distance from the
little-finger MCP relative to the palm size (wrist to middle MCP): a thumb folded across the palm comes close to
it. Only x and y are used, as in the paper, so image landmarks must be isotropic (see
:func:`handsyn.hand.angles.to_pixels`); the ratios are invariant to translation, in-plane rotation and scale.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handsyn.hand.angles import check_landmarks

__all__ = ["CLOSED", "HALF_OPEN", "OPEN", "STATE_NAMES", "FingerStateThresholds", "extension_ratios",
           "finger_states"]

CLOSED, HALF_OPEN, OPEN = 0, 1, 2
# landmark pairs whose distances make the ratios, numerator then denominator for thumb, index, ..., pinky:
# thumb |4-17| / |9-0|, then |tip-0| / |mcp-0| for each finger
_RATIO_FROM = [4, 9, 8, 5, 12, 9, 16, 13, 20, 17]
_RATIO_TO = [17, 0, 0, 0, 0, 0, 0, 0, 0, 0]
STATE_NAMES = {CLOSED: "closed", HALF_OPEN: "half-open", OPEN: "open"}


@dataclass(frozen=True)
class FingerStateThresholds:
    """Thresholds on the extension ratios (dimensionless).

    Attributes
    ----------
    finger_open : float
        A finger is open when its ratio is at least this.
    finger_closed : float
        A finger is closed when its ratio is below this; in between it is half-open.
    thumb_open : float
        The thumb is open when its tip is at least this many palm lengths from the little-finger MCP.
    """

    finger_open: float = 1.5
    finger_closed: float = 0.95
    thumb_open: float = 0.85

    def __post_init__(self) -> None:
        if not self.finger_closed < self.finger_open:
            raise ValueError(f"finger_closed ({self.finger_closed}) must be below finger_open ({self.finger_open})")


def extension_ratios(landmarks: np.ndarray) -> np.ndarray:
    """Extension ratios of thumb, index, middle, ring and pinky.

    Parameters
    ----------
    landmarks : ndarray, shape (..., 21, 2|3)
        Isotropic landmarks; only x, y are used.

    Returns
    -------
    ndarray, shape (..., 5)
        Thumb: ``|tip4 - mcp17| / |mcp9 - wrist|``; fingers: ``|tip - wrist| / |mcp - wrist|``.
    """
    xy = check_landmarks(landmarks)[..., :2]
    v = xy[..., _RATIO_FROM, :] - xy[..., _RATIO_TO, :]
    d = np.sqrt((v * v).sum(axis=-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return d[..., 0::2] / d[..., 1::2]


def finger_states(landmarks: np.ndarray, thresholds: FingerStateThresholds | None = None) -> np.ndarray:
    """States of thumb, index, middle, ring, pinky.

    Returns
    -------
    ndarray of int, shape (..., 5)
        Thumb: :data:`CLOSED` or :data:`OPEN`; fingers: :data:`CLOSED`, :data:`HALF_OPEN` or :data:`OPEN`.
    """
    th = thresholds or FingerStateThresholds()
    r = extension_ratios(landmarks)
    states = np.full(r.shape, HALF_OPEN, dtype=int)
    states[..., 1:] = np.where(r[..., 1:] >= th.finger_open, OPEN,
                               np.where(r[..., 1:] < th.finger_closed, CLOSED, HALF_OPEN))
    states[..., 0] = np.where(r[..., 0] >= th.thumb_open, OPEN, CLOSED)
    return states
