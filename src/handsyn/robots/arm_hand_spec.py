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

__all__ = ["ArmHandSpec", "DualArmHandSpec", "load_arm_hand", "is_arm_robot", "list_arm_hands", "replace_teleop", "HAND_PREFIX",
           "ARM_HANDS_DIR"]

HAND_PREFIX = "hand/"
ARM_HANDS_DIR = "arm_hands"
_KEYS = {"name", "description", "arm", "hand", "mount", "teleop", "view", "sides"}
_SIDE_KEYS = {"joints", "end_effector", "shoulder", "hand", "mount"}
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
    arm_start: int = 0                 # where the arm's joints start in the composed command
    hand_start: int | None = None      # where the hand's start (default: after the arm's)
    prefix: str = HAND_PREFIX          # the hand's names in the composed MJCF
    side: str | None = None            # a dual-arm robot's side ("left" / "right")

    @property
    def n_arm(self) -> int:
        return self.arm.n_joints

    @property
    def arm_slice(self) -> slice:
        return slice(self.arm_start, self.arm_start + self.arm.n_joints)

    @property
    def hand_slice(self) -> slice:
        start = self.arm_start + self.arm.n_joints if self.hand_start is None else self.hand_start
        return slice(start, start + self.hand.n_joints)


@dataclass(frozen=True)
class DualArmHandSpec:
    """Two arms of one robot, each with a hand (``sides:`` in the YAML; ``dual_iiwa_mitra``).

    Attributes
    ----------
    name, description, source : str
    arm : RobotSpec
        The two-armed robot as loaded (``dual_iiwa``: left j1-j7, right j1-j7).
    robot : RobotSpec
        The composed robot: the arms' joints, then the left hand's, then the right hand's (``left/thumb``, ...).
    sides : dict
        ``"left"`` / ``"right"`` -> an :class:`ArmHandSpec` of that arm (its joints a block of ``robot``) and hand.
    arm_mjcf : str or None
    """

    name: str
    description: str
    source: str
    arm: RobotSpec
    robot: RobotSpec
    sides: dict[str, ArmHandSpec]
    arm_mjcf: str | None = None


def _dirs() -> list[Path]:
    dirs = [Path(p) / ARM_HANDS_DIR for p in os.environ.get(ROBOTS_ENV, "").split(os.pathsep) if p]
    dirs.append(Path(__file__).parent / "data" / ARM_HANDS_DIR)
    return dirs


def list_arm_hands() -> list[str]:
    """Names of the arm + hand robots found (sorted)."""
    return sorted({p.stem for d in _dirs() if d.is_dir() for p in d.glob("*.yaml")})


def _find(name: str) -> Path | None:
    p = Path(name)
    try:          # a name too long for the file system (ENAMETOOLONG) is no robot, not an OSError
        if p.suffix in (".yaml", ".yml"):
            return p if p.is_file() else None
        for d in _dirs():
            if (d / f"{name}.yaml").is_file():
                return d / f"{name}.yaml"
    except (OSError, ValueError):
        return None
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


def load_arm_hand(name: str | os.PathLike[str]) -> ArmHandSpec | DualArmHandSpec:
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
    for key in ("name", "arm") + (() if "sides" in raw else ("hand",)):
        if key not in raw:
            raise InputError(f"{p}: missing required field {key!r}")
    if "sides" in raw:
        return _load_dual(raw, p)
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
    mount = _mount(raw.get("mount") or {}, "mount", p)
    teleop = _teleop(raw.get("teleop"), p)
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


def _mount(raw: Any, where: str, p: Path) -> dict[str, Any]:
    if not isinstance(raw, dict) or set(raw) - _MOUNT_KEYS:
        raise InputError(f"{p}: '{where}' takes body, pos (m) and euler (rad), got {excerpt(raw)}")
    if "body" in raw and not isinstance(raw["body"], str):
        raise InputError(f"{p}: {where}.body must be a body name of the hand's MJCF, got {excerpt(raw['body'])}")
    return {"body": raw.get("body"), "pos": _vec3(raw.get("pos"), f"{where}.pos", p),
            "euler": _vec3(raw.get("euler"), f"{where}.euler", p)}


def _teleop(raw: Any, p: Path) -> dict[str, float]:
    teleop = dict(_TELEOP_DEFAULTS)
    t_raw = raw or {}
    if not isinstance(t_raw, dict) or set(t_raw) - set(_TELEOP_DEFAULTS):
        raise InputError(f"{p}: 'teleop' takes {', '.join(_TELEOP_DEFAULTS)}, got {excerpt(t_raw)}")
    for k, v in t_raw.items():
        f = finite_float(v)
        if f is None or not (0 < f <= 2 if k == "reach_fraction" else -5 <= f <= 5):
            raise InputError(f"{p}: teleop.{k} out of range, got {excerpt(v)}")
        teleop[k] = f
    return teleop


def _sub_spec(spec: RobotSpec, idx: list[int], name: str) -> RobotSpec:
    """The robot restricted to the joints ``idx`` (one arm of a two-armed robot)."""
    return replace(spec, name=name, joints=tuple(spec.joints[i] for i in idx), lower=spec.lower[idx],
                   upper=spec.upper[idx], velocity=spec.velocity[idx], neutral=spec.neutral[idx],
                   reference=spec.reference[idx], safe=spec.safe[idx],
                   actuators=tuple(spec.actuators[i] for i in idx), coupling=())


def _load_dual(raw: dict[str, Any], p: Path) -> DualArmHandSpec:
    arm_raw = raw["arm"]
    if not isinstance(arm_raw, dict) or "robot" not in arm_raw or set(arm_raw) - {"robot", "mjcf"}:
        raise InputError(f"{p}: with 'sides', 'arm' is {{robot: TWO_ARMED_ROBOT}} (and optionally mjcf)")
    sides_raw = raw["sides"]
    if not isinstance(sides_raw, dict) or set(sides_raw) != {"left", "right"}:
        raise InputError(f"{p}: 'sides' must hold exactly 'left' and 'right', got {excerpt(sides_raw)}")
    base = p.parent.parent if p.parent.name == ARM_HANDS_DIR else p.parent
    arm = load_robot(_beside(str(arm_raw["robot"]), base))
    teleop = _teleop(raw.get("teleop"), p)
    hands, idxs, entries = {}, {}, {}
    for side in ("left", "right"):
        e = sides_raw[side]
        if not isinstance(e, dict) or not {"joints", "end_effector", "hand"} <= set(e) or set(e) - _SIDE_KEYS:
            raise InputError(f"{p}: sides.{side} needs joints, end_effector and hand (and optionally shoulder, "
                             f"mount), got {excerpt(e)}")
        js = e["joints"]
        if isinstance(js, str) and js.endswith("*"):
            names = [j for j in arm.joints if j.startswith(js[:-1])]
        elif isinstance(js, list) and all(isinstance(j, str) for j in js):
            names = list(js)
        else:
            raise InputError(f"{p}: sides.{side}.joints must be a list of joint names or 'PREFIX*', got {excerpt(js)}")
        missing = [j for j in names if j not in arm.joints]
        if missing or not names:
            raise InputError(f"{p}: sides.{side}.joints: {arm.name!r} has no joint(s) {', '.join(missing) or '(none given)'}")
        idx = [arm.index(j) for j in names]
        if idx != list(range(idx[0], idx[0] + len(idx))):
            raise InputError(f"{p}: sides.{side}.joints must be one block of {arm.name!r}'s command order")
        idxs[side], entries[side] = idx, e
        hands[side] = load_robot(_beside(str(e["hand"]), base))
    if set(idxs["left"]) & set(idxs["right"]):
        raise InputError(f"{p}: the two sides share joints")
    cat = np.concatenate
    hl, hr = hands["left"], hands["right"]
    names = arm.joints + tuple(f"left/{j}" for j in hl.joints) + tuple(f"right/{j}" for j in hr.joints)
    coupling = tuple({"joint": f"{side}/{c['joint']}", "follows": f"{side}/{c['follows']}", "ratio": c["ratio"]}
                     for side, h in (("left", hl), ("right", hr)) for c in h.coupling)
    robot = RobotSpec(
        name=str(raw["name"]), description=str(raw.get("description", "")), joints=names,
        lower=cat([arm.lower, hl.lower, hr.lower]), upper=cat([arm.upper, hl.upper, hr.upper]),
        velocity=cat([arm.velocity, hl.velocity, hr.velocity]), neutral=cat([arm.neutral, hl.neutral, hr.neutral]),
        reference=cat([arm.reference, hl.reference, hr.reference]), safe=cat([arm.safe, hl.safe, hr.safe]),
        actuators=arm.actuators + tuple(f"left/{a}" for a in hl.actuators) + tuple(f"right/{a}" for a in hr.actuators),
        coupling=coupling, view=dict(raw.get("view") or arm.view), source=str(p))
    sides = {}
    for side in ("left", "right"):
        e = entries[side]
        for key in ("end_effector", "shoulder"):
            if key in e and not isinstance(e[key], str):
                raise InputError(f"{p}: sides.{side}.{key} must be a string, got {excerpt(e[key])}")
        start = arm.n_joints + (0 if side == "left" else hl.n_joints)
        sides[side] = ArmHandSpec(
            name=f"{raw['name']}:{side}", description="", source=str(p),
            arm=_sub_spec(arm, idxs[side], f"{arm.name}:{side}"), hand=hands[side], robot=robot,
            end_effector=e["end_effector"], shoulder=e.get("shoulder", ""),
            mount=_mount(e.get("mount") or {}, f"sides.{side}.mount", p), teleop=teleop,
            arm_mjcf=arm_raw.get("mjcf"), arm_start=idxs[side][0], hand_start=start, prefix=f"{side}/", side=side)
    return DualArmHandSpec(name=str(raw["name"]), description=str(raw.get("description", "")), source=str(p),
                           arm=arm, robot=robot, sides=sides, arm_mjcf=arm_raw.get("mjcf"))
