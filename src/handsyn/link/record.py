"""Write a command stream to MCAP as ROS 2 ``sensor_msgs/msg/JointState`` (opens in Foxglove and ROS 2 tools)."""
from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from handsyn.atomic import atomic_path

__all__ = ["JointStateRecorder", "JOINT_STATE_MSGDEF", "read_joint_states", "DEFAULT_TOPIC"]

DEFAULT_TOPIC = "/handsyn/joint_command"
# sensor_msgs/msg/JointState with its dependencies, in the concatenated ROS 2 .msg form MCAP expects
JOINT_STATE_MSGDEF = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


class JointStateRecorder:
    """Record joint commands to an MCAP file, written atomically (complete on :meth:`close`, else absent).

    Parameters
    ----------
    path : path-like
        Output ``.mcap`` file.
    topic : str
        Topic name.
    frame_id : str
        ``header.frame_id`` (the robot name).

    Examples
    --------
    >>> with JointStateRecorder("out.mcap", frame_id="mitra") as rec:   # doctest: +SKIP
    ...     rec.write(["index"], [0.5], t=1.0)
    """

    def __init__(self, path: str | os.PathLike[str], topic: str = DEFAULT_TOPIC, frame_id: str = "") -> None:
        from mcap_ros2.writer import Writer

        self.path = Path(path)
        self.topic = topic
        self.frame_id = frame_id
        self.count = 0
        self._ctx = atomic_path(self.path)
        self._tmp = self._ctx.__enter__()
        self._file = open(self._tmp, "wb")
        self._writer = Writer(self._file)
        self._schema = self._writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSGDEF)
        self._closed = False

    def write(self, names: Sequence[str], positions: Sequence[float] | np.ndarray, t: float,
              velocity: Sequence[float] | None = None) -> None:
        """Append one JointState message; ``t`` is the command time in seconds (Unix time or stream time)."""
        self.write_ns(names, positions, int(round(float(t) * 1e9)), velocity)

    def write_ns(self, names: Sequence[str], positions: Sequence[float] | np.ndarray, stamp_ns: int,
                 velocity: Sequence[float] | None = None) -> None:
        """Append one JointState message stamped ``stamp_ns`` (integer nanoseconds: no rounding between stamps)."""
        ns = int(stamp_ns)
        msg: dict[str, Any] = {
            "header": {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000},
                       "frame_id": self.frame_id},
            "name": [str(n) for n in names],
            "position": [float(p) for p in positions],
            "velocity": [] if velocity is None else [float(v) for v in velocity],
            "effort": [],
        }
        self._writer.write_message(topic=self.topic, schema=self._schema, message=msg, log_time=ns,
                                   publish_time=ns, sequence=self.count)
        self.count += 1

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
    """Read the JointState messages of an MCAP file.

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
        for _schema, _channel, message, ros in reader.iter_decoded_messages(topics=[topic] if topic else None):
            out.append({"t": message.log_time / 1e9, "t_ns": int(message.log_time), "name": list(ros.name), "position": list(ros.position),
                        "frame_id": ros.header.frame_id})
    return out
