"""The channels a run publishes live (Foxglove WebSocket, ROS 2) and records (MCAP): one definition for all three.

========================  ===============================  ============  ============================================
topic                     schema                           encoding      what
========================  ===============================  ============  ============================================
``/joint_states``         ``sensor_msgs/msg/JointState``   cdr           every MJCF joint at the command (rad)
``/handsyn/joint_command`` ``sensor_msgs/msg/JointState``  cdr           the robot's command joints (what is sent)
``/tf``                   ``tf2_msgs/msg/TFMessage``       cdr           every robot link (parent -> child), the hand
``/robot_description``    ``std_msgs/msg/String``          cdr           the robot's MJCF (XML text)
``/robot_scene``          ``foxglove.SceneUpdate``         json          the robot's geoms, each locked to its link
``/hand/landmarks``       ``foxglove.SceneUpdate``         json          the 21 world landmarks and bones (frame hand)
``/hand/gesture``         ``handsyn.Gesture``              json          the recognised gesture of the frame
========================  ===============================  ============  ============================================

ROS 2 messages are CDR-encoded with their ``ros2msg`` definitions (those of ROS 2 Jazzy); Foxglove's own are JSON
(Foxglove's 3-D panel draws ``foxglove.SceneUpdate`` from either encoding). The MJCF on ``/robot_description`` is
for tools that read the model; Foxglove draws the robot from ``/robot_scene`` + ``/tf``, which need no mesh files.
The message builders return plain dicts (ROS 2 field names); :func:`encoder` turns a ROS 2 dict into CDR bytes.
"""
from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from handsyn.hand_topology import HAND_CONNECTIONS, N_LANDMARKS

__all__ = [
    "ChannelSpec", "CHANNELS", "JOINT_STATES", "JOINT_COMMAND", "TF", "ROBOT_DESCRIPTION", "ROBOT_SCENE",
    "LANDMARKS", "GESTURE", "HAND_FRAME", "HAND_OFFSET_M", "joint_state_msg", "tf_msg", "string_msg",
    "robot_scene_msg", "landmarks_msg", "gesture_msg", "hand_transform", "encoder", "ros_time",
]

JOINT_STATES = "/joint_states"
JOINT_COMMAND = "/handsyn/joint_command"
TF = "/tf"
ROBOT_DESCRIPTION = "/robot_description"
ROBOT_SCENE = "/robot_scene"
LANDMARKS = "/hand/landmarks"
GESTURE = "/hand/gesture"
HAND_FRAME = "hand"
HAND_OFFSET_M = (0.2, 0.0, 0.1)
"""Where the person's hand is drawn in the world frame, m: beside the robot, facing the same camera."""

_TIME = """================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
_HEADER = """================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
"""
JOINT_STATE_DEF = "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n" \
    + _HEADER + _TIME
TF_MESSAGE_DEF = ("geometry_msgs/TransformStamped[] transforms\n"
                  "================================================================================\n"
                  "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\n"
                  "geometry_msgs/Transform transform\n" + _HEADER + _TIME
                  + "================================================================================\n"
                    "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\n"
                    "geometry_msgs/Quaternion rotation\n"
                    "================================================================================\n"
                    "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
                    "================================================================================\n"
                    "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n")
STRING_DEF = "string data\n"

_OBJ: dict[str, Any] = {"type": "object"}
SCENE_UPDATE_SCHEMA: dict[str, Any] = {
    "title": "foxglove.SceneUpdate", "description": "An update to the entities of a scene (Foxglove schema)",
    "type": "object",
    "properties": {"deletions": {"type": "array", "items": _OBJ}, "entities": {"type": "array", "items": _OBJ}},
}
GESTURE_SCHEMA: dict[str, Any] = {
    "title": "handsyn.Gesture", "description": "The gesture handsyn recognised in one frame",
    "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "gesture": {"type": "string", "description": "the recognised gesture; empty: none"},
        "hand": {"type": "boolean", "description": "a hand was seen (else the robot holds)"},
        "handedness": {"type": "string"},
        "frame": {"type": "integer"},
    },
}


@dataclass(frozen=True)
class ChannelSpec:
    """One channel: topic, schema (name, encoding, text) and message encoding."""

    topic: str
    schema_name: str
    schema_encoding: str      # "ros2msg" or "jsonschema"
    schema_text: str
    message_encoding: str     # "cdr" or "json"

    @property
    def schema_data(self) -> bytes:
        return self.schema_text.encode()


CHANNELS: dict[str, ChannelSpec] = {c.topic: c for c in (
    ChannelSpec(JOINT_STATES, "sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE_DEF, "cdr"),
    ChannelSpec(JOINT_COMMAND, "sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE_DEF, "cdr"),
    ChannelSpec(TF, "tf2_msgs/msg/TFMessage", "ros2msg", TF_MESSAGE_DEF, "cdr"),
    ChannelSpec(ROBOT_DESCRIPTION, "std_msgs/msg/String", "ros2msg", STRING_DEF, "cdr"),
    ChannelSpec(ROBOT_SCENE, "foxglove.SceneUpdate", "jsonschema", json.dumps(SCENE_UPDATE_SCHEMA), "json"),
    ChannelSpec(LANDMARKS, "foxglove.SceneUpdate", "jsonschema", json.dumps(SCENE_UPDATE_SCHEMA), "json"),
    ChannelSpec(GESTURE, "handsyn.Gesture", "jsonschema", json.dumps(GESTURE_SCHEMA), "json"),
)}


def ros_time(stamp_ns: int) -> dict[str, int]:
    """``builtin_interfaces/Time`` of a Unix time in ns."""
    ns = int(stamp_ns)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _fox_time(stamp_ns: int) -> dict[str, int]:
    ns = int(stamp_ns)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def joint_state_msg(names: Sequence[str], positions: Sequence[float] | np.ndarray, stamp_ns: int,
                    frame_id: str = "", velocity: Sequence[float] | None = None) -> dict[str, Any]:
    """``sensor_msgs/msg/JointState`` (positions rad, or m for a slide joint)."""
    return {"header": {"stamp": ros_time(stamp_ns), "frame_id": frame_id}, "name": [str(n) for n in names],
            "position": [float(p) for p in positions],
            "velocity": [] if velocity is None else [float(v) for v in velocity], "effort": []}


def tf_msg(parents: Sequence[str], children: Sequence[str], translation: np.ndarray, rotation: np.ndarray,
           stamp_ns: int) -> dict[str, Any]:
    """``tf2_msgs/msg/TFMessage``: ``translation`` (n, 3) m, ``rotation`` (n, 4) quaternions ``(x, y, z, w)``."""
    stamp = ros_time(stamp_ns)
    return {"transforms": [
        {"header": {"stamp": stamp, "frame_id": p}, "child_frame_id": c,
         "transform": {"translation": {"x": float(t[0]), "y": float(t[1]), "z": float(t[2])},
                       "rotation": {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}}}
        for p, c, t, q in zip(parents, children, translation, rotation)]}


def hand_transform(world_frame: str = "world") -> tuple[list[str], list[str], np.ndarray, np.ndarray]:
    """The fixed pose of the hand's frame in the world: MediaPipe's world axes (x right, y down, z away from the
    camera) turned to z up, the hand :data:`HAND_OFFSET_M` beside the robot. Arguments of :func:`tf_msg`."""
    s = float(np.sqrt(0.5))
    return [world_frame], [HAND_FRAME], np.array([HAND_OFFSET_M]), np.array([[-s, 0.0, 0.0, s]])


def string_msg(text: str) -> dict[str, Any]:
    """``std_msgs/msg/String``."""
    return {"data": str(text)}


def _pose(pos: Sequence[float] = (0.0, 0.0, 0.0), quat: Sequence[float] = (0.0, 0.0, 0.0, 1.0)) -> dict[str, Any]:
    return {"position": {"x": float(pos[0]), "y": float(pos[1]), "z": float(pos[2])},
            "orientation": {"x": float(quat[0]), "y": float(quat[1]), "z": float(quat[2]), "w": float(quat[3])}}


def _color(rgba: Sequence[float]) -> dict[str, float]:
    return {"r": float(rgba[0]), "g": float(rgba[1]), "b": float(rgba[2]), "a": float(rgba[3])}


def _vec(x: float, y: float, z: float) -> dict[str, float]:
    return {"x": float(x), "y": float(y), "z": float(z)}


def _entity(entity_id: str, frame_id: str, stamp_ns: int, **primitives: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {"timestamp": _fox_time(stamp_ns), "frame_id": frame_id, "id": entity_id,
                           "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": True, "metadata": []}
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        out[kind] = primitives.get(kind, [])
    return out


def robot_scene_msg(geoms: Sequence[Any], stamp_ns: int, robot: str = "robot") -> dict[str, Any]:
    """``foxglove.SceneUpdate`` of the robot: one entity per link (id ``<robot>/<link>``) locked to the link's
    frame, its geoms (:class:`handsyn.link.robot_frames.Geom`) as cubes, spheres, cylinders (a capsule: a cylinder
    and two spheres) and triangle lists (meshes)."""
    per_body: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for g in geoms:
        prims = per_body.setdefault(g.body, {"cubes": [], "spheres": [], "cylinders": [], "triangles": []})
        col, s = _color(g.rgba), g.size
        if g.kind == "box":
            prims["cubes"].append({"pose": _pose(g.pos, g.quat), "size": _vec(*(2 * s)), "color": col})
        elif g.kind in ("sphere", "ellipsoid"):
            d = 2 * s if g.kind == "ellipsoid" else np.full(3, 2 * s[0])
            prims["spheres"].append({"pose": _pose(g.pos, g.quat), "size": _vec(*d), "color": col})
        elif g.kind in ("cylinder", "capsule"):
            r, h = float(s[0]), float(s[1])
            prims["cylinders"].append({"pose": _pose(g.pos, g.quat), "size": _vec(2 * r, 2 * r, 2 * h),
                                       "bottom_scale": 1.0, "top_scale": 1.0, "color": col})
            if g.kind == "capsule":
                x, y, z, w = g.quat
                axis = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])  # R @ e_z
                for end in (-1.0, 1.0):
                    prims["spheres"].append({"pose": _pose(g.pos + end * h * axis, g.quat),
                                             "size": _vec(2 * r, 2 * r, 2 * r), "color": col})
        elif g.kind == "mesh" and g.vertices is not None:
            # shared vertices + indices, rounded to 10 um: a Menagerie hand's scene stays a few MB of JSON
            pts = [{"x": x, "y": y, "z": z} for x, y, z in np.round(g.vertices, 5).tolist()]
            prims["triangles"].append({"pose": _pose(g.pos, g.quat), "points": pts, "color": col, "colors": [],
                                       "indices": np.asarray(g.faces).ravel().tolist()})
    return {"deletions": [], "entities": [_entity(f"{robot}/{body}", body, stamp_ns, **prims)
                                          for body, prims in per_body.items()]}


_HAND_RGBA = (0.95, 0.55, 0.2, 1.0)
_BONE_RGBA = (0.2, 0.6, 0.95, 1.0)


def landmarks_msg(world_landmarks: np.ndarray | None, stamp_ns: int, label: str = "") -> dict[str, Any]:
    """``foxglove.SceneUpdate`` of the person's hand in :data:`HAND_FRAME`: 21 spheres (MediaPipe world
    landmarks (21, 3) m), the bones as a line list and ``label`` above the wrist. None (no hand): the entity is
    deleted, so a stale hand does not stay drawn."""
    if world_landmarks is None:
        return {"deletions": [{"timestamp": _fox_time(stamp_ns), "type": 0, "id": "hand"}], "entities": []}
    lm = np.asarray(world_landmarks, dtype=float).reshape(N_LANDMARKS, 3)
    spheres = [{"pose": _pose(p), "size": _vec(0.012, 0.012, 0.012), "color": _color(_HAND_RGBA)} for p in lm]
    bones = [{"type": 2, "pose": _pose(), "thickness": 0.004, "scale_invariant": False,
              "points": [_vec(*lm[i]) for pair in HAND_CONNECTIONS for i in pair], "color": _color(_BONE_RGBA),
              "colors": [], "indices": []}]
    texts = [{"pose": _pose(lm[0] + (0.0, 0.05, 0.0)), "billboard": True, "font_size": 14.0,
              "scale_invariant": True, "color": _color((1, 1, 1, 1)), "text": label}] if label else []
    e = _entity("hand", HAND_FRAME, stamp_ns, spheres=spheres, lines=bones, texts=texts)
    e["lifetime"] = {"sec": 1, "nsec": 0}   # a hand not refreshed for a second fades out
    return {"deletions": [], "entities": [e]}


def gesture_msg(gesture: str | None, stamp_ns: int, hand: bool, handedness: str = "", frame: int = -1
                ) -> dict[str, Any]:
    """``handsyn.Gesture`` (JSON): the label (empty when none), whether a hand was seen."""
    return {"timestamp": _fox_time(stamp_ns), "gesture": gesture or "", "hand": bool(hand),
            "handedness": handedness, "frame": int(frame)}


def encoder(spec: ChannelSpec) -> Callable[[dict[str, Any]], bytes]:
    """Bytes of a message of channel ``spec``: CDR (ROS 2, via ``mcap_ros2``'s encoder of the definition) or
    compact JSON."""
    if spec.message_encoding == "json":
        return lambda msg: json.dumps(msg, separators=(",", ":")).encode()
    from mcap_ros2._dynamic import serialize_dynamic   # the encoder mcap_ros2's own Writer uses

    return serialize_dynamic(spec.schema_name, spec.schema_text)[spec.schema_name]


# ---- fast encoders for the per-frame messages -----------------------------------------------------------------
# The generic encoders above walk a dict per message (~160 us for a 17-link /tf, ~230 us for the hand's JSON). The
# per-frame messages keep their shape for a whole run (the same frame names, joint names, sphere count), so each is
# a byte template built once with the numbers patched in: the same bytes (tests/test_foxglove_channels.py compares
# them with mcap_ros2's encoder and with json.dumps of the dicts).
class _Cdr:
    """A little-endian CDR (XCDR1) body writer that remembers where values go."""

    def __init__(self) -> None:
        self.buf = bytearray(b"\x00\x01\x00\x00")   # encapsulation: CDR_LE

    def align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        self.buf += b"\x00" * pad

    def u32(self, v: int) -> int:
        self.align(4)
        at = len(self.buf)
        self.buf += int(v).to_bytes(4, "little")
        return at

    def string(self, s: str) -> None:
        b = s.encode()
        self.u32(len(b) + 1)
        self.buf += b + b"\x00"

    def f64s(self, n: int) -> int:
        self.align(8)
        at = len(self.buf)
        self.buf += b"\x00" * (8 * n)
        return at


def _scatter_index(offsets: list[int], width: int) -> np.ndarray:
    return (np.asarray(offsets)[:, None] + np.arange(width)[None, :]).ravel()


class TFEncoder:
    """CDR bytes of ``tf2_msgs/msg/TFMessage`` for a fixed list of (parent, child) frames (~10 us a message)."""

    def __init__(self, parents: Sequence[str], children: Sequence[str]) -> None:
        w = _Cdr()
        w.u32(len(parents))
        stamps, values = [], []
        for p, c in zip(parents, children):
            stamps.append(w.u32(0))
            w.u32(0)
            w.string(p)
            w.string(c)
            values.append(w.f64s(7))    # Vector3 translation then Quaternion rotation: 7 contiguous float64
        self._template = bytes(w.buf)
        self._stamp_idx = _scatter_index(stamps, 8)
        self._value_idx = _scatter_index(values, 56)
        self.n = len(parents)

    def encode(self, translation: np.ndarray, rotation: np.ndarray, stamp_ns: int) -> bytes:
        """``translation`` (n, 3) m, ``rotation`` (n, 4) ``(x, y, z, w)``, stamped ``stamp_ns``."""
        buf = np.frombuffer(bytearray(self._template), dtype=np.uint8)
        t = ros_time(stamp_ns)
        stamp = np.array([t["sec"], t["nanosec"]], dtype="<u4").view(np.uint8)
        buf[self._stamp_idx] = np.tile(stamp, self.n)
        vals = np.ascontiguousarray(np.hstack([translation, rotation]), dtype="<f8")
        buf[self._value_idx] = vals.view(np.uint8).ravel()
        return buf.tobytes()


class JointStateEncoder:
    """CDR bytes of ``sensor_msgs/msg/JointState`` for fixed joint names and frame id, positions only."""

    def __init__(self, names: Sequence[str], frame_id: str = "") -> None:
        w = _Cdr()
        self._stamp = w.u32(0)
        w.u32(0)
        w.string(frame_id)
        w.u32(len(names))
        for n in names:
            w.string(str(n))
        w.u32(len(names))
        self._pos = w.f64s(len(names))
        w.u32(0)   # velocity[]
        w.u32(0)   # effort[]
        self._template = bytes(w.buf)
        self.n = len(names)

    def encode(self, positions: np.ndarray, stamp_ns: int) -> bytes:
        buf = bytearray(self._template)
        t = ros_time(stamp_ns)
        buf[self._stamp:self._stamp + 8] = np.array([t["sec"], t["nanosec"]], dtype="<u4").tobytes()
        pos = np.asarray(positions, dtype="<f8")
        if pos.shape != (self.n,):
            raise ValueError(f"expected {self.n} joint positions, got shape {pos.shape}")
        buf[self._pos:self._pos + 8 * self.n] = pos.tobytes()
        return bytes(buf)


def _json_template(msg: dict[str, Any], number: str = "\u0000V", text: str = "\u0000S") -> str:
    """``msg`` as compact JSON with every string value ``number`` turned into a ``%r`` slot (a float's repr is
    what ``json.dumps`` writes) and every ``text`` into a ``%s`` slot (for a JSON string)."""
    out = json.dumps(msg, separators=(",", ":"))
    assert "%" not in out
    return out.replace(json.dumps(number), "%r").replace(json.dumps(text), "%s")


def _hand_template(label: bool) -> str:
    v = "\u0000V"
    lm = np.zeros((N_LANDMARKS, 3))
    msg = landmarks_msg(lm, 0, label="x" if label else "")
    e = msg["entities"][0]
    e["timestamp"] = {"sec": v, "nsec": v}
    for s in e["spheres"]:
        s["pose"]["position"] = {"x": v, "y": v, "z": v}
    e["lines"][0]["points"] = [{"x": v, "y": v, "z": v} for _ in e["lines"][0]["points"]]
    if label:
        e["texts"][0]["pose"]["position"] = {"x": v, "y": v, "z": v}
        e["texts"][0]["text"] = "\u0000S"
    return _json_template(msg)


_HAND_TEMPLATES = {True: _hand_template(True), False: _hand_template(False)}
_BONE_IDX = np.array([i for pair in HAND_CONNECTIONS for i in pair])


def landmarks_json(world_landmarks: np.ndarray | None, stamp_ns: int, label: str = "") -> bytes:
    """The JSON bytes of :func:`landmarks_msg` (the same text ``json.dumps`` writes), from a template."""
    if world_landmarks is None:
        return json.dumps(landmarks_msg(None, stamp_ns), separators=(",", ":")).encode()
    lm = np.asarray(world_landmarks, dtype=float).reshape(N_LANDMARKS, 3)
    if not np.isfinite(lm).all():
        raise ValueError("landmarks must be finite")
    ns = int(stamp_ns)
    values: list[Any] = [ns // 1_000_000_000, ns % 1_000_000_000, *lm.ravel().tolist(),
                         *lm[_BONE_IDX].ravel().tolist()]
    if label:
        values += [*(lm[0] + (0.0, 0.05, 0.0)).tolist(), json.dumps(label)]
    return (_HAND_TEMPLATES[bool(label)] % tuple(values)).encode()


class FrameEncoder:
    """Every channel's bytes for one robot, as the MCAP recorder and the live servers write them.

    Parameters
    ----------
    joints : sequence of str
        The robot's command joints (``/handsyn/joint_command``).
    frame_id : str
        ``header.frame_id`` of the joint states (the robot's name).
    frames : RobotFrames, optional
        The robot's kinematics (:class:`handsyn.link.robot_frames.RobotFrames`); without them only the command,
        the hand and the gesture are written.
    mjcf_text : str, optional
        The robot's MJCF, for ``/robot_description``.
    """

    def __init__(self, joints: Sequence[str], frame_id: str = "", frames: Any = None,
                 mjcf_text: str | None = None) -> None:
        self.frames, self.frame_id, self.mjcf_text = frames, frame_id, mjcf_text
        self._robot: list[tuple[str, bytes]] | None = None
        self._command = JointStateEncoder(joints, frame_id)
        self._json = encoder(CHANNELS[GESTURE])
        if frames is not None:
            hp, hc, self._hand_t, self._hand_q = hand_transform()
            self._tf = TFEncoder(list(frames.parents) + hp, list(frames.children) + hc)
            self._states = JointStateEncoder(frames.joint_names, frame_id)

    @property
    def topics(self) -> list[str]:
        """The topics this encoder writes."""
        robot = [JOINT_STATES, TF, ROBOT_SCENE] + ([ROBOT_DESCRIPTION] if self.mjcf_text is not None else [])
        return [JOINT_COMMAND, *(robot if self.frames is not None else []), LANDMARKS, GESTURE]

    def robot(self, stamp_ns: int) -> list[tuple[str, bytes]]:
        """The robot's description (MJCF) and scene (its geoms), to send once (and to each late subscriber);
        built on the first call (its stamp kept: the scene is locked to the link frames and never expires)."""
        if self.frames is None:
            return []
        if self._robot is not None:
            return self._robot
        out = []
        if self.mjcf_text is not None:
            out.append((ROBOT_DESCRIPTION, encoder(CHANNELS[ROBOT_DESCRIPTION])(string_msg(self.mjcf_text))))
        scene = robot_scene_msg(self.frames.geoms(), stamp_ns, robot=self.frame_id or "robot")
        out.append((ROBOT_SCENE, self._json(scene)))
        self._robot = out
        return out

    def command(self, command: np.ndarray, stamp_ns: int) -> list[tuple[str, bytes]]:
        """``/handsyn/joint_command``, and with the kinematics ``/joint_states`` and ``/tf``, at ``command``."""
        cmd = np.asarray(command, dtype=float)
        out = [(JOINT_COMMAND, self._command.encode(cmd, stamp_ns))]
        frames = self.frames
        if frames is not None:
            out.append((JOINT_STATES, self._states.encode(frames.joint_positions(cmd), stamp_ns)))
            t, q = frames.transforms(cmd)
            out.append((TF, self._tf.encode(np.vstack([t, self._hand_t]), np.vstack([q, self._hand_q]), stamp_ns)))
        return out

    def hand(self, world_landmarks: np.ndarray | None, gesture: str | None, handedness: str, stamp_ns: int,
             frame: int = -1) -> list[tuple[str, bytes]]:
        """``/hand/landmarks`` (None: delete the drawn hand) and ``/hand/gesture``."""
        label = f"{handedness}: {gesture}" if gesture else handedness
        lm = world_landmarks
        if lm is not None and not np.isfinite(np.asarray(lm, dtype=float)).all():
            lm = None
        return [(LANDMARKS, landmarks_json(lm, stamp_ns, label if lm is not None else "")),
                (GESTURE, self._json(gesture_msg(gesture, stamp_ns, lm is not None, handedness, frame)))]
