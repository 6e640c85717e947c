"""Two pictures side by side at one height (the person's frame | the robot hand mimicking it)."""
from __future__ import annotations

import cv2
import numpy as np

__all__ = ["compose_side_by_side"]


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
