"""The collaborative-assembly command loop (thesis Ch. 4.1, Fig. 4.1): left-hand start/stop gates right-hand
dynamic gesture recognition; recognised gestures become robot task commands.

States: 0 wait for the left hand's *start* pose (START event) -> 1 collect right-hand frames in a circular buffer
until the start pose ends (STOP event) -> 2 recognise the buffered gesture, DETECTED if the two best certainties
differ by more than the margin, else GARBAGE -> 3 send the command -> 0. As in the thesis, one gesture per
start/stop window.

A producer thread reads frames from a source into a bounded :class:`FrameRing` (oldest frames dropped when the
consumer lags, counted); the consumer thread runs the :class:`GestureStateMachine` and hands events to a sink
(printed, collected, or sent as ``task_command`` over the command link). A bad frame (NaN, wrong shape) is
skipped and counted; an error in recognition becomes a GARBAGE event; a failing sink is counted; the loop goes on.
"""
from __future__ import annotations

import json
import math
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any, TextIO

import numpy as np

from handsyn.errors import HandsynError, InputError

__all__ = [
    "TASKS", "START", "STOP", "DETECTED", "GARBAGE_EVENT", "StreamFrame", "Event", "LoopStats", "CircularBuffer",
    "FrameRing", "GestureStateMachine", "CommandLoop", "PrintSink", "ListSink", "LinkSink", "frames_from_table",
    "frames_from_capture",
]

TASKS: tuple[str, ...] = ("home", "hover", "next", "open", "previous", "stop")
START, STOP, DETECTED, GARBAGE_EVENT = "START", "STOP", "DETECTED", "GARBAGE"


@dataclass
class StreamFrame:
    """One frame of the live stream.

    Attributes
    ----------
    timestamp_ms : float
    left, right : ndarray (21, 3) or None
        The subject's left and right hand landmarks (None when not seen).
    received : float
        ``time.perf_counter()`` when the frame entered the loop (set by the producer).
    """

    timestamp_ms: float
    left: np.ndarray | None = None
    right: np.ndarray | None = None
    received: float = 0.0


@dataclass
class Event:
    """A state machine event: START, STOP, DETECTED or GARBAGE."""

    kind: str
    timestamp_ms: float
    label: str | None = None
    command: str | None = None
    score: float | None = None
    frames: int = 0
    reason: str = ""
    latency_s: float | None = None

    def as_dict(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if v is not None and v != ""}


@dataclass
class LoopStats:
    """Counters of the loop (all frames, skipped bad frames, dropped frames, events, sink failures)."""

    frames: int = 0
    skipped_frames: int = 0
    dropped_frames: int = 0
    truncated_frames: int = 0
    events: dict[str, int] = field(default_factory=lambda: {START: 0, STOP: 0, DETECTED: 0, GARBAGE_EVENT: 0})
    sink_errors: int = 0
    recognition_errors: int = 0
    latencies_s: list[float] = field(default_factory=list)


class CircularBuffer:
    """Fixed-capacity ring of landmark frames (the thesis's gesture buffer): the newest ``capacity`` frames.

    Parameters
    ----------
    capacity : int
        Frames kept; older ones are overwritten (and counted in :attr:`overwritten`).
    frame_shape : tuple of int
    """

    def __init__(self, capacity: int, frame_shape: tuple[int, ...] = (21, 3)):
        if capacity < 1:
            raise InputError(f"buffer capacity must be >= 1, got {capacity}")
        self._data = np.empty((capacity, *frame_shape))
        self._start = 0
        self._len = 0
        self.overwritten = 0

    def __len__(self) -> int:
        return self._len

    @property
    def capacity(self) -> int:
        return len(self._data)

    def append(self, frame: np.ndarray) -> None:
        cap = len(self._data)
        self._data[(self._start + self._len) % cap] = frame
        if self._len < cap:
            self._len += 1
        else:
            self._start = (self._start + 1) % cap
            self.overwritten += 1

    def snapshot(self) -> np.ndarray:
        """The buffered frames, oldest first, shape (n, *frame_shape) (a copy)."""
        idx = (self._start + np.arange(self._len)) % len(self._data)
        return self._data[idx].copy()

    def clear(self) -> None:
        self._start = self._len = 0


class FrameRing:
    """Thread-safe bounded queue between the producer and the consumer; drops the oldest frame when full."""

    def __init__(self, capacity: int = 64):
        self._items: list[Any] = []
        self._cap = capacity
        self._cond = threading.Condition()
        self._closed = False
        self.dropped = 0

    def put(self, item: Any) -> None:
        with self._cond:
            if len(self._items) >= self._cap:
                self._items.pop(0)
                self.dropped += 1
            self._items.append(item)
            self._cond.notify()

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def get(self, timeout: float | None = None) -> Any | None:
        """Next item, or None once closed and empty (or on timeout)."""
        with self._cond:
            end = None if timeout is None else time.monotonic() + timeout
            while not self._items and not self._closed:
                left = None if end is None else end - time.monotonic()
                if left is not None and left <= 0:
                    return None
                self._cond.wait(left)
            return self._items.pop(0) if self._items else None


def _valid(lm: Any) -> np.ndarray | None:
    if lm is None:
        return None
    a = np.asarray(lm, dtype=float)
    if a.shape != (21, 3) or not np.isfinite(a).all():
        raise ValueError(f"bad hand landmarks (shape {a.shape}, finite {bool(np.isfinite(a).all())})")
    return a


class GestureStateMachine:
    """States 0-3 of the thesis's Fig. 4.1.

    Parameters
    ----------
    start_stop : object with ``is_start(landmarks (21, d)) -> bool``
        Left-hand start/stop classifier (e.g. :class:`~handsyn.gestures.dynamic.startstop.StartStopSVM`).
    recognizer : DynamicGestureModel
        Right-hand model (landmark input); its ``predict`` applies the margin rule.
    commands : dict of str to str, optional
        Gesture label -> robot task (:data:`TASKS`); default: labels that are task names map to themselves.
    buffer_frames : int
        Circular buffer capacity (frames); a longer window keeps only the newest frames.
    start_frames, stop_frames : int
        Consecutive frames with / without the start pose needed for START / STOP (debounce; a lost left hand
        counts as "no start pose").
    margin : float, optional
        Override of the model's garbage margin.
    """

    def __init__(self, start_stop: Any, recognizer: Any, commands: dict[str, str] | None = None,
                 buffer_frames: int = 300, start_frames: int = 2, stop_frames: int = 3,
                 margin: float | None = None):
        self.start_stop = start_stop
        self.recognizer = recognizer
        classes = [str(c) for c in getattr(recognizer, "classes_", [])]
        self.commands = dict(commands) if commands is not None else {c: c for c in classes if c in TASKS}
        bad = sorted(set(self.commands.values()) - set(TASKS))
        if bad:
            raise InputError(f"unknown robot task(s) {', '.join(bad)}; tasks are {', '.join(TASKS)}")
        self.buffer = CircularBuffer(buffer_frames)
        self.start_frames = start_frames
        self.stop_frames = stop_frames
        self.margin = margin
        self.state = 0
        self.stats = LoopStats()
        self._run = 0  # consecutive frames agreeing with the next transition

    def step(self, frame: StreamFrame) -> list[Event]:
        """Advance by one frame; returns the events it caused (bad frames are skipped and counted)."""
        self.stats.frames += 1
        try:
            left, right = _valid(frame.left), _valid(frame.right)
        except ValueError:
            self.stats.skipped_frames += 1
            return []
        start_pose = left is not None and bool(self.start_stop.is_start(left))
        events: list[Event] = []
        if self.state == 0:
            self._run = self._run + 1 if start_pose else 0
            if self._run >= self.start_frames:
                self.state, self._run = 1, 0
                self.buffer.clear()
                events.append(self._event(START, frame))
        elif self.state == 1:
            if right is not None:
                self.buffer.append(right)
            self._run = 0 if start_pose else self._run + 1
            if self._run >= self.stop_frames:
                self._run = 0
                events.append(self._event(STOP, frame, frames=len(self.buffer)))
                self.state = 2
                events.append(self._recognise(frame))
                self.state = 0  # state 3 (command sent) is the sink's job; one gesture per window
        for e in events:
            self.stats.events[e.kind] += 1
        return events

    def _event(self, kind: str, frame: StreamFrame, **kw: Any) -> Event:
        lat = time.perf_counter() - frame.received if frame.received else None
        return Event(kind, float(frame.timestamp_ms), latency_s=lat, **kw)

    def _recognise(self, frame: StreamFrame) -> Event:
        seq = self.buffer.snapshot()
        self.stats.truncated_frames += self.buffer.overwritten
        self.buffer.overwritten = 0
        n = len(seq)
        need = int(getattr(self.recognizer, "min_frames", 1))
        if n < need:
            return self._event(GARBAGE_EVENT, frame, frames=n,
                               reason=f"{n} right-hand frame(s) collected, the model needs {need}")
        try:
            labels, scores = self.recognizer.predict([seq], ids=["live gesture"], margin=self.margin)
        except (HandsynError, ValueError, FloatingPointError) as exc:
            self.stats.recognition_errors += 1
            return self._event(GARBAGE_EVENT, frame, frames=n, reason=f"recognition failed: {exc}")
        label, score = str(labels[0]), float(scores[0])
        if label == "garbage":
            return self._event(GARBAGE_EVENT, frame, frames=n, score=score, reason="ambiguous (margin rule)")
        ev = self._event(DETECTED, frame, label=label, command=self.commands.get(label), score=score, frames=n)
        self.stats.latencies_s.append(ev.latency_s or 0.0)
        return ev


class PrintSink:
    """Print each event as one JSON line."""

    def __init__(self, stream: TextIO | None = None):
        self.stream = stream

    def __call__(self, event: Event) -> None:
        print(json.dumps(event.as_dict()), file=self.stream or sys.stdout, flush=True)


class ListSink:
    """Collect events in :attr:`events` (tests, benchmarks)."""

    def __init__(self) -> None:
        self.events: list[Event] = []

    def __call__(self, event: Event) -> None:
        self.events.append(event)


class LinkSink:
    """Send DETECTED events that map to a robot task as ``task_command`` over the command link.

    ``handsyn.link.CommandClient`` is imported when the sink is made; other events are only printed when
    ``echo`` is given.
    """

    def __init__(self, url: str = "tcp://127.0.0.1:8765", token: str | None = None, echo: TextIO | None = None):
        try:
            from handsyn.link import CommandClient  # written by the robots work; optional here
        except ImportError as exc:
            raise InputError(f"the command link (handsyn.link.CommandClient) is not available: {exc}") from None
        self.client = CommandClient(url=url, token=token)
        self.echo = PrintSink(echo) if echo is not None else None

    def __call__(self, event: Event) -> None:
        if self.echo:
            self.echo(event)
        if event.kind == DETECTED and event.command:
            self.client.send_task_command(event.command, score=event.score)

    def close(self) -> None:
        self.client.close()


class CommandLoop:
    """Producer / consumer threads around a :class:`GestureStateMachine`.

    Parameters
    ----------
    machine : GestureStateMachine
    sink : callable taking an :class:`Event`
    queue_frames : int
        Capacity of the producer -> consumer ring (oldest frames dropped when the consumer lags).
    realtime : bool
        Pace a replayed source by its timestamps (False: as fast as possible).
    """

    def __init__(self, machine: GestureStateMachine, sink: Callable[[Event], None], queue_frames: int = 64,
                 realtime: bool = False):
        self.machine = machine
        self.sink = sink
        self.ring = FrameRing(queue_frames)
        self.realtime = realtime
        self._stop = threading.Event()
        self.source_error: BaseException | None = None

    @property
    def stats(self) -> LoopStats:
        return self.machine.stats

    def _produce(self, frames: Iterable[StreamFrame]) -> None:
        t0 = first = None
        try:
            for f in frames:
                if self._stop.is_set():
                    break
                if self.realtime:
                    if t0 is None:
                        t0, first = time.perf_counter(), f.timestamp_ms
                    wait = (f.timestamp_ms - first) / 1000.0 - (time.perf_counter() - t0)
                    if wait > 0:
                        time.sleep(wait)
                f.received = time.perf_counter()
                self.ring.put(f)
        except HandsynError as exc:  # the source itself failed (e.g. camera lost): end the loop cleanly
            self.source_error = exc
        finally:
            self.ring.close()

    def _consume(self) -> None:
        while True:
            f = self.ring.get()
            if f is None:
                break
            for ev in self.machine.step(f):
                try:
                    self.sink(ev)
                except Exception:  # noqa: BLE001 - a failing sink must not stop the robot loop
                    self.machine.stats.sink_errors += 1

    def run(self, frames: Iterable[StreamFrame]) -> LoopStats:
        """Run until the source ends (or :meth:`stop`); returns the counters."""
        prod = threading.Thread(target=self._produce, args=(frames,), name="handsyn-producer", daemon=True)
        cons = threading.Thread(target=self._consume, name="handsyn-consumer", daemon=True)
        cons.start()
        prod.start()
        try:
            while prod.is_alive() or cons.is_alive():
                prod.join(0.1)
                cons.join(0.1)
        except KeyboardInterrupt:
            self.stop()
            raise
        self.machine.stats.dropped_frames = self.ring.dropped
        return self.machine.stats

    def stop(self) -> None:
        self._stop.set()


def frames_from_table(df: Any, name: str = "table") -> Iterator[StreamFrame]:
    """Replay a landmark table (one row per hand per frame, ``handedness`` Left/Right) as stream frames.

    Frames are grouped by ``frame`` (or ``timestamp_ms``); rows with NaN landmarks become bad frames that the
    state machine skips. World columns are used when present (metres), image columns otherwise.
    """
    from handsyn.datasets.landmark_table import coord_columns, world_columns

    cols = set(df.columns)
    if "handedness" not in cols:
        raise InputError(f"{name}: a live replay needs a 'handedness' column (Left/Right) to tell the hands apart")
    key = "frame" if "frame" in cols else "timestamp_ms" if "timestamp_ms" in cols else None
    if key is None:
        raise InputError(f"{name}: needs a 'frame' or 'timestamp_ms' column to group hands into frames")
    wc = world_columns()
    use = wc if all(c in cols for c in wc) else coord_columns(3)
    missing = [c for c in use if c not in cols]
    if missing:
        raise InputError(f"{name}: missing landmark column(s) {', '.join(missing[:5])}")
    for k, g in df.groupby(key, sort=True):
        ts = float(g["timestamp_ms"].iloc[0]) if "timestamp_ms" in cols else float(k)
        hands: dict[str, np.ndarray] = {}
        for _, row in g.iterrows():
            hands[str(row["handedness"])] = row[use].to_numpy(dtype=float).reshape(21, 3)
        yield StreamFrame(ts, hands.get("Left"), hands.get("Right"))


def frames_from_capture(source: Any, model_path: Any = None) -> Iterator[StreamFrame]:
    """Live frames from a camera, video or images through MediaPipe (``handsyn.capture``), world landmarks.

    A frame the detector fails on is yielded with NaN hands (skipped and counted by the state machine).
    """
    from handsyn.capture import HandLandmarkDetector, iter_frames  # imported on use: needs MediaPipe

    with HandLandmarkDetector(model_path=model_path, num_hands=2, mode="video") as det:
        for fr in iter_frames(source):
            try:
                obs = det.detect(fr.rgb, timestamp_ms=fr.timestamp_ms, frame=fr.index)
            except Exception:  # noqa: BLE001 - one bad frame must not end the loop
                bad = np.full((21, 3), math.nan)
                yield StreamFrame(fr.timestamp_ms, bad, bad)
                continue
            hands = {o.handedness: o.world_landmarks for o in obs}
            yield StreamFrame(fr.timestamp_ms, hands.get("Left"), hands.get("Right"))
