"""Live outputs (``LoopConfig.sinks``): every processed frame reaches each sink in order, with the command the
loop sent; a slow sink drops its own updates, never the loop's frames; a sink that raises never stops the loop."""
from __future__ import annotations

import time

import numpy as np
import pytest
from handsyn.demo import media_path
from handsyn.runtime import FrameEvent, FrameSink, LatestOnlySink, LoopConfig, run_loop


class _Recording(LatestOnlySink):
    name = "recording"

    def __init__(self, delay_s: float = 0.0, fail_at: int | None = None) -> None:
        super().__init__()
        self.delay_s, self.fail_at = delay_s, fail_at
        self.seen: list[FrameEvent] = []
        self.started = self.stopped = False

    def start(self) -> None:
        self.started = True

    def handle(self, event: FrameEvent) -> None:
        if event.index == self.fail_at:
            raise RuntimeError("view went away")
        time.sleep(self.delay_s)
        self.seen.append(event)

    def stop(self) -> dict:
        self.stopped = True
        return {"seen": len(self.seen)}


class _Direct:
    """A sink without the base class: the protocol alone."""

    name = "direct"

    def __init__(self) -> None:
        self.events: list[FrameEvent] = []
        self.opened_with = None

    def open(self, spec, mjcf=None) -> None:
        self.opened_with = spec.name

    def publish(self, event: FrameEvent) -> None:
        self.events.append(event)

    def close(self) -> dict:
        return {"events": len(self.events)}


def test_the_latest_only_base_drops_updates_a_slow_worker_cannot_take():
    sink = _Recording(delay_s=0.05)
    from handsyn.robots import load_robot
    sink.open(load_robot("mitra"))
    for i in range(20):
        sink.publish(FrameEvent(i, None, [], None, i))   # type: ignore[arg-type]
    report = sink.close()
    assert sink.started and sink.stopped
    assert report["published"] == 20
    assert report["handled"] + report["dropped"] == 20 and report["dropped"] >= 10
    assert [e.index for e in sink.seen][-1] == 19      # the newest one is always handled
    assert report["seen"] == report["handled"]


@pytest.mark.slow
def test_every_frame_reaches_the_sinks_and_a_slow_or_failing_one_costs_no_frame():
    video = media_path("human_hand_video.mp4")
    direct, slow, failing = _Direct(), _Recording(delay_s=0.2), _Recording(fail_at=2)
    assert isinstance(direct, FrameSink) and isinstance(slow, FrameSink)
    report = run_loop(LoopConfig(source=str(video), robot="mitra", mapping="joint", max_frames=12,
                                 sinks=[direct, slow, failing]))
    assert report["frames"] == 12
    assert direct.opened_with == "mitra"
    assert [e.index for e in direct.events] == list(range(12))
    stamps = [e.stamp_ns for e in direct.events]
    assert stamps == sorted(stamps) and len(set(stamps)) == 12
    ok = [e for e in direct.events if e.result.ok]
    from handsyn.robots import load_robot
    n_joints = len(load_robot("mitra").joints)
    assert ok and all(e.result.command.shape == (n_joints,) and np.all(np.isfinite(e.result.command)) for e in ok)
    assert report["sinks"]["direct"] == {"events": 12}
    assert report["sinks"]["recording"]["published"] == 12
    assert report["sinks"]["recording-3"]["published"] == 12   # a second sink of one name gets its own key
    assert failing.errors == 1 and failing.first_error == "RuntimeError: view went away"
    assert slow.dropped > 0 and slow.handled + slow.dropped == 12
    assert "sinks" in report["latency"]
