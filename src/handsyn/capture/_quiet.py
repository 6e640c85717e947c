"""Silence native (C/C++) log lines written straight to file descriptor 2."""
from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

__all__ = ["native_stderr_silenced"]


@contextlib.contextmanager
def native_stderr_silenced(active: bool = True) -> Iterator[None]:
    """Send file descriptor 2 to /dev/null for the duration (Python's own ``sys.stderr`` is flushed first).

    MediaPipe's C++ code logs through absl before ``absl::InitializeLog`` (``W0000 ... inference_feedback_manager``,
    ``INFO: Created TensorFlow Lite XNNPACK delegate``) and OpenCV's FFmpeg logs ``moov atom not found`` straight
    to fd 2, ignoring ``GLOG_minloglevel``; those lines would bury a command's one-line error or summary. Only the
    calls known to log (building the graph, the first frames, opening a video) are wrapped.
    """
    if not active:
        yield
        return
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 2)
        finally:
            os.close(devnull)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
