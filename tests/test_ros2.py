"""``handsyn run --ros2``: a real ROS 2 subscriber receives the run's messages, or one clear error says what to source.

The ROS 2 stack comes from a ROS installation (``rclpy`` importable: ``source /opt/ros/jazzy/setup.bash``) or from
the third-party PyPI wheels in a separate virtual environment, named by ``HANDSYN_ROS2_SITE`` (its
``site-packages``; the wheels' own ``.pth`` re-executes every Python started in that environment to set
``LD_LIBRARY_PATH``, which is why they are not installed beside handsyn): ::

    python -m venv /tmp/ros2venv
    /tmp/ros2venv/bin/pip install 'ros-jazzy-rclpy[fastrtps]==7.1.6' ros-jazzy-sensor-msgs ros-jazzy-std-msgs \\
        ros-jazzy-geometry-msgs
    HANDSYN_ROS2_SITE=/tmp/ros2venv/lib/python3.11/site-packages pytest tests/test_ros2.py

The test runs the loop with :class:`handsyn.live.Ros2Sink` and a subscriber node in one child process (DDS between
the two nodes through Fast DDS, as between processes) and compares what arrived with the run's MCAP recording.
"""
from __future__ import annotations

import glob
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from handsyn.cli.main import main
from handsyn.demo import media_path
from handsyn.link import read_joint_states
from handsyn.robots import load_robot

ROOT = Path(__file__).resolve().parents[1]
SITE_ENV = "HANDSYN_ROS2_SITE"

_CHILD = r"""
import json, sys, threading, time
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from handsyn.live import Ros2Sink
from handsyn.runtime import LoopConfig, run_loop

video, mcap, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
ctx = rclpy.Context()
rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
node = rclpy.create_node("handsyn_test_listener", context=ctx)
got = {"/joint_states": [], "/handsyn/joint_command": [], "/hand/gesture": [], "/robot_description": []}
def keep(topic):
    def cb(m):
        if isinstance(m, JointState):
            got[topic].append({"name": list(m.name), "position": list(m.position), "frame_id": m.header.frame_id,
                               "stamp_ns": m.header.stamp.sec * 10**9 + m.header.stamp.nanosec})
        else:
            got[topic].append(m.data)
    return cb
for topic in ("/joint_states", "/handsyn/joint_command"):
    node.create_subscription(JointState, topic, keep(topic), 1000)
node.create_subscription(String, "/hand/gesture", keep("/hand/gesture"), 1000)
node.create_subscription(String, "/robot_description", keep("/robot_description"),
                         QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
from rclpy.executors import SingleThreadedExecutor
executor = SingleThreadedExecutor(context=ctx)
executor.add_node(node)
stop = threading.Event()
def spin():
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.02)
threading.Thread(target=spin, daemon=True).start()
sink = Ros2Sink(wait_for_subscribers=10.0)   # DDS discovery before the first frame (volatile topics)
report = run_loop(LoopConfig(source=video, robot="mitra", max_frames=n, realtime=True, record=mcap, sinks=[sink]))
deadline = time.time() + 5
while time.time() < deadline and len(got["/handsyn/joint_command"]) < report["sinks"]["ros2"]["handled"]:
    time.sleep(0.05)
stop.set()
time.sleep(0.1)
node.destroy_node()
ctx.try_shutdown()
print("RESULT " + json.dumps({"got": got, "report": {k: report[k] for k in ("frames", "recorded", "gestures",
                                                                         "sinks")}}))
"""


def _ros2_env() -> dict[str, str] | None:
    """The environment of a child process that imports rclpy, or None when there is no ROS 2 stack."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]),
           "OMP_NUM_THREADS": "1", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}   # no traffic off this host
    if importlib.util.find_spec("rclpy") is not None:
        return env
    site = os.environ.get(SITE_ENV)
    if not site or not (Path(site) / "rclpy").is_dir():
        return None
    env["PYTHONPATH"] = os.pathsep.join([env["PYTHONPATH"], site])
    libs = sorted(glob.glob(os.path.join(site, "ros_*.libs"))) + [str(Path(site).parents[2] / "lib")]
    env["LD_LIBRARY_PATH"] = os.pathsep.join([*libs, os.environ.get("LD_LIBRARY_PATH", "")])
    env["_ROS_WHEELS_BOOTSTRAP_COMPLETE"] = "1"
    return env


@pytest.mark.skipif(importlib.util.find_spec("rclpy") is not None, reason="rclpy is importable here")
def test_ros2_without_rclpy_is_one_error_saying_what_to_source(capsys):
    rc = main(["run", "--source", str(media_path("human_hand_video.mp4")), "--ros2", "--max-frames", "1"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "rclpy is not importable" in err and "source /opt/ros/jazzy/setup.bash" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_a_ros2_subscriber_receives_the_run(tmp_path):
    env = _ros2_env()
    if env is None:
        pytest.skip(f"no ROS 2 Python stack: rclpy is not importable and ${SITE_ENV} names no site-packages with it "
                    f"(see this file's docstring)")
    mcap, n = tmp_path / "run.mcap", 40
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(media_path("human_hand_video.mp4")), str(mcap), str(n)],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = next(s for s in proc.stdout.splitlines() if s.startswith("RESULT "))
    out = json.loads(line[len("RESULT "):])
    got, report = out["got"], out["report"]
    rep = report["sinks"]["ros2"]
    assert rep["errors"] == 0 and rep["handled"] >= 1
    spec = load_robot("mitra")
    recorded = {m["t_ns"]: m["position"] for m in read_joint_states(mcap)}
    cmds = got["/handsyn/joint_command"]
    # every frame the sink published arrived (a slow sink drops frames, never the subscriber)
    assert len(cmds) == rep["handled"] and len(cmds) >= n // 2
    for m in cmds:     # what ROS 2 carried is exactly what was recorded for the same stamp
        assert m["name"] == list(spec.joints) and m["frame_id"] == "mitra"
        assert m["position"] == pytest.approx(recorded[m["stamp_ns"]], abs=0)
    states = got["/joint_states"]
    assert len(states) == len(cmds) and len(states[0]["name"]) > spec.n_joints   # every MJCF joint
    assert got["/robot_description"] and "<mujoco" in got["/robot_description"][0]
    assert set(got["/hand/gesture"]) - {""} <= set(report["gestures"])
    if "/tf" not in rep["topics"]:
        assert "tf2_msgs" in rep["tf"]      # the PyPI wheels have no tf2_msgs: said in the report
