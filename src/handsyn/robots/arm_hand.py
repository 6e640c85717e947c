"""Arm + hand robots as data: an arm's robot description with a hand's attached at its flange (MuJoCo ``MjSpec``).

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
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from handsyn.errors import InputError, excerpt, finite_float  # noqa: E402
from handsyn.robots.kinematics import RobotKinematics, palm_frame  # noqa: E402
from handsyn.robots.spec import (ROBOTS_ENV, RobotSpec, _read_yaml, load_robot,  # noqa: E402
                                 resolve_mjcf)

__all__ = ["ArmHandSpec", "ArmHandModel", "load_arm_hand", "is_arm_robot", "list_arm_hands", "compose_model",
           "HAND_PREFIX", "ARM_HANDS_DIR"]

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


def compose_model(spec: ArmHandSpec, arm_mjcf: str | os.PathLike[str] | None = None,
                  hand_mjcf: str | os.PathLike[str] | None = None) -> mujoco.MjModel:
    """The arm's MJCF with the hand's root body attached at the flange site (``MjSpec.attach``), compiled.

    Raises
    ------
    InputError
        A model that is missing or does not load, or a hand that does not fit the arm's mount: no such site in the
        arm, no such root body in the hand, a hand with no body, names that clash.
    """
    arm_path = resolve_mjcf(spec.arm, arm_mjcf if arm_mjcf is not None else spec.arm_mjcf)
    hand_path = resolve_mjcf(spec.hand, hand_mjcf)
    try:
        arm_ms = mujoco.MjSpec.from_file(str(arm_path))
        hand_ms = mujoco.MjSpec.from_file(str(hand_path))
    except ValueError as exc:
        raise InputError(f"robot {spec.name!r}: MuJoCo cannot load {arm_path.name} or {hand_path.name}: {exc}") from None
    sites = [s.name for s in arm_ms.sites]
    site = arm_ms.site(spec.end_effector) if spec.end_effector in sites else None
    if site is None:
        raise InputError(f"{spec.source}: the hand {spec.hand.name!r} does not fit the arm {spec.arm.name!r}: the "
                         f"arm model {arm_path.name} has no mount site {spec.end_effector!r} (arm.end_effector); its "
                         f"sites: {', '.join(sites) or 'none'}")
    if spec.shoulder and spec.shoulder not in {b.name for b in arm_ms.bodies}:
        raise InputError(f"{spec.source}: the arm model {arm_path.name} has no shoulder body {spec.shoulder!r} "
                         f"(arm.shoulder)")
    roots = [b for b in hand_ms.worldbody.bodies]
    want = spec.mount["body"]
    if want is None:
        if not roots:
            raise InputError(f"{spec.source}: the hand {spec.hand.name!r} does not fit the arm's mount: its model "
                             f"{hand_path.name} has no body to attach")
        root = roots[0]
    else:
        names = {b.name for b in hand_ms.bodies}
        if want not in names:
            raise InputError(f"{spec.source}: the hand {spec.hand.name!r} does not fit the arm's mount: its model "
                             f"{hand_path.name} has no body {want!r} (mount.body); top-level bodies: "
                             f"{', '.join(b.name for b in roots) or 'none'}")
        root = hand_ms.body(want)
    hand_ms.option.impratio, hand_ms.option.cone = arm_ms.option.impratio, arm_ms.option.cone
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            attached = site.attach_body(root, HAND_PREFIX, "")
            attached.pos = spec.mount["pos"]
            quat = np.zeros(4)
            mujoco.mju_euler2Quat(quat, spec.mount["euler"], "xyz")
            attached.quat = quat
            for b in arm_ms.worldbody.bodies:
                if b is not attached:
                    b.pos = np.asarray(b.pos) + spec.base
            if spec.base[2] > 0.01:   # the pedestal the arm stands on (drawn only: no contact)
                arm_ms.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.12, spec.base[2] / 2, 0],
                                          pos=[spec.base[0], spec.base[1], spec.base[2] / 2], contype=0,
                                          conaffinity=0, rgba=[0.3, 0.3, 0.33, 1])
            for b in arm_ms.bodies[1:]:
                b.gravcomp = 1.0   # the real arm's controller carries its weight (the render is kinematic anyway)
            model = arm_ms.compile()
    except ValueError as exc:
        raise InputError(f"{spec.source}: the hand {spec.hand.name!r} does not fit the arm {spec.arm.name!r}: "
                         f"MuJoCo cannot compose them ({exc})") from None
    return model


class ArmHandModel:
    """The composed model with what the teleoperation needs: kinematics of the composed command, the flange site,
    the shoulder point, the arm's reach and the palm frame's offset from the flange.

    Parameters
    ----------
    spec : ArmHandSpec
    arm_mjcf, hand_mjcf : path, optional
        Explicit MJCF files (else found as each robot's YAML says).

    Attributes
    ----------
    model : mujoco.MjModel
    kin : RobotKinematics
        Over :attr:`ArmHandSpec.robot` (``qpos = qpos0 + transmission @ command``).
    site : int
        The flange site's id.
    shoulder : ndarray (3,)
        The shoulder body's origin, m (world frame; it does not move with the arm's joints below it).
    reach : float
        Shoulder -> palm centre distance with the arm stretched (all arm joints 0), m.
    palm_in_site : ndarray (3, 3)
        The hand's palm frame (:func:`handsyn.robots.palm_frame` of its ``mimicry.palm`` points, as the person's is
        built) in the flange site frame; identity when the hand has no mimicry block.
    palm_offset : ndarray (3,)
        The palm centre (mean of the four palm points) in the flange site frame, m.
    side_landmark : int
        The human landmark of the palm frame's side point (17, or 13 for a four-fingered hand).
    """

    def __init__(self, spec: ArmHandSpec, arm_mjcf: str | os.PathLike[str] | None = None,
                 hand_mjcf: str | os.PathLike[str] | None = None) -> None:
        self.spec = spec
        self.model = compose_model(spec, arm_mjcf, hand_mjcf)
        self.kin = RobotKinematics(spec.robot, model=self.model)
        m = self.model
        self.site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, spec.end_effector)
        self.arm_dofs = self.kin.transmission[:, spec.arm_slice]
        q0 = spec.robot.neutral.copy()
        q0[spec.arm_slice] = 0.0
        self.kin.set_command(q0)
        d = self.kin.data
        self.palm_in_site, self.palm_offset, self.side_landmark = self._palm(d)
        if spec.shoulder:
            self.shoulder = d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, spec.shoulder)].copy()
        else:
            self.shoulder = d.xpos[int(m.jnt_bodyid[int(np.argmax(self.arm_dofs.any(axis=1)))])].copy()
        self.reach = float(np.linalg.norm(self.palm_point(d) - self.shoulder))
        if not self.reach > 0.05:
            raise InputError(f"{spec.source}: the arm's palm is {self.reach:.3f} m from its shoulder with the arm "
                             "stretched; arm.shoulder must name a body near the arm's base")

    def _palm(self, d: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, int]:
        block = self.spec.hand.mimicry.get("palm") if isinstance(self.spec.hand.mimicry, dict) else None
        R_site = d.site_xmat[self.site].reshape(3, 3)
        p_site = d.site_xpos[self.site]
        if not isinstance(block, dict) or not {"wrist", "index", "middle", "side"} <= set(block):
            return np.eye(3), np.zeros(3), 17
        pts = []
        for k in ("wrist", "index", "middle", "side"):
            entry = block[k]
            bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, HAND_PREFIX + str(entry.get("body")))
            if bid < 0:
                raise InputError(f"{self.spec.hand.source}: mimicry.palm.{k}: the hand model has no body "
                                 f"{excerpt(entry.get('body'))}")
            off = np.asarray(entry.get("offset", [0, 0, 0]), dtype=float)
            pts.append(d.xpos[bid] + d.xmat[bid].reshape(3, 3) @ off)
        R = palm_frame(*pts)
        side = int(block["side"].get("landmark", 17))
        return R_site.T @ R, R_site.T @ (np.mean(pts, axis=0) - p_site), side

    def palm_point(self, d: mujoco.MjData) -> np.ndarray:
        """The palm centre, world frame, m, at the state held in ``d``."""
        return d.site_xpos[self.site] + d.site_xmat[self.site].reshape(3, 3) @ self.palm_offset

    def palm_pose(self, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Palm centre (3,) m and palm frame (3, 3) in the world at a composed ``command`` (n_joints,) rad."""
        self.kin.set_command(np.asarray(command, dtype=float))
        d = self.kin.data
        return self.palm_point(d), d.site_xmat[self.site].reshape(3, 3) @ self.palm_in_site


def replace_teleop(spec: ArmHandSpec, **changes: float) -> ArmHandSpec:
    """A copy of ``spec`` with teleop settings changed (e.g. ``reach_fraction``)."""
    return replace(spec, teleop={**spec.teleop, **changes})
