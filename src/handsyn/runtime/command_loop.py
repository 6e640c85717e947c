"""The collaborative-assembly command loop (``handsyn command-loop``, thesis Ch. 4.1): a source of two-hand frames ->
the :class:`~handsyn.gestures.dynamic.state_machine.GestureStateMachine` -> events -> a sink.

A :class:`~handsyn.runtime.stream.Producer` thread reads the source into a bounded
:class:`~handsyn.runtime.stream.FrameQueue` (oldest frames dropped when the consumer lags, counted); the consumer
thread runs the state machine and hands its events to a sink (printed, collected, or sent as ``task_command``
over the command link). A bad frame is skipped and counted by the machine; a failing sink is counted; the loop
goes on.
"""
from __future__ import annotations

import json
import math
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any, TextIO

import numpy as np

from handsyn.capture import HandLandmarkDetector, iter_frames
from handsyn.datasets.landmark_table import coord_columns, world_columns
from handsyn.errors import HandsynError, InputError
from handsyn.gestures.dynamic.state_machine import DETECTED, Event, GestureStateMachine, LoopStats, StreamFrame
from handsyn.hand_topology import N_LANDMARKS
from handsyn.link import LinkError
from handsyn.runtime.robot_link import RobotLink
from handsyn.runtime.stream import FrameQueue, Pacer, Producer, detect_or_skip

__all__ = ["CommandLoop", "PrintSink", "ListSink", "LinkSink", "frames_from_table", "frames_from_capture"]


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

    The link reconnects after a loss (:class:`~handsyn.runtime.robot_link.RobotLink`); a task that cannot be sent
    raises :class:`~handsyn.link.LinkError`, which the loop counts in ``sink_errors``. Other events are only
    printed, when ``echo`` is given.
    """

    def __init__(self, url: str = "tcp://127.0.0.1:8765", token: str | None = None, echo: TextIO | None = None):
        self.link = RobotLink(url, token=token)
        self.echo = PrintSink(echo) if echo is not None else None

    def __call__(self, event: Event) -> None:
        if self.echo:
            self.echo(event)
        if event.kind == DETECTED and event.command:
            if not self.link.send_task_command(event.command, score=event.score):
                raise LinkError(f"task {event.command!r} not sent: the link to {self.link.url} is down")

    def close(self) -> None:
        self.link.close()


class CommandLoop:
    """Producer / consumer threads around a :class:`GestureStateMachine`.

    Parameters
    ----------
    machine : GestureStateMachine
    sink : callable taking an :class:`Event`
    queue_frames : int
        Capacity of the producer -> consumer queue (oldest frames dropped when the consumer lags).
    realtime : bool
        Pace a replayed source by its timestamps (False: as fast as possible).
    """

    def __init__(self, machine: GestureStateMachine, sink: Callable[[Event], None], queue_frames: int = 64,
                 realtime: bool = False):
        self.machine = machine
        self.sink = sink
        self.queue = FrameQueue(queue_frames, drop=True)
        self.realtime = realtime
        self.source_error: BaseException | None = None
        self.consumer_error: BaseException | None = None

    @property
    def stats(self) -> LoopStats:
        return self.machine.stats

    def _stamped(self, frames: Iterable[StreamFrame]) -> Iterator[StreamFrame]:
        pacer = Pacer() if self.realtime else None
        for f in frames:
            if pacer is not None:
                pacer.wait(f.timestamp_ms / 1000.0)
            f.received = time.perf_counter()
            yield f

    def _consume(self) -> None:
        try:
            while True:
                f = self.queue.get()
                if f is None:
                    break
                for ev in self.machine.step(f):
                    try:
                        self.sink(ev)
                    except Exception:  # noqa: BLE001 - a failing sink must not stop the robot loop
                        self.machine.stats.sink_errors += 1
        except BaseException as exc:  # the machine itself failed (not one bad frame): end the loop, report it
            self.consumer_error = exc
            self.queue.cancel()

    def run(self, frames: Iterable[StreamFrame]) -> LoopStats:
        """Run until the source ends (or :meth:`stop`); returns the counters.

        A source that fails with a :class:`~handsyn.errors.HandsynError` (a video that does not exist, no camera, a
        camera lost, a table without a ``handedness`` column) ends the loop cleanly: the error is kept in
        :attr:`source_error` for the caller to report (``handsyn command-loop`` exits 2 with it), the counters are
        returned. Any other error of the source, or an error of the state machine itself (kept in
        :attr:`consumer_error`), is raised here.
        """
        producer = Producer(self._stamped(frames), self.queue, name="handsyn-producer")
        cons = threading.Thread(target=self._consume, name="handsyn-consumer", daemon=True)
        cons.start()
        producer.start()
        try:
            while producer.thread.is_alive() or cons.is_alive():
                producer.thread.join(0.1)
                cons.join(0.1)
        except KeyboardInterrupt:
            self.stop()
            raise
        self.machine.stats.dropped_frames = self.queue.dropped
        self.source_error = producer.error
        if self.consumer_error is not None:
            raise self.consumer_error
        if producer.error is not None and not isinstance(producer.error, HandsynError):
            raise producer.error
        return self.machine.stats

    def stop(self) -> None:
        self.queue.cancel()


def frames_from_table(df: Any, name: str = "table") -> Iterator[StreamFrame]:
    """Replay a landmark table (one row per hand per frame, ``handedness`` Left/Right) as stream frames.

    Frames are grouped by ``frame`` (or ``timestamp_ms``); rows with NaN landmarks become bad frames that the
    state machine skips. World columns are used when present (metres), image columns otherwise.
    """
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
            hands[str(row["handedness"])] = row[use].to_numpy(dtype=float).reshape(N_LANDMARKS, 3)
        yield StreamFrame(ts, hands.get("Left"), hands.get("Right"))


def frames_from_capture(source: Any, model_path: Any = None) -> Iterator[StreamFrame]:
    """Live frames from a camera, video or images through MediaPipe (``handsyn.capture``), world landmarks.

    A frame the detector fails on is yielded with NaN hands (skipped and counted by the state machine).
    """
    with HandLandmarkDetector(model_path=model_path, num_hands=2, mode="video") as det:
        for fr in iter_frames(source):
            obs = detect_or_skip(det, fr)
            if obs is None:
                bad = np.full((N_LANDMARKS, 3), math.nan)
                yield StreamFrame(fr.timestamp_ms, bad, bad)
                continue
            hands = {o.handedness: o.world_landmarks for o in obs}
            yield StreamFrame(fr.timestamp_ms, hands.get("Left"), hands.get("Right"))
