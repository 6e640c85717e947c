"""Dual-arm hand-position control at the velocity level (paper 004, section 5.3) on a robot described as data.

:class:`DualArmIK` reads the hand positions and their Jacobians from MuJoCo (:class:`RobotKinematics`), turns the
hand targets into hand velocities, solves the QP of Eqs. 18-20 (:mod:`handsyn.robots.qp_ik`) and integrates one
control step. Joint limits hold by construction (the ``xi`` bounds with ``nu * dt <= 1``); every posture it returns
is within the robot's limits, and a caller still passes it through :class:`SafetyFilter` before the robot.
"""
from __future__ import annotations

from dataclasses import dataclass

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402  (after choosing the GL backend: the first import of mujoco fixes it)
import numpy as np

from handsyn.errors import InputError
from handsyn.robots.kinematics import RobotKinematics
from handsyn.robots.qp_ik import ExactQPSolver, QPResult, RecurrentNetworkSolver, xi_bounds
from handsyn.robots.spec import RobotSpec, load_robot

__all__ = ["DualArmIK", "ArmStep", "IK_SOLVERS"]

IK_SOLVERS = ("daqp", "quadprog", "network")


@dataclass(frozen=True)
class ArmStep:
    """One control step.

    Attributes
    ----------
    posture : ndarray (n_joints,)
        Joints after the step, rad (within limits).
    velocity : ndarray (n_joints,)
        The QP's joint velocity, rad/s.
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
        A robot whose joints split into one contiguous block per hand (``dual_iiwa``: left j1-j7, right j1-j7).
    hand_sites : tuple of str
        MJCF sites of the hands, one per arm, in joint-block order.
    solver : {"daqp", "quadprog", "network"}
        The exact QP solver (default) or the recurrent network of Eq. 23.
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
    """

    def __init__(self, spec: RobotSpec | str = "dual_iiwa", hand_sites: tuple[str, ...] = ("left_palm", "right_palm"),
                 solver: str = "daqp", gain: float = 4.0, max_speed: float = 0.5, nu: float = 2.0,
                 network_seconds: float | None = None) -> None:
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
        n = self.spec.n_joints
        if n % len(hand_sites):
            raise InputError(f"robot {self.spec.name!r}: {n} joints do not split into {len(hand_sites)} arms")
        self.arm_joints = n // len(hand_sites)
        self.solver_name = solver
        self._solver = RecurrentNetworkSolver() if solver == "network" else ExactQPSolver(solver)
        self.gain, self.max_speed, self.nu = float(gain), float(max_speed), float(nu)
        if network_seconds is not None and not (np.isfinite(network_seconds) and network_seconds > 0):
            raise InputError(f"network_seconds must be a finite number > 0 s, got {network_seconds!r}")
        self.network_seconds = network_seconds

    def hands(self, posture: np.ndarray) -> np.ndarray:
        """Hand positions (n_hands, 3) m at ``posture`` (n_joints,) rad."""
        return self.kin.tips(np.asarray(posture, dtype=float), self._tips)[0]

    def jacobian(self, posture: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hand positions (n_hands, 3) and the block-diagonal Jacobian (3 n_hands, n_joints) of Eq. 19, m/rad.

        MuJoCo's ``mj_jacSite`` after ``mj_kinematics`` + ``mj_comPos``, mapped to command joints by the
        transmission; each hand's row block keeps only its own arm's joints.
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
            J[3 * a:3 * a + 3, a * k:(a + 1) * k] = (self._jacp @ kin.transmission)[:, a * k:(a + 1) * k]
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
        if tg.shape != (len(self.hand_sites), 3) or not np.all(np.isfinite(tg)):
            raise InputError(f"targets must be finite with shape ({len(self.hand_sites)}, 3) m, got {tg.shape}")
        if not (0 < dt and self.nu * dt <= 1.0):
            raise InputError(f"control step dt must be in (0, 1/nu = {1 / self.nu:g}] s, got {dt}")
        p, J = self.jacobian(q)
        err = tg - p
        v = self.gain * err
        if target_velocity is not None:
            v = v + np.asarray(target_velocity, dtype=float)
        speed = np.linalg.norm(v, axis=1, keepdims=True)
        v = v * np.minimum(1.0, self.max_speed / np.maximum(speed, 1e-12))
        lo, hi = xi_bounds(q, self.spec.lower, self.spec.upper, self.spec.velocity, self.nu)
        if isinstance(self._solver, RecurrentNetworkSolver):
            budget = dt if self.network_seconds is None else self.network_seconds
            res = self._solver.solve(J, v.ravel(), lo, hi, max_seconds=budget)
        else:
            res = self._solver.solve(J, v.ravel(), lo, hi)
        nxt = np.clip(q + res.velocity * dt, self.spec.lower, self.spec.upper)
        return ArmStep(nxt, res.velocity, p, np.linalg.norm(err, axis=1), res)
