"""Replay a recording in the live view (``handsyn view RECORDING``).

Two kinds of recording:

* an MCAP written by ``handsyn run --record``: the ROS 2 ``JointState`` commands (the robot is named by each
  message's ``header.frame_id``, or ``--robot``) and, where the file has them, the person's hand
  (``/hand/landmarks``, the 21 world landmarks) and gesture (``/hand/gesture``) of the same frame (same log time);
  an MCAP of commands only replays the robot alone;
* a landmark table (CSV / Parquet, :mod:`handsyn.datasets.landmark_table`) with world landmarks: each frame's first
  hand goes through the same per-frame pipeline as ``handsyn run`` (gesture, synergies, mapping, safety filter), so
  the view shows the hand, the robot, the gesture and its mimicry.

:func:`read_recording` reads and checks the whole file (bad input is one :class:`~handsyn.errors.InputError` naming
the file and what is wrong); :func:`replay` feeds its frames to a sink at their recorded pace.
"""
from __future__ import annotations

import json
import math
import tempfile
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from handsyn.capture import Frame, HandObservation
from handsyn.datasets import landmarks_array, read_landmark_table, world_landmarks_array
from handsyn.errors import HandsynError, InputError, excerpt
from handsyn.extras import require_for
from handsyn.hand_topology import N_LANDMARKS
from handsyn.link.channels import GESTURE, LANDMARKS
from handsyn.robots import load_robot
from handsyn.robots.arm_hand import composed_robot, write_composed
from handsyn.robots.arm_hand_spec import is_arm_robot, load_arm_hand
from handsyn.runtime.pipeline import FramePipeline, FrameResult
from handsyn.runtime.sinks import FrameEvent

__all__ = ["Recording", "read_recording", "replay", "MAX_FRAMES"]

MAX_FRAMES = 1_000_000       # more frames than this in one recording is refused (about 9 hours at 30 fps)
_EMPTY_RGB = np.zeros((1, 1, 3), dtype=np.uint8)


@dataclass
class Recording:
    """A recording ready to replay.

    Attributes
    ----------
    path : Path
    kind : {"mcap", "landmarks"}
    robot : RobotSpec
        The robot it drives.
    events : list of FrameEvent
        One per frame, in time order; ``frame.timestamp_ms`` from the recording's start.
    """

    path: Path
    kind: str
    robot: Any
    events: list[Any]
    model_dir: Any = None     # an arm + hand robot's composed MJCF lives here while the recording is in use

    @property
    def duration_s(self) -> float:
        return self.events[-1].frame.timestamp_ms / 1000.0 if self.events else 0.0

    @property
    def frames_with_hand(self) -> int:
        return sum(1 for e in self.events if e.hands)


def _kind_of(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix == ".mcap":
        return "mcap"
    if suffix in (".csv", ".parquet", ".pq"):
        return "landmarks"
    try:
        with open(path, "rb") as f:
            magic = f.read(8)
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if magic.startswith(b"\x89MCAP"):
        return "mcap"
    if magic.startswith(b"PAR1"):
        return "landmarks"
    raise InputError(f"{path}: not a recording handsyn view reads (an .mcap from handsyn run --record, or a "
                     f"landmark table .csv / .parquet)")


def read_recording(path: str | os.PathLike[str], robot: str | None = None, mjcf: str | None = None,
                   mapping: str = "default", gestures: Any = "common") -> Recording:
    """Read an MCAP of commands or a landmark table into frames for the view.

    Parameters
    ----------
    path : path-like
    robot : str, optional
        The robot (name or YAML). Default: an MCAP's ``frame_id``, else ``mitra``.
    mjcf : path, optional
    mapping, gestures
        For a landmark table: the mapping and gesture recogniser of the pipeline (as ``handsyn run``).

    Raises
    ------
    InputError
        Missing, unreadable or damaged file; no frames; joints that do not match the robot; no world landmarks.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    kind = _kind_of(p)
    if kind == "mcap":
        return _read_mcap(p, robot)
    return _read_table(p, robot, mjcf, mapping, gestures)


def _hand_message(data: bytes) -> tuple[np.ndarray | None, str] | None:
    """The hand of a ``/hand/landmarks`` message (``foxglove.SceneUpdate`` JSON, :func:`handsyn.link.channels.
    landmarks_msg`): ((21, 3) world landmarks m or None for "no hand", label); None when it is not such a message
    (a damaged or foreign one is left out of the replay, never guessed)."""
    try:
        msg = json.loads(data)
        entities = msg.get("entities") or []
        if not entities:
            return (None, "") if msg.get("deletions") else None
        e = entities[0]
        pts = [[s["pose"]["position"][a] for a in "xyz"] for s in e["spheres"]]
        texts = e.get("texts") or []
        label = str(texts[0].get("text", "")) if texts else ""
    except (ValueError, TypeError, KeyError, AttributeError, IndexError, RecursionError):
        return None
    try:
        lm = np.asarray(pts, dtype=float) if all(isinstance(v, (int, float)) for q in pts for v in q) else None
    except (OverflowError, ValueError):   # an integer beyond float range
        return None
    if lm is None or lm.shape != (N_LANDMARKS, 3) or not np.isfinite(lm).all():
        return None
    return lm, label


def _gesture_message(data: bytes) -> tuple[str, str] | None:
    """(gesture, handedness) of a ``/hand/gesture`` message (``handsyn.Gesture`` JSON), None if it is not one."""
    try:
        msg = json.loads(data)
        g, h = msg.get("gesture", ""), msg.get("handedness", "")
    except (ValueError, TypeError, AttributeError, RecursionError):
        return None
    return (g, h) if isinstance(g, str) and isinstance(h, str) else None


def _read_mcap(p: Path, robot: str | None) -> Recording:
    require_for("handsyn view RECORDING.mcap", (None, "mcap"))
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    messages = []
    hands: dict[int, tuple[np.ndarray | None, str]] = {}     # log time -> the person's hand of that frame
    gestures: dict[int, tuple[str, str]] = {}
    factory = DecoderFactory()
    decoders: dict[int, Any] = {}
    try:
        with open(p, "rb") as f:
            reader = make_reader(f)
            for schema, channel, message in reader.iter_messages():
                if len(hands) > MAX_FRAMES or len(gestures) > MAX_FRAMES:
                    raise InputError(f"{p}: more than {MAX_FRAMES} hand messages")
                if schema is None:
                    continue
                if channel.topic == LANDMARKS and channel.message_encoding == "json":
                    h = _hand_message(message.data)
                    if h is not None:
                        hands[int(message.log_time)] = h
                    continue
                if channel.topic == GESTURE and channel.message_encoding == "json":
                    g = _gesture_message(message.data)
                    if g is not None:
                        gestures[int(message.log_time)] = g
                    continue
                if schema.name != "sensor_msgs/msg/JointState":
                    continue
                if schema.id not in decoders:
                    decoders[schema.id] = factory.decoder_for(channel.message_encoding, schema)
                    if decoders[schema.id] is None:
                        raise InputError(f"{p}: channel {excerpt(channel.topic)}: JointState in encoding "
                                         f"{excerpt(channel.message_encoding)}, not ROS 2 CDR")
                ros = decoders[schema.id](message.data)
                messages.append((int(message.log_time), str(ros.header.frame_id), list(ros.name),
                                 np.asarray(list(ros.position), dtype=float), channel.topic))
                if len(messages) > MAX_FRAMES:
                    raise InputError(f"{p}: more than {MAX_FRAMES} JointState messages")
    except HandsynError:
        raise
    except Exception as exc:   # the readers raise many types on a damaged file (struct, zstd, lz4, decode)
        raise InputError(f"{p}: not a readable MCAP of JointState messages: {type(exc).__name__}: "
                         f"{excerpt(str(exc))}") from None
    if not messages:
        raise InputError(f"{p}: holds no sensor_msgs/msg/JointState message (an MCAP from handsyn run --record)")
    topic = messages[0][4]
    messages = [m for m in messages if m[4] == topic]
    name = robot or messages[0][1] or "mitra"
    model_dir = None
    try:
        if is_arm_robot(name):    # an arm + hand robot's run: its composed model, written as the arm loop does
            arm = load_arm_hand(name)
            model_dir = tempfile.TemporaryDirectory(prefix="handsyn_view_")
            spec = composed_robot(arm, write_composed(arm, model_dir.name))
        else:
            spec = load_robot(name)
    except InputError as exc:
        raise InputError(f"{p}: robot {excerpt(name)} (its frame_id; pass --robot): {exc}") from None
    t0 = messages[0][0]
    events = []
    index = {j: i for i, j in enumerate(spec.joints)}
    for k, (t, _, names, pos, _) in enumerate(messages):
        if len(names) != len(pos):
            raise InputError(f"{p}: message {k} on {topic}: {len(names)} joint names but {len(pos)} positions")
        missing = [j for j in spec.joints if j not in names]
        if missing:
            raise InputError(f"{p}: message {k} on {topic} has no joint {excerpt(missing[0])} of robot "
                             f"{spec.name!r} (pass --robot ROBOT)")
        cmd = np.empty(spec.n_joints)
        for n, v in zip(names, pos):
            if n in index:
                cmd[index[n]] = v
        if not np.all(np.isfinite(cmd)):
            raise InputError(f"{p}: message {k} on {topic}: a joint position is not finite")
        ms = (t - t0) / 1e6
        if k and ms < events[-1].frame.timestamp_ms:
            raise InputError(f"{p}: message {k} on {topic} is stamped before the one before it")
        hand, (gesture, handed) = hands.get(t), gestures.get(t, ("", ""))
        obs = []
        if hand is not None and hand[0] is not None:
            obs = [HandObservation(str(p), k, ms, 0, handed if handed in ("Left", "Right") else "Right", 1.0,
                                   np.full((N_LANDMARKS, 3), np.nan), hand[0], 640, 480)]
        result = FrameResult(np.clip(cmd, spec.lower, spec.upper), gesture or None, None, True)
        events.append(_event(k, ms, obs, result, t))
    return Recording(p, "mcap", spec, events, model_dir)


def _event(k: int, ms: float, hands: list, result: Any, stamp_ns: int) -> Any:
    return FrameEvent(k, Frame(k, ms, _EMPTY_RGB, ""), hands, result, stamp_ns)


def _read_table(p: Path, robot: str | None, mjcf: str | None, mapping: str, gestures: Any) -> Recording:
    df = read_landmark_table(p)
    if len(df) == 0:
        raise InputError(f"{p}: the landmark table has no rows")
    if len(df) > MAX_FRAMES:
        raise InputError(f"{p}: more than {MAX_FRAMES} rows")
    try:   # world_landmarks_array raises ValueError on a non-numeric world cell (the reader checks image columns)
        world = world_landmarks_array(df, name=str(p))
        image = landmarks_array(df, dims=3, name=str(p)) if "z0" in df.columns else None
    except HandsynError:
        raise
    except (ValueError, TypeError) as exc:
        raise InputError(f"{p}: the landmark columns must hold numbers ({excerpt(str(exc))})") from None
    if not np.all(np.isfinite(world)):
        raise InputError(f"{p}: a world landmark is missing or not finite (row "
                         f"{int(np.flatnonzero(~np.isfinite(world).all(axis=(1, 2)))[0])})")
    frame = _int_column(df, "frame", p, default=np.arange(len(df)))
    hand = _int_column(df, "hand", p, default=np.zeros(len(df), dtype=int))
    if "timestamp_ms" in df.columns:
        try:
            t_ms = np.asarray(df["timestamp_ms"], dtype=float)
        except (ValueError, TypeError):
            raise InputError(f"{p}: column 'timestamp_ms' must hold numbers") from None
    else:
        t_ms = np.full(len(df), np.nan)
    if not np.all(np.isfinite(t_ms)):
        t_ms = (frame - frame.min()) * (1000.0 / 30.0)   # no times: 30 frames/s
    handed = df["handedness"].astype(str).to_numpy() if "handedness" in df.columns else np.full(len(df), "Right")
    bad = [h for h in dict.fromkeys(handed) if h not in ("Left", "Right")]
    if bad:
        raise InputError(f"{p}: column 'handedness' must be Left or Right, got {excerpt(bad[0])}")
    width = _int_column(df, "image_width", p, default=np.full(len(df), 640))
    height = _int_column(df, "image_height", p, default=np.full(len(df), 480))
    pipe = FramePipeline(robot or "mitra", mapping, gestures=gestures, mjcf=mjcf)
    rows = np.lexsort((hand, frame))
    first = rows[np.r_[True, frame[rows][1:] != frame[rows][:-1]]]     # each frame's first hand
    events, t_prev = [], None
    t0 = float(t_ms[first[0]])
    for k, r in enumerate(first):
        ms = float(t_ms[r]) - t0
        if t_prev is not None and ms < t_prev:
            raise InputError(f"{p}: frame {int(frame[r])} is stamped before the frame before it")
        dt = 1 / 30 if t_prev is None else max((ms - t_prev) / 1000.0, 1e-3)
        t_prev = ms
        img = image[r] if image is not None else None
        obs = HandObservation(str(p), int(frame[r]), ms, int(hand[r]), str(handed[r]), 1.0,
                              img if img is not None else np.full((21, 3), np.nan), world[r],
                              int(width[r]), int(height[r]))
        res = pipe.process(world[r], img, dt, handedness=str(handed[r]), image_size=(int(width[r]), int(height[r])))
        events.append(_event(k, ms, [obs] if res.ok else [], res, int(round(ms * 1e6))))
    return Recording(p, "landmarks", pipe.spec, events)


def _int_column(df: Any, col: str, p: Path, default: np.ndarray) -> np.ndarray:
    if col not in df.columns:
        return np.asarray(default, dtype=np.int64)
    try:
        v = np.asarray(df[col], dtype=float)
    except (ValueError, TypeError):
        raise InputError(f"{p}: column {col!r} must hold whole numbers") from None
    if not np.all(np.isfinite(v)) or np.any(np.abs(v) > 2**31) or np.any(v != np.round(v)):
        raise InputError(f"{p}: column {col!r} must hold whole numbers")
    return v.astype(np.int64)


def replay(rec: Recording, sink: Any, speed: float = 1.0, repeat: bool = False,
           stop: threading.Event | None = None, mjcf: str | None = None, hold: bool = False) -> dict[str, Any]:
    """Play ``rec`` into ``sink`` (a :class:`~handsyn.runtime.sinks.FrameSink`) at ``speed`` times its pace.

    Returns the sink's report, with ``frames`` (published) and ``seconds``. ``stop`` ends it early; ``repeat``
    plays again from the start until ``stop`` is set; ``hold`` keeps the last frame shown (the sink open) until
    ``stop`` is set.
    """
    if not (speed > 0 and math.isfinite(speed)):
        raise InputError(f"--speed must be a positive number, got {speed}")
    sink.open(rec.robot, mjcf)
    sent, t_start = 0, time.perf_counter()
    try:
        while True:
            t0 = time.perf_counter()
            for e in rec.events:
                due = t0 + e.frame.timestamp_ms / 1000.0 / speed
                while stop is None or not stop.is_set():
                    left = due - time.perf_counter()
                    if left <= 0:
                        break
                    time.sleep(min(left, 0.05))
                if stop is not None and stop.is_set():
                    break
                sink.publish(e)
                sent += 1
            if not repeat or (stop is not None and stop.is_set()):
                break
        while hold and stop is not None and not stop.is_set():
            stop.wait(0.2)
    finally:
        report = sink.close()
    report.update({"frames": sent, "seconds": time.perf_counter() - t_start})
    return report
