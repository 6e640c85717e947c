"""The command link: line-delimited JSON over TCP between the commanding loop and the robot.

:class:`CommandServer` plays the robot (a simulated one, a logger, or your hardware via a
:class:`RobotBackend`); :class:`CommandClient` sends commands from any thread; :class:`JointStateRecorder`
writes the stream to MCAP (ROS 2 ``sensor_msgs/msg/JointState``). The wire format is in ``docs/link-protocol.md``.

The names below load on first use (:func:`handsyn.lazy.lazy_exports`): ``handsyn.link.protocol`` or
``handsyn.link.auth`` alone loads neither the server and asyncio nor the client.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from handsyn.lazy import lazy_exports

if TYPE_CHECKING:  # the same names as _EXPORTS (tests/test_import_flow.py checks that they agree)
    from handsyn.link.backend import LogBackend, RobotBackend
    from handsyn.link.client import CommandClient, LinkError, parse_url
    from handsyn.link.faults import FaultLog
    from handsyn.link.protocol import (
        ERROR_CODES, MAX_DEPTH, MAX_LINE_BYTES, MESSAGE_TYPES, PROTOCOL_VERSION, SEQ_MAX, TASK_NAMES, ProtocolError,
        decode, encode, joint_command, task_command, validate_client_message,
    )
    from handsyn.link.record import DEFAULT_TOPIC, JOINT_STATE_MSGDEF, JointStateRecorder, read_joint_states
    from handsyn.link.server import CommandServer
    from handsyn.link.thread import ServerThread

# public name -> the submodule that defines it, in __all__ order
_EXPORTS: dict[str, str] = {
    "CommandServer": "server", "ServerThread": "thread",
    **dict.fromkeys(("CommandClient", "LinkError", "parse_url"), "client"),
    **dict.fromkeys(("RobotBackend", "LogBackend"), "backend"),
    **dict.fromkeys(("JointStateRecorder", "read_joint_states", "JOINT_STATE_MSGDEF", "DEFAULT_TOPIC"), "record"),
    "FaultLog": "faults",
    **dict.fromkeys(("PROTOCOL_VERSION", "MAX_LINE_BYTES", "MAX_DEPTH", "SEQ_MAX", "TASK_NAMES", "MESSAGE_TYPES",
                     "ERROR_CODES", "ProtocolError", "encode", "decode", "joint_command", "task_command",
                     "validate_client_message"), "protocol"),
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
