"""``handsyn run`` and ``handsyn robots serve`` from the command line."""
from __future__ import annotations

import json

import pytest
from conftest import shared_path

from handsyn.cli.main import main


def test_run_reports_counts_and_latency(tmp_path, capsys):
    video = shared_path("hand_media", "human_hand_video.mp4")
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
])
def test_run_bad_arguments_give_one_line_errors(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("handsyn: error: ") and message in err


def test_serve_with_duration_exits_cleanly(tmp_path, capsys):
    rc = main(["robots", "serve", "mitra", "--port", "0", "--duration", "0.3", "--port-file", str(tmp_path / "p")])
    assert rc == 0
    out = capsys.readouterr().out
    assert "listening on tcp://127.0.0.1:" in out and "served 0 clients" in out
    assert int((tmp_path / "p").read_text()) > 0
