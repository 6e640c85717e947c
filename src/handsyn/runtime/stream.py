"""The core both live loops share: a bounded frame queue, a producer thread, wall-clock pacing, safe detection.

``handsyn run`` (:mod:`handsyn.runtime.loop`) and ``handsyn command-loop`` (:mod:`handsyn.runtime.command_loop`)
read a source in a producer thread into a :class:`FrameQueue` and consume it in another; a live camera keeps only
the newest frames (older ones dropped and counted), a file is paced by its timestamps when a robot lives in wall
time (:class:`Pacer`), and a frame MediaPipe fails on is skipped and counted (:func:`detect_or_skip`).
:class:`ProgressLine` tells the person watching how the run goes while it runs.
"""
from __future__ import annotations

import logging
import math
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, TextIO

from handsyn.capture import Frame, HandLandmarkDetector, HandObservation
from handsyn.errors import HandsynError

__all__ = ["Captured", "FrameQueue", "Producer", "Pacer", "ProgressLine", "detect_or_skip", "DETECTOR_ERRORS"]

log = logging.getLogger(__name__)

# what MediaPipe raises on a corrupt frame: skip it, stay safe
DETECTOR_ERRORS: tuple[type[BaseException], ...] = (HandsynError, RuntimeError, ValueError)


@dataclass(frozen=True, slots=True)
class Captured:
    """An item of a :class:`Producer` with ``stamp=True``: the item and when it left its source.

    Attributes
    ----------
    item : object
        What the source gave (a :class:`~handsyn.capture.Frame`).
    t_ns : int
        :func:`time.monotonic_ns` when the source handed it over (a camera: the read returned; a paced file: the
        frame was due), the start of the capture -> command latency.
    """

    item: Any
    t_ns: int


class FrameQueue:
    """Thread-safe bounded queue between a producer and a consumer.

    Parameters
    ----------
    maxsize : int
        Capacity (at least 1).
    drop : bool
        A full queue discards its oldest item (counted in :attr:`dropped`); otherwise :meth:`put` waits.
    """

    def __init__(self, maxsize: int = 2, drop: bool = True) -> None:
        self.maxsize = max(int(maxsize), 1)
        self.drop = drop
        self.dropped = 0
        self.stop = threading.Event()   # set by the consumer: the producer stops, a waiting put returns
        self._items: deque[Any] = deque()
        self._cond = threading.Condition()
        self._closed = False

    def put(self, item: Any) -> bool:
        """Add an item; returns False (item not added) once :attr:`stop` is set or the queue is closed."""
        with self._cond:
            while not self.drop and len(self._items) >= self.maxsize and not self._ended():
                self._cond.wait(0.05)
            if self._ended():
                return False
            if len(self._items) >= self.maxsize:
                self._items.popleft()
                self.dropped += 1
            self._items.append(item)
            self._cond.notify_all()
            return True

    def _ended(self) -> bool:
        return self._closed or self.stop.is_set()

    def close(self) -> None:
        """End of the stream: :meth:`get` returns what is left, then None."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def cancel(self) -> None:
        """Stop the producer (a waiting :meth:`put` returns False)."""
        self.stop.set()
        with self._cond:
            self._cond.notify_all()

    def get(self, stop: threading.Event | None = None, timeout: float | None = None) -> Any | None:
        """Next item, oldest first; None at the end of the stream, once ``stop`` is set, or after ``timeout`` s."""
        end = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while not self._items and not self._closed:
                if stop is not None and stop.is_set():
                    return None
                left = 0.1 if end is None else min(end - time.monotonic(), 0.1)
                if left <= 0:
                    return None
                self._cond.wait(left)
            if not self._items or (stop is not None and stop.is_set()):
                return None  # closed and drained, or stopped
            item = self._items.popleft()
            self._cond.notify_all()
            return item

    def __len__(self) -> int:
        return len(self._items)


class Pacer:
    """Play a recorded stream no faster than it was filmed: :meth:`wait` sleeps until wall time reaches it."""

    def __init__(self) -> None:
        self._first: tuple[float, float] | None = None  # (wall, stream time) of the first frame, s

    def wait(self, t_s: float) -> None:
        """Sleep until ``t_s`` (stream time, s) is due, counted from the first call (NaN: no wait)."""
        now = time.perf_counter()
        if not math.isfinite(t_s):
            return
        if self._first is None:
            self._first = (now, t_s)
            return
        ahead = (t_s - self._first[1]) - (now - self._first[0])
        if ahead > 0:
            time.sleep(ahead)


class Producer:
    """A daemon thread that pumps ``items`` into ``queue`` and closes it at the end.

    An exception raised by the source ends the stream; it is kept in :attr:`error` for the consumer to surface
    (an interrupted loop may ignore it).

    Parameters
    ----------
    items : iterable
        The source (frames, stream frames); iterated in the thread.
    queue : FrameQueue
    max_items : int, optional
        Stop after this many.
    name : str
        Thread name.
    stamp : bool
        Put each item as :class:`Captured` (the item and the monotonic time it left the source).
    pace : callable, optional
        ``pace(item)`` -> the item's stream time, s: hand each item over no sooner than it is due (a
        :class:`Pacer`), as a camera delivers frames: a file played at its frame rate. With a dropping queue the
        consumer then sees what a camera would give it, the newest frames, stale ones dropped.
    """

    def __init__(self, items: Iterable[Any], queue: FrameQueue, max_items: int | None = None,
                 name: str = "handsyn-frames", stamp: bool = False,
                 pace: Callable[[Any], float] | None = None) -> None:
        self.items = items
        self.queue = queue
        self.max_items = max_items
        self.stamp = stamp
        self.pace = pace
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, name=name, daemon=True)

    def _run(self) -> None:
        pacer = Pacer() if self.pace is not None else None
        try:
            for i, item in enumerate(self.items):
                if self.queue.stop.is_set() or (self.max_items is not None and i >= self.max_items):
                    break
                if pacer is not None and self.pace is not None:
                    pacer.wait(self.pace(item))
                self.queue.put(Captured(item, time.monotonic_ns()) if self.stamp else item)
        except BaseException as exc:  # surfaced by the consumer
            self.error = exc
        finally:
            self.queue.close()

    def start(self) -> Producer:
        self.thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Cancel the queue and wait (up to ``timeout`` s) for the thread."""
        self.queue.cancel()
        if self.thread.is_alive():
            self.thread.join(timeout)


class ProgressLine:
    """A live loop's status on stderr, at most once per ``interval_s``, and its events at once.

    On a terminal the status is one line rewritten in place; otherwise (a pipe, a log file) each status is a plain
    line. :meth:`say` prints an event (``link ... lost``) on a line of its own at once, above the status line.

    Parameters
    ----------
    stream : text file, optional
        Where to write (default: ``sys.stderr`` at construction).
    interval_s : float
        Shortest time between two status lines, s.
    updates : bool
        False (``--quiet``): no status lines, events only.
    tty : bool, optional
        Rewrite one line in place (default: when ``stream`` is a terminal).
    """

    def __init__(self, stream: TextIO | None = None, interval_s: float = 1.0, updates: bool = True,
                 tty: bool | None = None) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.interval_s = float(interval_s)
        self.updates = updates
        if tty is None:
            isatty = getattr(self.stream, "isatty", None)
            tty = bool(isatty()) if callable(isatty) else False
        self.tty = tty
        self._next = time.monotonic() + self.interval_s
        self._drawn = False             # a status line is on the terminal, not yet ended by a newline

    def start(self) -> None:
        """The run starts now: the first status line is due ``interval_s`` from here."""
        self._next = time.monotonic() + self.interval_s

    def due(self) -> bool:
        """True when a status line is due (cheap: call it every frame, build the text only when True)."""
        if not self.updates:
            return False
        now = time.monotonic()
        if now < self._next:
            return False
        self._next = now + self.interval_s
        return True

    def show(self, text: str) -> None:
        """Write the status line ``text``."""
        if self.tty:
            self.stream.write(f"\r{text}\x1b[K")
            self._drawn = True
        else:
            self.stream.write(f"{text}\n")
        self.stream.flush()

    def say(self, text: str) -> None:
        """Print the event ``text`` at once, as ``handsyn: TEXT`` on a line of its own."""
        if self._drawn:
            self.stream.write("\r\x1b[K")
            self._drawn = False
        self.stream.write(f"handsyn: {text}\n")
        self.stream.flush()

    def close(self) -> None:
        """End the status line (a terminal's next output starts on a line of its own)."""
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False


def detect_or_skip(detector: HandLandmarkDetector, frame: Frame) -> list[HandObservation] | None:
    """The hands MediaPipe finds in ``frame`` (their ``source``: the frame's), or None when it fails on the frame
    (logged; the caller counts it)."""
    try:
        return detector.detect(frame.rgb, timestamp_ms=frame.timestamp_ms, frame=frame.index, source=frame.source)
    except DETECTOR_ERRORS as exc:
        log.warning("frame %d: %s", frame.index, exc)
        return None
