"""The command-link wire format: line-delimited JSON, one object per line (UTF-8, ``\\n`` terminated).

Every message carries ``"v"`` (protocol version), ``"type"``, ``"seq"`` (int, strictly increasing per connection)
and ``"t"`` (sender time, seconds, float). See ``docs/link-protocol.md`` for the full description.

Client -> robot: ``hello`` (optional ``token``), ``joint_command`` (``robot``, ``positions``: object name -> rad, or
list in the robot's joint order), ``task_command`` (``name`` in :data:`TASK_NAMES`, optional ``score``),
``status`` (ask for counters and joint state). Robot -> client: ``welcome``, ``ack``, ``error``, ``status``.
"""
from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "PROTOCOL_VERSION", "MAX_LINE_BYTES", "TASK_NAMES", "MESSAGE_TYPES", "ERROR_CODES", "ProtocolError",
    "encode", "decode", "joint_command", "task_command", "validate_client_message",
]

PROTOCOL_VERSION = 1
MAX_LINE_BYTES = 65536  # one line longer than this is rejected as "oversized" without being buffered
TASK_NAMES: tuple[str, ...] = ("home", "hover", "next", "open", "previous", "stop")
MESSAGE_TYPES: tuple[str, ...] = ("hello", "joint_command", "task_command", "status")
ERROR_CODES: tuple[str, ...] = (
    "malformed",      # not UTF-8 / not JSON / not an object
    "oversized",      # line longer than MAX_LINE_BYTES
    "version",        # missing or unsupported "v"
    "bad_field",      # missing field or wrong type
    "unknown_type",   # "type" not one of MESSAGE_TYPES
    "unauthorized",   # token required and missing or wrong
    "out_of_order",   # seq not greater than the last accepted seq of this connection
    "unknown_robot",  # joint_command for another robot
    "unknown_joint",  # a joint name the robot does not have / wrong list length
    "out_of_limits",  # a position outside the joint limits, or not finite
    "too_many_clients",
    "robot_fault",    # the robot backend raised while applying an accepted command
    "busy",           # another connection is commanding the robot (one commander at a time)
    "timeout",        # a line not finished within line_timeout, no hello within it (token), or idle_timeout
)


class ProtocolError(Exception):
    """A message that breaks the protocol; ``code`` is one of :data:`ERROR_CODES`."""

    def __init__(self, code: str, message: str, seq: int | None = None) -> None:
        super().__init__(message)
        self.code = code
        self.seq = seq


def encode(msg: Mapping[str, Any]) -> bytes:
    """One message as a JSON line (compact, ``\\n`` terminated, NaN/inf refused)."""
    return (json.dumps(msg, separators=(",", ":"), allow_nan=False) + "\n").encode("utf-8")


def decode(line: bytes) -> dict[str, Any]:
    """Parse one line (without or with its ``\\n``) into a JSON object.

    Raises
    ------
    ProtocolError
        ``malformed`` for bytes that are not UTF-8 JSON objects; ``oversized`` past :data:`MAX_LINE_BYTES`.
    """
    if len(line) > MAX_LINE_BYTES:
        raise ProtocolError("oversized", f"line of {len(line)} bytes exceeds the limit of {MAX_LINE_BYTES}")
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProtocolError("malformed", f"line is not UTF-8 ({exc.reason} at byte {exc.start})") from None
    try:
        obj = json.loads(text, parse_constant=_reject_constant)
    except (json.JSONDecodeError, ValueError) as exc:
        raise ProtocolError("malformed", f"line is not valid JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise ProtocolError("malformed", f"a message must be a JSON object, got {type(obj).__name__}")
    return obj


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not allowed")


def joint_command(seq: int, robot: str, positions: Mapping[str, float] | Sequence[float] | np.ndarray,
                  t: float | None = None, names: Sequence[str] | None = None) -> dict[str, Any]:
    """Build a ``joint_command`` message.

    Parameters
    ----------
    seq : int
        Sequence number (strictly increasing on a connection).
    robot : str
        Robot name (as in ``handsyn robots list``).
    positions : mapping name -> rad, or array (n_joints,) rad
        Joint targets. An array is sent as an object when ``names`` is given, else as a list in the robot's order.
    t : float, optional
        Sender time in seconds (default ``time.time()``).
    """
    if isinstance(positions, Mapping):
        pos: Any = {str(k): float(v) for k, v in positions.items()}
    else:
        arr = np.asarray(positions, dtype=float).ravel()
        pos = dict(zip(names, arr.tolist())) if names is not None else arr.tolist()
    return {"v": PROTOCOL_VERSION, "type": "joint_command", "seq": int(seq),
            "t": float(time.time() if t is None else t), "robot": robot, "positions": pos}


def task_command(seq: int, name: str, score: float | None = None, t: float | None = None) -> dict[str, Any]:
    """Build a ``task_command`` message (``name`` one of :data:`TASK_NAMES`)."""
    if name not in TASK_NAMES:
        raise ValueError(f"unknown task {name!r}; expected one of {', '.join(TASK_NAMES)}")
    msg: dict[str, Any] = {"v": PROTOCOL_VERSION, "type": "task_command", "seq": int(seq),
                           "t": float(time.time() if t is None else t), "name": name}
    if score is not None:
        msg["score"] = float(score)
    return msg


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _is_num(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def validate_client_message(msg: dict[str, Any]) -> dict[str, Any]:
    """Check the envelope and the fields of a client message; returns it unchanged.

    Raises
    ------
    ProtocolError
        With the code and a message naming the field at fault.
    """
    seq = msg.get("seq")
    seq_i = seq if _is_int(seq) else None
    if msg.get("v") != PROTOCOL_VERSION:
        raise ProtocolError("version", f"unsupported protocol version {msg.get('v')!r}; "
                            f"this robot speaks v={PROTOCOL_VERSION}", seq_i)
    kind = msg.get("type")
    if not isinstance(kind, str):
        raise ProtocolError("bad_field", "field 'type' must be a string", seq_i)
    if kind not in MESSAGE_TYPES:
        raise ProtocolError("unknown_type", f"unknown message type {kind!r}; expected one of "
                            f"{', '.join(MESSAGE_TYPES)}", seq_i)
    if seq_i is None or seq_i < 0:
        raise ProtocolError("bad_field", f"field 'seq' must be a non-negative integer, got {seq!r}")
    t = msg.get("t")
    if not _is_num(t) or not math.isfinite(t):
        raise ProtocolError("bad_field", f"field 't' must be a finite number (seconds), got {t!r}", seq_i)
    if kind == "joint_command":
        if not isinstance(msg.get("robot"), str):
            raise ProtocolError("bad_field", "field 'robot' must be a string", seq_i)
        pos = msg.get("positions")
        if isinstance(pos, dict):
            bad = [k for k, v in pos.items() if not _is_num(v)]
        elif isinstance(pos, list):
            bad = [str(i) for i, v in enumerate(pos) if not _is_num(v)]
        else:
            raise ProtocolError("bad_field", "field 'positions' must be an object {joint: rad} or a list of "
                                f"numbers, got {type(pos).__name__}", seq_i)
        if bad:
            raise ProtocolError("bad_field", f"positions must be numbers; bad entries: {', '.join(bad[:5])}",
                                seq_i)
    elif kind == "task_command":
        name = msg.get("name")
        if name not in TASK_NAMES:
            raise ProtocolError("bad_field", f"task 'name' must be one of {', '.join(TASK_NAMES)}, "
                                f"got {name!r}", seq_i)
        if "score" in msg and msg["score"] is not None and not _is_num(msg["score"]):
            raise ProtocolError("bad_field", f"field 'score' must be a number, got {msg['score']!r}", seq_i)
    elif kind == "hello":
        if "token" in msg and msg["token"] is not None and not isinstance(msg["token"], str):
            raise ProtocolError("bad_field", "field 'token' must be a string", seq_i)
    return msg
