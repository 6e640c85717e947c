"""One detected hand in one frame: the record every capture path produces."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from handsyn.errors import InputError
from handsyn.landmark_checks import check_landmarks

__all__ = ["HandObservation", "HANDEDNESS_LABELS"]

HANDEDNESS_LABELS: tuple[str, str] = ("Left", "Right")


def _frozen_array(a: object, name: str) -> np.ndarray:
    # a private copy, so the record cannot change under the caller
    arr = check_landmarks(np.array(a, dtype=float), name=f"HandObservation.{name}", dims=(3,), lead=None)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class HandObservation:
    """A hand found by the landmark detector.

    Attributes
    ----------
    source : str
        Where the frame came from (file path or ``camera:N``).
    frame : int
        Frame index within the source (0 for a single image; position in sorted order for a folder).
    timestamp_ms : float
        Presentation time of the frame in milliseconds (video: from the container; camera: since capture
        start; still images: NaN unless a frame rate was given).
    hand : int
        Index of the hand within the frame (0, 1, ... in MediaPipe's output order).
    handedness : str
        ``"Left"`` or ``"Right"``: the subject's own hand, as MediaPipe's Tasks API labels an unmirrored image.
    handedness_score : float
        MediaPipe's confidence in ``handedness``, 0..1.
    landmarks : ndarray, shape (21, 3)
        Image landmarks: x, y normalised by image width and height (0..1 inside the image, y down), z relative
        depth with the wrist at 0, about the scale of x (smaller = nearer the camera).
    world_landmarks : ndarray, shape (21, 3)
        Landmarks in metres, origin at the hand's approximate geometric centre, axes roughly those of the
        image (x right, y down, z depth).
    image_width, image_height : int
        Frame size in pixels.

    Arrays are read-only copies; records compare by identity (``eq=False``) because they hold arrays.
    """

    source: str
    frame: int
    timestamp_ms: float
    hand: int
    handedness: str
    handedness_score: float
    landmarks: np.ndarray = field(repr=False)
    world_landmarks: np.ndarray = field(repr=False)
    image_width: int
    image_height: int

    def __post_init__(self) -> None:
        if self.handedness not in HANDEDNESS_LABELS:
            raise InputError(f"HandObservation.handedness must be 'Left' or 'Right', got {self.handedness!r}")
        object.__setattr__(self, "landmarks", _frozen_array(self.landmarks, "landmarks"))
        object.__setattr__(self, "world_landmarks", _frozen_array(self.world_landmarks, "world_landmarks"))
        object.__setattr__(self, "timestamp_ms", float(self.timestamp_ms))
        object.__setattr__(self, "handedness_score", float(self.handedness_score))
        if self.image_width <= 0 or self.image_height <= 0:
            raise InputError(f"HandObservation image size must be positive, got {self.image_width}x{self.image_height}")

    @property
    def pixel_landmarks(self) -> np.ndarray:
        """Image landmarks in pixels, shape (21, 2) (x right, y down)."""
        return self.landmarks[:, :2] * np.array([self.image_width, self.image_height], dtype=float)

    @property
    def has_timestamp(self) -> bool:
        """Whether the frame carries a real time (False for still images without a frame rate)."""
        return not math.isnan(self.timestamp_ms)
