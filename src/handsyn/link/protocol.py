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
import re
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from handsyn.robot_tasks import TASKS

__all__ = [
    "PROTOCOL_VERSION", "MAX_LINE_BYTES", "MAX_DEPTH", "SEQ_MAX", "TASK_NAMES", "MESSAGE_TYPES", "ERROR_CODES",
    "ProtocolError", "encode", "decode", "joint_command", "task_command", "validate_client_message",
]

PROTOCOL_VERSION = 1
MAX_LINE_BYTES = 65536  # one line longer than this is rejected as "oversized" without being buffered
MAX_DEPTH = 16  # nesting of JSON objects/arrays; a message needs 2 (envelope, positions)
SEQ_MAX = 2**63 - 1  # seq fits a signed 64-bit integer (what most languages read JSON integers into)
TASK_NAMES: tuple[str, ...] = TASKS  # one vocabulary (handsyn.robot_tasks): the tasks the gesture state machine emits
MESSAGE_TYPES: tuple[str, ...] = ("hello", "joint_command", "task_command", "status")
ERROR_CODES: tuple[str, ...] = (
    "malformed",      # not UTF-8 / not strict JSON (see decode) / not an object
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
    "timeout",        # a line not finished within line_timeout, no valid first message within it, idle_timeout
    "internal_error",  # the server failed on this line (a bug); the connection stays open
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


def decode(line: bytes | bytearray | memoryview) -> dict[str, Any]:
    """Parse one line (without or with its ``\\n``) into a JSON object, strictly.

    Total: any bytes give either a dict or a :class:`ProtocolError`, never another exception. Beyond plain JSON
    it refuses NaN/Infinity literals, numbers that are not finite doubles (``1e400``, an integer past 1.8e308),
    nesting deeper than :data:`MAX_DEPTH`, duplicate object keys and strings with lone surrogates.

    Raises
    ------
    ProtocolError
        ``oversized`` past :data:`MAX_LINE_BYTES`; ``malformed`` for anything else that is not such an object,
        with a short reason.
    """
    if len(line) > MAX_LINE_BYTES:
        raise ProtocolError("oversized", f"line of {len(line)} bytes exceeds the limit of {MAX_LINE_BYTES}")
    try:
        text = bytes(line).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProtocolError("malformed", f"line is not UTF-8 ({exc.reason} at byte {exc.start})") from None
    depth = _nesting_depth(text)
    if depth > MAX_DEPTH:
        raise ProtocolError("malformed", f"JSON nested {depth} deep; at most {MAX_DEPTH} levels are allowed")
    try:
        obj = json.loads(text, parse_constant=_reject_constant, parse_float=_parse_float, parse_int=_parse_int,
                         object_pairs_hook=_unique_keys)
    except _Refused as exc:
        raise ProtocolError("malformed", str(exc)) from None
    except json.JSONDecodeError as exc:
        raise ProtocolError("malformed", f"line is not valid JSON: {exc}") from None
    except (ValueError, RecursionError) as exc:  # belt and braces: the depth scan should have caught nesting
        raise ProtocolError("malformed", f"line is not valid JSON: {type(exc).__name__}") from None
    if not isinstance(obj, dict):
        raise ProtocolError("malformed", f"a message must be a JSON object, got {_json_kind(obj)}")
    if _MAYBE_SURROGATE.search(text) and _has_lone_surrogate(obj):
        raise ProtocolError("malformed", "a string holds a lone UTF-16 surrogate (\\ud800-\\udfff)")
    return obj


# a JSON string, or an unterminated one up to the end (so every match succeeds at once: linear time)
_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"?', re.DOTALL)
_MAYBE_SURROGATE = re.compile(r"\\u[dD][89a-fA-F]")
_BRACKET_STEP = np.zeros(256, dtype=np.int64)  # byte -> change of nesting depth
_BRACKET_STEP[[ord("["), ord("{")]] = 1
_BRACKET_STEP[[ord("]"), ord("}")]] = -1
_MAX_NUMBER_CHARS = 400  # longer digit strings are refused before int() sees them (its cost is quadratic)


class _Refused(ValueError):
    """A JSON value that is valid JSON but not allowed on the link."""


def _nesting_depth(text: str) -> int:
    """Deepest ``[``/``{`` nesting of a JSON text, found without recursion (brackets inside strings do not count).

    Cheap: a line with at most :data:`MAX_DEPTH` opening brackets (every real message) returns their count, an
    upper bound; otherwise strings are cut out in one regex pass and the depth is a cumulative sum (NumPy).
    """
    n_open = text.count("[") + text.count("{")
    if n_open <= MAX_DEPTH:
        return n_open
    bare = np.frombuffer(_STRING.sub("", text).encode("utf-8"), dtype=np.uint8)
    return int(np.cumsum(_BRACKET_STEP[bare]).max(initial=0))


def _reject_constant(name: str) -> float:
    raise _Refused(f"{name} is not allowed (numbers must be finite)")


def _parse_float(s: str) -> float:
    x = float(s)
    if not math.isfinite(x):
        raise _Refused(f"number {s[:24]} is out of range (numbers must be finite doubles)")
    return x


def _parse_int(s: str) -> int:
    x = int(s) if len(s) <= _MAX_NUMBER_CHARS else None
    if x is None or abs(x) > _FLOAT_MAX:
        raise _Refused(f"integer {s[:24]}{'...' if len(s) > 24 else ''} is out of range "
                       "(numbers must be finite doubles)")
    return x


_FLOAT_MAX = int(sys.float_info.max)


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    obj = dict(pairs)
    if len(obj) != len(pairs):
        seen: set[str] = set()
        dup = next(k for k, _ in pairs if k in seen or seen.add(k))  # type: ignore[func-returns-value]
        raise _Refused(f"duplicate key {brief_repr(dup)} in an object")
    return obj


def _has_lone_surrogate(obj: Any) -> bool:
    try:
        json.dumps(obj, ensure_ascii=False).encode("utf-8")
    except UnicodeEncodeError:
        return True
    return False


def _json_kind(obj: Any) -> str:
    return {list: "an array", str: "a string", bool: "a boolean", int: "a number", float: "a number",
            type(None): "null"}.get(type(obj), type(obj).__name__)


def brief_repr(x: Any, n: int = 40) -> str:
    """``repr`` of a client-sent value, cut to ``n`` characters (error messages echo values, never whole lines)."""
    r = repr(x)
    return r if len(r) <= n else r[:n - 3] + "..."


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


def _is_real(x: Any) -> bool:
    """A JSON number that converts to a double (NaN and inf included; bool and huge integers not)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    try:
        float(x)
    except OverflowError:
        return False
    return True


def _is_finite(x: Any) -> bool:
    return _is_real(x) and math.isfinite(x)


def validate_client_message(msg: dict[str, Any]) -> dict[str, Any]:
    """Check the envelope and the fields of a client message; returns it unchanged.

    Strict: ``v`` must be the integer :data:`PROTOCOL_VERSION` (not ``true``, not ``1.0``), ``seq`` an integer in
    ``[0, 2**63 - 1]`` (not a bool), ``t`` and ``score`` finite numbers, ``positions`` numbers. Fields not
    described are ignored.

    Raises
    ------
    ProtocolError
        With the code and a message naming the field at fault.
    """
    seq = msg.get("seq")
    seq_i = seq if _is_int(seq) and 0 <= seq <= SEQ_MAX else None
    v = msg.get("v")
    if not (_is_int(v) and v == PROTOCOL_VERSION):
        raise ProtocolError("version", f"unsupported protocol version {brief_repr(v)}; this robot speaks "
                            f"v={PROTOCOL_VERSION} (an integer)", seq_i)
    kind = msg.get("type")
    if not isinstance(kind, str):
        raise ProtocolError("bad_field", f"field 'type' must be a string, got {brief_repr(kind)}", seq_i)
    if kind not in MESSAGE_TYPES:
        raise ProtocolError("unknown_type", f"unknown message type {brief_repr(kind)}; expected one of "
                            f"{', '.join(MESSAGE_TYPES)}", seq_i)
    if seq_i is None:
        raise ProtocolError("bad_field", f"field 'seq' must be an integer in [0, 2**63-1], got {brief_repr(seq)}")
    t = msg.get("t")
    if not _is_finite(t):
        raise ProtocolError("bad_field", f"field 't' must be a finite number (seconds), got {brief_repr(t)}", seq_i)
    if kind == "joint_command":
        if not isinstance(msg.get("robot"), str):
            raise ProtocolError("bad_field", f"field 'robot' must be a string, got {brief_repr(msg.get('robot'))}",
                                seq_i)
        pos = msg.get("positions")
        if isinstance(pos, dict):
            bad = [brief_repr(k, 24) for k, v in pos.items() if not _is_real(v)]
        elif isinstance(pos, list):
            bad = [str(i) for i, v in enumerate(pos) if not _is_real(v)]
        else:
            raise ProtocolError("bad_field", "field 'positions' must be an object {joint: rad} or a list of "
                                f"numbers, got {_json_kind(pos)}", seq_i)
        if bad:
            raise ProtocolError("bad_field", f"positions must be numbers; bad entries: {', '.join(bad[:5])}",
                                seq_i)
    elif kind == "task_command":
        name = msg.get("name")
        if not (isinstance(name, str) and name in TASK_NAMES):
            raise ProtocolError("bad_field", f"task 'name' must be one of {', '.join(TASK_NAMES)}, "
                                f"got {brief_repr(name)}", seq_i)
        score = msg.get("score")
        if score is not None and not _is_finite(score):
            raise ProtocolError("bad_field", f"field 'score' must be a finite number, got {brief_repr(score)}", seq_i)
    elif kind == "hello":
        token = msg.get("token")
        if token is not None and not isinstance(token, str):
            raise ProtocolError("bad_field", "field 'token' must be a string", seq_i)
    return msg
