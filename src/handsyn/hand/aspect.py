"""The unknown image aspect of raw landmarks, estimated from the hand itself.

Raw MediaPipe image landmarks are fractions of the image width (x, and z, which MediaPipe puts on x's scale) and
of the height (y). Without the image size a hand's proportions are off by the camera's width/height ratio ``a``:
in one unit (the height) the hand is ``(a·x, y, a·z)``. The palm -- the wrist and the four finger MCP joints -- is
nearly rigid, so ``a`` is the factor that makes the palm's ten 3-D pairwise distances closest (as log-ratios, up
to the hand's size) to a canonical palm. z carries the palm's width when the palm is seen edge-on; MediaPipe's
image z comes out flatter than x, so it is multiplied by a z gain first.

The canonical palm and the z gain were calibrated without any image size, on the ASL signer's recording
(``../shared/data/asl_letters``, 7 359 frames of one webcam; :func:`palm_rigidity`): the (aspect, z gain) that
make that one palm most rigid over all its frames are 1.80 (a 16:9 camera) and 1.43, and the canonical palm is its
mean shape there. ``scripts/train_common.py --calibrate-aspect`` recomputes them.

Measured (``scripts/train_common.py --evaluate``, on hands whose true aspect is known and that were never used to
calibrate): see ``docs/gestures.md``.
"""
from __future__ import annotations

import itertools

import numpy as np

from handsyn.hand.angles import check_landmarks
from handsyn.landmark_checks import check_landmarks as check_shaped

__all__ = ["CANONICAL_PALM", "PALM_JOINTS", "PALM_PAIRS", "Z_GAIN", "apply_aspect", "estimate_aspect",
           "palm_rigidity"]

PALM_JOINTS = (0, 5, 9, 13, 17)
"""Wrist and the index, middle, ring and little-finger MCP joints."""
PALM_PAIRS = np.array(list(itertools.combinations(PALM_JOINTS, 2)))
"""The ten joint pairs whose distances describe the palm's shape, shape (10, 2)."""
CANONICAL_PALM = np.array([1.85, 1.7425, 1.6451, 1.6154, 0.453, 0.9076, 1.361, 0.4675, 0.9381, 0.4756])
"""Distances of :data:`PALM_PAIRS` over their geometric mean (dimensionless), from :func:`palm_rigidity` on the
ASL signer's recording at its most rigid aspect."""
Z_GAIN = 1.43
"""MediaPipe's image z times this is on x's scale (from the same calibration)."""
ASPECT_GRID = np.exp(np.linspace(np.log(0.3), np.log(3.3), 241))
"""Candidate width/height factors searched (log-spaced; 9:16 .. 16:9 cameras lie well inside)."""


def _palm_deltas(landmarks: np.ndarray) -> np.ndarray:
    lm = check_shaped(landmarks, name="aspect estimation (3-D landmarks)", dims=(3,), flat=True)
    return lm[:, PALM_PAIRS[:, 1]] - lm[:, PALM_PAIRS[:, 0]]


def palm_rigidity(landmarks: np.ndarray, aspect: float, z_gain: float) -> tuple[float, np.ndarray]:
    """How much one recording's palm changes shape across its frames if its aspect and z gain were these.

    Parameters
    ----------
    landmarks : ndarray, shape (n, 21, 3)
        Raw image landmarks of one camera (many frames, the hand turning).
    aspect : float
        Width/height factor applied to x and z.
    z_gain : float
        Extra factor on z.

    Returns
    -------
    cost : float
        Sum over the ten palm distances of the variance, across frames, of their log over the frame's geometric
        mean (0 for a perfectly rigid palm).
    shape : ndarray, shape (10,)
        The mean palm shape (distances over their geometric mean).
    """
    d = _palm_deltas(landmarks)
    length = np.sqrt((aspect * d[..., 0]) ** 2 + d[..., 1] ** 2 + (aspect * z_gain * d[..., 2]) ** 2)
    lg = np.log(np.maximum(length, 1e-12))
    lg -= lg.mean(axis=1, keepdims=True)
    return float(lg.var(axis=0).sum()), np.exp(lg.mean(axis=0))


def estimate_aspect(landmarks: np.ndarray, canonical: np.ndarray = CANONICAL_PALM, z_gain: float = Z_GAIN,
                    noise: float = 0.1, prior_sd: float = 0.5, prior_centre: float = 1.0) -> np.ndarray:
    """The width/height factor of each hand's camera, from its palm (a MAP estimate on :data:`ASPECT_GRID`).

    Parameters
    ----------
    landmarks : ndarray, shape (n, 21, 3)
        Raw image-normalised landmarks (x, z in width units, y in height units).
    canonical : ndarray, shape (10,)
        Palm shape to match (:data:`CANONICAL_PALM`).
    z_gain : float
        Factor on z before matching (:data:`Z_GAIN`).
    noise : float
        Standard deviation of a palm distance's log around the canonical shape (people's palms differ).
    prior_sd, prior_centre : float
        Log-normal prior of the factor: centre and standard deviation of its log (keeps edge-on palms, whose shape
        says little, near a square image).

    Returns
    -------
    ndarray, shape (n,)
        Estimated width/height factor ``a``; ``(a·x, y, a·z)`` has one unit on every axis.
    """
    d = _palm_deltas(landmarks)
    sq = d ** 2
    g = ASPECT_GRID[None, :, None]
    length2 = (sq[..., 0] + z_gain ** 2 * sq[..., 2])[:, None, :] * g ** 2 + sq[..., 1][:, None, :]
    resid = 0.5 * np.log(np.maximum(length2, 1e-24)) - np.log(np.asarray(canonical, dtype=float))
    cost = resid.var(axis=2) / noise ** 2 + ((np.log(ASPECT_GRID) - np.log(prior_centre)) / prior_sd) ** 2
    return ASPECT_GRID[np.argmin(cost, axis=1)]


def apply_aspect(landmarks: np.ndarray, aspect: float | np.ndarray) -> np.ndarray:
    """Raw image landmarks in one unit: x (and z) multiplied by the width/height factor (one or one per hand).

    Parameters
    ----------
    landmarks : ndarray, shape (n, 21, 2|3)
    aspect : float or ndarray of shape (n,)

    Returns
    -------
    ndarray, shape (n, 21, 2|3)
    """
    lm = np.array(check_landmarks(landmarks), dtype=float)
    a = np.broadcast_to(np.asarray(aspect, dtype=float), lm.shape[:1])[:, None]
    lm[..., 0] *= a
    if lm.shape[-1] == 3:
        lm[..., 2] *= a
    return lm
