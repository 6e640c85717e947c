"""Draw hand landmarks, bones and labels on RGB images with OpenCV."""
from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from handsyn.errors import InputError
from handsyn.hand_topology import FINGER_CHAINS, HAND_CONNECTIONS
from handsyn.landmark_checks import check_landmarks

__all__ = ["FINGER_COLORS", "PALM_COLOR", "draw_hand", "draw_caption", "landmarks_to_pixels"]

RGB = tuple[int, int, int]
# one colour per digit (RGB), palm bones in white: tells fingers apart at a glance, also for colour-blind viewers
FINGER_COLORS: dict[str, RGB] = {
    "thumb": (255, 193, 7), "index": (0, 200, 83), "middle": (0, 176, 255), "ring": (233, 30, 99),
    "pinky": (156, 39, 176),
}
PALM_COLOR: RGB = (255, 255, 255)
_LANDMARK_DIGIT = {i: f for f, chain in FINGER_CHAINS.items() for i in chain[1:]}


def _check_image(rgb: np.ndarray) -> np.ndarray:
    img = np.asarray(rgb)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"image must be RGB uint8 of shape (H, W, 3), got {img.dtype} {img.shape}")
    return img


def landmarks_to_pixels(landmarks: np.ndarray, width: int, height: int, normalized: bool = True) -> np.ndarray:
    """Landmark x, y as pixel coordinates.

    Parameters
    ----------
    landmarks : ndarray, shape (21, 2|3)
        Image-normalised (x, y in 0..1) when ``normalized``, else already in pixels.
    width, height : int
        Image size in pixels.

    Returns
    -------
    ndarray, shape (21, 2), float
    """
    lm = check_landmarks(landmarks, lead=None)
    xy = lm[:, :2]
    return xy * np.array([width, height], dtype=float) if normalized else xy.copy()


def _bone_color(a: int, b: int) -> RGB:
    # phalanges (and the thumb's metacarpal 0-1) take the digit's colour; wrist-MCP and MCP-MCP bones are palm
    da, db = _LANDMARK_DIGIT.get(a), _LANDMARK_DIGIT.get(b)
    if db is not None and (da == db or (a == 0 and db == "thumb")):
        return FINGER_COLORS[db]
    return PALM_COLOR


def _put_label(img: np.ndarray, text: str, anchor: tuple[int, int], scale: float, color: RGB) -> None:
    font = cv2.FONT_HERSHEY_SIMPLEX
    thick = max(1, int(round(scale * 2)))
    (tw, th), base = cv2.getTextSize(text, font, scale, thick)
    h, w = img.shape[:2]
    pad = max(2, int(round(4 * scale)))
    x = int(np.clip(anchor[0] - tw // 2, 0, max(0, w - tw - 2 * pad)))
    y = int(np.clip(anchor[1], th + 2 * pad, h - 1))
    cv2.rectangle(img, (x, y - th - 2 * pad), (x + tw + 2 * pad, y + base), (0, 0, 0), -1)
    cv2.putText(img, text, (x + pad, y - pad), font, scale, color, thick, cv2.LINE_AA)


def draw_hand(rgb: np.ndarray, landmarks: np.ndarray, label: str | None = None, *, normalized: bool = True,
              color: RGB | None = None, thickness: int | None = None, copy: bool = True) -> np.ndarray:
    """Draw one hand: its 21 bones (:data:`HAND_CONNECTIONS`), joints and an optional label above it.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3), uint8
        RGB image.
    landmarks : ndarray, shape (21, 2|3)
        Image-normalised landmarks (MediaPipe ``x, y``); pixels when ``normalized=False``. A hand with any
        non-finite coordinate is not drawn (the image is returned unchanged).
    label : str, optional
        Text drawn in a black box above the hand (e.g. ``"Right: V"``).
    color : (r, g, b), optional
        One colour for all bones; default colours each digit (:data:`FINGER_COLORS`).
    thickness : int, optional
        Bone width in pixels; default scales with the image (about 0.5 % of its diagonal).
    copy : bool
        Draw on a copy (default) or in place.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        The annotated image.
    """
    img = _check_image(rgb)
    img = img.copy() if copy else img
    if not img.flags.c_contiguous:
        raise InputError("draw_hand(copy=False) needs a C-contiguous image")
    h, w = img.shape[:2]
    px = landmarks_to_pixels(landmarks, w, h, normalized)
    if not np.isfinite(px).all():
        return img
    diag = float(np.hypot(w, h))
    t = thickness if thickness is not None else max(1, int(round(diag / 250)))
    pts = np.round(px).astype(np.int32)
    for a, b in HAND_CONNECTIONS:
        c = color or _bone_color(a, b)
        cv2.line(img, tuple(int(v) for v in pts[a]), tuple(int(v) for v in pts[b]), c, t, cv2.LINE_AA)
    r = max(2, int(round(t * 1.4)))
    for i, p in enumerate(pts):
        c = color or (FINGER_COLORS[_LANDMARK_DIGIT[i]] if i in _LANDMARK_DIGIT else PALM_COLOR)
        cv2.circle(img, (int(p[0]), int(p[1])), r, (0, 0, 0), -1, cv2.LINE_AA)
        cv2.circle(img, (int(p[0]), int(p[1])), max(1, r - 1), c, -1, cv2.LINE_AA)
    if label:
        scale = max(0.4, diag / 1400)
        top = int(pts[:, 1].min()) - 2 * r
        _put_label(img, label, (int(pts[:, 0].mean()), top), scale, (255, 255, 255))
    return img


def draw_caption(rgb: np.ndarray, lines: str | Sequence[str], *, copy: bool = True) -> np.ndarray:
    """Write one or more lines of text in the top-left corner on a dark band.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3), uint8
    lines : str or sequence of str

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
    """
    img = _check_image(rgb)
    img = img.copy() if copy else img
    texts = [lines] if isinstance(lines, str) else list(lines)
    h, w = img.shape[:2]
    scale = max(0.4, float(np.hypot(w, h)) / 1600)
    thick = max(1, int(round(scale * 2)))
    font = cv2.FONT_HERSHEY_SIMPLEX
    y = 0
    for text in texts:
        (tw, th), base = cv2.getTextSize(text, font, scale, thick)
        pad = max(3, int(round(5 * scale)))
        band = img[y:y + th + base + 2 * pad, :min(w, tw + 2 * pad)]
        band[:] = (band * 0.35).astype(np.uint8)  # darken, keep the picture visible
        cv2.putText(img, text, (pad, y + pad + th), font, scale, (255, 255, 255), thick, cv2.LINE_AA)
        y += th + base + 2 * pad
    return img
