"""Landmarks of a folder of images on every core: one MediaPipe landmarker per worker process, same table.

A folder runs in IMAGE mode, where every image is detected on its own (no tracking state), so the images can be
split into contiguous chunks, detected by separate processes and put back in order: the table is the one
:func:`~handsyn.capture.detect_landmarks` writes in one process, row for row. A video is tracked frame after
frame (VIDEO mode), so one video stays in one process; images, videos and cameras go to
:func:`~handsyn.capture.detect_landmarks` unchanged.
"""
from __future__ import annotations

import math
import multiprocessing
import os
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pandas as pd

from handsyn.capture.detector import CaptureSummary, HandLandmarkDetector, detect_landmarks
from handsyn.capture.frames import list_images, read_image, source_kind, source_name
from handsyn.capture.observation import HandObservation
from handsyn.capture.table import observations_to_table
from handsyn.errors import InputError, NoHandError

__all__ = ["default_workers", "detect_landmarks_parallel", "MIN_IMAGES_PER_WORKER"]

MIN_IMAGES_PER_WORKER = 16
"""Fewer images than this per worker are not worth a process start (MediaPipe loads in about a second)."""

_detector: HandLandmarkDetector | None = None   # one per worker process


def default_workers() -> int:
    """The cores this process may run on (``os.sched_getaffinity`` where available, else ``os.cpu_count``)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not on Linux
        return max(os.cpu_count() or 1, 1)


def _start_worker(model_path: str | None, num_hands: int, min_detection_confidence: float) -> None:
    global _detector
    _detector = HandLandmarkDetector(model_path, num_hands=num_hands, mode="image",
                                     min_detection_confidence=min_detection_confidence)


def _detect_chunk(start: int, files: Sequence[str], fps: float | None, name: str) -> list[list[HandObservation]]:
    """Hands of images ``files`` whose frame indices start at ``start`` (as :func:`iter_frames` numbers them)."""
    assert _detector is not None, "worker not initialised"
    out = []
    for i, f in enumerate(files, start):
        t = i * 1000.0 / fps if fps else math.nan
        try:
            out.append(_detector.detect(read_image(f), timestamp_ms=t, frame=i, source=f or name))
        except (RuntimeError, ValueError) as exc:
            raise InputError(f"{f}: frame {i}: MediaPipe failed ({exc})") from exc
    return out


def detect_landmarks_parallel(source: str | os.PathLike[str] | int, workers: int | None = None,
                              model_path: str | os.PathLike[str] | None = None, num_hands: int = 2,
                              progress: bool = False, *, fps: float | None = None, max_frames: int | None = None,
                              require_hand: bool = False, min_detection_confidence: float = 0.5,
                              min_per_worker: int = MIN_IMAGES_PER_WORKER) -> tuple[pd.DataFrame, CaptureSummary]:
    """:func:`~handsyn.capture.detect_landmarks` with a folder of images spread over worker processes.

    Parameters
    ----------
    source, model_path, num_hands, progress, fps, max_frames, require_hand, min_detection_confidence
        As :func:`~handsyn.capture.detect_landmarks`.
    workers : int, optional
        Processes (default :func:`default_workers`); fewer are started when the folder has fewer than
        ``min_per_worker`` images per worker, and 1 runs in this process.
    min_per_worker : int
        Images per worker below which fewer workers are started.

    Returns
    -------
    table : DataFrame
        Identical to the one-process table (same rows, same order, same values).
    summary : CaptureSummary
    """
    n_workers = default_workers() if workers is None else int(workers)
    if n_workers < 1:
        raise InputError(f"workers must be at least 1, got {workers}")
    if max_frames is not None and max_frames < 1:
        raise InputError(f"max_frames must be >= 1, got {max_frames}")
    if fps is not None and not (math.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a positive number, got {fps}")
    kind = source_kind(source)
    files = [str(f) for f in list_images(source)] if kind == "folder" else []  # type: ignore[arg-type]
    if max_frames is not None:
        files = files[:max_frames]
    n_workers = min(n_workers, len(files) // max(int(min_per_worker), 1))
    if kind != "folder" or n_workers <= 1:
        return detect_landmarks(source, model_path=model_path, num_hands=num_hands, progress=progress, fps=fps,
                                max_frames=max_frames, require_hand=require_hand,
                                min_detection_confidence=min_detection_confidence)
    name = source_name(source)
    # a few chunks per worker balance uneven images; contiguous, so the table is put back in order
    size = max(1, math.ceil(len(files) / (4 * n_workers)))
    starts = list(range(0, len(files), size))
    model = None if model_path is None else str(model_path)
    t0 = time.perf_counter()
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(files), unit="frame", desc=Path(name).name, leave=False, dynamic_ncols=True,
                   disable=None)  # None: off when stderr is no terminal
    frames: list[list[HandObservation]] = []
    # spawn: a fresh interpreter per worker (MediaPipe's threads do not survive fork)
    ctx = multiprocessing.get_context("spawn")
    try:
        with ProcessPoolExecutor(n_workers, mp_context=ctx, initializer=_start_worker,
                                 initargs=(model, num_hands, min_detection_confidence)) as pool:
            futures = [pool.submit(_detect_chunk, s, files[s:s + size], fps, name) for s in starts]
            for fut in futures:              # in order: the table is the one-process table
                part = fut.result()
                frames.extend(part)
                if bar is not None:
                    bar.update(len(part))
    finally:
        if bar is not None:
            bar.close()
    seconds = time.perf_counter() - t0
    observations = [h for hands in frames for h in hands]
    n_with = sum(bool(h) for h in frames)
    summary = CaptureSummary(source=name, kind=kind, mode="image", frames=len(frames), frames_with_hand=n_with,
                             hands=len(observations), seconds=seconds,
                             fps=len(frames) / seconds if seconds > 0 else 0.0, source_fps=None)
    if require_hand and not observations:
        raise NoHandError(f"no hand found in any of the {len(frames)} frame(s) of {name}")
    return observations_to_table(observations), summary
