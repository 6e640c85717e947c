"""Live outputs of the loop that must never slow it: a browser view, a Foxglove or ROS 2 publisher.

:func:`handsyn.runtime.run_loop` hands each processed frame to every :class:`FrameSink` of
``LoopConfig.sinks`` as one :class:`FrameEvent`. A sink's :meth:`~FrameSink.publish` is on the per-frame path, so
it must return at once; :class:`LatestOnlySink` is the base that does this for slow work: ``publish`` leaves the
event in a one-slot mailbox and a worker thread handles the newest one, so a slow browser drops view updates
(counted), never frames.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    from handsyn.capture import Frame, HandObservation
    from handsyn.robots import RobotSpec
    from handsyn.runtime.pipeline import FrameResult

__all__ = ["FrameEvent", "FrameSink", "LatestOnlySink"]


@dataclass(frozen=True)
class FrameEvent:
    """One processed frame, as the loop's live outputs see it.

    Attributes
    ----------
    index : int
        Frame number in this run, from 0.
    frame : Frame
        The captured frame (``rgb`` (H, W, 3) uint8, ``timestamp_ms``).
    hands : list of HandObservation
        The hands detected (image ``landmarks`` (21, 3) normalised, ``world_landmarks`` (21, 3) m); empty when none.
    result : FrameResult
        ``command`` (n_joints,) rad, safe; ``gesture``; ``ok`` (False: no hand or a bad frame, the robot held).
    stamp_ns : int
        Unix time stamp of the command, ns (the one the link and the MCAP recording use).
    latency_ms : dict
        Capture -> this point of the loop, ms, and other per-frame durations the loop measured (may be empty).
    """

    index: int
    frame: Frame
    hands: list[HandObservation]
    result: FrameResult
    stamp_ns: int
    latency_ms: dict[str, float] = field(default_factory=dict)


@runtime_checkable
class FrameSink(Protocol):
    """What the loop needs of a live output."""

    name: str

    def open(self, spec: RobotSpec, mjcf: Any = None) -> None:
        """Called once before the first frame, with the robot the loop drives (and its MJCF, when given)."""

    def publish(self, event: FrameEvent) -> None:
        """Called on every frame; must return at once (hand slow work to a thread)."""

    def close(self) -> dict[str, Any]:
        """Called once at the end (also after an error); returns this sink's part of the run report."""


class LatestOnlySink:
    """Base of a sink whose work is slow: :meth:`publish` keeps only the newest event; a worker thread calls
    :meth:`handle` on it. Events that arrive while the worker is busy replace the waiting one and are counted in
    ``dropped``; an exception in :meth:`handle` is counted in ``errors`` (the first one kept in ``first_error``)
    and never reaches the loop.

    Subclasses implement :meth:`handle` and, where they hold resources, :meth:`start` / :meth:`stop`.
    """

    name = "sink"

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._pending: FrameEvent | None = None
        self._closing = False
        self._thread: threading.Thread | None = None
        self.published = 0
        self.handled = 0
        self.dropped = 0
        self.errors = 0
        self.first_error: str | None = None
        self.spec: RobotSpec | None = None
        self.mjcf: Any = None

    # ---- what subclasses override -------------------------------------------------------------------------
    def start(self) -> None:
        """Open resources (servers, files) before the first frame; runs in the loop's thread."""

    def handle(self, event: FrameEvent) -> None:
        """The slow work for one event; runs in the worker thread."""
        raise NotImplementedError

    def stop(self) -> dict[str, Any]:
        """Release resources; returns extra report entries."""
        return {}

    # ---- the FrameSink protocol ---------------------------------------------------------------------------
    def open(self, spec: RobotSpec, mjcf: Any = None) -> None:
        self.spec, self.mjcf = spec, mjcf
        self.start()
        self._thread = threading.Thread(target=self._work, name=f"handsyn-{self.name}", daemon=True)
        self._thread.start()

    def publish(self, event: FrameEvent) -> None:
        with self._cond:
            self.published += 1
            if self._pending is not None:
                self.dropped += 1
            self._pending = event
            self._cond.notify()

    def close(self) -> dict[str, Any]:
        with self._cond:
            self._closing = True
            self._cond.notify()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        report: dict[str, Any] = {"published": self.published, "handled": self.handled, "dropped": self.dropped,
                                  "errors": self.errors}
        if self.first_error is not None:
            report["first_error"] = self.first_error
        report.update(self.stop())
        return report

    def _work(self) -> None:
        while True:
            with self._cond:
                while self._pending is None and not self._closing:
                    self._cond.wait()
                if self._pending is None:
                    return
                event, self._pending = self._pending, None
            self.handle_counted(event)

    def handle_counted(self, event: FrameEvent) -> None:
        """:meth:`handle` one event, counted in ``handled``, or in ``errors`` when it raises (the first error kept
        in ``first_error``): a live output never stops the loop. The worker calls it; a subclass that works on the
        loop's thread may too."""
        try:
            self.handle(event)
            self.handled += 1
        except Exception as exc:  # a live output never stops the loop
            self.errors += 1
            if self.first_error is None:
                self.first_error = f"{type(exc).__name__}: {exc}"

