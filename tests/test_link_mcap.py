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


def test_served_recording_respects_the_velocity_limit_between_stamps(tmp_path):
    """The server stamps each recorded JointState with the instant the command was applied, on the clock its rate
    limiter uses: so |dq| / dt <= velocity limit for every consecutive pair read back from the file, even with a
    robot driver whose apply() takes a variable time (it used to be stamped after apply, with another clock)."""
    import time

    from handsyn.link import CommandClient, CommandServer, LogBackend, ServerThread
    from handsyn.robots import load_robot

    class SlowDriver(LogBackend):  # a servo bus that sometimes takes 15 ms to accept a command
        calls = 0

        def apply(self, positions, t):
            self.calls += 1
            if self.calls % 2:
                time.sleep(0.015)
            super().apply(positions, t)

    spec = load_robot("mitra")
    path = tmp_path / "served.mcap"
    rec = JointStateRecorder(path, frame_id=spec.name)
    server = CommandServer(spec, backend=SlowDriver(spec), stale_timeout=5.0, recorder=rec)
    with ServerThread(server) as srv, CommandClient(f"tcp://127.0.0.1:{srv.port}") as c:
        for target in (spec.upper, spec.lower, spec.upper):     # three full sweeps at the velocity limit
            c.send_joint_command(target.copy())
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline and not np.allclose(c.status()["command"], target):
                time.sleep(0.02)
    rec.close()
    msgs = read_joint_states(path)
    assert len(msgs) >= 30
    q = np.array([m["position"] for m in msgs])
    t_ns = np.array([m["t_ns"] for m in msgs])
    assert np.all(np.diff(t_ns) > 0)
    speed = np.abs(np.diff(q, axis=0)) / (np.diff(t_ns)[:, None] / 1e9)     # rad/s, per joint and pair
    assert np.all(speed <= spec.velocity * (1 + 1e-9) + 1e-9), speed.max()
    assert speed.max() > 0.5 * spec.velocity.max()                           # it did move at about the limit
    assert abs(msgs[0]["t"] - time.time()) < 60                              # Unix time
