"""Write a command stream to MCAP as ROS 2 ``sensor_msgs/msg/JointState`` (opens in Foxglove and ROS 2 tools).

Given the robot (``robot=``), the file also holds what Foxglove's 3-D panel needs to draw the run
(:mod:`handsyn.link.channels`): ``/joint_states`` (every MJCF joint), ``/tf`` (every link, from MuJoCo forward
kinematics of each command, and the person's hand frame), ``/robot_description`` (the MJCF) and ``/robot_scene``
(the robot's geoms, written once), and per frame with a hand ``/hand/landmarks`` and ``/hand/gesture``
(:meth:`JointStateRecorder.write_hand`). The command channel and :func:`read_joint_states` are unchanged.
"""
from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from handsyn import robots   # lazy: nothing of it loads unless the recording draws the robot
from handsyn.atomic import atomic_path
from handsyn.link import channels as ch
from handsyn.link.robot_frames import RobotFrames, robot_frames_or_none

if TYPE_CHECKING:
    from handsyn.robots import RobotSpec

__all__ = ["JointStateRecorder", "JOINT_STATE_MSGDEF", "read_joint_states", "DEFAULT_TOPIC"]

DEFAULT_TOPIC = ch.JOINT_COMMAND
# sensor_msgs/msg/JointState with its dependencies, in the concatenated ROS 2 .msg form MCAP expects
JOINT_STATE_MSGDEF = ch.JOINT_STATE_DEF


class JointStateRecorder:
    """Record joint commands to an MCAP file, written atomically (complete on :meth:`close`, else absent).

    Parameters
    ----------
    path : path-like
        Output ``.mcap`` file.
    topic : str
        Topic of the commands.
    frame_id : str
        ``header.frame_id`` (the robot name).
    robot : RobotSpec, optional
        The robot: adds ``/joint_states``, ``/tf``, ``/robot_description`` and ``/robot_scene`` (needs its MJCF;
        without one the file holds the commands only and :attr:`robot_channels_note` says why).
    mjcf : path, optional
        The robot's MJCF (``--mjcf``).
    frames : RobotFrames, optional
        Already built kinematics of ``robot`` (else built here).

    Examples
    --------
    >>> with JointStateRecorder("out.mcap", frame_id="mitra") as rec:   # doctest: +SKIP
    ...     rec.write(["index"], [0.5], t=1.0)
    """

    def __init__(self, path: str | os.PathLike[str], topic: str = DEFAULT_TOPIC, frame_id: str = "",
                 robot: RobotSpec | None = None, mjcf: str | os.PathLike[str] | None = None,
                 frames: RobotFrames | None = None) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self.topic = topic
        self.frame_id = frame_id
        self.count = 0
        self.frames = frames
        self.robot_channels_note: str | None = None
        if robot is not None and frames is None:
            self.frames, self.robot_channels_note = robot_frames_or_none(robot, mjcf)
        self._ctx = atomic_path(self.path)
        self._tmp = self._ctx.__enter__()
        self._file = open(self._tmp, "wb")
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2" if self.frames is None else "", library="handsyn")
        self._channels: dict[str, int] = {}
        self._enc: ch.FrameEncoder | None = None
        self._enc_names: tuple[str, ...] = ()
        self._generic_command = ch.encoder(ch.CHANNELS[ch.JOINT_COMMAND])
        self._seq: dict[str, int] = {}
        self._schemas: dict[tuple[str, str], int] = {}
        self._last_ns: int | None = None
        self._closed = False
        self._mjcf_text: str | None = None
        if self.frames is not None:
            try:
                self._mjcf_text = Path(robots.resolve_mjcf(self.frames.spec, mjcf)).read_text()
            except (OSError, UnicodeDecodeError):
                self._mjcf_text = None

    # ---- channels ----------------------------------------------------------------------------------------
    def _channel_id(self, topic: str, spec: ch.ChannelSpec) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            key = (spec.schema_name, spec.schema_encoding)
            sid = self._schemas.get(key)
            if sid is None:
                sid = self._schemas[key] = self._writer.register_schema(spec.schema_name, spec.schema_encoding,
                                                                        spec.schema_data)
            cid = self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding=spec.message_encoding, schema_id=sid)
        return cid

    def _write(self, topic: str, data: bytes, stamp_ns: int) -> None:
        """One message of a channel of :data:`handsyn.link.channels.CHANNELS` (the commands: on ``self.topic``)."""
        spec = ch.CHANNELS[topic]
        if topic == ch.JOINT_COMMAND:
            topic = self.topic
        cid = self._channel_id(topic, spec)
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        self._writer.add_message(channel_id=cid, log_time=stamp_ns, publish_time=stamp_ns, sequence=seq, data=data)

    def _encoder(self, names: Sequence[str]) -> ch.FrameEncoder:
        key = tuple(str(n) for n in names)
        if self._enc is None or self._enc_names != key:
            frames = self.frames if self.frames is not None and key == tuple(self.frames.spec.joints) else None
            self._enc, self._enc_names = ch.FrameEncoder(key, self.frame_id, frames, self._mjcf_text), key
        return self._enc

    # ---- what callers write ------------------------------------------------------------------------------
    def write(self, names: Sequence[str], positions: Sequence[float] | np.ndarray, t: float,
              velocity: Sequence[float] | None = None) -> None:
        """Append one JointState message; ``t`` is the command time in seconds (Unix time or stream time)."""
        self.write_ns(names, positions, int(round(float(t) * 1e9)), velocity)

    def write_ns(self, names: Sequence[str], positions: Sequence[float] | np.ndarray, stamp_ns: int,
                 velocity: Sequence[float] | None = None) -> None:
        """Append one JointState message stamped ``stamp_ns`` (integer nanoseconds: no rounding between stamps);
        with the robot's kinematics, also its ``/joint_states`` and ``/tf`` at this command."""
        ns = int(stamp_ns)
        q = np.asarray(positions, dtype=float)
        enc = self._encoder(names) if q.shape == (len(names),) else None
        if enc is not None and self._last_ns is None:
            for topic, data in enc.robot(ns):
                self._write(topic, data, ns)
        if enc is not None and velocity is None:
            out = enc.command(q, ns)
        else:   # the general (slower) encoder
            msg = ch.joint_state_msg(names, positions, ns, self.frame_id, velocity)
            out = [(ch.JOINT_COMMAND, self._generic_command(msg))] + (enc.command(q, ns)[1:] if enc else [])
        for topic, data in out:
            self._write(topic, data, ns)
        self.count += 1
        self._last_ns = ns

    def write_hand(self, world_landmarks: np.ndarray | None, gesture: str | None, handedness: str = "",
                   stamp_ns: int | None = None, frame: int = -1) -> None:
        """Append the person's hand (``/hand/landmarks``: world landmarks (21, 3) m, None: no hand) and the
        gesture (``/hand/gesture``), stamped ``stamp_ns`` (default: the last command's stamp)."""
        ns = self._last_ns if stamp_ns is None else int(stamp_ns)
        if ns is None or self._enc is None:
            return
        for topic, data in self._enc.hand(world_landmarks, gesture, handedness, ns, frame):
            self._write(topic, data, ns)

    @property
    def topics(self) -> list[str]:
        """The topics written so far."""
        return list(self._channels)

    def close(self) -> None:
        """Finish the file and move it into place."""
        if self._closed:
            return
        self._closed = True
        self._writer.finish()
        self._file.close()
        self._ctx.__exit__(None, None, None)

    def abort(self) -> None:
        """Drop the partial file."""
        if self._closed:
            return
        self._closed = True
        try:
            self._file.close()
        finally:
            self._ctx.__exit__(RuntimeError, RuntimeError("aborted"), None)

    def __enter__(self) -> JointStateRecorder:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def read_joint_states(path: str | os.PathLike[str], topic: str | None = DEFAULT_TOPIC) -> list[dict[str, Any]]:
    """Read the JointState messages of an MCAP file (``topic=None``: of every JointState channel).

    Returns
    -------
    list of dict
        ``{"t": s, "t_ns": int ns, "name": [...], "position": [...], "frame_id": str}`` in file order; ``t_ns`` is
        the exact stamp (``t`` as a float loses sub-microsecond detail at Unix-time magnitudes).
    """
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        if topic is None:
            summary = reader.get_summary()
            topics = None if summary is None else [   # a file without a summary holds commands only
                c.topic for c in summary.channels.values() if c.schema_id in summary.schemas
                and summary.schemas[c.schema_id].name == "sensor_msgs/msg/JointState"]
        else:
            topics = [topic]
        for _schema, _channel, message, ros in reader.iter_decoded_messages(topics=topics):
            out.append({"t": message.log_time / 1e9, "t_ns": int(message.log_time), "name": list(ros.name),
                        "position": list(ros.position), "frame_id": ros.header.frame_id})
    return out
