"""``handsyn run --record``: each command is stamped with its frame's capture time (on a Unix-time base taken once),
so the recording's stamps are as far apart as the frames, however fast the file was processed."""
from __future__ import annotations

import json
import time

import numpy as np

from handsyn.capture import iter_frames
from handsyn.cli.main import main
from handsyn.demo import media_path
from handsyn.link import read_joint_states


def test_recorded_stamps_are_the_frames_capture_times_on_one_unix_base(tmp_path, capsys):
    video = media_path("human_hand_video.mp4")
    mcap = tmp_path / "run.mcap"
    before = time.time_ns()
    rc = main(["run", "--source", str(video), "--robot", "mitra", "--max-frames", "10", "--record", str(mcap),
               "--json"])
    after = time.time_ns()
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    msgs = read_joint_states(mcap)
    assert len(msgs) == rep["recorded"] == rep["frames_with_hand"] == 10
    frame_ns = np.array([round(f.timestamp_ms / 1000.0 * 1e9) for f, _ in zip(iter_frames(video), range(10))])
    stamps = np.array([m["t_ns"] for m in msgs])
    # the frame steps exactly (33.3 ms at 30 fps), not the time each frame took to process
    np.testing.assert_array_equal(np.diff(stamps), np.diff(frame_ns))
    assert before <= stamps[0] - frame_ns[0] <= after          # the base: Unix time when the run began
    assert stamps[-1] < after + 10**9
