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
        elif g.kind == "mesh" and g.triangles is not None:
            pts = [_vec(*p) for p in g.triangles.reshape(-1, 3)]
            prims["triangles"].append({"pose": _pose(g.pos, g.quat), "points": pts, "color": col, "colors": [],
                                       "indices": []})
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
