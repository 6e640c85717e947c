"""Silence native (C/C++) log lines written straight to file descriptor 2."""
from __future__ import annotations

import contextlib
import os
import sys
import threading
from collections.abc import Iterator

__all__ = ["native_stderr_silenced"]

# fd 2 is one per process: the silenced windows of all threads are merged into one. The first thread in saves the
# real stderr and points fd 2 at /dev/null, the last one out restores it. (Saving and restoring per call, a
# thread that entered while another held the window saved /dev/null as "the real stderr": the first one out
# un-silenced the second one's MediaPipe start-up, and the second one out left fd 2 on /dev/null for good.)
_lock = threading.Lock()
_depth = 0
_saved_fd: int | None = None


@contextlib.contextmanager
def native_stderr_silenced(active: bool = True) -> Iterator[None]:
    """Send file descriptor 2 to /dev/null for the duration (Python's own ``sys.stderr`` is flushed first).

    MediaPipe's C++ code logs through absl before ``absl::InitializeLog`` (``W0000 ... inference_feedback_manager``,
    ``INFO: Created TensorFlow Lite XNNPACK delegate``) and OpenCV's FFmpeg logs ``moov atom not found`` straight
    to fd 2, ignoring ``GLOG_minloglevel``; those lines would bury a command's one-line error or summary. Only the
    calls known to log (building the graph, the first frames, opening a video) are wrapped. Safe to use from
    several threads at once (the live loop opens the video in one thread while it builds the landmarker in
    another): fd 2 stays silenced until the last window closes.
    """
    if not active:
        yield
        return
    _enter()
    try:
        yield
    finally:
        _leave()


def _enter() -> None:
    global _depth, _saved_fd
    with _lock:
        if _depth == 0:
            sys.stderr.flush()
            saved = os.dup(2)
            devnull = os.open(os.devnull, os.O_WRONLY)
            try:
                os.dup2(devnull, 2)
            except OSError:
                os.close(saved)
                raise
            finally:
                os.close(devnull)
            _saved_fd = saved
        _depth += 1


def _leave() -> None:
    global _depth, _saved_fd
    with _lock:
        _depth -= 1
        if _depth == 0 and _saved_fd is not None:
            saved, _saved_fd = _saved_fd, None
            try:
                os.dup2(saved, 2)
            finally:
                os.close(saved)
