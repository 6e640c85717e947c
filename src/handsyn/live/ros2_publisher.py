"""A ROS 2 publisher fed by the loop (``handsyn run --ros2``): the channels of :mod:`handsyn.link.channels` as
ROS 2 topics, through ``rclpy``.

Published (node ``handsyn``): ``/joint_states`` (``sensor_msgs/msg/JointState``, every MJCF joint),
``/handsyn/joint_command`` (``sensor_msgs/msg/JointState``, the command joints: what a ros2_control position
controller takes, see docs/foxglove-ros2.md), ``/hand/gesture`` (``std_msgs/msg/String``), ``/robot_description``
(``std_msgs/msg/String``, the MJCF, transient-local like robot_state_publisher's) and ``/tf``
(``tf2_msgs/msg/TFMessage``) when ``tf2_msgs`` is importable.

``rclpy`` comes from a ROS 2 installation (``source /opt/ros/jazzy/setup.bash``) or from the third-party PyPI
wheels (``pip install 'ros-jazzy-rclpy[fastrtps]' ros-jazzy-sensor-msgs ros-jazzy-std-msgs
ros-jazzy-geometry-msgs``; no ``tf2_msgs`` wheel exists there, so ``/tf`` needs the installation). Without it,
:meth:`Ros2Sink.check` raises one :class:`~handsyn.errors.InputError` saying what to source.
"""
from __future__ import annotations

import importlib
import importlib.util
import time
from pathlib import Path
from typing import Any

import numpy as np

from handsyn.errors import InputError
from handsyn.link import channels as ch
from handsyn.link.robot_frames import RobotFrames, robot_frames_or_none
from handsyn.robots import resolve_mjcf
from handsyn.runtime.sinks import FrameEvent, LatestOnlySink

__all__ = ["Ros2Sink", "ros2_available", "ROS2_HOWTO"]

ROS2_HOWTO = ("source your ROS 2 installation first (source /opt/ros/jazzy/setup.bash), or run from a virtual "
              "environment with the PyPI wheels: pip install 'ros-jazzy-rclpy[fastrtps]' ros-jazzy-sensor-msgs "
              "ros-jazzy-std-msgs ros-jazzy-geometry-msgs")


def ros2_available() -> str | None:
    """None when ``rclpy``, ``sensor_msgs`` and ``std_msgs`` import; else why not (the message to print)."""
    for module in ("rclpy", "sensor_msgs.msg", "std_msgs.msg"):
        top = module.split(".")[0]
        if importlib.util.find_spec(top) is None:
            return f"--ros2 needs a ROS 2 Python stack: {top} is not importable; {ROS2_HOWTO}"
        try:
            importlib.import_module(module)
        except Exception as exc:   # a ROS install's C libraries not on LD_LIBRARY_PATH, a Python mismatch
            return f"--ros2: {module} does not import ({type(exc).__name__}: {exc}); {ROS2_HOWTO}"
    return None


class Ros2Sink(LatestOnlySink):
    """Publish each frame on ROS 2 topics (see the module docstring).

    Parameters
    ----------
    node_name : str
        The ROS 2 node's name.
    wait_for_subscribers : float
        Before the first frame, wait up to this many seconds until every topic has a subscriber (DDS discovery
        takes a few hundred ms; messages published before it are not delivered to volatile subscribers). 0: don't.
    """

    name = "ros2"

    def __init__(self, node_name: str = "handsyn", wait_for_subscribers: float = 0.0) -> None:
        super().__init__()
        self.node_name = node_name
        self.wait_for_subscribers = float(wait_for_subscribers)
        self.frames: RobotFrames | None = None
        self.robot_note: str | None = None
        self.tf_note: str | None = None
        self.messages = 0
        self._node: Any = None
        self._ctx: Any = None
        self._pubs: dict[str, Any] = {}

    @staticmethod
    def check() -> None:
        """Raise the one InputError saying what to source when no ROS 2 Python stack imports."""
        why = ros2_available()
        if why is not None:
            raise InputError(why)

    def start(self) -> None:
        self.check()
        import rclpy
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String

        assert self.spec is not None
        self._JointState, self._String = JointState, String
        self.frames, self.robot_note = robot_frames_or_none(self.spec, self.mjcf)
        self._ctx = rclpy.Context()
        rclpy.init(context=self._ctx, signal_handler_options=SignalHandlerOptions.NO)  # Ctrl-C stays handsyn's
        self._node = rclpy.create_node(self.node_name, context=self._ctx)
        n = self._node
        self._pubs[ch.JOINT_COMMAND] = n.create_publisher(JointState, ch.JOINT_COMMAND, 10)
        self._pubs[ch.GESTURE] = n.create_publisher(String, ch.GESTURE, 10)
        if self.frames is not None:
            self._pubs[ch.JOINT_STATES] = n.create_publisher(JointState, ch.JOINT_STATES, 10)
            latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self._pubs[ch.ROBOT_DESCRIPTION] = n.create_publisher(String, ch.ROBOT_DESCRIPTION, latched)
            try:
                from geometry_msgs.msg import TransformStamped
                from tf2_msgs.msg import TFMessage

                self._TF, self._TransformStamped = TFMessage, TransformStamped
                self._pubs[ch.TF] = n.create_publisher(TFMessage, ch.TF, 100)
            except ImportError as exc:
                self.tf_note = (f"/tf not published: {exc} (no tf2_msgs wheel on PyPI; source "
                                f"/opt/ros/jazzy/setup.bash for it)")
            try:
                text = Path(resolve_mjcf(self.spec, self.mjcf)).read_text()
                self._pubs[ch.ROBOT_DESCRIPTION].publish(String(data=text))
                self.messages += 1
            except (OSError, UnicodeDecodeError):
                pass
        deadline = time.monotonic() + self.wait_for_subscribers
        while time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in self._pubs.values()):
            time.sleep(0.02)

    def _stamp(self, header: Any, ns: int, frame_id: str) -> None:
        t = ch.ros_time(ns)
        header.stamp.sec, header.stamp.nanosec = t["sec"], t["nanosec"]
        header.frame_id = frame_id

    def _joint_state(self, names: list[str], q: np.ndarray, ns: int) -> Any:
        assert self.spec is not None
        m = self._JointState()
        self._stamp(m.header, ns, self.spec.name)
        m.name = list(names)
        m.position = [float(v) for v in q]
        return m

    def handle(self, event: FrameEvent) -> None:
        assert self.spec is not None
        ns, res = int(event.stamp_ns), event.result
        cmd = np.asarray(res.command, dtype=float)
        self._pubs[ch.JOINT_COMMAND].publish(self._joint_state(self.spec.joints, cmd, ns))
        self.messages += 1
        frames = self.frames
        if frames is not None:
            self._pubs[ch.JOINT_STATES].publish(self._joint_state(frames.joint_names, frames.joint_positions(cmd), ns))
            self.messages += 1
            if ch.TF in self._pubs:
                t, q = frames.transforms(cmd)
                msg = self._TF()
                out = []
                for parent, child, tr, rot in zip(frames.parents, frames.children, t, q):
                    ts = self._TransformStamped()
                    self._stamp(ts.header, ns, parent)
                    ts.child_frame_id = child
                    ts.transform.translation.x, ts.transform.translation.y, ts.transform.translation.z = map(float, tr)
                    r = ts.transform.rotation
                    r.x, r.y, r.z, r.w = map(float, rot)
                    out.append(ts)
                msg.transforms = out
                self._pubs[ch.TF].publish(msg)
                self.messages += 1
        self._pubs[ch.GESTURE].publish(self._String(data=(res.gesture or "") if res.ok else ""))
        self.messages += 1

    def stop(self) -> dict[str, Any]:
        if self._node is not None:
            self._node.destroy_node()
            self._node = None
        if self._ctx is not None:
            try:
                self._ctx.try_shutdown()
            except Exception:   # already shut down (a signal handler of rclpy's)
                pass
            self._ctx = None
        out: dict[str, Any] = {"node": self.node_name, "messages": self.messages, "topics": sorted(self._pubs)}
        if self.robot_note:
            out["robot_channels"] = f"no /joint_states, /tf or /robot_description: {self.robot_note}"
        if self.tf_note:
            out["tf"] = self.tf_note
        return out
