"""Landmark normalisation that makes features comparable across cameras, people and hands.

:func:`normalize_landmarks` is the Kazuhito normalisation (wrist-relative, divided by the largest absolute
coordinate), so tables already normalised that way (``mediapipe_keypoints/keypoint.csv``) pass through unchanged
(the operation is idempotent) and raw MediaPipe tables end up in the same feature space. Left hands can be
mirrored onto right hands.
"""
from __future__ import annotations

import numpy as np

from handsyn.hand.angles import check_landmarks

__all__ = ["mirror", "normalize_landmarks"]


def mirror(landmarks: np.ndarray, which: np.ndarray | bool = True) -> np.ndarray:
    """Flip x about the wrist for the frames selected by ``which`` (a left hand becomes a right hand).

    Parameters
    ----------
    landmarks : ndarray, shape (..., 21, d)
    which : bool or ndarray of bool, shape (...)
        Frames to mirror.
    """
    lm = check_landmarks(landmarks).copy()
    sel = np.broadcast_to(np.asarray(which, dtype=bool), lm.shape[:-2])
    wrist_x = lm[..., :1, 0]
    flipped = 2 * wrist_x - lm[..., 0]
    lm[..., 0] = np.where(sel[..., None], flipped, lm[..., 0])
    return lm


def normalize_landmarks(landmarks: np.ndarray, mirror_left: bool = False,
                        handedness: np.ndarray | list[str] | None = None,
                        image_size: tuple[np.ndarray | float, np.ndarray | float] | None = None) -> np.ndarray:
    """Wrist-relative, scale-free landmarks.

    Parameters
    ----------
    landmarks : ndarray, shape (..., 21, d), d = 2 or 3
        Image-normalised (MediaPipe) or already-normalised landmarks.
    mirror_left : bool
        Mirror frames whose ``handedness`` is ``"Left"`` onto right hands.
    handedness : sequence of str, shape (...), optional
        ``"Left"``/``"Right"`` per frame (needed when ``mirror_left``).
    image_size : (width, height), optional
        Pixels (scalars or per-frame arrays); x is multiplied by width, y by height and z by width first, so the
        hand's aspect ratio is right. Without it the coordinates are taken as given (as in Kazuhito's tables,
        which are in pixels already).

    Returns
    -------
    ndarray, shape (..., 21, d)
        Wrist at the origin, largest absolute coordinate 1.
    """
    lm = check_landmarks(landmarks).copy()
    if image_size is not None:
        w = np.asarray(image_size[0], dtype=float)[..., None]
        h = np.asarray(image_size[1], dtype=float)[..., None]
        lm[..., 0] *= w
        lm[..., 1] *= h
        if lm.shape[-1] == 3:
            lm[..., 2] *= w
    lm = lm - lm[..., :1, :]
    if mirror_left and handedness is not None:
        left = np.char.lower(np.asarray(handedness, dtype=str)) == "left"
        lm = mirror(lm, left)
    scale = np.max(np.abs(lm), axis=(-2, -1), keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(scale > 0, lm / scale, lm)
