"""Capture -> command latency a user can read: frames stamped as they leave the source, a file paced in the
producer as a camera delivers frames (stale ones dropped by a dropping queue), the per-frame latency in the run
report, the stage table and every live output's FrameEvent, and the first command's time since the start.

No test here asserts a speed: the pacing tests bound waits from below (a sleep never ends early), the loop test
checks that the numbers are there, consistent and counted over the right frames."""
from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from handsyn.capture import Frame
from handsyn.demo import media_path
from handsyn.runtime import FrameQueue, LoopConfig, Producer, run_loop
from handsyn.runtime.latency import CAPTURE_TO_COMMAND, StageTimer, process_age_s
from handsyn.runtime.stream import Captured, Pacer

VIDEO = media_path("human_hand_video.mp4")
_PIXEL = np.zeros((2, 2, 3), dtype=np.uint8)


def _frames(n: int, fps: float = 30.0):
    return [Frame(i, i * 1000.0 / fps, _PIXEL, "test") for i in range(n)]


def _drain(q: FrameQueue, delay_s: float = 0.0) -> list:
    out = []
    while (item := q.get(timeout=10)) is not None:
        out.append(item)
        time.sleep(delay_s)
    return out


def test_a_stamping_producer_hands_over_each_frame_with_its_capture_time():
    q = FrameQueue(100, drop=False)
    before = time.monotonic_ns()
    Producer(iter(_frames(5)), q, stamp=True).start()
    got = _drain(q)
    assert all(isinstance(c, Captured) for c in got)
    assert [c.item.index for c in got] == [0, 1, 2, 3, 4]
    stamps = [c.t_ns for c in got]
    assert before <= stamps[0] and stamps == sorted(stamps) and stamps[-1] <= time.monotonic_ns()


def test_a_paced_producer_hands_over_no_frame_before_it_is_due():
    q = FrameQueue(100, drop=False)
    frames = _frames(6, fps=20.0)     # 50 ms apart
    Producer(iter(frames), q, stamp=True, pace=lambda f: f.timestamp_ms / 1000).start()
    got = _drain(q)
    t0 = got[0].t_ns
    for c in got[1:]:
        due_ns = c.item.timestamp_ms * 1e6
        assert c.t_ns - t0 >= due_ns - 2e6, f"frame {c.item.index} handed over before it was due"


def test_a_paced_source_with_a_slow_consumer_drops_stale_frames_as_a_camera_does():
    q = FrameQueue(2, drop=True)
    n = 30
    Producer(iter(_frames(n)), q, stamp=True, pace=lambda f: f.timestamp_ms / 1000).start()
    got = _drain(q, delay_s=0.25)     # a consumer 7x slower than the 30 fps source
    indices = [c.item.index for c in got]
    assert q.dropped > 0 and len(got) + q.dropped == n
    assert indices == sorted(indices) and indices[-1] == n - 1   # newest kept, none repeated


def test_the_pacer_ignores_frames_without_a_time():
    pacer = Pacer()
    t0 = time.perf_counter()
    for t in (math.nan, 0.0, math.nan, 0.01):
        pacer.wait(t)
    assert pacer._first is not None and math.isfinite(pacer._first[1])
    assert time.perf_counter() - t0 >= 0.01 - 1e-3


def test_the_stage_table_fits_the_end_to_end_row():
    t = StageTimer()
    t.add("landmarks", 0.012)
    t.add(CAPTURE_TO_COMMAND, 0.034)
    rows = t.table().splitlines()
    assert rows[2].split() == [CAPTURE_TO_COMMAND, "1", "34.000", "34.000", "34.000"]
    assert len({len(r) for r in rows}) == 1        # one column width for every row


def test_the_process_age_counts_from_the_process_start():
    age = process_age_s()
    assert age is not None and 0 < age < 3600


class _Events:
    name = "events"

    def __init__(self) -> None:
        self.events: list = []
        self.lock = threading.Lock()

    def open(self, spec, mjcf=None) -> None:
        pass

    def publish(self, event) -> None:
        with self.lock:
            self.events.append(event)

    def close(self) -> dict:
        return {"n": len(self.events)}


@pytest.mark.parametrize("paced", [False, True], ids=["file", "paced-drop-stale"])
def test_the_run_reports_capture_to_command_per_frame(paced):
    sink = _Events()
    cfg = LoopConfig(source=str(VIDEO), robot="mitra", mapping="joint", max_frames=12, sinks=[sink],
                     realtime=paced, drop_frames=paced)
    report = run_loop(cfg)
    e2e = report["capture_to_command_ms"]
    with_command = [e for e in sink.events if e.result.ok]
    assert with_command and e2e["n"] == len(with_command) <= report["frames_with_hand"]
    assert 0 < e2e["median_ms"] <= e2e["p99_ms"] <= e2e["max_ms"] * 1.005
    assert report["latency"][CAPTURE_TO_COMMAND]["n"] == e2e["n"] and CAPTURE_TO_COMMAND in report["latency_table"]
    lat = [e.latency_ms["capture_to_command"] for e in with_command]
    assert max(lat) == pytest.approx(e2e["max_ms"], rel=1e-9)
    assert all(e.latency_ms == {} for e in sink.events if not e.result.ok)
    start = report["startup"]
    assert start["from"] == "process start" and 0 < start["first_frame_s"] <= start["first_command_s"]
    assert set(report["compiled_kernels"]) == {"compiled", "switched_at_frame", "ready_s", "error"}
    assert report["compiled_kernels"]["error"] is None and report["compiled_kernels"]["ready_s"] > 0
    assert report["frames"] + report["dropped"] == 12 and (report["dropped"] == 0 or paced)


def test_the_run_summary_line_says_latency_start_up_and_kernels():
    from handsyn.cli.run import _latency_line

    report = {"capture_to_command_ms": {"n": 280, "median_ms": 41.26, "p99_ms": 80.04, "max_ms": 95.0},
              "startup": {"first_frame_s": 1.2, "first_command_s": 1.31, "from": "process start"},
              "compiled_kernels": {"compiled": True, "switched_at_frame": 37, "ready_s": 9.0, "error": None}}
    assert _latency_line(report) == ("capture -> command: median 41.3 ms, p99 80.0 ms over 280 frames; first "
                                     "command 1.31 s after the process start; compiled kernels from frame 37")
    report["capture_to_command_ms"] = None
    report["compiled_kernels"] = {"compiled": False, "switched_at_frame": None}
    assert _latency_line(report).startswith("capture -> command: no command sent; ")
    assert _latency_line(report).endswith("NumPy kernels throughout")
