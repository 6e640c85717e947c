"""Read RGB frames from an image, a folder of images, a video file or a camera.

A *source* is one of
- an image file (``.jpg .jpeg .png .bmp .webp .tif .tiff``): one frame;
- a folder: every image file in it (not recursive), sorted by name, non-image files ignored;
- any other file: decoded as a video with OpenCV (FFmpeg backend);
- a camera index, as an ``int`` or a digit string such as ``"0"``.

Every frame is RGB ``uint8`` of shape (H, W, 3), whatever the file stores (grey, BGR, alpha, 16-bit).
"""
from __future__ import annotations

import math
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from handsyn.capture.quiet import native_stderr_silenced
from handsyn.errors import InputError

__all__ = ["Frame", "IMAGE_EXTENSIONS", "VIDEO_EXTENSIONS", "SourceKind", "source_kind", "source_name", "iter_frames",
           "frame_count", "source_fps", "read_image", "list_images"]

IMAGE_EXTENSIONS: frozenset[str] = frozenset({".jpg", ".jpeg", ".png", ".bmp", ".webp", ".tif", ".tiff"})
VIDEO_EXTENSIONS: frozenset[str] = frozenset({".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg"})
"""The suffixes taken for videos where a file's kind must be known before it is opened (a folder of videos, an
input that may be a video or a table). :func:`source_kind` itself decodes any non-image file as a video."""
SourceKind = str  # "image" | "folder" | "video" | "camera"
Source = str | os.PathLike[str] | int


@dataclass(frozen=True, eq=False)
class Frame:
    """One decoded frame.

    Attributes
    ----------
    index : int
        Position in the source, from 0.
    timestamp_ms : float
        Presentation time in milliseconds (NaN for still images without a frame rate).
    rgb : ndarray, shape (H, W, 3), uint8
        The picture, RGB channel order.
    source : str
        Where this frame came from: the image file (also for each image of a folder), the video path or
        ``camera:N``.
    """

    index: int
    timestamp_ms: float
    rgb: np.ndarray = field(repr=False)
    source: str = ""


def _camera_index(source: Source) -> int | None:
    if isinstance(source, bool):
        return None
    if isinstance(source, int):
        return source
    if isinstance(source, str) and source.strip().isdigit():
        return int(source.strip())
    return None


def source_kind(source: Source) -> SourceKind:
    """Classify a source as ``"image"``, ``"folder"``, ``"video"`` or ``"camera"``.

    Raises
    ------
    InputError
        A path that does not exist.
    """
    if _camera_index(source) is not None:
        return "camera"
    p = Path(source)
    if not p.exists():
        raise InputError(f"{p}: no such file or folder (expected an image, a folder of images, a video or a"
                         " camera index)")
    if p.is_dir():
        return "folder"
    return "image" if p.suffix.lower() in IMAGE_EXTENSIONS else "video"


def source_name(source: Source) -> str:
    """The ``source`` string stored in records: the path as given, or ``camera:N``."""
    cam = _camera_index(source)
    return f"camera:{cam}" if cam is not None else str(source)


def _to_rgb_uint8(img: np.ndarray, name: str) -> np.ndarray:
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    elif img.dtype != np.uint8:
        raise InputError(f"{name}: unsupported pixel type {img.dtype} (expected 8- or 16-bit)")
    if img.ndim == 2:
        return cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)
    if img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def read_image(path: str | os.PathLike[str]) -> np.ndarray:
    """Read an image file as RGB uint8, shape (H, W, 3); EXIF orientation applied.

    Raises
    ------
    InputError
        Missing file, or a file OpenCV cannot decode as an image.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: image file not found")
    # imdecode on the bytes also works for non-ASCII paths, where cv2.imread fails on some platforms;
    # IMREAD_COLOR gives 8-bit BGR from grey, alpha and 16-bit files and applies the EXIF orientation
    buf = np.fromfile(p, dtype=np.uint8)
    img = cv2.imdecode(buf, cv2.IMREAD_COLOR) if buf.size else None
    if img is None:
        raise InputError(f"{p}: cannot read image (not a picture format OpenCV can decode, or the file is damaged)")
    return _to_rgb_uint8(img, str(p))


def list_images(folder: str | os.PathLike[str]) -> list[Path]:
    """Image files directly inside ``folder``, sorted by name (hidden files skipped)."""
    p = Path(folder)
    return sorted((f for f in p.iterdir() if f.is_file() and f.suffix.lower() in IMAGE_EXTENSIONS
                   and not f.name.startswith(".")), key=lambda f: f.name)


def _open_video(path: Path) -> cv2.VideoCapture:
    with native_stderr_silenced():  # FFmpeg's own complaint would precede our one-line error
        cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        cap.release()
        raise InputError(f"{path}: cannot open as a video (not a video format OpenCV/FFmpeg can decode, or the"
                         " file is damaged)")
    return cap


def _iter_video(path: Path) -> Iterator[Frame]:
    cap = _open_video(path)
    try:
        fps = cap.get(cv2.CAP_PROP_FPS)
        fps = fps if fps and math.isfinite(fps) and 0 < fps < 1000 else 0.0
        index, last_t = 0, -math.inf
        while True:
            ok, bgr = cap.read()
            if not ok or bgr is None:
                break
            t = cap.get(cv2.CAP_PROP_POS_MSEC)  # after read(): the presentation time of this frame
            if not (math.isfinite(t) and t > last_t):
                t = index * 1000.0 / fps if fps else (last_t + 1.0 if index else 0.0)
                if t <= last_t:  # container and frame-rate clocks disagree; keep time moving forward
                    t = last_t + 1.0
            last_t = t
            yield Frame(index, float(t), _to_rgb_uint8(bgr, str(path)), str(path))
            index += 1
        if index == 0:
            raise InputError(f"{path}: no frame could be decoded (empty or damaged video)")
    finally:
        cap.release()


def _iter_camera(cam: int) -> Iterator[Frame]:
    with native_stderr_silenced():  # OpenCV tries every backend and logs each failure to fd 2
        cap = cv2.VideoCapture(cam)
    if not cap.isOpened():
        cap.release()
        raise InputError(f"camera {cam}: cannot open (no camera at this index, or no permission to use it)")
    try:
        t0 = time.monotonic()
        index = 0
        while True:
            ok, bgr = cap.read()
            if not ok or bgr is None:
                if index == 0:
                    raise InputError(f"camera {cam}: opened but delivered no frame")
                break
            yield Frame(index, (time.monotonic() - t0) * 1000.0, _to_rgb_uint8(bgr, f"camera {cam}"),
                        f"camera:{cam}")
            index += 1
    finally:
        cap.release()


def iter_frames(source: Source, fps: float | None = None) -> Iterator[Frame]:
    """Yield the frames of a source in order.

    Parameters
    ----------
    source : path-like or int
        Image, folder of images, video file or camera index (see module docstring).
    fps : float, optional
        Frame rate to give still images timestamps (``index * 1000 / fps``); without it they are NaN. Ignored
        for videos and cameras, which carry their own time.

    Yields
    ------
    Frame
        Timestamps strictly increase for videos and cameras.

    Raises
    ------
    InputError
        Missing path, empty folder, undecodable image or video, camera that cannot be opened.
    """
    if fps is not None and not (math.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a positive number, got {fps}")
    kind = source_kind(source)
    if kind == "camera":
        yield from _iter_camera(_camera_index(source))  # type: ignore[arg-type]
        return
    p = Path(source)
    if kind == "video":
        yield from _iter_video(p)
        return

    def still_time(i: int) -> float:
        return i * 1000.0 / fps if fps else math.nan

    if kind == "image":
        yield Frame(0, still_time(0), read_image(p), str(p))
        return
    files = list_images(p)
    if not files:
        raise InputError(f"{p}: folder has no image files ({', '.join(sorted(IMAGE_EXTENSIONS))})")
    for i, f in enumerate(files):
        yield Frame(i, still_time(i), read_image(f), str(f))


def frame_count(source: Source) -> int | None:
    """Number of frames: 1 for an image, the image count of a folder, the container's count for a video
    (None when unknown), None for a camera."""
    kind = source_kind(source)
    if kind == "camera":
        return None
    if kind == "image":
        return 1
    if kind == "folder":
        return len(list_images(source))  # type: ignore[arg-type]
    cap = _open_video(Path(source))
    try:
        n = cap.get(cv2.CAP_PROP_FRAME_COUNT)
    finally:
        cap.release()
    return int(n) if n and math.isfinite(n) and n > 0 else None


def source_fps(source: Source) -> float | None:
    """Frame rate stored in a video file; None for images, folders, cameras and videos without one."""
    if source_kind(source) != "video":
        return None
    cap = _open_video(Path(source))
    try:
        fps = cap.get(cv2.CAP_PROP_FPS)
    finally:
        cap.release()
    return float(fps) if fps and math.isfinite(fps) and 0 < fps < 1000 else None
