"""The arm's velocity QP with an orientation task and a posture term: palm position + palm frame of an arm + hand.

Each control step of ``dt`` is split in ``substeps``; each substep ``h`` solves, for the arm's joint velocity
``v`` (n,)::

    minimise   |Jp v - vp|^2 + wo^2 |W (Jr v - w)|^2 + lam |v - kp (q_posture - q)|^2
    subject to xi_minus <= v <= xi_plus                     (paper 004 Eq. 20, handsyn.robots.qp_ik.xi_bounds)

``Jp``, ``Jr``: the palm point's translational and rotational Jacobians (MuJoCo ``mj_jac``, composed command ->
arm columns); ``vp = a (target - p) / h`` and ``w = a rotvec(R_target R^T) / h`` (capped), ``a`` the fraction of
the error closed per substep; ``W`` = I for a full palm frame, ``I - y y^T`` when only the palm's finger axis ``y``
is given (a skeleton has no palm). The posture term has a weight ``lam`` far below the tasks' (1e-3): it only picks
among the velocities the tasks leave free (the null space, in effect), toward the arm's reference posture. With
``nu * h <= 1`` the bounds keep every joint inside its limits and under its velocity limit, so an unreachable
target gets the best effort within the limits, never a jump.

The problem is a box QP. With the default ``solver="active-set"`` and numba, the whole control step (all substeps:
the palm chain's kinematics and Jacobians, the QP by a warm-started primal active-set method, the integration) is
one compiled call, :func:`handsyn.robots.arm_qp_numba.arm_pose_step_kernel`. Its reference, ``solver="daqp"`` (also
what ``jit=False`` / ``HANDSYN_NO_JIT`` run), is the same step with MuJoCo's ``mj_jac`` and DAQP; both find the
QP's exact minimiser (the tests compare them to 1e-9 rad/s on the shipped arms).
"""
from __future__ import annotations

from dataclasses import dataclass

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from handsyn.errors import InputError  # noqa: E402
from handsyn.jit import jit_enabled  # noqa: E402
from handsyn.robots.arm_hand import ArmHandModel  # noqa: E402
from handsyn.robots.arm_qp_numba import (MODE_AXIS, MODE_FRAME, MODE_POSITION, QP_OK, STEP_OK,  # noqa: E402
                                         arm_pose_step_kernel, box_qp_kernel, pack_pose_task)
from handsyn.robots.kinematic_tree import KinematicTree, tree_support  # noqa: E402
from handsyn.robots.qp_ik import xi_bounds  # noqa: E402

__all__ = ["ArmPoseIK", "ArmIKStep", "rotation_error", "ARM_QP_SOLVERS"]

ARM_QP_SOLVERS = ("active-set", "daqp")
_QP_MAX_ITER = 100   # active-set iterations per substep (a tracking arm takes 1-3; n + 2 changes of set at most
                     # are typical from a cold start)
# the scalar settings live in the compiled step's task (reals), so that setting one updates it there too
_SLOTS = {"closing": 0, "wo": 1, "lam": 2, "kp": 3, "max_speed": 4, "max_rotation": 5, "nu": 6}


class _Packed:
    """A float setting stored in ``ArmPoseIK._reals`` (the compiled step reads it from there)."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.slot = _SLOTS[name]

    def __get__(self, obj: "ArmPoseIK", owner: type | None = None) -> float:
        return float(obj._reals[self.slot])

    def __set__(self, obj: "ArmPoseIK", value: float) -> None:
        obj._reals[self.slot] = float(value)


def rotation_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) rad, world frame, taking ``R`` to ``R_target`` (both (3, 3))."""
    Re = R_target @ R.T
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(Re).ravel())
    v = np.empty(3)
    mujoco.mju_quat2Vel(v, q, 1.0)
    return v


@dataclass(frozen=True)
class ArmIKStep:
    """One control step of the arm.

    Attributes
    ----------
    posture : ndarray (n_arm,)
        Arm joints after the step, rad (within limits).
    velocity : ndarray (n_arm,)
        Mean joint velocity over the step, rad/s.
    position_error : float
        |target - palm| after the step, m.
    orientation_error_deg : float
        Angle between the palm frame (or finger axis) and its target after the step, deg (NaN: no target).
    at_position_limit, at_velocity_limit : bool
        Some joint within 0.01 rad of a position limit / at its velocity limit (bound active) during the step.
    """

    posture: np.ndarray
    velocity: np.ndarray
    position_error: float
    orientation_error_deg: float
    at_position_limit: bool
    at_velocity_limit: bool


class ArmPoseIK:
    """Velocity-level palm pose tracking for the arm of an :class:`~handsyn.robots.arm_hand.ArmHandModel`.

    Parameters
    ----------
    model : ArmHandModel
    substeps : int
        QP solves per control step (each re-linearises the kinematics).
    closing : float
        Fraction of the remaining error each substep asks for (0-1].
    orientation_weight : float
        ``wo``, m per rad: one radian of palm-frame error costs as much as this many metres of position error.
    posture_weight : float
        ``lam`` (dimensionless, against the tasks' m^2/s^2).
    posture_gain : float
        ``kp``, 1/s: the posture term's velocity toward the reference posture.
    max_speed, max_rotation : float
        Caps on the asked-for palm speed (m/s) and rotation rate (rad/s).
    nu : float
        The ``nu`` of Eq. 20, 1/s.
    solver : {"active-set", "daqp"}
        The compiled step (default; its QP by a warm-started primal active-set method), or the reference: MuJoCo's
        Jacobians and DAQP. Both give the same joint velocities (to ~1e-10 rad/s).
    jit : bool, optional
        ``solver="active-set"``: compiled (default: :func:`handsyn.jit.jit_enabled`); False runs the reference.
    jacobians : {"compiled", "mujoco"}
        With the compiled ``solver="active-set"``: the whole step in one call, kinematics and Jacobians on the palm's
        chain included (default; taken only when that chain holds hinges and slides alone), or MuJoCo's
        ``mj_kinematics`` + ``mj_jac`` per substep with the compiled QP (one call per substep).

    Attributes
    ----------
    compiled : bool
        Whether :meth:`step` runs the compiled kernel.
    """

    closing = _Packed()
    wo = _Packed()
    lam = _Packed()
    kp = _Packed()
    max_speed = _Packed()
    max_rotation = _Packed()
    nu = _Packed()

    def __init__(self, model: ArmHandModel, substeps: int = 3, closing: float = 0.6, orientation_weight: float = 0.15,
                 posture_weight: float = 1e-3, posture_gain: float = 1.0, max_speed: float = 3.0,
                 max_rotation: float = 4.0, nu: float = 2.0, solver: str = "active-set",
                 jit: bool | None = None, jacobians: str = "compiled") -> None:
        if not 0 < closing <= 1:
            raise InputError(f"closing must be in (0, 1], got {closing}")
        if solver not in ARM_QP_SOLVERS:
            raise InputError(f"unknown arm QP solver {solver!r}; expected one of {', '.join(ARM_QP_SOLVERS)}")
        if jacobians not in ("compiled", "mujoco"):
            raise InputError(f"jacobians must be 'compiled' or 'mujoco', got {jacobians!r}")
        self.m = model
        spec = model.spec
        self.arm = spec.arm_slice
        self.n = spec.n_arm
        self.lower, self.upper = spec.robot.lower[self.arm], spec.robot.upper[self.arm]
        self.vmax = spec.robot.velocity[self.arm]
        mm = model.model
        self._body = int(mm.site_bodyid[model.site])
        site_R = np.empty(9)
        mujoco.mju_quat2Mat(site_R, mm.site_quat[model.site])
        site_R = site_R.reshape(3, 3)
        palm_rot = site_R @ model.palm_in_site     # the palm frame and point in the site's body frame
        palm_pt = mm.site_pos[model.site] + site_R @ model.palm_offset
        arm_idx = np.arange(spec.robot.n_joints)[self.arm]
        self._ints, self._reals = pack_pose_task(
            spec.robot.n_joints, arm_idx, 1, _QP_MAX_ITER, closing, orientation_weight, posture_weight, posture_gain,
            max_speed, max_rotation, nu, palm_rot, spec.arm.reference, self.lower, self.upper, self.vmax)
        self.substeps = substeps
        self.solver_name = solver
        self._jacp = np.zeros((3, mm.nv))
        self._jacr = np.zeros((3, mm.nv))
        self._T = np.ascontiguousarray(model.kin.transmission[:, self.arm])
        self._none = np.zeros((0, self.n))
        self._sense = np.zeros(self.n, dtype=np.int32)
        self._kernel = None
        self._qp_kernel = box_qp_kernel if solver == "active-set" and jit_enabled(jit) else None
        self._active = np.zeros(self.n, dtype=np.int64)
        if self._qp_kernel is not None and jacobians == "compiled" and tree_support(mm, [self._body]) is None:
            tree = KinematicTree.from_model(mm, model.kin.transmission, model.kin.qpos0, [self._body],
                                            palm_pt[None, :])
            self._tree = tree.packed()
            self._goal = np.zeros((3, 3))
            self._cmd_shape = (spec.robot.n_joints,)
            self._out = np.empty(2 * self.n + 5)
            self._kernel = arm_pose_step_kernel
            # compiled or loaded from numba's cache here, not on the first tracked frame (a loop's first command)
            self._kernel(self._tree[0], self._tree[1], self._ints, self._reals, spec.robot.neutral.astype(float),
                         model.shoulder.astype(float), MODE_POSITION, self._goal, 0.03,
                         np.zeros(self.n, dtype=np.int64), self._out)
        self.compiled = self._kernel is not None
        """Whether :meth:`step` runs the whole step compiled (else MuJoCo's Jacobians, and the compiled QP when
        ``solver="active-set"`` with numba, DAQP otherwise)."""
        self.qp_iterations = 0
        """QP iterations (active-set changes + 1, summed over the substeps) of the last compiled step."""

    @property
    def substeps(self) -> int:
        return int(self._ints[2])

    @substeps.setter
    def substeps(self, value: int) -> None:
        if not (isinstance(value, (int, np.integer)) and 1 <= value <= 50):
            raise InputError(f"substeps must be a whole number in 1-50, got {value!r}")
        self._ints[2] = int(value)

    @property
    def posture(self) -> np.ndarray:
        """The posture term's reference (n_arm,) rad (a view: writing into it changes the term)."""
        return self._reals[16:16 + self.n]

    @posture.setter
    def posture(self, value: np.ndarray) -> None:
        v = np.asarray(value, dtype=float)
        if v.shape != (self.n,) or not np.all(np.isfinite(v)):
            raise InputError(f"the arm's reference posture must be {self.n} finite numbers (rad), got {v}")
        self._reals[16:16 + self.n] = v

    def _pose_jac(self, cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        kin = self.m.kin
        kin.set_command(cmd, jacobians=True)
        d = kin.data
        p = self.m.palm_point(d)
        R = d.site_xmat[self.m.site].reshape(3, 3) @ self.m.palm_in_site
        mujoco.mj_jac(kin.model, d, self._jacp, self._jacr, p, self._body)
        return p, R, self._jacp @ self._T, self._jacr @ self._T   # hinge joints: dof i <-> qpos i

    def step(self, command: np.ndarray, target: np.ndarray, dt: float, frame: np.ndarray | None = None,
             axis: np.ndarray | None = None) -> ArmIKStep:
        """One control step from the composed ``command`` (n_joints,) toward the palm ``target`` (3,) m.

        ``frame`` (3, 3): the palm frame's target (columns x, y, z); or ``axis`` (3,): only the palm's y axis (wrist
        -> middle knuckle) target; neither: position only. ``dt`` s with ``nu * dt / substeps <= 1``.
        """
        if self._kernel is not None:
            st = self._compiled_step(command, target, dt, frame, axis)
            if st is not None:
                return st
        cmd = np.array(command, dtype=float)
        tg = np.asarray(target, dtype=float)
        if tg.shape != (3,) or not np.all(np.isfinite(tg)):
            raise InputError(f"the palm target must be 3 finite numbers (m), got {tg}")
        h = float(dt) / self.substeps
        if not (h > 0 and self.nu * h <= 1.0):
            raise InputError(f"control step dt must be in (0, {self.substeps / self.nu:g}] s, got {dt}")
        return self._reference_step(cmd, tg, float(dt), frame, axis)

    def _compiled_step(self, command: np.ndarray, target: np.ndarray, dt: float, frame: np.ndarray | None,
                       axis: np.ndarray | None) -> ArmIKStep | None:
        """The step in one compiled call; None hands it to the reference, which raises on bad input (an odd shape,
        a non-finite value, ``dt`` out of range) or solves a QP the active-set method did not."""
        cmd = np.ascontiguousarray(command, dtype=float)
        tg = np.ascontiguousarray(target, dtype=float)
        if cmd.shape != self._cmd_shape or tg.shape != (3,):
            return None
        if frame is not None:
            goal = np.ascontiguousarray(frame, dtype=float)
            if goal.shape != (3, 3):
                return None
            mode = MODE_FRAME
        elif axis is not None:
            goal = np.ascontiguousarray(axis, dtype=float)
            if goal.shape != (3,):
                return None
            goal = goal.reshape(1, 3)
            mode = MODE_AXIS
        else:
            goal, mode = self._goal, MODE_POSITION
        out = self._out
        if self._kernel(self._tree[0], self._tree[1], self._ints, self._reals, cmd, tg, mode, goal, float(dt),
                        self._active, out) != STEP_OK:
            return None
        n = self.n
        self.qp_iterations = int(out[2 * n + 4])
        e, o, ap, av = out[2 * n:2 * n + 4].tolist()
        return ArmIKStep(out[:n].copy(), out[n:2 * n].copy(), e, o, ap > 0, av > 0)

    def _reference_step(self, cmd: np.ndarray, tg: np.ndarray, dt: float, frame: np.ndarray | None,
                        axis: np.ndarray | None) -> ArmIKStep:
        """MuJoCo's Jacobians and DAQP (the reference of the compiled step), or the compiled QP."""
        v = np.empty(self.n)
        h = dt / self.substeps
        q0 = cmd[self.arm].copy()
        at_pos = at_vel = False
        a = self.closing
        for _ in range(self.substeps):
            q = cmd[self.arm]
            p, R, Jp, Jr = self._pose_jac(cmd)
            vp = a * (tg - p) / h
            sp = float(np.sqrt(vp @ vp))
            if sp > self.max_speed:
                vp *= self.max_speed / sp
            H = Jp.T @ Jp
            f = -(Jp.T @ vp)
            if frame is not None or axis is not None:
                if frame is not None:
                    w = rotation_error(frame, R)
                    W = np.eye(3)
                else:
                    y = R[:, 1]
                    ax = np.asarray(axis, dtype=float)
                    c = np.cross(y, ax)
                    s = float(np.linalg.norm(c))
                    ang = float(np.arctan2(s, float(y @ ax)))
                    w = c / s * ang if s > 1e-9 else np.zeros(3)
                    W = np.eye(3) - np.outer(y, y)
                w = a * w / h
                sw = float(np.sqrt(w @ w))
                if sw > self.max_rotation:
                    w *= self.max_rotation / sw
                JrW = W @ Jr
                H += self.wo ** 2 * JrW.T @ JrW
                f -= self.wo ** 2 * JrW.T @ (W @ w)
            vpost = self.kp * (self.posture - q)
            H[np.diag_indices_from(H)] += self.lam
            f -= self.lam * vpost
            lo, hi = xi_bounds(q, self.lower, self.upper, self.vmax, self.nu)
            flag = 0
            if self._qp_kernel is not None:
                _, st = self._qp_kernel(H, f, lo, hi, self._active, v, _QP_MAX_ITER)
                flag = 1 if st == QP_OK else 0
                if not flag:
                    self._active[:] = 0
            if not flag:   # DAQP: the reference, or the compiled QP's fallback
                import daqp  # optional compiled solver (the sim extra)

                v, _, flag, _ = daqp.solve(H, f, self._none, hi, lo, self._sense)
            if flag < 1 or not np.all(np.isfinite(v)):
                v = np.zeros(self.n)   # no step rather than a bad one (the target holds no finite answer)
            v = np.clip(v, lo, hi)
            at_vel |= bool(np.any(np.abs(v) >= self.vmax * (1 - 1e-6)))
            cmd[self.arm] = np.clip(q + v * h, self.lower, self.upper)
        qa = cmd[self.arm]
        at_pos = bool(np.any((qa - self.lower < 0.01) | (self.upper - qa < 0.01)))
        p, R = self.m.palm_pose(cmd)
        err = float(np.linalg.norm(tg - p))
        if frame is not None:
            ori = float(np.degrees(np.linalg.norm(rotation_error(frame, R))))
        elif axis is not None:
            ax = np.asarray(axis, dtype=float)
            ori = float(np.degrees(np.arccos(np.clip(R[:, 1] @ ax / np.linalg.norm(ax), -1, 1))))
        else:
            ori = float("nan")
        return ArmIKStep(qa.copy(), (qa - q0) / float(dt), err, ori, at_pos, at_vel)
