r"""How far each digit is closed, 0 (straight) to 1 (curled), from distances alone: the person's side of the
posture check that no mapping optimises (issue 19).

The mappings match joint angles or fingertip *directions* in the palm frame; this measure reads neither. A finger's
closure is how much nearer its tip is to the wrist than the length of its chain (wrist -> MCP -> PIP -> DIP -> tip),

.. math:: r = \frac{\lVert p_{tip} - p_{wrist} \rVert}{\sum_{bones} \lVert p_{k+1} - p_k \rVert}, \qquad
          f = \operatorname{clip}\Big(\frac{1 - r}{1 - r_{fist}}, 0, 1\Big),

so it sees MCP flexion as well as PIP/DIP curl and is blind to spread and to where the finger points. The arccos
makes it near linear in the bend: two equal bones bent by :math:`\theta` give :math:`r = \cos(\theta / 2)`. The
thumb's closure reads its own chain (CMC -> MCP -> IP -> tip) the same way, with :data:`THUMB_FIST_RATIO`: it says
how bent the thumb is, not where it is opposed to (a pinch's thumb is near straight).

The two ratios are anatomical, measured on the calibration hands only (the fists of ``human_hand_video.mp4`` in
``tests/fixtures/robots/labelled_hands.csv``; never the held-out video or photos): :data:`FIST_RATIO` (a finger's
tip-to-wrist distance in a fist, over its chain length) and :data:`THUMB_FIST_RATIO` (the thumb's tip-to-CMC
distance over its length, wrapped over a fist). Distances are unit-free, so world landmarks (m) and pixels give the same values; a
depth gain (:func:`handsyn.hand.depth.scale_depth`) applies to them as to the angles.
"""
from __future__ import annotations

import numpy as np

from handsyn.hand.angles import check_landmarks
from handsyn.hand_topology import FINGER_CHAINS, FINGERS

__all__ = ["FIST_RATIO", "THUMB_FIST_RATIO", "POSTURE_CLASSES", "digit_flexion",
           "flexion_class", "label_agrees"]

FIST_RATIO = 0.45
"""A finger's tip-to-wrist distance over its chain length in a fist (the closure reads 1 there)."""
THUMB_FIST_RATIO = 0.85
"""The thumb's tip-to-CMC distance over its length, wrapped over a fist (closure 1)."""
POSTURE_CLASSES: dict[str, tuple[float, float]] = {
    "S": (-np.inf, 0.35),   # straight
    "H": (0.2, 0.8),        # half: bent, neither straight nor closed (the bands overlap: a label by eye is fuzzy)
    "C": (0.65, np.inf),    # curled
    "B": (0.2, np.inf),     # bent: half or curled
}
"""Closure bands (lower, upper) that agree with each label of ``tests/fixtures/robots/labelled_hands.csv``."""

_THUMB = list(FINGER_CHAINS["thumb"][1:])                          # CMC, MCP, IP, tip
_FINGER_CHAINS = np.array([FINGER_CHAINS[f] for f in FINGERS[1:]])  # (4, 5): wrist .. tip
_RATIOS = np.array([THUMB_FIST_RATIO] + [FIST_RATIO] * 4)


def digit_flexion(landmarks: np.ndarray) -> np.ndarray:
    """Closure of each digit, 0 straight .. 1 curled.

    Parameters
    ----------
    landmarks : ndarray (..., 21, 3)
        Isotropic landmarks (world metres, or pixels), one or many hands.

    Returns
    -------
    ndarray (..., 5)
        Thumb, index, middle, ring, pinky; NaN where a hand is degenerate (zero-length chain).
    """
    lm = check_landmarks(landmarks)
    r = np.empty(lm.shape[:-2] + (len(FINGERS),))
    with np.errstate(invalid="ignore", divide="ignore"):
        th = lm[..., _THUMB, :]
        r[..., 0] = (np.linalg.norm(th[..., -1, :] - th[..., 0, :], axis=-1)
                     / np.linalg.norm(np.diff(th, axis=-2), axis=-1).sum(axis=-1))
        ch = lm[..., _FINGER_CHAINS, :]                                 # (..., 4, 5, 3)
        r[..., 1:] = (np.linalg.norm(ch[..., -1, :] - ch[..., 0, :], axis=-1)
                      / np.linalg.norm(np.diff(ch, axis=-2), axis=-1).sum(axis=-1))
    return np.clip(np.arccos(np.clip(r, -1.0, 1.0)) / np.arccos(_RATIOS), 0.0, 1.0)


def flexion_class(flexion: np.ndarray) -> np.ndarray:
    """The strict class of each closure: ``"S"`` below 0.35, ``"C"`` above 0.65, ``"H"`` between (str array)."""
    f = np.asarray(flexion, dtype=float)
    return np.where(f < POSTURE_CLASSES["S"][1], "S", np.where(f > POSTURE_CLASSES["C"][0], "C", "H"))


def label_agrees(label: np.ndarray, flexion: np.ndarray) -> np.ndarray:
    """Whether each closure agrees with its by-eye label (:data:`POSTURE_CLASSES`); ``"-"`` (not judged) -> True.

    Parameters
    ----------
    label : array of str (...)
        ``S``, ``H``, ``C``, ``B`` or ``-``.
    flexion : ndarray (...)
        Closures, 0..1 (NaN never agrees).
    """
    lab = np.asarray(label)
    f = np.asarray(flexion, dtype=float)
    ok = lab == "-"
    for name, (lo, hi) in POSTURE_CLASSES.items():
        ok |= (lab == name) & (f >= lo) & (f <= hi)
    return ok
