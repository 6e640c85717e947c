"""MediaPipe hand landmark detection (Tasks API, ``mediapipe.tasks.python.vision.HandLandmarker``).

IMAGE mode treats every frame on its own (palm detection each time): right for photos and folders of unrelated
images. VIDEO mode tracks hands from frame to frame (palm detection only when tracking is lost), which is faster
and steadier on videos and cameras; it needs strictly increasing integer-millisecond timestamps.

The landmarker holds native resources: use :class:`HandLandmarkDetector` as a context manager (or call
:meth:`~HandLandmarkDetector.close`). MediaPipe 0.10.33 prints a ``TypeError`` from ``__del__`` at interpreter
exit for a landmarker that was never closed.
"""
from __future__ import annotations

import contextlib
import logging
import math
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import numpy as np
import pandas as pd

from handsyn.capture.quiet import native_stderr_silenced
from handsyn.capture.frames import Frame, frame_count, iter_frames, source_fps, source_kind, source_name
from handsyn.capture.landmarker_models import resolve_model_path
from handsyn.capture.observation import HandObservation
from handsyn.capture.table import observations_to_table
from handsyn.errors import InputError, NoHandError

__all__ = ["HandLandmarkDetector", "CaptureSummary", "detect_landmarks", "RUNNING_MODES"]

RUNNING_MODES = ("image", "video")
_log = logging.getLogger(__name__)
_NOISY_FIRST_CALLS = 3  # MediaPipe logs its start-up warnings on the first detections only


def _check_unit(name: str, value: float) -> float:
    v = float(value)
    if not (0.0 <= v <= 1.0):
        raise InputError(f"{name} must be between 0 and 1, got {value}")
    return v


class HandLandmarkDetector:
    """Find up to ``num_hands`` hands in RGB frames and return 21 image and world landmarks for each.

    Parameters
    ----------
    model_path : path-like, optional
        ``hand_landmarker.task``; resolved and checksum-verified by :func:`resolve_model_path`.
    num_hands : int
        Maximum number of hands per frame (>= 1).
    mode : {"image", "video"}
        ``"image"`` for independent pictures, ``"video"`` for consecutive frames (tracking).
    min_detection_confidence : float
        Palm detector score threshold, 0..1.
    min_presence_confidence : float
        Hand presence score threshold of the landmark model, 0..1.
    min_tracking_confidence : float
        VIDEO mode: below this the hand is re-detected instead of tracked, 0..1.
    quiet : bool
        Hide MediaPipe's native start-up log lines (written to file descriptor 2) while the landmarker is
        built and on its first frames.

    Examples
    --------
    >>> with HandLandmarkDetector(mode="image") as det:                      # doctest: +SKIP
    ...     hands = det.detect(rgb, frame=0, source="photo.jpg")
    """

    def __init__(self, model_path: str | os.PathLike[str] | None = None, num_hands: int = 2, mode: str = "image",
                 min_detection_confidence: float = 0.5, min_presence_confidence: float = 0.5,
                 min_tracking_confidence: float = 0.5, quiet: bool = True) -> None:
        if mode not in RUNNING_MODES:
            raise InputError(f"mode must be one of {', '.join(RUNNING_MODES)}, got {mode!r}")
        if isinstance(num_hands, bool) or not isinstance(num_hands, (int, np.integer)) or num_hands < 1:
            raise InputError(f"num_hands must be a positive integer, got {num_hands!r}")
        self.model_path = resolve_model_path(model_path)
        self.num_hands = int(num_hands)
        self.mode = mode
        self.min_detection_confidence = _check_unit("min_detection_confidence", min_detection_confidence)
        self.min_presence_confidence = _check_unit("min_presence_confidence", min_presence_confidence)
        self.min_tracking_confidence = _check_unit("min_tracking_confidence", min_tracking_confidence)
        self.quiet = bool(quiet)
        self._last_ts = -1  # last integer timestamp given to MediaPipe (VIDEO mode)
        self._n_detect = 0
        self._landmarker = None
        import mediapipe as mp  # heavy import kept out of `import handsyn.capture`
        from mediapipe.tasks.python import BaseOptions, vision
        self._mp = mp
        options = vision.HandLandmarkerOptions(
            base_options=BaseOptions(model_asset_path=str(self.model_path)),
            running_mode=vision.RunningMode.IMAGE if mode == "image" else vision.RunningMode.VIDEO,
            num_hands=self.num_hands,
            min_hand_detection_confidence=self.min_detection_confidence,
            min_hand_presence_confidence=self.min_presence_confidence,
            min_tracking_confidence=self.min_tracking_confidence)
        with native_stderr_silenced(self.quiet):
            self._landmarker = vision.HandLandmarker.create_from_options(options)

    # context manager -------------------------------------------------------------------------------------
    def __enter__(self) -> HandLandmarkDetector:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        """Release the native landmarker (idempotent)."""
        lm, self._landmarker = self._landmarker, None
        if lm is not None:
            lm.close()

    def __del__(self) -> None:  # safety net only; rely on the context manager
        with contextlib.suppress(Exception):
            self.close()

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has been called."""
        return self._landmarker is None

    # detection -------------------------------------------------------------------------------------------
    def _mp_image(self, rgb: np.ndarray):  # -> mediapipe.Image
        arr = np.asarray(rgb)
        if arr.dtype != np.uint8:
            raise InputError(f"frame must be uint8 RGB, got dtype {arr.dtype}")
        if arr.ndim != 3 or arr.shape[2] not in (3, 4) or arr.shape[0] < 1 or arr.shape[1] < 1:
            raise InputError(f"frame must have shape (H, W, 3) RGB or (H, W, 4) RGBA, got {arr.shape}")
        fmt = self._mp.ImageFormat.SRGB if arr.shape[2] == 3 else self._mp.ImageFormat.SRGBA
        return self._mp.Image(image_format=fmt, data=np.ascontiguousarray(arr))

    def _video_timestamp(self, timestamp_ms: float | None) -> int:
        if timestamp_ms is None or not math.isfinite(timestamp_ms):
            ts = self._last_ts + 1
        else:
            ts = int(round(timestamp_ms))
        # MediaPipe refuses a timestamp that is not strictly greater than the previous one (e.g. two frames
        # within the same millisecond, or a camera clock hiccup); nudging forward keeps tracking alive
        ts = max(ts, self._last_ts + 1)
        self._last_ts = ts
        return ts

    def detect(self, rgb: np.ndarray, timestamp_ms: float | None = None, frame: int = 0,
               source: str = "") -> list[HandObservation]:
        """Detect hands in one frame.

        Parameters
        ----------
        rgb : ndarray, shape (H, W, 3), uint8
            RGB picture (RGBA accepted).
        timestamp_ms : float, optional
            Frame time in ms. VIDEO mode needs increasing times: missing or non-increasing ones are moved to
            1 ms after the previous frame. Stored in the records as given (NaN when None).
        frame : int
            Frame index stored in the records.
        source : str
            Source name stored in the records.

        Returns
        -------
        list of HandObservation
            One per hand found, in MediaPipe's order; empty when there is none.
        """
        if self._landmarker is None:
            raise InputError("HandLandmarkDetector is closed")
        image = self._mp_image(rgb)
        h, w = image.height, image.width
        with native_stderr_silenced(self.quiet and self._n_detect < _NOISY_FIRST_CALLS):
            if self.mode == "image":
                result = self._landmarker.detect(image)
            else:
                result = self._landmarker.detect_for_video(image, self._video_timestamp(timestamp_ms))
        self._n_detect += 1
        ts = math.nan if timestamp_ms is None else float(timestamp_ms)
        out = []
        for k, (cats, lms, wlms) in enumerate(zip(result.handedness, result.hand_landmarks,
                                                 result.hand_world_landmarks)):
            best = max(cats, key=lambda c: c.score)
            out.append(HandObservation(
                source=source, frame=int(frame), timestamp_ms=ts, hand=k,
                handedness=best.category_name, handedness_score=float(best.score),
                landmarks=np.array([[p.x, p.y, p.z] for p in lms], dtype=float),
                world_landmarks=np.array([[p.x, p.y, p.z] for p in wlms], dtype=float),
                image_width=int(w), image_height=int(h)))
        return out

    def detect_frames(self, frames: Iterable[Frame], source: str = "") -> list[list[HandObservation]]:
        """Detect hands in each :class:`~handsyn.capture.frames.Frame`; one list of hands per frame."""
        return [self.detect(f.rgb, timestamp_ms=f.timestamp_ms, frame=f.index, source=source or f.source)
                for f in frames]

    def __repr__(self) -> str:
        return (f"HandLandmarkDetector(model_path={str(self.model_path)!r}, num_hands={self.num_hands},"
                f" mode={self.mode!r}{', closed' if self.closed else ''})")


@dataclass(frozen=True)
class CaptureSummary:
    """What :func:`detect_landmarks` saw.

    Attributes
    ----------
    source : str
        The source name.
    kind : str
        ``"image"``, ``"folder"``, ``"video"`` or ``"camera"``.
    mode : str
        MediaPipe running mode used (``"image"`` or ``"video"``).
    frames : int
        Frames read.
    frames_with_hand : int
        Frames with at least one hand.
    hands : int
        Hands found in all (rows of the table).
    seconds : float
        Wall time of reading + detection.
    fps : float
        Processing speed, frames per second of wall time.
    source_fps : float or None
        Frame rate stored in the video (None for images, folders, cameras).
    frames_skipped : int
        Camera frames MediaPipe rejected; a live capture skips them instead of stopping (counted in ``frames``).
    """

    source: str
    kind: str
    mode: str
    frames: int
    frames_with_hand: int
    hands: int
    seconds: float
    fps: float
    source_fps: float | None = None
    frames_skipped: int = 0

    @property
    def hand_fraction(self) -> float:
        """Fraction of frames with a hand (0 when no frame was read)."""
        return self.frames_with_hand / self.frames if self.frames else 0.0

    def describe(self) -> str:
        """One line for people: frames, frames with a hand, hands, processing speed."""
        rate = f", video {self.source_fps:g} fps" if self.source_fps else ""
        skipped = f", {self.frames_skipped} skipped (MediaPipe error)" if self.frames_skipped else ""
        return (f"{self.frames} frame(s), {self.frames_with_hand} with a hand ({100 * self.hand_fraction:.1f} %),"
                f" {self.hands} hand(s){skipped}; {self.seconds:.1f} s, {self.fps:.1f} frames/s processed{rate}")


def detect_landmarks(source: str | os.PathLike[str] | int, model_path: str | os.PathLike[str] | None = None,
                     num_hands: int = 2, progress: bool = False, *, fps: float | None = None,
                     max_frames: int | None = None, require_hand: bool = False,
                     min_detection_confidence: float = 0.5,
                     on_frame: Callable[[Frame, list[HandObservation]], None] | None = None,
                     ) -> tuple[pd.DataFrame, CaptureSummary]:
    """Detect hands in every frame of a source and return the landmark table.

    Images and folders run in IMAGE mode, videos and cameras in VIDEO mode (tracking).

    Parameters
    ----------
    source : path-like or int
        Image, folder of images, video file or camera index.
    model_path : path-like, optional
        Model file (see :func:`resolve_model_path`).
    num_hands : int
        Maximum hands per frame.
    progress : bool
        Show a tqdm progress bar on stderr (videos, folders and cameras).
    fps : float, optional
        Frame rate giving still images timestamps.
    max_frames : int, optional
        Stop after this many frames (a camera otherwise runs until Ctrl-C, which ends the capture cleanly).
    require_hand : bool
        Raise :class:`NoHandError` when no hand is found in any frame.
    min_detection_confidence : float
        Palm detector score threshold.
    on_frame : callable, optional
        Called as ``on_frame(frame, hands)`` after each frame (for drawing or live display).

    Returns
    -------
    table : DataFrame
        One row per hand per frame with image and world landmarks (see ``handsyn.datasets.landmark_table``).
    summary : CaptureSummary
    """
    if max_frames is not None and max_frames < 1:
        raise InputError(f"max_frames must be >= 1, got {max_frames}")
    kind = source_kind(source)
    name = source_name(source)
    mode = "image" if kind in ("image", "folder") else "video"
    total = frame_count(source)
    if max_frames is not None and total is not None:
        total = min(total, max_frames)
    observations: list[HandObservation] = []
    n_frames = n_with = n_skipped = 0
    t0 = time.perf_counter()
    with HandLandmarkDetector(model_path, num_hands=num_hands, mode=mode,
                              min_detection_confidence=min_detection_confidence) as det:
        frames = iter_frames(source, fps=fps)
        bar = None
        if progress and kind != "image":
            from tqdm import tqdm
            bar = tqdm(total=total, unit="frame", desc=Path(name).name if kind != "camera" else name,
                       leave=False, dynamic_ncols=True, disable=None)  # None: off when stderr is no terminal
        try:
            for fr in frames:
                try:
                    hands = det.detect(fr.rgb, timestamp_ms=fr.timestamp_ms, frame=fr.index,
                                       source=fr.source or name)
                except (RuntimeError, ValueError) as exc:
                    if kind != "camera":
                        raise InputError(f"{fr.source or name}: frame {fr.index}: MediaPipe failed ({exc})") from exc
                    # a live capture must not die on one bad frame: skip it, count it
                    n_skipped += 1
                    _log.warning("%s: frame %d skipped: %s", name, fr.index, exc)
                    hands = []
                observations.extend(hands)
                n_frames += 1
                n_with += bool(hands)
                if on_frame is not None:
                    on_frame(fr, hands)
                if bar is not None:
                    bar.update(1)
                if max_frames is not None and n_frames >= max_frames:
                    break
        except KeyboardInterrupt:
            if kind != "camera":
                raise
            # Ctrl-C is how a live capture is stopped: keep what was recorded
        finally:
            frames.close()
            if bar is not None:
                bar.close()
    seconds = time.perf_counter() - t0
    summary = CaptureSummary(source=name, kind=kind, mode=mode, frames=n_frames, frames_with_hand=n_with,
                             hands=len(observations), seconds=seconds,
                             fps=n_frames / seconds if seconds > 0 else 0.0, source_fps=source_fps(source),
                             frames_skipped=n_skipped)
    if require_hand and not observations:
        where = name if kind == "image" else f"any of the {n_frames} frame(s) of {name}"
        raise NoHandError(f"no hand found in {where}")
    return observations_to_table(observations), summary
