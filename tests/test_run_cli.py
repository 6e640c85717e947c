"""``handsyn run`` and ``handsyn robots serve`` from the command line."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from handsyn.cli.main import main
from handsyn.demo import media_path


def test_run_reports_counts_and_latency(tmp_path, capsys):
    video = media_path("human_hand_video.mp4")
    out = tmp_path / "sbs.mp4"
    rc = main(["run", "--source", str(video), "--robot", "sr_fingers", "--mapping", "synergy",
               "--max-frames", "12", "--render", str(out), "--json"])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["frames"] == 12 and rep["frames_with_hand"] == 12 and rep["robot"] == "sr_fingers"
    assert rep["latency"]["mapping"]["n"] == 12 and rep["latency"]["mapping"]["p99_ms"] > 0
    assert rep["tracking_error_rad"]["median"] < 0.2
    import imageio.v3 as iio
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == 12 and frames.shape[1] == 480      # person | robot, 480 high


@pytest.mark.parametrize("argv, message", [
    (["run", "--source", "nope.mp4"], "--source nope.mp4: no such file"),
    (["run", "--source", "0", "--link", "http://x"], "link URL must look like tcp://"),
    (["run", "--source", "0", "--robot", "wall-e"], "unknown robot 'wall-e'"),
    (["run", "--source", "0", "--max-frames", "0"], "--max-frames must be at least 1"),
    (["run", "--source", "0", "--link", "tcp://127.0.0.1:99999"], "link URL must look like tcp://"),
    (["run", "--source", "0", "--link", "tcp://127.0.0.1:abc"], "link URL must look like tcp://"),
])
def test_run_bad_arguments_give_one_line_errors(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("handsyn: error: ") and message in err


def test_serve_bad_port_busy_port_and_bad_timeout_are_one_line_errors(tmp_path, capsys):
    import socket
    with socket.create_server(("127.0.0.1", 0)) as busy:
        taken = busy.getsockname()[1]
        for argv, message in [
            (["--port", "99999"], "--port must be 0-65535"),
            (["--port", "0", "--stale-timeout", "-1"], "--stale-timeout must be > 0"),
            (["--port", str(taken), "--record", str(tmp_path / "x.mcap")], f"cannot listen on 127.0.0.1:{taken}"),
        ]:
            assert main(["robots", "serve", "mitra", *argv]) == 2
            err = capsys.readouterr().err
            assert err.startswith("handsyn: error: ") and message in err, err
    assert not list(tmp_path.iterdir())          # no recording (nor its temporary file) from a server that never ran


def test_serve_with_duration_exits_cleanly(tmp_path, capsys):
    rc = main(["robots", "serve", "mitra", "--port", "0", "--duration", "0.3", "--port-file", str(tmp_path / "p")])
    assert rc == 0
    out = capsys.readouterr().out
    assert "listening on tcp://127.0.0.1:" in out and "served 0 clients" in out
    assert int((tmp_path / "p").read_text()) > 0


@pytest.mark.slow
def test_sigterm_ends_a_run_cleanly_with_complete_recording_and_video(tmp_path):
    """A camera never ends: a signal is how a live run stops. The MCAP and the MP4 must then be complete files
    holding every frame processed, and the report still printed."""
    from handsyn.link import read_joint_states

    video = media_path("human_hand_video.mp4")   # 621 frames: ~20 s when paced
    mcap, mp4 = tmp_path / "run.mcap", tmp_path / "run.mp4"
    proc = subprocess.Popen([sys.executable, "-m", "handsyn.cli.main", "run", "--source", str(video),
                             "--robot", "mitra", "--realtime", "--record", str(mcap), "--render", str(mp4),
                             "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        t0 = time.monotonic()   # the video's temporary file grows once frames are being processed
        while not any(p.stat().st_size > 0 for p in tmp_path.glob(".run.mp4.*")):
            assert proc.poll() is None and time.monotonic() - t0 < 120, proc.stderr.read()[-2000:]
            time.sleep(0.05)
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err[-2000:]
    rep = json.loads(out)
    assert rep["interrupted"] is True and 0 < rep["frames"] < 621
    msgs = read_joint_states(mcap)
    assert len(msgs) == rep["recorded"] == rep["frames_with_hand"] > 0
    import imageio.v3 as iio
    assert iio.imread(mp4, index=None).shape[0] == rep["frames"]
    assert not list(tmp_path.glob(".run.*"))                      # no temporary files left behind
