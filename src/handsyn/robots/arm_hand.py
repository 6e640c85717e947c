"""Arm + hand robots composed in MuJoCo: the hand's MJCF root body attached at the arm's flange site (``MjSpec``).

The description (YAML) side is :mod:`handsyn.robots.arm_hand_spec`; this module compiles the composed model and
holds what the arm's teleoperation reads from it (:class:`ArmHandModel`).
"""
from __future__ import annotations

import os
import warnings
from dataclasses import replace
from pathlib import Path

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from handsyn.errors import InputError, excerpt  # noqa: E402
from handsyn.robots.arm_hand_spec import ArmHandSpec, DualArmHandSpec  # noqa: E402
from handsyn.robots.kinematics import RobotKinematics, palm_frame  # noqa: E402
from handsyn.robots.spec import RobotSpec, resolve_mjcf  # noqa: E402

__all__ = ["ArmHandModel", "compose_model", "compose_spec", "side_models", "write_composed", "composed_robot"]


def compose_model(spec: ArmHandSpec | DualArmHandSpec, arm_mjcf: str | os.PathLike[str] | None = None,
                  hand_mjcf: str | os.PathLike[str] | None = None) -> mujoco.MjModel:
    """The arm's MJCF with each hand's root body attached at its flange site (``MjSpec.attach``), compiled.

    Raises
    ------
    InputError
        A model that is missing or does not load, or a hand that does not fit the arm's mount: no such site in the
        arm, no such root body in the hand, a hand with no body, names that clash.
    """
    return compose_spec(spec, arm_mjcf, hand_mjcf)[1]


def _load_spec(path: Path, name: str) -> mujoco.MjSpec:
    """An MJCF file as an ``MjSpec`` whose asset files are absolute paths, so that the composed model written out
    (:func:`write_composed`) loads from any folder (the arm's and the hand's assets live in different ones)."""
    try:
        ms = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        raise InputError(f"robot {name!r}: MuJoCo cannot load {path.name}: {exc}") from None
    root = Path(ms.modelfiledir or path.parent)
    for items, sub in ((ms.meshes, ms.meshdir), (ms.hfields, ms.meshdir), (ms.skins, ms.meshdir),
                       (ms.textures, ms.texturedir)):
        for item in items:
            if item.file and not Path(item.file).is_absolute():
                item.file = str((root / (sub or "") / item.file).resolve())
    ms.meshdir = ms.texturedir = ""
    return ms


def compose_spec(spec: ArmHandSpec | DualArmHandSpec, arm_mjcf: str | os.PathLike[str] | None = None,
                 hand_mjcf: str | os.PathLike[str] | None = None) -> tuple[mujoco.MjSpec, mujoco.MjModel]:
    """The composed ``MjSpec`` (asset files as absolute paths) and its compiled model (see :func:`compose_model`)."""
    sides = list(spec.sides.values()) if isinstance(spec, DualArmHandSpec) else [spec]
    arm_path = resolve_mjcf(spec.arm, arm_mjcf if arm_mjcf is not None else spec.arm_mjcf)
    arm_ms = _load_spec(arm_path, spec.name)
    roots = list(arm_ms.worldbody.bodies)
    for side in sides:
        _attach(arm_ms, side, arm_path.name, hand_mjcf if len(sides) == 1 else None)
    base = sides[0].base if len(sides) == 1 else np.zeros(3)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for b in roots:
                b.pos = np.asarray(b.pos) + base
            if base[2] > 0.01:   # the pedestal the arm stands on (drawn only: no contact)
                arm_ms.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.12, base[2] / 2, 0],
                                          pos=[base[0], base[1], base[2] / 2], contype=0, conaffinity=0,
                                          rgba=[0.3, 0.3, 0.33, 1])
            for b in arm_ms.bodies[1:]:
                b.gravcomp = 1.0   # the real arm's controller carries its weight (the render is kinematic anyway)
            model = arm_ms.compile()
    except ValueError as exc:
        raise InputError(f"{spec.source}: the hand(s) do not fit the arm {spec.arm.name!r}: MuJoCo cannot compose "
                         f"them ({exc})") from None
    return arm_ms, model


def write_composed(spec: ArmHandSpec | DualArmHandSpec, folder: str | os.PathLike[str],
                   arm_mjcf: str | os.PathLike[str] | None = None,
                   hand_mjcf: str | os.PathLike[str] | None = None) -> Path:
    """Write the composed model as one MJCF file ``folder/NAME.xml`` (its meshes and textures referenced by
    absolute path), so that whatever reads a robot's MJCF (the live view, Foxglove and ROS 2 ``/tf``, the MCAP's
    robot channels, ``robots serve --sim``) reads the arm and its hand(s) as one robot; returns the file.

    Raises
    ------
    InputError
        As :func:`compose_model`; or MuJoCo cannot write the model out.
    """
    ms, _ = compose_spec(spec, arm_mjcf, hand_mjcf)
    try:
        xml = ms.to_xml()
    except ValueError as exc:
        raise InputError(f"robot {spec.name!r}: MuJoCo cannot write the composed model out: {exc}") from None
    out = Path(folder) / f"{Path(spec.name.replace(':', '_')).name}.xml"
    out.write_text(xml, encoding="utf-8")
    return out


def composed_robot(spec: ArmHandSpec | DualArmHandSpec, model_file: str | os.PathLike[str]) -> RobotSpec:
    """The composed robot (:attr:`ArmHandSpec.robot`) with its MJCF set to ``model_file`` (:func:`write_composed`):
    a robot description every MJCF reader of handsyn takes as it takes a robot hand's."""
    return replace(spec.robot, mjcf={"path": str(Path(model_file).resolve())})


def _attach(arm_ms: mujoco.MjSpec, spec: ArmHandSpec, arm_file: str,
            hand_mjcf: str | os.PathLike[str] | None) -> None:
    """Attach ``spec.hand``'s root body at ``spec.end_effector`` of ``arm_ms`` (names prefixed ``spec.prefix``)."""
    hand_path = resolve_mjcf(spec.hand, hand_mjcf)
    hand_ms = _load_spec(hand_path, spec.name)
    arm_name = spec.arm.name
    sites = [s.name for s in arm_ms.sites]
    if spec.end_effector not in sites:
        raise InputError(f"{spec.source}: the hand {spec.hand.name!r} does not fit the arm {arm_name!r}: the "
                         f"arm model {arm_file} has no mount site {excerpt(spec.end_effector)} (end_effector); its "
                         f"sites: {', '.join(sites) or 'none'}")
    site = arm_ms.site(spec.end_effector)
    if spec.shoulder and spec.shoulder not in {b.name for b in arm_ms.bodies}:
        raise InputError(f"{spec.source}: the arm model {arm_file} has no shoulder body {excerpt(spec.shoulder)} "
                         f"(shoulder)")
    roots = list(hand_ms.worldbody.bodies)
    want = spec.mount["body"]
    if want is None:
        if not roots:
            raise InputError(f"{spec.source}: the hand {spec.hand.name!r} does not fit the arm's mount: its model "
                             f"{hand_path.name} has no body to attach")
        root = roots[0]
    else:
        if want not in {b.name for b in hand_ms.bodies}:
            raise InputError(f"{spec.source}: the hand {spec.hand.name!r} does not fit the arm's mount: its model "
                             f"{hand_path.name} has no body {excerpt(want)} (mount.body); top-level bodies: "
                             f"{', '.join(b.name for b in roots) or 'none'}")
        root = hand_ms.body(want)
    o, p = hand_ms.option, arm_ms.option   # the arm's physics options win (MuJoCo warns on each difference)
    o.impratio, o.cone, o.integrator, o.timestep = p.impratio, p.cone, p.integrator, p.timestep
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            attached = site.attach_body(root, spec.prefix, "")
    except ValueError as exc:
        raise InputError(f"{spec.source}: the hand {spec.hand.name!r} does not fit the arm {arm_name!r}: "
                         f"MuJoCo cannot attach it ({exc})") from None
    attached.pos = spec.mount["pos"]
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, spec.mount["euler"], "xyz")
    attached.quat = quat


class ArmHandModel:
    """The composed model with what the teleoperation needs: kinematics of the composed command, the flange site,
    the shoulder point, the arm's reach and the palm frame's offset from the flange.

    Parameters
    ----------
    spec : ArmHandSpec
    arm_mjcf, hand_mjcf : path, optional
        Explicit MJCF files (else found as each robot's YAML says).
    model : mujoco.MjModel, optional
        The composed model, already built (one side of a :class:`DualArmHandSpec`: both sides share it).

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
                 hand_mjcf: str | os.PathLike[str] | None = None, model: mujoco.MjModel | None = None) -> None:
        self.spec = spec
        self.model = compose_model(spec, arm_mjcf, hand_mjcf) if model is None else model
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
            bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, self.spec.prefix + str(entry.get("body")))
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


def side_models(spec: ArmHandSpec | DualArmHandSpec, arm_mjcf: str | os.PathLike[str] | None = None,
                hand_mjcf: str | os.PathLike[str] | None = None) -> list[ArmHandModel]:
    """One :class:`ArmHandModel` per arm (two for a dual-arm robot, on one composed model)."""
    if not isinstance(spec, DualArmHandSpec):
        return [ArmHandModel(spec, arm_mjcf, hand_mjcf)]
    model = compose_model(spec, arm_mjcf)
    return [ArmHandModel(s, model=model) for s in spec.sides.values()]
