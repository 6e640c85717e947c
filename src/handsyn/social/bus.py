"""Perception and behaviour as two processes over ZeroMQ on 127.0.0.1 (``handsyn social run``).

* **perception** replays a recorded skeleton and either streams its frames through a body gesture model
  (:class:`~handsyn.body.live.BodyStreamRecognizer`) or takes the gestures from a labels file, and
  pushes ``{"type": "hello", "reply_port"}`` (where behaviour answers), then per frame
  ``{"type": "frame", "t", "joints", "hand"}``, on a change of the recognised label
  ``{"type": "gesture", "t", "label", "hand", "score", "source"}`` (the fields of a
  :class:`~handsyn.body.live.RecognisedGesture`), and at the end ``{"type": "end", "t", "perception"}``
  (frames seen, bad frames skipped, decisions made);
* **behaviour** pulls them, runs :class:`BehaviourEngine` on the stream's time and writes the outputs (WAV, viseme
  track, MCAP of the arm commands, events, the arm motion video beside the skeleton).

Both push a heartbeat to each other (behaviour every 0.1 s; perception's frames are its heartbeat). A side that
hears nothing for ``peer_timeout`` s goes safe and says so: behaviour sends the arms to the safe posture and
still writes its outputs; perception stops replaying. Messages are JSON (one per ZeroMQ frame), PUSH/PULL in each
direction (no subscription race, no message lost to a slow joiner).

Every frame a side receives is checked before it is used (:func:`decode_frame`, :func:`validate_message`): at
most :data:`MAX_FRAME_BYTES`, UTF-8 JSON, an object of a known type, the bus token, the fields of its type (finite
numbers, positions within :data:`MAX_COORD_M`, 20 joints, a printable label of at most :data:`MAX_LABEL_CHARS`)
and a time near the stream's clock (:class:`BusClock`). A bad frame is dropped and counted, never fatal; the
count goes to the run's summary (``events.json``: ``bus``) and its last log line. Only valid frames count as the
peer's heartbeat.

The bus's token: ``social run`` draws a fresh one per run and hands it to both processes in the environment
(:data:`TOKEN_ENV`, never on a command line); every frame carries it as ``"token"`` and a frame without it is
dropped, so another local process cannot inject gestures. ``social perceive`` / ``social behave`` started by hand
use ``$HANDSYN_SOCIAL_TOKEN`` when set (both the same), and without it accept frames from any local process, as
the command link does on loopback.
"""
from __future__ import annotations

import csv
import io
import json
import os
import signal
import sys
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402  (after choosing the GL backend: the first import of mujoco fixes it)
import numpy as np
import zmq

from handsyn.atomic import atomic_write_text
from handsyn.body.skeletons import IDLE_LABEL
from handsyn.errors import InputError, decode_utf8, excerpt, finite_float, shorten
from handsyn.body.live import BodyStreamRecognizer, DecisionGate, RecognisedGesture
from handsyn.body.model_file import load_body_model
from handsyn.body.rejection import REJECT_LABEL
from handsyn.link import JointStateRecorder
from handsyn.link.auth import token_matches
from handsyn.sim.robot_sim import RobotSim
from handsyn.social.behaviour import BehaviourEngine
from handsyn.social.reactions import MAX_NAME_CHARS, load_reactions
from handsyn.body.recording import (MAX_FRAME_GAP_S, MAX_PERSON_M, MAX_REPLAY_S, RIGHT_HAND, draw_skeleton,
                                    read_recording, skeleton_in_robot_frame)
from handsyn.social.speech import Utterance
from handsyn.viz import VideoWriter, compose_side_by_side, draw_caption

__all__ = ["read_labels", "run_perception", "run_behaviour", "EXIT_PEER_LOST", "TOKEN_ENV", "BusFrameError",
           "BusClock", "BusEndpoint", "BehaviourSession", "decode_frame", "validate_message", "MAX_FRAME_BYTES",
           "MAX_LABEL_CHARS", "env_token"]

EXIT_PEER_LOST = 3
_HEARTBEAT_S = 0.1
CONNECT_TIMEOUT_S = 60.0


def read_labels(path: str | os.PathLike[str], frames: np.ndarray) -> list[str]:
    """Per-frame gesture labels from a CSV ``frame,gesture`` (a label holds until the next row; empty = none).

    Raises
    ------
    InputError
        The file is missing, not UTF-8, not a CSV with those columns, has a frame that is not a whole number,
        a field too long for a CSV reader, or a label that is not a printable name of at most
        :data:`MAX_LABEL_CHARS` characters (the line and a short excerpt are named).
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"labels file {p} does not exist")
    text = decode_utf8(p.read_bytes(), p, "a labels CSV")
    reader = csv.DictReader(io.StringIO(text, newline=""))
    try:
        rows = list(reader)
    except csv.Error as exc:
        raise InputError(f"{p}: line {reader.line_num}: not a readable CSV row: {shorten(str(exc), 120)}") from None
    if not rows or not {"frame", "gesture"} <= set(rows[0]):
        raise InputError(f"{p}: expected a CSV with columns frame,gesture")
    marks = []
    for i, r in enumerate(rows, start=2):
        try:
            frame = int(r["frame"])
        except (TypeError, ValueError):
            raise InputError(f"{p}: line {i}: frame must be a whole number, got {excerpt(r['frame'])}") from None
        label = (r["gesture"] or "").strip()
        if len(label) > MAX_LABEL_CHARS or not label.isprintable():
            raise InputError(f"{p}: line {i}: a gesture label is a printable name of at most {MAX_LABEL_CHARS} "
                             f"characters, got {excerpt(label)}" + (f" ({len(label):,} characters)"
                                                                   if len(label) > MAX_LABEL_CHARS else ""))
        marks.append((frame, label))
    marks.sort()
    out, k, cur = [], 0, ""
    for fr in frames:
        while k < len(marks) and marks[k][0] <= fr:
            cur = marks[k][1]
            k += 1
        out.append(cur)
    return out


class _Stop:
    """SIGTERM / SIGINT -> a flag (clean shutdown: outputs complete, arms safe)."""

    def __init__(self) -> None:
        self.requested = False
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, self._set)

    def _set(self, *_: Any) -> None:
        self.requested = True


def _log(who: str, msg: str) -> None:
    print(f"handsyn social {who}: {msg}", file=sys.stderr, flush=True)


class _Recogniser:
    """Frames -> recognised gestures: a body model's stream recogniser, or labels from a file."""

    def __init__(self, frame_ids: np.ndarray, joint_names: tuple[str, ...], source: str, labels: str | None,
                 model: str | None, window: int, hop: int, min_score: float, hold: int = 1,
                 reject_threshold: float | None = None, with_hands: bool = False):
        if (labels is None) == (model is None):
            raise InputError("give exactly one of --model (a body gesture model) and --labels (a CSV frame,gesture)")
        if not 0.0 <= min_score <= 1.0:
            raise InputError(f"--min-score must be in [0, 1], got {min_score}")
        self.gate = DecisionGate(min_score, hold)
        self.stream: BodyStreamRecognizer | None = None
        self.labels: list[str] = []
        self.idle_decisions = 0   # passed decisions of the model's idle class: no gesture
        self.rejected_decisions = 0   # decisions the model's open-set threshold refused: no gesture
        if model is not None:
            recogniser, _ = load_body_model(model)
            self.stream = BodyStreamRecognizer(recogniser, joint_names, window=window, hop=hop, source=source,
                                               reject_threshold=reject_threshold, with_hands=with_hands)
        else:
            self.labels = read_labels(str(labels), frame_ids)

    def push(self, i: int, frame: np.ndarray, t: float,
             hands: np.ndarray | None = None) -> tuple[bool, RecognisedGesture | None]:
        """(whether this frame brought a decision, the gesture it passes or None for idle); ``hands`` (2, 21, 3)
        for a model that reads them.

        A decision labelled :data:`~handsyn.body.skeletons.IDLE_LABEL` (a model trained with ``--idle``, or a
        labels file saying ``idle``) is no gesture: it passes as None and is counted in ``idle_decisions``. A
        decision the model's open-set threshold rejects (:data:`~handsyn.body.rejection.REJECT_LABEL`) is no
        gesture too, counted in ``rejected_decisions``.
        """
        if self.stream is None:
            label = self.labels[i]
            return True, (RecognisedGesture(label, 1.0, t, "labels") if label and label != IDLE_LABEL else None)
        g = self.stream.push(frame, t, hands)
        if g is None:
            return False, None
        if g.label == REJECT_LABEL:   # none of the taught gestures: no gesture, and it breaks a run of agreement
            self.rejected_decisions += 1
            self.gate.reset()
            return True, None
        passed = self.gate.update(g)
        if passed is not None and passed.label == IDLE_LABEL:
            self.idle_decisions += 1
            return True, None
        return True, passed

    def counters(self) -> dict[str, int]:
        if self.stream is None:
            return {}
        c = self.stream.counters
        return {"frames": c.frames, "bad_frames": c.bad_frames, "decisions": c.decisions,
                "idle_decisions": self.idle_decisions, "rejected_decisions": self.rejected_decisions}



# ------------------------------------------------------------------------------------------------ the protocol
#: Environment variable holding the bus's shared token for ``social perceive`` / ``social behave``.
TOKEN_ENV = "HANDSYN_SOCIAL_TOKEN"
MAX_FRAME_BYTES = 64 * 1024        # one skeleton frame is about 1 KB
MAX_LABEL_CHARS = MAX_NAME_CHARS   # a gesture label (a class name)
MAX_COORD_M = MAX_PERSON_M         # a joint or hand further than this from the robot is no person in front of it
MAX_STREAM_S = MAX_REPLAY_S        # stream time of one run (the replay bounds recordings to this)
MAX_STEP_S = MAX_FRAME_GAP_S       # how far one message may move the stream's clock ahead
CLOCK_SLACK_S = 1.0                # how far behind the clock a message's time may be (equal times are the rule)
_N_JOINTS = 20
_MAX_COUNTERS = 32
_TRACK_DT = 0.01                   # skeleton frames kept for the video: at most one per 10 ms of stream time
TO_BEHAVIOUR = ("hello", "frame", "gesture", "end")   # what perception sends
TO_PERCEPTION = ("heartbeat", "done")                 # what behaviour sends back


def env_token() -> str | None:
    """The bus token of :data:`TOKEN_ENV` (None when unset or empty)."""
    return os.environ.get(TOKEN_ENV) or None


class BusFrameError(InputError):
    """A bus frame that breaks the protocol (the receiver drops and counts it; never fatal).

    ``kind`` is the class of problem it is counted under: ``too_large``, ``not_utf8``, ``not_json``,
    ``not_object``, ``unauthorized``, ``unknown_type``, ``bad_field``, ``bad_time`` or ``second_hello``.
    """

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number")


def decode_frame(raw: bytes, token: str | None, types: tuple[str, ...] = TO_BEHAVIOUR) -> dict[str, Any]:
    """One ZeroMQ frame -> a JSON object of one of ``types``, its bus ``token`` checked (None: no token).

    Raises
    ------
    BusFrameError
        The frame is too large, not UTF-8, not JSON (NaN and Infinity included), nested too deeply, not an
        object, of an unknown type, or without the right token. The message quotes at most a short excerpt.
    """
    if len(raw) > MAX_FRAME_BYTES:
        raise BusFrameError("too_large", f"a frame of {len(raw):,} bytes (at most {MAX_FRAME_BYTES:,})")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BusFrameError("not_utf8", f"not UTF-8 (byte {raw[exc.start]:#04x} at offset {exc.start})") from None
    try:
        msg = json.loads(text, parse_constant=_reject_constant)
    except RecursionError:
        raise BusFrameError("not_json", "not JSON: nested too deeply") from None
    except ValueError as exc:
        raise BusFrameError("not_json", f"not JSON: {shorten(str(exc), 120)}") from None
    if not isinstance(msg, dict):
        raise BusFrameError("not_object", f"a frame is a JSON object, got {type(msg).__name__} "
                                          f"{excerpt(msg, 40)}")
    if token is not None and not token_matches(token, msg.get("token")):
        raise BusFrameError("unauthorized", "missing or wrong bus token")
    kind = msg.get("type")
    if not isinstance(kind, str) or kind not in types:
        raise BusFrameError("unknown_type", f"unknown frame type {excerpt(kind, 40)} (expected "
                                            f"{', '.join(types)})")
    return msg


def _bad(kind: str, key: str, want: str, value: Any) -> BusFrameError:
    return BusFrameError("bad_field", f"{kind}: '{key}' must be {want}, got {excerpt(value, 40)}")


def _number(msg: dict[str, Any], key: str, lo: float, hi: float, required: bool = True) -> float | None:
    v = msg.get(key)
    if v is None and not required:
        return None
    f = finite_float(v)
    if f is None or not lo <= f <= hi:
        raise _bad(msg["type"], key, f"a number in [{lo:g}, {hi:g}]", v)
    return f


def _xyz(value: Any) -> list[float] | None:
    """x, y, z finite and within :data:`MAX_COORD_M` m, or None."""
    if not (isinstance(value, list) and len(value) == 3):
        return None
    out = [finite_float(x) for x in value]
    if any(x is None or abs(x) > MAX_COORD_M for x in out):
        return None
    return out  # type: ignore[return-value]


def _point(msg: dict[str, Any], key: str) -> list[float] | None:
    v = msg.get(key)
    if v is None:
        return None
    p = _xyz(v)
    if p is None:
        raise _bad(msg["type"], key, f"null or x,y,z: 3 finite numbers within {MAX_COORD_M:g} m", v)
    return p


def _joints(msg: dict[str, Any]) -> list[list[float]] | None:
    v = msg.get("joints")
    if v is None:
        return None
    pts = [_xyz(j) for j in v] if isinstance(v, list) and len(v) == _N_JOINTS else [None]
    if any(p is None for p in pts):
        raise _bad("frame", "joints", f"null or {_N_JOINTS} positions x,y,z within {MAX_COORD_M:g} m", v)
    return pts  # type: ignore[return-value]


class BusClock:
    """The stream time a receiver has reached; a message's ``t`` must lie near it.

    A time is a finite number in ``[0, MAX_STREAM_S]`` s, at most :data:`CLOCK_SLACK_S` behind the latest
    accepted time and at most :data:`MAX_STEP_S` ahead of it (a replayed recording's frames are never further
    apart), so one frame can neither make the behaviour engine step for ever nor turn its clock back.
    """

    def __init__(self) -> None:
        self.t = 0.0

    def check(self, msg: dict[str, Any]) -> float:
        """The message's time, checked (the clock itself moves only when the whole message is valid)."""
        t = _number(msg, "t", 0.0, MAX_STREAM_S)
        assert t is not None
        if t < self.t - CLOCK_SLACK_S:
            raise BusFrameError("bad_time", f"{msg['type']}: time {t:g} s is behind the stream's clock "
                                            f"({self.t:g} s)")
        if t > self.t + MAX_STEP_S:
            raise BusFrameError("bad_time", f"{msg['type']}: time {t:g} s jumps more than {MAX_STEP_S:g} s ahead "
                                            f"of the stream's clock ({self.t:g} s)")
        return t


def validate_message(msg: dict[str, Any], clock: BusClock) -> dict[str, Any]:
    """The fields behaviour uses of a decoded perception message, checked and normalised; advances ``clock``.

    Raises
    ------
    BusFrameError
        A field is missing or of the wrong type or range, or the time is not near the clock.
    """
    kind = msg["type"]
    if kind == "hello":
        port = msg.get("reply_port")
        if not isinstance(port, int) or isinstance(port, bool) or not 1 <= port <= 65535:
            raise _bad(kind, "reply_port", "a port number 1-65535", port)
        return {"type": kind, "reply_port": port}
    t = clock.check(msg)
    out: dict[str, Any] = {"type": kind, "t": t}
    if kind == "frame":
        out["hand"] = _point(msg, "hand")
        out["joints"] = _joints(msg)
    elif kind == "gesture":
        label = msg.get("label")
        if (not isinstance(label, str) or not label.strip() or len(label) > MAX_LABEL_CHARS
                or not label.isprintable()):
            raise _bad(kind, "label", f"a printable name of 1-{MAX_LABEL_CHARS} characters", label)
        out["label"] = label
        out["score"] = _number(msg, "score", 0.0, 1.0, required=False)
        out["hand"] = _point(msg, "hand")
    elif kind == "end":
        counters = msg.get("perception")
        if counters is None:
            counters = {}
        if not (isinstance(counters, dict) and len(counters) <= _MAX_COUNTERS and all(
                isinstance(k, str) and 0 < len(k) <= 64 and k.isprintable() and isinstance(v, int)
                and not isinstance(v, bool) and 0 <= v < 2 ** 53 for k, v in counters.items())):
            raise _bad(kind, "perception", "a mapping of counter names to whole numbers >= 0", counters)
        out["perception"] = dict(counters)
    clock.t = max(clock.t, t)
    return out


def _send(sock: zmq.Socket, msg: dict[str, Any], token: str | None, block: bool = True) -> None:
    """One JSON message, with the bus token when there is one (``block=False``: drop it when the queue is full)."""
    try:
        sock.send_json({**msg, "token": token} if token else msg, 0 if block else zmq.NOBLOCK)
    except zmq.Again:
        pass


class BusEndpoint:
    """The behaviour side of the bus: a PULL socket bound on 127.0.0.1 for perception's frames, and a PUSH back
    to the port perception's first ``hello`` names.

    Every frame is checked (:func:`decode_frame`, :func:`validate_message`); a bad one is dropped and counted
    by kind (:attr:`dropped`), the first :attr:`LOG_FIRST` are logged, and the endpoint carries on.

    Parameters
    ----------
    token : str or None
        The bus's shared token: a frame without it (``"token"``) is dropped; None or "" accepts any frame.
    log : callable or None
        Called with one line for each of the first drops.
    """

    LOG_FIRST = 5

    def __init__(self, token: str | None = None, log: Callable[[str], None] | None = None) -> None:
        self.token = token or None
        self.ctx = zmq.Context()
        self.pull = self.ctx.socket(zmq.PULL)
        self.push = self.ctx.socket(zmq.PUSH)
        self.pull.setsockopt(zmq.LINGER, 0)
        self.pull.setsockopt(zmq.MAXMSGSIZE, 16 * MAX_FRAME_BYTES)   # zmq itself cuts off a sender of more
        self.push.setsockopt(zmq.LINGER, 1000)
        self.port = self.pull.bind_to_random_port("tcp://127.0.0.1")
        self.clock = BusClock()
        self.accepted = 0
        self.dropped: Counter[str] = Counter()
        self.reply_port: int | None = None
        self._log = log

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())

    def receive(self, timeout_ms: int) -> dict[str, Any] | None:
        """The next valid message (its fields as :func:`validate_message` returns them), or None when none came
        within ``timeout_ms`` or the frame that came was dropped."""
        if not self.pull.poll(timeout_ms):
            return None
        raw = self.pull.recv()
        try:
            msg = validate_message(decode_frame(raw, self.token), self.clock)
            if msg["type"] == "hello":
                port = msg["reply_port"]
                if self.reply_port is not None and port != self.reply_port:
                    raise BusFrameError("second_hello", f"hello: a second reply port {port} (perception's is "
                                                        f"{self.reply_port})")
                if self.reply_port is None:
                    self.push.connect(f"tcp://127.0.0.1:{port}")
                    self.reply_port = port
        except BusFrameError as exc:
            self.dropped[exc.kind] += 1
            n = self.dropped_total
            if self._log is not None and n <= self.LOG_FIRST:
                self._log(f"dropped a bad bus frame: {exc}"
                          + (" (further drops are counted, not logged)" if n == self.LOG_FIRST else ""))
            return None
        self.accepted += 1
        return msg

    def send(self, msg: dict[str, Any]) -> None:
        """Send to perception without blocking (nothing before its hello, or while its queue is full)."""
        if self.reply_port is not None:
            _send(self.push, msg, self.token, block=False)

    def summary(self) -> dict[str, Any]:
        """Accepted and dropped frames (by kind), for the run's summary."""
        return {"accepted": self.accepted, "dropped": self.dropped_total,
                "dropped_by_kind": dict(sorted(self.dropped.items()))}

    def close(self) -> None:
        self.pull.close()
        self.push.close()
        self.ctx.term()


def _from_behaviour(raw: bytes, token: str | None) -> dict[str, Any] | None:
    """A message from behaviour (heartbeat / done) or None for a bad frame (perception ignores those)."""
    try:
        return decode_frame(raw, token, TO_PERCEPTION)
    except BusFrameError:
        return None


def run_perception(skeleton: str, labels: str | None, connect: str, fps: float = 30.0, speed: float = 1.0,
                   distance: float = 1.0, peer_timeout: float = 2.0, model: str | None = None, window: int = 20,
                   hop: int = 5, min_score: float = 0.0, hold: int = 1, token: str | None = None,
                   reject_threshold: float | None = None) -> int:
    """Replay the skeleton to the behaviour process at ``connect`` (``tcp://127.0.0.1:PORT``) with the gestures
    a body ``model`` recognises in it (every ``hop`` frames over the last ``window``; a decision is idle unless it
    scores at least ``min_score`` and the last ``hold`` decisions agree, see
    :class:`~handsyn.body.live.DecisionGate`) or, instead, those of a ``labels`` CSV ``frame,gesture``.

    Frames are sent at their recording times (UTKinect numbers frames at the camera's 30 frames/s and keeps a
    skeleton every few; ``fps`` is the rate of a skeleton-npz file), ``speed`` times faster than real time. A
    gesture message goes out when the recognised label changes (an idle decision clears it, so the same gesture
    recognised again after an idle spell is sent again). Every message carries the bus ``token`` when one is
    given; behaviour's frames without it are ignored.
    """
    if not (finite_float(speed) and speed > 0 and finite_float(fps) and fps > 0):
        raise InputError(f"replay speed and frame rate must be finite and > 0, got {speed}, {fps}")
    if not (finite_float(peer_timeout) and peer_timeout > 0):
        raise InputError(f"--peer-timeout must be a finite number of seconds > 0, got {peer_timeout}")
    token = token or None
    rec = read_recording(skeleton, fps=fps)
    robot = skeleton_in_robot_frame(rec.in_kinect_order(), distance)
    # a skeleton-npz recorded with hands (`handsyn pose --with-hands`) feeds them to a model that reads them
    recogniser = _Recogniser(rec.frame_ids, rec.joint_names, Path(skeleton).name, labels, model, window, hop,
                             min_score, hold, reject_threshold, with_hands=rec.hands is not None)
    stop = _Stop()
    ctx = zmq.Context()
    push = ctx.socket(zmq.PUSH)
    pull = ctx.socket(zmq.PULL)
    push.setsockopt(zmq.LINGER, 2000)
    pull.setsockopt(zmq.LINGER, 0)
    pull.setsockopt(zmq.MAXMSGSIZE, 16 * MAX_FRAME_BYTES)

    def send(msg: dict[str, Any]) -> None:
        _send(push, msg, token)

    try:
        push.connect(connect)
        back = pull.bind_to_random_port("tcp://127.0.0.1")
        send({"type": "hello", "reply_port": back})
        last_peer = time.monotonic()
        t0 = time.monotonic()
        prev = ""
        for i in range(len(rec.times)):
            t = float(rec.times[i])
            wait = t0 + t / speed - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            while pull.poll(0):
                if _from_behaviour(pull.recv(), token) is not None:
                    last_peer = time.monotonic()
            if stop.requested:
                _log("perception", "stopped by signal")
                send({"type": "end", "t": t, "reason": "perception stopped"})
                return 0
            if time.monotonic() - last_peer > peer_timeout:
                _log("perception", f"behaviour process silent for {peer_timeout:.1f} s: stopping the replay")
                return EXIT_PEER_LOST
            tracked = bool(np.isfinite(robot[i]).all())
            hand = robot[i, RIGHT_HAND].tolist() if tracked else None
            if tracked:
                send({"type": "frame", "t": t, "frame": int(rec.frame_ids[i]), "hand": hand,
                      "joints": np.round(robot[i], 4).tolist()})
            else:   # a lost frame still beats the heartbeat
                send({"type": "frame", "t": t, "frame": int(rec.frame_ids[i]), "hand": None, "joints": None})
            decided, g = recogniser.push(i, rec.joints[i], t, None if rec.hands is None else rec.hands[i])
            label = g.label if g is not None else ("" if decided else prev)
            if g is not None and label != prev:
                send({"type": "gesture", "t": t, "label": g.label, "score": g.score, "source": g.source,
                      "hand": hand})
            prev = label
        send({"type": "end", "t": float(rec.times[-1]), "perception": recogniser.counters()})
        # wait for the behaviour side to finish writing (it says "done"), or give up when it goes silent
        deadline = time.monotonic() + peer_timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                _log("perception", f"behaviour process silent for {peer_timeout:.1f} s after the end")
                return EXIT_PEER_LOST
            if pull.poll(max(1, int(left * 1000))):
                msg = _from_behaviour(pull.recv(), token)
                if msg is None:
                    continue
                if msg["type"] == "done":
                    return 0
                deadline = time.monotonic() + peer_timeout
    finally:
        push.close()
        pull.close()
        ctx.term()


class BehaviourSession:
    """Valid perception messages (from :meth:`BusEndpoint.receive`) -> the behaviour engine.

    Keeps the skeleton track for the video (at most one frame per 10 ms of stream time) and perception's
    counters from its ``end`` message; :attr:`ended` turns True at that message.
    """

    def __init__(self, engine: BehaviourEngine, log: Callable[[str], None] | None = None) -> None:
        self.engine = engine
        self.skeleton_track: list[tuple[float, np.ndarray]] = []
        self.perception: dict[str, int] = {}
        self.ended = False
        self._log = log

    def handle(self, msg: dict[str, Any]) -> None:
        kind = msg["type"]
        if kind == "hello":
            return
        engine = self.engine
        engine.run_until(msg["t"])
        if kind == "frame":
            engine.observe_hand(msg["t"], None if msg["hand"] is None else np.asarray(msg["hand"], dtype=float))
            if msg["joints"] is not None and (not self.skeleton_track
                                              or msg["t"] >= self.skeleton_track[-1][0] + _TRACK_DT):
                self.skeleton_track.append((msg["t"], np.asarray(msg["joints"], dtype=np.float32)))
        elif kind == "gesture":
            hand = None if msg["hand"] is None else np.asarray(msg["hand"], dtype=float)
            label = msg["label"]
            r = engine.on_gesture(label, hand, msg["score"])
            if r is not None:
                answer = f"{r.gesture}: {r.motion}, {r.utterance!r}"
            else:
                answer = "no reaction" if engine.table.get(label) is None else "ignored (busy)"
            if self._log is not None:
                self._log(f"t={msg['t']:.2f}s gesture {excerpt(label)} -> {answer}")
        elif kind == "end":
            self.perception = msg["perception"]
            self.ended = True


def run_behaviour(out_dir: str, port_file: str, reactions: str | None = None, peer_timeout: float = 1.0,
                  render: bool = True, speak: bool = True, token: str | None = None,
                  connect_timeout: float = CONNECT_TIMEOUT_S) -> int:
    """Pull perception's messages, react, and write the outputs to ``out_dir``; the bound port goes to
    ``port_file``. Returns 0, or :data:`EXIT_PEER_LOST` when perception went silent (arms sent safe).

    Frames without the bus ``token`` (when one is given) and malformed frames are dropped and counted (see the
    module). Stopped by a signal before perception connected, it writes nothing.
    """
    if not (finite_float(peer_timeout) and peer_timeout > 0):
        raise InputError(f"--peer-timeout must be a finite number of seconds > 0, got {peer_timeout}")
    table = load_reactions(reactions)
    engine = BehaviourEngine(table, speak=speak)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stop = _Stop()

    def log(line: str) -> None:
        _log("behaviour", line)

    bus = BusEndpoint(token, log=log)
    session = BehaviourSession(engine, log=log)
    status, code = "completed", 0
    try:
        atomic_write_text(port_file, f"{bus.port}\n")
        t_start = time.monotonic()
        last_msg: float | None = None   # when the last valid message came
        last_beat = 0.0
        while not session.ended:
            now = time.monotonic()
            if now - last_beat > _HEARTBEAT_S:
                bus.send({"type": "heartbeat", "t": engine.t})
                last_beat = now
            if stop.requested:
                if last_msg is None:
                    log("stopped by signal before a perception process connected; nothing written")
                    return 0
                status = "stopped by signal"
                engine.go_safe(status)
                break
            if last_msg is None and now - t_start > connect_timeout:
                dropped = f" ({bus.dropped_total} bad frame(s) dropped)" if bus.dropped_total else ""
                raise InputError(f"no perception process connected within {connect_timeout:g} s{dropped}")
            if last_msg is not None and now - last_msg > peer_timeout:
                status = f"perception silent for {peer_timeout:.1f} s: arms to the safe posture"
                log(status)
                engine.go_safe(status)
                code = EXIT_PEER_LOST
                break
            msg = bus.receive(int(_HEARTBEAT_S * 1000))
            if msg is not None:
                session.handle(msg)
                last_msg = time.monotonic()
        engine.settle()
        if code == 0:   # perception may go; writing the outputs (the video) takes a while
            bus.send({"type": "done", "t": engine.t})
        summary = _write_outputs(engine, out, session.skeleton_track, render, status, session.perception,
                                 bus.summary())
        if engine.unanswered:
            log(f"{sum(engine.unanswered.values())} recognised gesture(s) with no reaction in the table: "
                + ", ".join(f"{excerpt(k)} x{v}" for k, v in sorted(engine.unanswered.items())))
        dropped = ""
        if bus.dropped_total:
            dropped = (f", {bus.dropped_total} bad bus frame(s) dropped ("
                       + ", ".join(f"{k} x{v}" for k, v in sorted(bus.dropped.items())) + ")")
        log(f"{status}; {len([e for e in summary['reactions'] if 'gesture' in e])} reaction(s), "
            f"{engine.ignored_busy} gesture(s) ignored while busy{dropped}; outputs in {out}")
        return code
    finally:
        bus.close()


def _write_outputs(engine: BehaviourEngine, out: Path, skeleton_track: list[tuple[float, Any]], render: bool,
                   status: str, perception: dict[str, int] | None = None,
                   bus: dict[str, Any] | None = None) -> dict[str, Any]:
    spec = engine.ik.spec
    cmds = np.array(engine.commands)
    audio, rate = engine.audio()
    Utterance("", audio, rate, ()).write_wav(out / "speech.wav")
    engine.write_visemes(out / "visemes.csv")
    t_wall = time.time()
    with JointStateRecorder(out / "arm_commands.mcap") as rec:
        for t, q in zip(engine.times, cmds):
            rec.write(spec.joints, q, t_wall + t)
    summary = {"status": status, "duration_s": round(engine.t, 3), "commands": len(cmds),
               "within_limits": bool(all(spec.within_limits(q) for q in cmds)),
               "max_joint_speed_ratio": float(np.max(np.abs(np.diff(cmds, axis=0)) / (spec.velocity * engine.dt)))
               if len(cmds) > 1 else 0.0,
               "reactions": engine.events, "ignored_busy": engine.ignored_busy,
               "ignored_unknown": engine.ignored_unknown, "unanswered": dict(sorted(engine.unanswered.items())),
               "perception": dict(perception or {}), "bus": dict(bus or {}), "utterances": len(engine.lines)}
    if render and len(cmds):
        _render(engine, cmds, skeleton_track, out / "arms.mp4")
        summary["video"] = str(out / "arms.mp4")
    atomic_write_text(out / "events.json", json.dumps(summary, indent=2) + "\n")
    return summary


def _render(engine: BehaviourEngine, cmds: np.ndarray, skeleton_track: list[tuple[float, Any]], path: Path,
            every: int = 4) -> None:
    """MuJoCo replay of the arm commands beside the skeleton the robot saw, 25 frames/s."""
    times = np.array(engine.times)
    sk_t = np.array([s[0] for s in skeleton_track]) if skeleton_track else np.zeros(0)
    events = [(e["t"], e) for e in engine.events if "gesture" in e]
    with RobotSim(engine.ik.spec) as sim, VideoWriter(path, fps=1.0 / (engine.dt * every)) as vw:
        sim.reset(engine.ik.spec.safe)
        marker = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, "person_hand")
        for k, q in enumerate(cmds):
            sim.set_target(q)
            sim.step(engine.dt)
            if k % every:
                continue
            t = times[k]
            if len(sk_t) and marker >= 0:
                j = int(np.clip(np.searchsorted(sk_t, t), 0, len(sk_t) - 1))
                sim.model.site_pos[marker] = np.asarray(skeleton_track[j][1])[RIGHT_HAND]
            robot_img = sim.render(480, 480)
            current = [e for te, e in events if te <= t <= te + float(e["duration_s"])]
            caption = f"t={t:.2f}s  " + (f"{current[-1]['gesture']} -> {current[-1]['motion']}, "
                                         f"{current[-1]['expression']}" if current else "idle")
            robot_img = draw_caption(robot_img, caption)
            if len(sk_t):
                i = int(np.clip(np.searchsorted(sk_t, t), 0, len(sk_t) - 1))
                person = draw_skeleton(np.asarray(skeleton_track[i][1]), caption="person (Kinect)")
                vw.write(compose_side_by_side(person, robot_img))
            else:
                vw.write(robot_img)
