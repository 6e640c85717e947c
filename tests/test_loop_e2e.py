"""End to end: real video -> landmarks -> gesture -> synergies -> mapping -> TCP -> a robot server in another
process driving MuJoCo; the simulated joints track the targets and the MCAP holds one message per hand frame."""
from __future__ import annotations

import os
import subprocess
import sys
import time

import imageio_ffmpeg
import numpy as np
import pytest
from handsyn.datasets import landmarks_array, read_landmark_table
from handsyn.demo import media_path
from handsyn.link import CommandClient, read_joint_states
from handsyn.robots import load_robot
from handsyn.runtime import LoopConfig, run_loop

N_FRAMES = 60
SETTLED_BOUND_RAD = 0.02   # |MuJoCo joint - last target| once settled (within 10 s; about 0.5 s unloaded)


@pytest.fixture
def robot_server(tmp_path):
    port_file = tmp_path / "port"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "handsyn.cli.main", "robots", "serve", "mitra", "--sim", "--port", "0",
         "--port-file", str(port_file), "--stale-timeout", "5", "--duration", "120",
         "--record", str(tmp_path / "server.mcap")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    t0 = time.monotonic()
    while not port_file.exists():
        if proc.poll() is not None or time.monotonic() - t0 > 60:
            proc.kill()
            pytest.fail(f"robot server did not start: {proc.communicate()[1][-2000:]}")
        time.sleep(0.05)
    yield f"tcp://127.0.0.1:{int(port_file.read_text())}", proc
    if proc.poll() is None:
        proc.kill()
        proc.wait(10)


@pytest.mark.slow
def test_video_to_simulated_robot_over_tcp(tmp_path, robot_server):
    video = media_path("human_hand_video.mp4")
    url, proc = robot_server
    mcap = tmp_path / "commands.mcap"
    report = run_loop(LoopConfig(source=str(video), robot="mitra", mapping="joint", link=url, record=mcap,
                                 max_frames=N_FRAMES))
    assert report["frames"] == N_FRAMES
    assert report["frames_with_hand"] == N_FRAMES          # MediaPipe finds the hand in every frame of this clip
    assert report["commands_sent"] == report["frames_with_hand"] and report["link_errors"] == 0
    assert set(report["latency"]) >= {"landmarks", "angles", "gesture", "synergy", "mapping", "send"}

    spec = load_robot("mitra")
    with CommandClient(url) as c:   # let the simulation settle (the server process may be starved for CPU)
        t0 = time.monotonic()
        while True:
            st = c.status()
            settled = np.max(np.abs(np.array(st["measured"]) - np.array(st["command"]))) < SETTLED_BOUND_RAD
            if settled or time.monotonic() - t0 > 10:
                break
            time.sleep(0.1)
    assert st["counts"]["joint_command"] == report["frames_with_hand"]
    assert not {k for k in st["counts"] if k not in ("hello", "joint_command", "status")}   # no errors
    measured, command = np.array(st["measured"]), np.array(st["command"])
    assert np.max(np.abs(measured - command)) < SETTLED_BOUND_RAD
    assert spec.within_limits(command)
    assert np.any(np.abs(command - spec.safe) > 0.05)      # the robot moved away from its rest posture

    msgs = read_joint_states(mcap)
    assert len(msgs) == report["frames_with_hand"]
    assert msgs[0]["name"] == list(spec.joints) and msgs[0]["frame_id"] == "mitra"
    pos = np.array([m["position"] for m in msgs])
    assert np.all(pos >= spec.lower) and np.all(pos <= spec.upper)
    assert pos[-1] == pytest.approx(command)               # the last recorded command is what the robot holds
    t = np.array([m["t"] for m in msgs])
    assert np.all(np.diff(t) >= 0)

    # SIGTERM stops the server cleanly and completes its own recording of the applied commands
    proc.terminate()
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err[-2000:]
    assert "served" in out
    applied = read_joint_states(mcap.parent / "server.mcap")
    assert len(applied) >= report["frames_with_hand"]      # plus the rate-limited moves between commands
    assert applied[-1]["position"] == pytest.approx(command)


@pytest.mark.slow
def test_the_loop_reconnects_when_the_robot_server_restarts():
    """The robot side restarts mid-run (a crash, a redeploy): the loop keeps going, counts the lost commands and
    reconnects on its own; the new server gets commands from the same run."""
    import threading

    from handsyn.link import CommandServer, ServerThread

    video = media_path("human_hand_video.mp4")
    spec = load_robot("mitra")
    first = CommandServer(spec, stale_timeout=5.0)
    srv = ServerThread(first).start()
    port = srv.port
    stop = threading.Event()
    cfg = LoopConfig(source=str(video), robot="mitra", link=f"tcp://127.0.0.1:{port}", realtime=True,
                     reconnect_s=0.2, stop=stop)
    out: dict = {}
    th = threading.Thread(target=lambda: out.update(run_loop(cfg)))
    th.start()
    try:
        def count(server):
            return srv.call(lambda: server.counts["joint_command"])
        t0 = time.monotonic()
        while count(first) < 5:
            assert th.is_alive() and time.monotonic() - t0 < 60
            time.sleep(0.05)
        srv.stop()                                               # the robot side goes away ...
        time.sleep(0.5)
        second = CommandServer(spec, port=port, stale_timeout=5.0)
        srv = ServerThread(second).start()                       # ... and comes back on the same port
        t0 = time.monotonic()
        while count(second) < 5:
            assert th.is_alive() and time.monotonic() - t0 < 30
            time.sleep(0.05)
    finally:
        stop.set()
        th.join(30)
        srv.stop()
    assert out["interrupted"] and out["reconnects"] >= 1
    assert out["commands_sent"] + out["link_errors"] == out["frames_with_hand"]
    assert out["link_replies"]["acks"] >= 10 and not out["link_replies"]["errors"]


def test_one_pass_writes_the_annotated_person_video_and_the_landmark_table(tmp_path):
    """What ``handsyn demo`` reads from the loop: every frame of the person, annotated, and the table of every
    hand detected, from the same pass that commands the robot (the video is detected once)."""
    video = media_path("human_hand_video.mp4")
    report = run_loop(LoopConfig(source=str(video), robot="mitra", mapping="joint", max_frames=6,
                                 annotated=tmp_path / "person.mp4", landmarks=tmp_path / "hands.csv"))
    assert report["frames"] == report["frames_with_hand"] == 6
    assert report["latency"]["landmarks"]["n"] == 6 and report["latency"]["annotate"]["n"] == 6
    reader = imageio_ffmpeg.read_frames(report["annotated"])
    meta = next(reader)
    assert meta["size"] == (1280, 720) and sum(1 for _ in reader) == 6
    table = read_landmark_table(report["landmarks"])
    assert table["frame"].tolist() == list(range(6)) and landmarks_array(table).shape == (6, 21, 3)
