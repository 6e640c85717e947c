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
target gets the best effort within the limits, never a jump. The problem is a box QP solved with DAQP (as
:mod:`handsyn.robots.qp_ik`'s fallback is).
"""
from __future__ import annotations

from dataclasses import dataclass

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from handsyn.errors import InputError  # noqa: E402
from handsyn.robots.arm_hand import ArmHandModel  # noqa: E402
from handsyn.robots.qp_ik import xi_bounds  # noqa: E402

__all__ = ["ArmPoseIK", "ArmIKStep", "rotation_error"]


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
    """

    def __init__(self, model: ArmHandModel, substeps: int = 3, closing: float = 0.6, orientation_weight: float = 0.15,
                 posture_weight: float = 1e-3, posture_gain: float = 1.0, max_speed: float = 3.0,
                 max_rotation: float = 4.0, nu: float = 2.0) -> None:
        if not (isinstance(substeps, int) and 1 <= substeps <= 50):
            raise InputError(f"substeps must be a whole number in 1-50, got {substeps!r}")
        if not 0 < closing <= 1:
            raise InputError(f"closing must be in (0, 1], got {closing}")
        self.m = model
        spec = model.spec
        self.arm = spec.arm_slice
        self.n = spec.n_arm
        self.lower, self.upper = spec.robot.lower[self.arm], spec.robot.upper[self.arm]
        self.vmax = spec.robot.velocity[self.arm]
        self.posture = spec.arm.reference.copy()
        self.substeps, self.closing = substeps, float(closing)
        self.wo, self.lam, self.kp = float(orientation_weight), float(posture_weight), float(posture_gain)
        self.max_speed, self.max_rotation, self.nu = float(max_speed), float(max_rotation), float(nu)
        mm = model.model
        self._body = int(mm.site_bodyid[model.site])
        self._jacp = np.zeros((3, mm.nv))
        self._jacr = np.zeros((3, mm.nv))
        self._T = np.ascontiguousarray(model.kin.transmission[:, self.arm])
        self._none = np.zeros((0, self.n))
        self._sense = np.zeros(self.n, dtype=np.int32)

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
        import daqp  # optional compiled solver (the sim extra)

        cmd = np.array(command, dtype=float)
        tg = np.asarray(target, dtype=float)
        if tg.shape != (3,) or not np.all(np.isfinite(tg)):
            raise InputError(f"the palm target must be 3 finite numbers (m), got {tg}")
        h = float(dt) / self.substeps
        if not (h > 0 and self.nu * h <= 1.0):
            raise InputError(f"control step dt must be in (0, {self.substeps / self.nu:g}] s, got {dt}")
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
