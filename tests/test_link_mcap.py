"""MCAP recording of the command stream as ROS 2 sensor_msgs/msg/JointState."""
from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader

from handsyn.link import JointStateRecorder, read_joint_states


def test_mcap_round_trip_with_ros2_schema(tmp_path):
    path = tmp_path / "cmd.mcap"
    names = ["thumb", "index", "middle", "ring", "pinky"]
    with JointStateRecorder(path, frame_id="mitra") as rec:
        for k in range(25):
            rec.write(names, np.full(5, 0.01 * k), t=1000.0 + k / 30)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = {s.name for s in summary.schemas.values()}
        assert schemas == {"sensor_msgs/msg/JointState"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert summary.statistics.message_count == 25
    msgs = read_joint_states(path)
    assert len(msgs) == 25
    assert msgs[7]["name"] == names and msgs[7]["position"] == pytest.approx([0.07] * 5)
    assert msgs[7]["frame_id"] == "mitra"
    assert msgs[7]["t"] == pytest.approx(1000.0 + 7 / 30, abs=1e-6)


def test_failed_recording_leaves_no_file(tmp_path):
    path = tmp_path / "cmd.mcap"
    with pytest.raises(RuntimeError):
        with JointStateRecorder(path) as rec:
            rec.write(["a"], [0.0], t=0.0)
            raise RuntimeError("loop crashed")
    assert not path.exists() and list(tmp_path.iterdir()) == []
