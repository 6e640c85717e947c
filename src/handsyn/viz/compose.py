"""Two pictures side by side at one height (the person's frame | the robot hand mimicking it)."""
from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from handsyn.atomic import atomic_path
from handsyn.errors import InputError

__all__ = ["compose_side_by_side", "write_image"]


def compose_side_by_side(person_rgb: np.ndarray, robot_rgb: np.ndarray, height: int = 480) -> np.ndarray:
    """Scale both images (H, W, 3) uint8 to ``height`` pixels and put them side by side.

    Returns (height, W, 3) uint8 with W even (what H.264 video needs).
    """
    def fit(img: np.ndarray) -> np.ndarray:
        h, w = img.shape[:2]
        new_w = max(int(round(w * height / h)), 2)
        return cv2.resize(img, (new_w, height), interpolation=cv2.INTER_AREA)

    out = np.concatenate([fit(person_rgb), fit(robot_rgb)], axis=1)
    if out.shape[1] % 2:
        out = out[:, :-1]
    return np.ascontiguousarray(out)


def write_image(rgb: np.ndarray, path: str | os.PathLike[str]) -> Path:
    """Write an RGB uint8 picture (H, W, 3) as PNG or JPEG (by the suffix), atomically; returns the path.

    Raises
    ------
    InputError
        Not an RGB uint8 picture, or a suffix OpenCV has no encoder for.
    """
    p = Path(path)
    img = np.asarray(rgb)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"{p}: a picture must be RGB uint8 of shape (H, W, 3), got {img.dtype} {img.shape}")
    try:
        ok, encoded = cv2.imencode(p.suffix or ".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    except cv2.error:
        ok = False
    if not ok:
        raise InputError(f"{p}: cannot write a picture with this suffix (use .png or .jpg)")
    with atomic_path(p) as tmp:
        tmp.write_bytes(encoded.tobytes())
    return p
