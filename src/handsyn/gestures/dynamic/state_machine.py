"""The collaborative-assembly state machine (thesis Ch. 4.1, Fig. 4.1): the left hand's start/stop pose gates
right-hand dynamic gesture recognition; a recognised gesture becomes a robot task.

States: 0 wait for the left hand's *start* pose (START event) -> 1 collect right-hand frames in a circular buffer
until the start pose ends (STOP event) -> 2 recognise the buffered gesture, DETECTED if the two best certainties
differ by more than the margin, else GARBAGE -> 3 send the command (the sink's job) -> 0. As in the thesis, one
gesture per start/stop window. A bad frame (NaN, wrong shape) is skipped and counted; an error in recognition
becomes a GARBAGE event.

This module is pure logic, one frame at a time; the threads, sources and sinks that run it live in
:mod:`handsyn.runtime.command_loop`.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from handsyn.errors import HandsynError, InputError
from handsyn.gestures.dynamic.decision import check_margin
from handsyn.hand_topology import N_LANDMARKS
from handsyn.landmark_checks import check_landmarks
from handsyn.robot_tasks import TASKS  # re-exported: the vocabulary lives at the foundation (handsyn.robot_tasks)

__all__ = ["TASKS", "START", "STOP", "DETECTED", "GARBAGE_EVENT", "StreamFrame", "Event", "LoopStats",
           "CircularBuffer", "GestureStateMachine"]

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

    def __init__(self, capacity: int, frame_shape: tuple[int, ...] = (N_LANDMARKS, 3)):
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


def _valid(lm: Any) -> np.ndarray | None:
    if lm is None:
        return None
    return check_landmarks(lm, name="hand landmarks", dims=(3,), lead=None, allow_nan=False)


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
        Override of the model's garbage margin, in [0, 1].

    A start/stop model trained on 2-D landmarks (``n_features_in_`` 9, e.g. from a Kazuhito ``keypoint.csv``) is
    given the x, y of the left hand: its features (distances in hand lengths, angles) do not depend on the unit.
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
        self.margin = None if margin is None else check_margin(margin)
        self._left_dims = 2 if getattr(start_stop, "n_features_in_", None) == 9 else 3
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
        start_pose = left is not None and bool(self.start_stop.is_start(left[:, :self._left_dims]))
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
        decide = getattr(self.recognizer, "decide", None)   # a model that says why it refuses
        try:
            if decide is not None:
                labels, scores, reasons = decide([seq], ids=["live gesture"], margin=self.margin)
            else:
                labels, scores = self.recognizer.predict([seq], ids=["live gesture"], margin=self.margin)
                reasons = ["ambiguous (margin rule)"]
        except (HandsynError, ValueError, FloatingPointError) as exc:
            self.stats.recognition_errors += 1
            return self._event(GARBAGE_EVENT, frame, frames=n, reason=f"recognition failed: {exc}")
        label, score = str(labels[0]), float(scores[0])
        if label == "garbage":
            return self._event(GARBAGE_EVENT, frame, frames=n, score=score, reason=reasons[0] or "garbage")
        ev = self._event(DETECTED, frame, label=label, command=self.commands.get(label), score=score, frames=n)
        self.stats.latencies_s.append(ev.latency_s or 0.0)
        return ev
