"""Arm + hand robots as data: an arm's robot description with a hand's attached at its flange (the YAML side; the
MuJoCo composition is :mod:`handsyn.robots.arm_hand`).

An arm + hand robot is a small YAML file in ``arm_hands/`` beside the robot descriptions (or in
``$HANDSYN_ROBOTS/arm_hands/``, or a path)::

    name: iiwa_mitra
    arm: {robot: iiwa14, end_effector: attachment_site, shoulder: link2}
    hand: mitra
    mount: {body: palm, pos: [0, 0, 0.035], euler: [0, 0, 0]}
    teleop: {reach_fraction: 0.85, min_height: 0.15}

``arm.robot`` and ``hand`` name ordinary robot descriptions (:func:`handsyn.robots.load_robot`): the arm's joints,
limits and postures come from the first, the hand's joints, mapping and mimicry block from the second. The hand's
MJCF root body (``mount.body``, default its world body's first child) is attached at the arm's ``end_effector``
site with the ``mount`` offset; its names get the prefix ``hand/``. The composed robot (:attr:`ArmHandSpec.robot`)
commands the arm's joints then the hand's, and one :class:`~handsyn.robots.SafetyFilter` takes it; the hand's
mapping reads only the hand's joints (:attr:`ArmHandSpec.hand`), the arm's QP only the arm's.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from handsyn.errors import InputError, excerpt, finite_float
from handsyn.robots.spec import ROBOTS_ENV, RobotSpec, _read_yaml, load_robot

__all__ = ["ArmHandSpec", "load_arm_hand", "is_arm_robot", "list_arm_hands", "replace_teleop", "HAND_PREFIX",
           "ARM_HANDS_DIR"]

HAND_PREFIX = "hand/"
ARM_HANDS_DIR = "arm_hands"
_KEYS = {"name", "description", "arm", "hand", "mount", "teleop", "view"}
_ARM_KEYS = {"robot", "end_effector", "shoulder", "mjcf", "base"}
_MOUNT_KEYS = {"body", "pos", "euler"}
_TELEOP_DEFAULTS = {"reach_fraction": 0.85, "min_height": 0.15}


@dataclass(frozen=True)
class ArmHandSpec:
    """An arm with a hand on it.

    Attributes
    ----------
    name, description, source : str
    arm, hand : RobotSpec
        The two descriptions as loaded (each one's own joints, in its own command order).
    robot : RobotSpec
        The composed robot: joints = arm joints then hand joints (a hand joint named like an arm joint gets the
        ``hand/`` prefix), limits, velocities and postures concatenated, actuators and coupled joints of the hand
        prefixed ``hand/`` (their names in the composed MJCF).
    end_effector, shoulder : str
        The arm MJCF's flange site and shoulder body.
    mount : dict
        ``body`` (the hand MJCF's root body), ``pos`` (3,) m and ``euler`` (3,) rad in the flange site frame.
    base : ndarray (3,)
        Where the arm's base stands, m (``arm.base``; a pedestal is drawn under it when it is above the floor).
    teleop : dict
        ``reach_fraction``, ``min_height`` (m) of the person -> robot target map (:mod:`handsyn.robots.arm_teleop`).
    """

    name: str
    description: str
    source: str
    arm: RobotSpec
    hand: RobotSpec
    robot: RobotSpec
    end_effector: str
    shoulder: str
    mount: dict[str, Any]
    teleop: dict[str, float] = field(default_factory=dict)
    arm_mjcf: str | None = None
    base: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def n_arm(self) -> int:
        return self.arm.n_joints

    @property
    def arm_slice(self) -> slice:
        return slice(0, self.arm.n_joints)

    @property
    def hand_slice(self) -> slice:
        return slice(self.arm.n_joints, self.robot.n_joints)


def _dirs() -> list[Path]:
    dirs = [Path(p) / ARM_HANDS_DIR for p in os.environ.get(ROBOTS_ENV, "").split(os.pathsep) if p]
    dirs.append(Path(__file__).parent / "data" / ARM_HANDS_DIR)
    return dirs


def list_arm_hands() -> list[str]:
    """Names of the arm + hand robots found (sorted)."""
    return sorted({p.stem for d in _dirs() if d.is_dir() for p in d.glob("*.yaml")})


def _find(name: str) -> Path | None:
    p = Path(name)
    if p.suffix in (".yaml", ".yml"):
        return p if p.is_file() else None
    for d in _dirs():
        if (d / f"{name}.yaml").is_file():
            return d / f"{name}.yaml"
    return None


def is_arm_robot(name: str | os.PathLike[str]) -> bool:
    """Whether ``name`` is an arm + hand robot (a name in ``arm_hands/`` or a YAML file with an ``arm:`` block)."""
    p = _find(str(name))
    if p is None:
        return False
    if p.parent.name == ARM_HANDS_DIR:
        return True
    try:
        raw = _read_yaml(p)
    except InputError:
        return False
    return isinstance(raw, dict) and "arm" in raw


def _vec3(raw: Any, where: str, src: Path) -> np.ndarray:
    if raw is None:
        return np.zeros(3)
    if not (isinstance(raw, list) and len(raw) == 3 and all(finite_float(v) is not None for v in raw)):
        raise InputError(f"{src}: {where} must be [x, y, z] (finite numbers), got {excerpt(raw)}")
    out = np.array([float(v) for v in raw])
    if np.abs(out).max() > 10:
        raise InputError(f"{src}: {where} = {out.tolist()} is more than 10 (m or rad) from zero")
    return out


def load_arm_hand(name: str | os.PathLike[str]) -> ArmHandSpec:
    """Load an arm + hand robot by name (``iiwa_mitra``) or YAML path; checks the arm and hand descriptions.

    Raises
    ------
    InputError
        Unknown robot, a bad field (file and field named), or an arm / hand description that does not load. Whether
        the hand fits the arm's mount (site, root body) is checked when the model is composed
        (:func:`compose_model`).
    """
    p = _find(str(name))
    if p is None:
        raise InputError(f"unknown arm + hand robot {str(name)!r}; known: {', '.join(list_arm_hands()) or 'none'}")
    raw = _read_yaml(p)
    if not isinstance(raw, dict):
        raise InputError(f"{p}: an arm + hand robot description must be a YAML mapping")
    unknown = set(raw) - _KEYS
    if unknown:
        raise InputError(f"{p}: unknown field(s) {', '.join(sorted(map(str, unknown)))}; expected "
                         f"{', '.join(sorted(_KEYS))}")
    for key in ("name", "arm", "hand"):
        if key not in raw:
            raise InputError(f"{p}: missing required field {key!r}")
    if not isinstance(raw["name"], str) or not raw["name"]:
        raise InputError(f"{p}: 'name' must be a non-empty string")
    arm_raw = raw["arm"]
    if not isinstance(arm_raw, dict) or not {"robot", "end_effector"} <= set(arm_raw) or set(arm_raw) - _ARM_KEYS:
        raise InputError(f"{p}: 'arm' must be a mapping with 'robot' and 'end_effector' (and optionally 'shoulder', "
                         f"'mjcf'), got {excerpt(arm_raw)}")
    for key in ("robot", "end_effector", "shoulder", "mjcf"):
        if key in arm_raw and not isinstance(arm_raw[key], str):
            raise InputError(f"{p}: arm.{key} must be a string, got {excerpt(arm_raw[key])}")
    if not isinstance(raw["hand"], str):
        raise InputError(f"{p}: 'hand' must name a robot hand (handsyn robots list), got {excerpt(raw['hand'])}")
    arm_name, hand_name = arm_raw["robot"], raw["hand"]
    if is_arm_robot(hand_name) or is_arm_robot(arm_name):
        raise InputError(f"{p}: the arm and the hand must be plain robot descriptions, not arm + hand robots")
    base = p.parent.parent if p.parent.name == ARM_HANDS_DIR else p.parent
    arm = load_robot(_beside(arm_name, base))
    hand = load_robot(_beside(hand_name, base))
    mount_raw = raw.get("mount") or {}
    if not isinstance(mount_raw, dict) or set(mount_raw) - _MOUNT_KEYS:
        raise InputError(f"{p}: 'mount' takes body, pos (m) and euler (rad), got {excerpt(mount_raw)}")
    if "body" in mount_raw and not isinstance(mount_raw["body"], str):
        raise InputError(f"{p}: mount.body must be a body name of the hand's MJCF, got {excerpt(mount_raw['body'])}")
    mount = {"body": mount_raw.get("body"), "pos": _vec3(mount_raw.get("pos"), "mount.pos", p),
             "euler": _vec3(mount_raw.get("euler"), "mount.euler", p)}
    teleop = dict(_TELEOP_DEFAULTS)
    t_raw = raw.get("teleop") or {}
    if not isinstance(t_raw, dict) or set(t_raw) - set(_TELEOP_DEFAULTS):
        raise InputError(f"{p}: 'teleop' takes {', '.join(_TELEOP_DEFAULTS)}, got {excerpt(t_raw)}")
    for k, v in t_raw.items():
        f = finite_float(v)
        if f is None or not (0 < f <= 2 if k == "reach_fraction" else -5 <= f <= 5):
            raise InputError(f"{p}: teleop.{k} out of range, got {excerpt(v)}")
        teleop[k] = f
    view = raw.get("view") or arm.view
    robot = _combined(raw["name"], str(raw.get("description", "")), arm, hand, p, view)
    return ArmHandSpec(name=raw["name"], description=str(raw.get("description", "")), source=str(p), arm=arm,
                       hand=hand, robot=robot, end_effector=arm_raw["end_effector"],
                       shoulder=arm_raw.get("shoulder", ""), mount=mount, teleop=teleop,
                       arm_mjcf=arm_raw.get("mjcf"), base=_vec3(arm_raw.get("base"), "arm.base", p))


def _beside(name: str, base: Path) -> str:
    """A robot named in an arm + hand file: a YAML path is read relative to the file's robot folder."""
    if name.endswith((".yaml", ".yml")) and not Path(name).is_absolute():
        return str(base / name)
    return name


def _combined(name: str, description: str, arm: RobotSpec, hand: RobotSpec, src: Path,
              view: dict[str, Any]) -> RobotSpec:
    hand_names = tuple(HAND_PREFIX + j if j in arm.joints else j for j in hand.joints)
    cat = np.concatenate
    return RobotSpec(
        name=name, description=description or f"{arm.name} arm with the {hand.name} hand",
        joints=arm.joints + hand_names, lower=cat([arm.lower, hand.lower]), upper=cat([arm.upper, hand.upper]),
        velocity=cat([arm.velocity, hand.velocity]), neutral=cat([arm.neutral, hand.neutral]),
        reference=cat([arm.reference, hand.reference]), safe=cat([arm.safe, hand.safe]),
        actuators=arm.actuators + tuple(HAND_PREFIX + a for a in hand.actuators), handedness=hand.handedness,
        coupling=tuple({"joint": HAND_PREFIX + c["joint"], "follows": hand_names[hand.index(c["follows"])],
                        "ratio": c["ratio"]} for c in hand.coupling),
        mjcf={}, view=dict(view or {}), source=str(src))


def replace_teleop(spec: ArmHandSpec, **changes: float) -> ArmHandSpec:
    """A copy of ``spec`` with teleop settings changed (e.g. ``reach_fraction``)."""
    return replace(spec, teleop={**spec.teleop, **changes})
