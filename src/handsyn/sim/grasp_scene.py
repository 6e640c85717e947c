"""A grasp with contact physics: the robot hand closes on a free object and EMG sets the force (paper 003 Fig. 10).

The scene is the robot's MJCF (with its ``sim:`` block) plus one free object. The object is fitted to the
pre-grasp posture the camera (or a recorded posture) chose: its centre and radius are those that make the
grasping digits (and, for a power grip, the palm) just touch it (least squares on the signed surface distances,
:func:`fit_object`), then it is shrunk to leave ``gap`` so that V = 0 holds the posture with no force, as in the
paper's Fig. 10a. EMG then closes the grasp further (Eqs. 9-10): the position servos press the digits into the
object and the contact forces grow with V(t).

Contacts: the hand's geoms collide with the object only (not with each other, as the MJCF has it); the object's
geom has priority, so its friction (sliding, torsional, rolling), ``condim`` and ``solref`` / ``solimp`` are the
contact's. The defaults are stiff enough that a fingertip pressed at the servo's full torque sinks less than a
millimetre (``tests/test_grasp_scene.py``).

Measured each control tick (:class:`GraspTrace`): the grip force (the normal forces of every hand-object contact
summed, :func:`mujoco.mj_contactForce`), the deepest penetration, the object's displacement relative to the palm
since the support let go (slip), and the joint commands. The object starts on a support (its weight carried and
its motion damped, the table it lies on) that is removed at ``release_s``: from then on only the grip holds it
against gravity.
"""
from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402  (after choosing the GL backend)
import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

from handsyn.emg.grasp import EmgGraspController, GripSupervisor  # noqa: E402
from handsyn.errors import InputError  # noqa: E402
from handsyn.robots.kinematics import RobotKinematics  # noqa: E402
from handsyn.robots.spec import RobotSpec, load_robot  # noqa: E402
from handsyn.sim.physics import load_sim_model  # noqa: E402

__all__ = ["ContactParams", "GraspObject", "GraspScene", "GraspTrace", "fit_object", "GRASP_SHAPES",
           "force_activation_curve", "time_to_grip"]

#: Object shape per grasp class: a handle across the fingers for the power grip, a ball between the pads else.
GRASP_SHAPES: dict[str, str] = {"power_grip": "capsule", "chuck_grip": "sphere", "pinch_grip": "sphere"}
OBJECT = "grasp_object"
_HAND_BIT = 2                          # hand geoms collide with the object only
#: The support: the object's weight carried (gravity compensation) and its motion damped (N s/m, N m s/rad on
#: the free joint's 6 dofs), as on a table it is lifted from, so a finger brushing it does not send it floating off.
SUPPORT_DAMPING = np.array([2.0, 2.0, 2.0, 0.002, 0.002, 0.002])


@dataclass(frozen=True)
class ContactParams:
    """The object's contact and mass (SI units).

    Attributes
    ----------
    friction : (sliding, torsional, rolling)
        Sliding 0.8 (rubber pad on plastic); torsional and rolling keep a ball from spinning out of a pinch.
    condim : int
        6: normal, 2 sliding, torsional and 2 rolling directions.
    solref : (timeconst s, dampratio)
        0.004 s = 2 time steps, the stiffest MuJoCo integrates stably at 2 ms.
    solimp : (dmin, dmax, width m, midpoint, power)
    mass : float
        kg (0.1: a small bottle / a tennis ball is 0.058).
    impratio : float
        Frictional to normal constraint impedance (MuJoCo ``option/impratio``, with the elliptic cone).
    """

    friction: tuple[float, float, float] = (0.8, 0.01, 0.001)
    condim: int = 6
    solref: tuple[float, float] = (0.004, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    mass: float = 0.1
    impratio: float = 10.0

    def __post_init__(self) -> None:
        if self.condim not in (1, 3, 4, 6):
            raise InputError(f"condim must be 1, 3, 4 or 6, got {self.condim!r}")
        if not (np.isfinite(self.mass) and self.mass > 0):
            raise InputError(f"object mass must be a positive number of kg, got {self.mass!r}")
        if len(self.friction) != 3 or not all(np.isfinite(f) and f >= 0 for f in self.friction):
            raise InputError(f"friction must be 3 finite numbers >= 0, got {self.friction!r}")


@dataclass(frozen=True)
class GraspObject:
    """The object fitted to a pre-grasp posture.

    Attributes
    ----------
    shape : str
        ``"capsule"`` (axis across the fingers) or ``"sphere"``.
    radius : float
        m.
    half_length : float
        Capsule half-length, m (0 for a sphere).
    pos : ndarray (3,)
        Centre in the world (the palm is fixed in the world), m.
    quat : ndarray (4,)
        Orientation (w, x, y, z): the capsule's axis is its local z.
    digits : tuple of str
        The digits (and ``"palm"``) it was fitted to touch.
    fit_rms_mm : float
        RMS of their surface distances after the fit (before the gap), mm.
    gap_mm : float
        Clearance left to the nearest hand geom at the pre-grasp posture, mm.
    """

    shape: str
    radius: float
    half_length: float
    pos: np.ndarray
    quat: np.ndarray
    digits: tuple[str, ...]
    fit_rms_mm: float
    gap_mm: float


def _subtree(model: mujoco.MjModel, root: int) -> np.ndarray:
    inside = np.zeros(model.nbody, dtype=bool)
    inside[root] = True
    for b in range(root + 1, model.nbody):      # bodies come after their parents
        inside[b] |= inside[model.body_parentid[b]]
    return inside


def _digit_geoms(spec: RobotSpec, model: mujoco.MjModel, kin: RobotKinematics, q0: np.ndarray
                 ) -> tuple[dict[str, np.ndarray], dict[str, float], np.ndarray]:
    """(geoms of each digit, each digit's flexion share at ``q0``, the palm's geoms)."""
    mim = spec.mimicry or {}
    fingers, palm = mim.get("fingers") or {}, (mim.get("palm") or {}).get("wrist", {}).get("body")
    if not fingers or not palm:
        raise InputError(f"robot {spec.name!r}: the grasp scene needs the YAML's mimicry block (palm wrist body and "
                         f"fingers' base bodies) to know which geoms are digits")
    span = np.where(spec.upper > spec.lower, spec.upper - spec.lower, 1.0)
    share = np.abs(q0 - spec.safe) / span
    geoms, flex = {}, {}
    for name, f in fingers.items():
        base = kin.body_id(f["base"]["body"])
        inside = _subtree(model, base)
        geoms[name] = np.flatnonzero(inside[model.geom_bodyid])
        # the command joints that move this digit: its own MJCF joints' columns of the transmission
        jnts = np.flatnonzero(inside[model.jnt_bodyid])
        cols = np.any(kin.transmission[model.jnt_qposadr[jnts]] != 0, axis=0)
        flex[name] = float(share[cols].max()) if cols.any() else 0.0
    palm_geoms = np.flatnonzero(model.geom_bodyid == kin.body_id(palm))
    return geoms, flex, palm_geoms


def _add_object(ms: mujoco.MjSpec, shape: str, radius: float, half_length: float, pos: np.ndarray,
                quat: np.ndarray, contact: ContactParams, free: bool) -> None:
    """The object body (free, or mocap for fitting) and hand geoms that collide with it."""
    world = ms.worldbody
    if free:
        # MuJoCo's soft friction lets a squeezed object creep (mm/s under tens of N); the elliptic cone with a
        # high impedance ratio makes friction stiff against the normal force (the documented grasping setting)
        ms.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        ms.option.impratio = contact.impratio
    for b in ms.bodies[1:]:                       # the hand's geoms, not the world's (a floor)
        for g in b.geoms:
            g.contype, g.conaffinity = 0, _HAND_BIT
    body = world.add_body(name=OBJECT, pos=pos, quat=quat, mocap=not free)
    if free:
        body.add_freejoint()
        body.gravcomp = 1.0                        # on its support until release()
    g = body.add_geom(name=OBJECT, type=mujoco.mjtGeom.mjGEOM_CAPSULE if shape == "capsule"
                      else mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, half_length, 0], mass=contact.mass,
                      rgba=[0.2, 0.55, 0.85, 1.0])
    g.contype, g.conaffinity = _HAND_BIT, 0
    g.condim, g.priority = contact.condim, 1
    g.friction = list(contact.friction)
    g.solref, g.solimp = list(contact.solref), list(contact.solimp)


def fit_object(spec: RobotSpec, q0: np.ndarray, shape: str, gap: float = 0.0005,
               mjcf: str | os.PathLike[str] | None = None, min_share: float = 0.25) -> GraspObject:
    """The object the pre-grasp posture ``q0`` holds: touching every grasping digit, leaving ``gap`` m.

    Grasping digits are those flexed by at least ``min_share`` of their range from the safe posture; a capsule
    (power grip) is fitted to them and the palm, its axis along the line of the fingers' bases; a sphere to the
    digits alone. The centre and radius minimise the squared signed distances from the object's surface to each
    digit (its nearest geom), with any other hand geom kept outside.

    Raises
    ------
    InputError
        Fewer than two surfaces to fit (nothing is grasped), or no fit leaves the object outside the hand.
    """
    if shape not in ("capsule", "sphere"):
        raise InputError(f"object shape must be 'capsule' or 'sphere', got {shape!r}")
    q0 = np.clip(np.asarray(q0, dtype=float), spec.lower, spec.upper)
    hand = load_sim_model(spec, mjcf)
    kin = RobotKinematics(spec, model=hand)
    kin.set_command(q0)
    geoms, flex, palm = _digit_geoms(spec, hand, kin, q0)
    digits = [d for d in geoms if flex[d] >= min_share]
    # the fingers' bases in the order of the YAML, the thumb (the first, by the mimicry convention) left out
    bases = np.array([kin.data.xpos[kin.body_id(spec.mimicry["fingers"][d]["base"]["body"])] for d in geoms][1:])
    groups = [geoms[d] for d in digits] + ([palm] if shape == "capsule" else [])
    if len(groups) < 2:
        raise InputError(f"{spec.name}: the posture grasps with {digits or 'no digit'}; a grasp needs two surfaces "
                         f"to hold an object between")
    tips = np.array([kin.data.geom_xpos[g].mean(axis=0) for g in (geoms[d] for d in digits)])
    if shape == "capsule":
        axis = bases[0] - bases[-1]
        half = 0.5 * float(np.linalg.norm(axis)) + 0.012
        axis = axis / np.linalg.norm(axis)
        centre0 = 0.5 * (tips.mean(axis=0) + kin.data.geom_xpos[palm].mean(axis=0))
        centre0 = centre0 - ((centre0 - bases.mean(axis=0)) @ axis) * axis
    else:
        axis, half, centre0 = np.array([0.0, 0.0, 1.0]), 0.0, tips.mean(axis=0)
    quat = np.zeros(4)
    mujoco.mju_quatZ2Vec(quat, axis)

    probe = load_sim_model(spec, mjcf, edit=lambda ms: _add_object(ms, shape, 0.005, half, centre0, quat,
                                                                   ContactParams(), free=False))
    data = mujoco.MjData(probe)
    data.qpos[:kin.model.nq] = kin.qpos(q0)
    obj = mujoco.mj_name2id(probe, mujoco.mjtObj.mjOBJ_GEOM, OBJECT)
    hand_geoms = np.flatnonzero(probe.geom_bodyid != probe.geom_bodyid[obj])
    hand_geoms = hand_geoms[probe.geom_bodyid[hand_geoms] != 0]
    # directions the centre may move: all 3 for a sphere, across the axis for a capsule
    basis = np.eye(3) if shape == "sphere" else np.linalg.svd(np.eye(3) - np.outer(axis, axis))[0][:, :2]

    def distances(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        probe.geom_size[obj, 0] = max(x[-1], 1e-4)
        probe.geom_rbound[obj] = x[-1] + half
        data.mocap_pos[0] = centre0 + basis @ x[:-1]
        mujoco.mj_kinematics(probe, data)
        d = np.array([mujoco.mj_geomDistance(probe, data, obj, int(g), 0.3, None) for g in hand_geoms])
        by_geom = dict(zip(hand_geoms.tolist(), d))
        return np.array([min(by_geom[int(g)] for g in grp) for grp in groups]), d

    def cost(x: np.ndarray) -> float:
        per_group, every = distances(x)
        return float(np.sum(per_group ** 2) + 100.0 * np.sum(np.minimum(every, 0.0) ** 2))

    x0 = np.r_[np.zeros(basis.shape[1]), 0.01]
    res = minimize(cost, x0, method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-12, "maxiter": 4000})
    per_group, every = distances(res.x)
    radius = float(res.x[-1] + every.min() - gap)       # every hand geom at least ``gap`` away
    if radius < 0.003:
        raise InputError(f"{spec.name}: no object fits between {digits} at this posture (radius "
                         f"{1000 * radius:.1f} mm); is the hand closed to a fist?")
    names = tuple(digits) + (("palm",) if shape == "capsule" else ())
    return GraspObject(shape, radius, half, centre0 + basis @ res.x[:-1], quat, names,
                       float(1000 * np.sqrt(np.mean(per_group ** 2))), 1000 * gap)


@dataclass
class GraspTrace:
    """One simulated grasp, sampled every control tick (n ticks).

    Attributes
    ----------
    time_s, activation, force_n, penetration_mm, slip_mm : ndarray (n,)
        Time from the start of the EMG, V(t) commanded (after a supervisor's hold / relax), the grip force
        (hand-object normal forces summed, N), the deepest hand-object penetration (mm, 0 when none), and the
        object's displacement relative to the palm since the support let go (mm, 0 before).
    contacts : ndarray (n,) int
        Hand-object contacts.
    commands, positions : ndarray (n, n_joints)
        Safe commands and measured joint positions, rad.
    state : list of str
        The supervisor's state per tick (``"live"`` without one).
    release_s : float
        When the support let go (s; inf if never).
    """

    time_s: np.ndarray
    activation: np.ndarray
    force_n: np.ndarray
    penetration_mm: np.ndarray
    slip_mm: np.ndarray
    contacts: np.ndarray
    commands: np.ndarray
    positions: np.ndarray
    state: list[str] = field(default_factory=list)
    release_s: float = np.inf

    def held(self, after_s: float | None = None) -> float:
        """Largest slip (mm) from ``after_s`` (default: the release) to the end."""
        t0 = self.release_s if after_s is None else after_s
        m = self.time_s >= t0
        return float(self.slip_mm[m].max()) if m.any() else 0.0


class GraspScene:
    """The robot hand, one free object fitted to the pre-grasp posture, and its support.

    Parameters
    ----------
    spec : RobotSpec or str
    pre_grasp : ndarray (n_joints,)
        The pre-grasp posture the camera (or a recorded posture) chose, rad: the object is fitted to it.
    shape : {"capsule", "sphere"}
    contact : ContactParams
    gap : float
        Clearance at the pre-grasp posture, m.
    control_hz : float
        Commands per second (the physics runs at the model's time step in between).
    mjcf : path, optional
    """

    def __init__(self, spec: RobotSpec | str, pre_grasp: np.ndarray, shape: str = "capsule",
                 contact: ContactParams | None = None, gap: float = 0.0005, control_hz: float = 100.0,
                 mjcf: str | os.PathLike[str] | None = None) -> None:
        self.spec = load_robot(spec) if isinstance(spec, str) else spec
        self.contact = contact or ContactParams()
        self.pre_grasp = np.clip(np.asarray(pre_grasp, dtype=float), self.spec.lower, self.spec.upper)
        self.object = fit_object(self.spec, self.pre_grasp, shape, gap, mjcf)
        o = self.object
        self.model = load_sim_model(self.spec, mjcf, edit=lambda ms: _add_object(
            ms, o.shape, o.radius, o.half_length, o.pos, o.quat, self.contact, free=True))
        self.data = mujoco.MjData(self.model)
        self.kin = RobotKinematics(self.spec, model=load_sim_model(self.spec, mjcf))
        self._nq = self.kin.model.nq                      # the object's free joint comes after the hand's joints
        self.actuators = self.kin.actuator_ids
        self.obj_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, OBJECT)
        self.obj_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, OBJECT)
        self.palm_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY,
                                           self.spec.mimicry["palm"]["wrist"]["body"])
        adr = self.model.jnt_dofadr[self.model.body_jntadr[self.obj_body]]
        self._obj_dofs = np.arange(adr, adr + 6)
        self.control_dt = 1.0 / float(control_hz)
        self._substeps = max(int(round(self.control_dt / self.model.opt.timestep)), 1)
        self._f6 = np.zeros(6)
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self.reset()

    def reset(self, posture: np.ndarray | None = None) -> None:
        """Hand at ``posture`` (default: safe, open), at rest; the object on its support."""
        q = self.spec.safe if posture is None else np.asarray(posture, dtype=float)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:self._nq] = self.kin.qpos(q)
        self.data.ctrl[self.actuators] = q
        self.model.body_gravcomp[self.obj_body] = 1.0
        self.model.dof_damping[self._obj_dofs] = SUPPORT_DAMPING
        mujoco.mj_forward(self.model, self.data)
        self._anchor: np.ndarray | None = None

    def release(self) -> None:
        """Take the support away: from now on only the grip holds the object."""
        self.model.body_gravcomp[self.obj_body] = 0.0
        self.model.dof_damping[self._obj_dofs] = 0.0
        self._anchor = self.object_in_palm()

    def object_in_palm(self) -> np.ndarray:
        """The object's centre in the palm's frame (3,), m."""
        d = self.data
        r = d.xmat[self.palm_body].reshape(3, 3)
        return r.T @ (d.xpos[self.obj_body] - d.xpos[self.palm_body])

    def step(self, command: np.ndarray) -> None:
        """Hold ``command`` (n_joints,) rad for one control period."""
        self.data.ctrl[self.actuators] = command
        mujoco.mj_step(self.model, self.data, nstep=self._substeps)

    def measure(self) -> tuple[float, float, float, int]:
        """(grip force N, deepest penetration mm, slip mm, contacts) now."""
        d = self.data
        force, depth, n = 0.0, 0.0, 0
        for i in range(d.ncon):
            c = d.contact[i]
            if self.obj_geom not in (c.geom1, c.geom2) or c.efc_address < 0:
                continue
            mujoco.mj_contactForce(self.model, d, i, self._f6)
            force += float(self._f6[0])
            depth = max(depth, -float(c.dist))
            n += 1
        slip = 0.0 if self._anchor is None else float(np.linalg.norm(self.object_in_palm() - self._anchor))
        return force, 1000.0 * depth, 1000.0 * slip, n

    def positions(self) -> np.ndarray:
        return self.kin.command_from_qpos(self.data.qpos[:self._nq])

    def run(self, controller: EmgGraspController | GripSupervisor, posture_deg: np.ndarray,
            activation: np.ndarray, rate_hz: float, release_s: float = 1.0, approach_s: float = 0.5,
            emg_stops_s: float = np.inf, camera_stops_s: float = np.inf,
            on_tick: Callable[[GraspScene, float], None] | None = None) -> GraspTrace:
        """Simulate a grasp: approach (V = 0, hand from open to the posture), then the EMG series.

        Parameters
        ----------
        controller : EmgGraspController or GripSupervisor
            A supervisor also sees the streams stop at ``emg_stops_s`` / ``camera_stops_s``.
        posture_deg : ndarray (11,)
            The held human posture (deg), the camera's (or a recorded) choice.
        activation : ndarray (m,)
            V(t) at ``rate_hz`` (normalised: 1 = the calibrated MVC); the control samples its newest value.
        release_s : float
            When the support lets go, s after the EMG starts.
        approach_s : float
            Time given to reach the posture before the EMG starts, s.
        emg_stops_s, camera_stops_s : float
            When each stream stops delivering samples (s after the EMG starts; inf: never).
        on_tick : callable, optional
            Called as ``on_tick(scene, t)`` after every control tick of the EMG part (to render frames).
        """
        v = np.asarray(activation, dtype=float)
        if v.ndim != 1 or not len(v):
            raise InputError(f"activation must be a non-empty series (n,), got shape {v.shape}")
        sup = controller if isinstance(controller, GripSupervisor) else None
        ctrl = sup.controller if sup is not None else controller
        self.reset()
        (sup.reset() if sup is not None else ctrl.filter.reset())
        dt = self.control_dt
        n_pre = int(round(approach_s / dt))
        n = int(np.floor(len(v) / rate_hz / dt))
        rows, states, cmds, pos = [], [], [], []
        released = False
        for k in range(-n_pre, n):
            t = k * dt
            vk = 0.0 if k < 0 else float(v[min(int(t * rate_hz), len(v) - 1)])
            if not released and t >= release_s:
                self.release()
                released = True
            if sup is not None:
                cmd = sup.tick(t, dt, vk if t < emg_stops_s else None,
                               posture_deg if t < camera_stops_s else None)
                states.append(sup.state)
                vk = sup.commanded_v
            else:
                cmd = ctrl.command(posture_deg, vk, dt)
                states.append("live")
            self.step(cmd)
            if k >= 0:
                rows.append((t + dt, vk, *self.measure()))
                cmds.append(cmd)
                pos.append(self.positions())
                if on_tick is not None:
                    on_tick(self, t + dt)
        a = np.array(rows, dtype=float).reshape(-1, 6)
        return GraspTrace(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4], a[:, 5].astype(int), np.array(cmds),
                          np.array(pos), states[n_pre:], release_s if released else np.inf)

    def render(self, width: int = 480, height: int = 480, camera: mujoco.MjvCamera | None = None) -> np.ndarray:
        """The scene now, (height, width, 3) uint8, from the palm side, the object in view."""
        vis = self.model.vis.global_
        vis.offwidth, vis.offheight = max(vis.offwidth, width), max(vis.offheight, height)
        if camera is None:
            camera = mujoco.MjvCamera()
            mujoco.mjv_defaultFreeCamera(self.model, camera)
            camera.lookat[:] = 0.5 * (self.data.xpos[self.obj_body] + self.data.xpos[self.palm_body]) + [0, 0, 0.04]
            camera.distance, camera.azimuth, camera.elevation = 0.3, 115.0, -20.0
        r = self._renderers.get((width, height))
        if r is None:
            r = self._renderers[(width, height)] = mujoco.Renderer(self.model, height=height, width=width)
        r.update_scene(self.data, camera=camera)
        return r.render().copy()

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


def time_to_grip(trace: GraspTrace, onset_v: float = 0.05, share: float = 0.9) -> tuple[float, float]:
    """(EMG onset s, time to grip s): from V(t) first reaching ``onset_v`` to the grip force first reaching
    ``share`` of its median over the last second (NaN when V never reaches the onset or no force builds)."""
    on = np.flatnonzero(trace.activation >= onset_v)
    if not len(on):
        return float("nan"), float("nan")
    t_on = float(trace.time_s[on[0]])
    final = float(np.median(trace.force_n[trace.time_s >= trace.time_s[-1] - 1.0]))
    hit = np.flatnonzero((trace.time_s >= t_on) & (trace.force_n >= share * final))
    if final <= 0 or not len(hit):
        return t_on, float("nan")
    return t_on, float(trace.time_s[hit[0]] - t_on)


def force_activation_curve(scene: GraspScene, controller: EmgGraspController, posture_deg: np.ndarray,
                           levels: np.ndarray, settle_s: float = 1.0, hold_s: float = 1.0,
                           render: tuple[int, int] | None = None) -> list[dict]:
    """Steady grip at constant activations: per V, the force once settled on the support, then released.

    Parameters
    ----------
    render : (width, height), optional
        Also keep a frame of each level at the end of the settling (``"frame"``, (height, width, 3) uint8).

    Returns
    -------
    list of dict (one per level): ``v``, ``force_n`` (settled, supported), ``force_held_n`` (end of the hold),
    ``penetration_mm`` (deepest over the run), ``slip_mm`` (largest after release), ``contacts`` (at the end).
    """
    out = []
    rate = 1.0 / scene.control_dt
    for level in np.asarray(levels, dtype=float):
        v = np.full(int(round((settle_s + hold_s) * rate)), level)
        frame: list[np.ndarray] = []

        def grab(sc: GraspScene, t: float) -> None:
            if not frame and t >= settle_s - 1e-9:
                frame.append(sc.render(*render))

        tr = scene.run(controller, posture_deg, v, rate, release_s=settle_s,
                       on_tick=grab if render is not None else None)
        before = tr.time_s < settle_s
        row = {"v": float(level), "force_n": float(tr.force_n[before][-1]),
               "force_held_n": float(tr.force_n[-1]), "penetration_mm": float(tr.penetration_mm.max()),
               "slip_mm": tr.held(), "contacts": int(tr.contacts[-1])}
        if frame:
            row["frame"] = frame[0]
        out.append(row)
    return out
