"""Dual-arm hand-position control at the velocity level (paper 004, section 5.3) on a robot described as data.

:class:`DualArmIK` reads the hand positions and their Jacobians from MuJoCo (:class:`RobotKinematics`), turns the
hand targets into hand velocities, solves the QP of Eqs. 18-20 (:mod:`handsyn.robots.qp_ik`) and integrates one
control step. With the default ``solver="projection"`` and numba, the whole step is one compiled call
(:func:`handsyn.robots.qp_ik_numba.arm_step_kernel`: kinematics, Jacobians, bounds, Eq. 22 by warm-started Newton
steps, integration); ``jit=False`` runs its reference (MuJoCo + :class:`~handsyn.robots.qp_ik.ProjectionSolver`). Joint limits hold by construction (the ``xi`` bounds with ``nu * dt <= 1``); every posture it returns
is within the robot's limits, and a caller still passes it through :class:`SafetyFilter` before the robot.
"""
from __future__ import annotations

from dataclasses import dataclass

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402  (after choosing the GL backend: the first import of mujoco fixes it)
import numpy as np

from handsyn.errors import InputError
from handsyn.jit import jit_enabled
from handsyn.robots.kinematic_tree import KinematicTree, tree_support
from handsyn.robots.kinematics import RobotKinematics
from handsyn.robots.qp_ik import (_FALLBACK_EPS, NEWTON_MAX_ITER, NEWTON_TOL, ExactQPSolver, ProjectionSolver, QPResult,
                                  RecurrentNetworkSolver, xi_bounds)
from handsyn.robots.qp_ik_numba import arm_step_kernel, pack_arm_task
from handsyn.robots.spec import RobotSpec, load_robot

__all__ = ["DualArmIK", "ArmStep", "IK_SOLVERS"]

IK_SOLVERS = ("projection", "daqp", "quadprog", "network")


@dataclass(frozen=True)
class ArmStep:
    """One control step.

    Attributes
    ----------
    posture : ndarray (n_joints,)
        Joints after the step, rad (within limits; joints outside the QP's ``joints`` unchanged).
    velocity : ndarray (n_joints,)
        The QP's joint velocity, rad/s (0 for joints outside the QP).
    hands : ndarray (n_hands, 3)
        Hand positions before the step, m.
    error : ndarray (n_hands,)
        Distance from each hand to its target before the step, m.
    qp : QPResult
    """

    posture: np.ndarray
    velocity: np.ndarray
    hands: np.ndarray
    error: np.ndarray
    qp: QPResult


class DualArmIK:
    """Velocity-level IK for several arms' hand points (two for the dual-arm robot).

    Parameters
    ----------
    spec : RobotSpec or str
        A robot whose joints (or ``joints``) split into one contiguous block per hand (``dual_iiwa``: left j1-j7,
        right j1-j7).
    hand_sites : tuple of str
        MJCF sites of the hands, one per arm, in joint-block order.
    solver : {"projection", "daqp", "quadprog", "network"}
        Eq. 22 by warm-started semismooth Newton steps (default; compiled with numba, the whole step in one call),
        an exact active-set QP solver, or the recurrent network of Eq. 23 (Euler steps). All give the same joint
        velocities (to ~1e-9 rad/s).
    gain : float
        Hand-position feedback gain, 1/s: the hand velocity asked for is ``gain * (target - hand)``.
    max_speed : float
        Cap on each hand's asked-for speed, m/s.
    nu : float
        The ``nu`` of Eq. 20, 1/s.
    network_seconds : float, optional
        With ``solver="network"``: wall-clock bound of one control step's solve, s (default: the control step
        ``dt`` itself, as a real-time controller must); past it the step takes the best effort so far, inside
        the limits (``qp.feasible`` False). The network's iterations are bounded too (its ``max_steps``).
    joints : tuple of str, optional
        The command joints the QP moves, in arm-block order (default: all of the robot's): e.g. one arm of
        ``dual_iiwa``, or the arm joints of an arm with a hand on it. The others are held.
    jit : bool, optional
        ``solver="projection"``: the compiled step (default: :func:`handsyn.jit.jit_enabled`; also off when the
        hands' chains hold joints other than hinges and slides); False its NumPy + MuJoCo reference.
    """

    def __init__(self, spec: RobotSpec | str = "dual_iiwa", hand_sites: tuple[str, ...] = ("left_palm", "right_palm"),
                 solver: str = "projection", gain: float = 4.0, max_speed: float = 0.5, nu: float = 2.0,
                 network_seconds: float | None = None, joints: tuple[str, ...] | None = None,
                 jit: bool | None = None) -> None:
        self.spec = load_robot(spec) if isinstance(spec, str) else spec
        if solver not in IK_SOLVERS:
            raise InputError(f"unknown IK solver {solver!r}; expected one of {', '.join(IK_SOLVERS)}")
        self.kin = RobotKinematics(self.spec)
        m = self.kin.model
        bodies, offsets = [], []
        for s in hand_sites:
            sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s)
            if sid < 0:
                raise InputError(f"robot {self.spec.name!r}: the MJCF has no site {s!r}")
            bodies.append(int(m.site_bodyid[sid]))
            offsets.append(m.site_pos[sid].copy())
        self.hand_sites = tuple(hand_sites)
        self._site_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s) for s in hand_sites]
        self._tips = self.kin.tip_model(bodies, np.array(offsets))
        self._jacp = np.zeros((3, m.nv))
        if joints is None:
            self._qp_idx = None
            n = self.spec.n_joints
        else:
            names = list(self.spec.joints)
            bad = [j for j in joints if j not in names]
            if bad or len(set(joints)) != len(joints) or not joints:
                raise InputError(f"robot {self.spec.name!r}: QP joints must be distinct joints of the robot; "
                                 f"unknown: {bad}" if bad else f"robot {self.spec.name!r}: QP joints must be "
                                 f"distinct and not empty, got {list(joints)}")
            self._qp_idx = np.array([names.index(j) for j in joints], dtype=np.int64)
            n = len(joints)
        if n % len(hand_sites):
            raise InputError(f"robot {self.spec.name!r}: {n} joints do not split into {len(hand_sites)} arms")
        self.arm_joints = n // len(hand_sites)
        self.qp_joints = np.arange(self.spec.n_joints) if self._qp_idx is None else self._qp_idx.copy()
        self.solver_name = solver
        self._task: tuple[np.ndarray, np.ndarray] | None = None
        self.gain, self.max_speed, self.nu = float(gain), float(max_speed), float(nu)
        if network_seconds is not None and not (np.isfinite(network_seconds) and network_seconds > 0):
            raise InputError(f"network_seconds must be a finite number > 0 s, got {network_seconds!r}")
        self.network_seconds = network_seconds
        if solver == "network":
            self._solver = RecurrentNetworkSolver()
        elif solver == "projection":
            self._solver = ProjectionSolver()
        else:
            self._solver = ExactQPSolver(solver)
        self._kernel = None
        if solver == "projection" and jit_enabled(jit) and tree_support(m, bodies) is None:
            tree = KinematicTree.from_model(m, self.kin.transmission, self.kin.qpos0, bodies, np.array(offsets))
            self._tree = tree.packed()
            s = self.spec
            self._task = pack_arm_task(s.n_joints, self.qp_joints, len(hand_sites), self.gain, self.max_speed,
                                       self.nu, NEWTON_TOL, _FALLBACK_EPS, NEWTON_MAX_ITER, s.lower, s.upper,
                                       s.velocity)
            self._lam = np.zeros(3 * len(hand_sites))
            self._zero_v = np.zeros((len(hand_sites), 3))
            self._kernel = arm_step_kernel
            # compile (or load) the step now, not on the first control step: a live loop (the social robot's
            # behaviour process, its heartbeat) must not stall for seconds on a fresh install's first compile
            mid = 0.5 * (s.lower + s.upper)
            self._kernel(self._tree[0], self._tree[1], self._task[0], self._task[1], np.ascontiguousarray(mid),
                         np.zeros((len(hand_sites), 3)), self._zero_v, min(0.01, 1.0 / self.nu),
                         np.zeros_like(self._lam), np.empty(2 * s.n_joints + 4 * len(hand_sites) + 3))
        self.compiled = self._kernel is not None
        """Whether :meth:`step` runs the compiled kernel."""

    # gain, max_speed and nu are packed into the compiled step's task: setting one updates it there too
    @property
    def gain(self) -> float:
        return self._gain

    @gain.setter
    def gain(self, value: float) -> None:
        self._set_param("_gain", 0, value)

    @property
    def max_speed(self) -> float:
        return self._max_speed

    @max_speed.setter
    def max_speed(self, value: float) -> None:
        self._set_param("_max_speed", 1, value)

    @property
    def nu(self) -> float:
        return self._nu

    @nu.setter
    def nu(self, value: float) -> None:
        self._set_param("_nu", 2, value)

    def _set_param(self, name: str, slot: int, value: float) -> None:
        v = float(value)
        if not (np.isfinite(v) and v > 0):
            raise InputError(f"{name.lstrip('_')} must be a finite number > 0, got {value!r}")
        setattr(self, name, v)
        if self._task is not None:
            self._task[1][slot] = v

    def hands(self, posture: np.ndarray) -> np.ndarray:
        """Hand positions (n_hands, 3) m at ``posture`` (n_joints,) rad."""
        return self.kin.tips(np.asarray(posture, dtype=float), self._tips)[0]

    def jacobian(self, posture: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hand positions (n_hands, 3) and the block-diagonal Jacobian (3 n_hands, n_joints) of Eq. 19, m/rad.

        MuJoCo's ``mj_jacSite`` after ``mj_kinematics`` + ``mj_comPos``, mapped to command joints by the
        transmission; each hand's row block keeps only its own arm's joints (columns of joints outside the QP's
        ``joints`` are 0).
        """
        kin, m, d = self.kin, self.kin.model, self.kin.data
        d.qpos[:] = kin.qpos0 + kin.transmission @ np.asarray(posture, dtype=float)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        nh, k = len(self._site_ids), self.arm_joints
        p = np.empty((nh, 3))
        J = np.zeros((3 * nh, self.spec.n_joints))
        for a, sid in enumerate(self._site_ids):
            mujoco.mj_jacSite(m, d, self._jacp, None, sid)
            p[a] = d.site_xpos[sid]
            cols = slice(a * k, (a + 1) * k) if self._qp_idx is None else self._qp_idx[a * k:(a + 1) * k]
            J[3 * a:3 * a + 3, cols] = (self._jacp @ kin.transmission)[:, cols]
        return p, J

    def step(self, posture: np.ndarray, targets: np.ndarray, dt: float,
             target_velocity: np.ndarray | None = None) -> ArmStep:
        """One control step toward hand ``targets`` (n_hands, 3) m; ``dt`` s (``nu * dt <= 1``).

        ``target_velocity`` (n_hands, 3) m/s is a feed-forward term (a moving target). An unreachable target gives
        the best effort within the limits (``qp.feasible`` False).
        """
        q = np.asarray(posture, dtype=float)
        tg = np.asarray(targets, dtype=float)
        if q.shape != (self.spec.n_joints,):
            raise InputError(f"posture must have shape ({self.spec.n_joints},), got {q.shape}")
        if not (0 < dt and self.nu * dt <= 1.0):
            raise InputError(f"control step dt must be in (0, 1/nu = {1 / self.nu:g}] s, got {dt}")
        if self._kernel is not None:
            nh = len(self.hand_sites)
            if tg.shape == (nh, 3):
                tv = self._zero_v if target_velocity is None else np.asarray(target_velocity, dtype=float)
                if tv.shape == (nh, 3):
                    st = self._compiled_step(q, tg, tv, dt)
                    if st is not None:
                        return st
        return self._reference_step(q, tg, dt, target_velocity)

    def _compiled_step(self, q: np.ndarray, tg: np.ndarray, tv: np.ndarray, dt: float) -> ArmStep | None:
        """The step in one compiled call; None hands it to the reference (bad input, a stalled Newton solve)."""
        n, nh = self.spec.n_joints, len(self.hand_sites)
        out = np.empty(2 * n + 4 * nh + 3)
        status = self._kernel(self._tree[0], self._tree[1], self._task[0], self._task[1],
                              np.ascontiguousarray(q), np.ascontiguousarray(tg), np.ascontiguousarray(tv),
                              float(dt), self._lam, out)
        if status > 1:   # STEP_STALLED / STEP_NONFINITE
            return None
        b = 2 * n + 4 * nh
        vel = out[n:2 * n]
        x = vel if self._qp_idx is None else vel[self._qp_idx]
        res = QPResult(x, bool(out[b + 2]), float(out[b]), int(out[b + 1]))
        return ArmStep(out[:n], vel, out[2 * n:2 * n + 3 * nh].reshape(nh, 3), out[2 * n + 3 * nh:b], res)

    def _reference_step(self, q: np.ndarray, tg: np.ndarray, dt: float,
                        target_velocity: np.ndarray | None) -> ArmStep:
        if tg.shape != (len(self.hand_sites), 3) or not np.all(np.isfinite(tg)):
            raise InputError(f"targets must be finite with shape ({len(self.hand_sites)}, 3) m, got {tg.shape}")
        p, J = self.jacobian(q)
        err = tg - p
        v = self.gain * err
        if target_velocity is not None:
            ff = np.asarray(target_velocity, dtype=float)
            if not np.all(np.isfinite(ff)):
                raise InputError("target_velocity must be finite (m/s)")
            v = v + ff
        speed = np.linalg.norm(v, axis=1, keepdims=True)
        v = v * np.minimum(1.0, self.max_speed / np.maximum(speed, 1e-12))
        s, idx = self.spec, self._qp_idx
        if idx is None:
            lo, hi = xi_bounds(q, s.lower, s.upper, s.velocity, self.nu)
        else:
            J = J[:, idx]
            lo, hi = xi_bounds(q[idx], s.lower[idx], s.upper[idx], s.velocity[idx], self.nu)
        if isinstance(self._solver, RecurrentNetworkSolver):
            budget = dt if self.network_seconds is None else self.network_seconds
            res = self._solver.solve(J, v.ravel(), lo, hi, max_seconds=budget)
        else:
            res = self._solver.solve(J, v.ravel(), lo, hi)
        if idx is None:
            nxt = np.clip(q + res.velocity * dt, s.lower, s.upper)
            return ArmStep(nxt, res.velocity, p, np.linalg.norm(err, axis=1), res)
        nxt, vel = q.copy(), np.zeros(s.n_joints)
        vel[idx] = res.velocity
        nxt[idx] = np.clip(q[idx] + res.velocity * dt, s.lower[idx], s.upper[idx])
        return ArmStep(nxt, vel, p, np.linalg.norm(err, axis=1), res)
