"""The core both live loops share (handsyn.runtime.stream, handsyn.runtime.robot_link): the bounded frame queue,
the producer thread, pacing, skipping a frame MediaPipe fails on, and a link that reconnects to a restarted robot."""
from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from handsyn.capture import Frame, HandLandmarkDetector, read_image
from handsyn.demo import media_path
from handsyn.errors import InputError
from handsyn.link import CommandServer, LinkError, LogBackend, ServerThread
from handsyn.robots import load_robot
from handsyn.runtime import FrameQueue, Pacer, Producer, RobotLink, detect_or_skip


def test_a_dropping_queue_keeps_the_newest_items():
    q = FrameQueue(3, drop=True)
    for i in range(7):
        assert q.put(i)
    q.close()
    assert [q.get() for _ in range(4)] == [4, 5, 6, None] and q.dropped == 4
    assert not q.put(99)                       # closed: nothing more goes in


def test_a_blocking_queue_waits_for_the_consumer_and_cancel_releases_it():
    q = FrameQueue(1, drop=False)
    assert q.put("a")
    done = threading.Event()
    result: list[bool] = []
    th = threading.Thread(target=lambda: (result.append(q.put("b")), done.set()))
    th.start()
    assert not done.wait(0.2)                  # full: the producer waits, nothing is dropped
    assert q.get() == "a"
    assert done.wait(5) and result == [True] and q.get() == "b" and q.dropped == 0
    assert q.put("c")
    th2 = threading.Thread(target=lambda: result.append(q.put("d")))
    th2.start()
    time.sleep(0.1)
    q.cancel()                                 # the consumer is gone: the waiting producer gives up
    th2.join(5)
    assert result == [True, False]


def test_get_gives_up_on_stop_and_on_timeout():
    q = FrameQueue(2)
    assert q.get(timeout=0.05) is None
    stop = threading.Event()
    stop.set()
    q.put(1)
    assert q.get(stop) is None                 # once stopped, the loop ends even with frames waiting


def test_the_producer_keeps_the_source_error_and_closes_the_queue():
    def source():
        yield from range(3)
        raise InputError("camera 0 stopped delivering frames")

    q = FrameQueue(10, drop=False)
    p = Producer(source(), q).start()
    got = []
    while (item := q.get(timeout=5)) is not None:
        got.append(item)
    p.thread.join(5)
    assert got == [0, 1, 2] and isinstance(p.error, InputError) and "camera 0" in str(p.error)
    q2 = FrameQueue(10, drop=False)
    p2 = Producer(iter(range(100)), q2, max_items=4).start()
    p2.thread.join(5)
    assert [q2.get() for _ in range(5)] == [0, 1, 2, 3, None] and p2.error is None


def test_the_pacer_plays_a_recording_no_faster_than_filmed():
    pacer = Pacer()
    t0 = time.perf_counter()
    for t in (10.0, 10.05, 10.10):             # stream time in seconds; the first frame sets the origin
        pacer.wait(t)
    assert time.perf_counter() - t0 >= 0.095   # sleep never returns early; no upper bound (a loaded machine)


def test_a_frame_mediapipe_cannot_read_is_skipped_not_raised():
    img = read_image(media_path("thumbs_up.jpg"))   # bundled package data: never skipped
    with HandLandmarkDetector(num_hands=1, mode="video") as det:
        good = detect_or_skip(det, Frame(0, 0.0, img, "test"))
        bad = detect_or_skip(det, Frame(1, 33.0, img.astype(np.float32), "test"))   # not uint8
        again = detect_or_skip(det, Frame(2, 66.0, img, "test"))
    assert good is not None and len(good) == 1
    assert bad is None
    assert again is not None and len(again) == 1   # the detector goes on after the bad frame


def test_the_link_counts_lost_commands_and_reconnects_to_a_restarted_robot():
    spec = load_robot("mitra")
    srv = ServerThread(CommandServer(spec, backend=LogBackend(spec), stale_timeout=5.0)).start()
    port = srv.port
    link = RobotLink(f"tcp://127.0.0.1:{port}", robot="mitra", reconnect_s=0.1)
    try:
        cmd = np.asarray(spec.safe, dtype=float)
        assert link.send_joint_command(cmd) and link.send_task_command("home")
        srv.stop()
        t0 = time.monotonic()
        while link.connected and time.monotonic() - t0 < 5:   # the reader thread sees the robot side close
            time.sleep(0.02)
        assert not link.send_joint_command(cmd) and link.lost >= 1
        srv = ServerThread(CommandServer(spec, port=port, backend=LogBackend(spec), stale_timeout=5.0)).start()
        t0 = time.monotonic()
        while not link.send_joint_command(cmd):
            assert time.monotonic() - t0 < 10
            time.sleep(0.05)
        assert link.reconnects == 1 and link.sent >= 3
        t0 = time.monotonic()
        while link.replies()["acks"] < 3 and time.monotonic() - t0 < 5:
            time.sleep(0.02)
        assert link.replies()["acks"] >= 3 and not link.replies()["errors"]   # summed over both connections
    finally:
        link.close()
        srv.stop()
    with pytest.raises(LinkError, match="cannot reach the robot"):
        RobotLink(f"tcp://127.0.0.1:{port}", timeout=0.5)
