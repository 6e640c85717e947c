"""Fingertip-direction retargeting: each robot digit points where the person's does, near the joint mapping.

The robot's and the person's digits are compared as the mimicry measure compares them
(:mod:`handsyn.robots.mimicry`): the unit vector from the digit's base (MCP) to its tip, in a palm frame built the
same way on both sides. Per frame::

    min_q  sum_d |u_d(q) - p_d|^2 + lambda |q - q_joint|^2 + mu |q - q_prev|^2      s.t. lower <= q <= upper

``u_d`` the robot digit's direction at command ``q`` (forward kinematics), ``p_d`` the person's, ``q_joint`` the
joint mapping's command for the same frame (it settles what the directions leave free: coupled PIP/DIP,
abduction, joints that move no digit's direction) and ``q_prev`` the previous frame's command (smoothness; also the
warm start, unless the prior is the better start of the same cost). ``|u - p|^2 = 2 - 2 cos``, so the solve raises the mimicry cosine as far as the joint limits allow.
Joints that move the palm points (a wrist) are held at ``q_joint``. Projected Levenberg-Marquardt on analytic
Jacobians, as :class:`~handsyn.robots.mapping.VectorRetargeting`. Two implementations give the same commands
(``tests/test_direction_kernels.py``): the reference (``jit=False`` or ``HANDSYN_NO_JIT=1``: a Python loop on
MuJoCo's kinematics) and one compiled call per frame (:mod:`handsyn.robots._direction_kernels`).

Settings: the constructor's arguments, else the YAML's ``mimicry.direction`` block (``regularization``,
``smoothness``, ``iterations``), else the defaults below.
"""
from __future__ import annotations

import logging
import os

import numpy as np

from handsyn.errors import InputError
from handsyn.hand_topology import N_LANDMARKS
from handsyn.jit import jit_enabled
from handsyn.landmark_checks import shape_error
from handsyn.robots._direction_kernels import (STATUS_DEGENERATE, STATUS_OK, direction_map_kernel,
                                               direction_solve_kernel, pack_direction_task)
from handsyn.robots._vector_kernels import tree_points
from handsyn.robots.kinematic_tree import KinematicTree, UnsupportedKinematics
from handsyn.robots.kinematics import RobotKinematics, palm_frame
from handsyn.robots.mapping.base import Mapping
from handsyn.robots.mapping.joint import JointMapping
from handsyn.robots.mimicry import RobotFingerDirections
from handsyn.robots.spec import RobotSpec

__all__ = ["DirectionRetargeting", "DIRECTION_DEFAULTS"]

log = logging.getLogger(__name__)

DIRECTION_DEFAULTS: dict[str, float] = {"regularization": 0.02, "smoothness": 0.01, "iterations": 10}
"""lambda (per rad^2), mu (per rad^2) and Levenberg-Marquardt iterations per frame (chosen a priori; see
docs/robots.md)."""

_SELF_CHECK_TOL = 1e-9


class DirectionRetargeting(Mapping):
    """Match each digit's MCP->tip direction in the palm frame, regularised toward the joint mapping's command.

    Parameters
    ----------
    spec : RobotSpec
        A robot with a ``joint_map`` and a ``mimicry`` block.
    kinematics : RobotKinematics, optional
        Shared kinematics (else built from the robot's MJCF, see ``mjcf``).
    mjcf : path, optional
    regularization : float, optional
        ``lambda``: weight of |q - q_joint|^2, per rad^2.
    smoothness : float, optional
        ``mu``: weight of |q - q_prev|^2, per rad^2.
    iterations : int, optional
        Levenberg-Marquardt iterations per frame.
    tol : float
        Stop when the largest joint step is below this, rad.
    ftol : float
        Stop when a step lowers the cost by less than this fraction.
    damping : float
        Initial Levenberg-Marquardt damping (per rad^2).
    jit : bool, optional
        One compiled call per frame (default: yes unless ``HANDSYN_NO_JIT`` is set); False runs the reference.

    Attributes
    ----------
    prior : JointMapping
        The joint mapping (no moving average: the smoothness term smooths) whose command regularises the solve and
        drives the held joints.
    directions : RobotFingerDirections
        The mimicry measure's robot side (digits, their bases and tips, the person's digits each follows).
    free_idx : int array
        Command joints the solve moves (those that turn a digit's direction and move no palm point).
    jit : bool
        Whether the compiled solve is in use (False when asked, or when the kinematics cannot be compiled:
        :attr:`fallback_reason`).
    last_cosine : float
        Mean mimicry cosine over the digits at the last command.
    last_iterations, last_evaluations : int
    """

    name = "direction"

    def __init__(self, spec: RobotSpec, kinematics: RobotKinematics | None = None,
                 mjcf: str | os.PathLike[str] | None = None, regularization: float | None = None,
                 smoothness: float | None = None, iterations: int | None = None, tol: float = 1e-3,
                 ftol: float = 1e-3, damping: float = 1e-3, jit: bool | None = None) -> None:
        self.spec = spec
        self.kin = kinematics if kinematics is not None else RobotKinematics(spec, mjcf=mjcf)
        self.prior = JointMapping(spec, smoothing=1, jit=False)   # map_angles only: the solve is compiled whole
        self.directions = RobotFingerDirections(spec, kinematics=self.kin)
        cfg = dict(DIRECTION_DEFAULTS)
        block = spec.mimicry.get("direction") or {}
        if not isinstance(block, dict) or set(block) - set(cfg):
            raise InputError(f"{spec.source}: mimicry.direction may set {', '.join(cfg)} only, got {block!r}")
        cfg.update(block)
        for key, val in (("regularization", regularization), ("smoothness", smoothness), ("iterations", iterations)):
            if val is not None:
                cfg[key] = val
        self.regularization = float(cfg["regularization"])
        self.smoothness = float(cfg["smoothness"])
        self.iterations = int(cfg["iterations"])
        if not (self.regularization >= 0 and self.smoothness >= 0 and self.iterations >= 1):
            raise InputError(f"{spec.source}: mimicry.direction needs regularization, smoothness >= 0 and "
                             f"iterations >= 1, got {cfg}")
        self.tol, self.ftol, self.damping = float(tol), float(ftol), float(damping)
        d = self.directions
        self._bodies = [int(b) for b in d._bodies]
        self._offsets = np.asarray(d._offsets[:, :, 0], dtype=float)
        self._tm = self.kin.tip_model(self._bodies, self._offsets)
        self.free_idx = self._free_joints()
        self.free = np.zeros(spec.n_joints, dtype=bool)
        self.free[self.free_idx] = True
        self._h_tips = np.asarray(d._tips, dtype=np.int64)
        self._h_bases = np.asarray(d._bases, dtype=np.int64)
        self.q: np.ndarray | None = None
        self._buffer = np.empty(self.spec.n_joints)     # the other of the two command buffers (map_arrays)
        self.last_cosine = np.nan
        self.last_iterations = 0
        self.last_evaluations = 0
        self.fallback_reason: str | None = None
        self.tree: KinematicTree | None = None
        self._info = np.zeros(3)
        self.jit = jit_enabled(jit) and self._compile()

    def _free_joints(self) -> np.ndarray:
        """Command joints that move a digit's base or tip and move no palm point.

        A joint in a palm point's chain whose axis passes through the point (a knuckle body's own joint) leaves it
        in place: the palm points' Jacobian is read at the neutral posture and at two seeded ones, and a joint
        counts as moving the palm where any entry exceeds 1e-9 m/rad.
        """
        tm, spec = self._tm, self.spec
        rng = np.random.default_rng(0)
        palm = np.zeros(spec.n_joints, dtype=bool)
        digit = np.zeros(spec.n_joints, dtype=bool)
        for q in (spec.neutral, rng.uniform(spec.lower, spec.upper), rng.uniform(spec.lower, spec.upper)):
            _, jac = self.kin.tips(q, tm, jacobian=True)                  # (n_points, 3, n_cmd)
            palm |= np.abs(jac[:4]).max(axis=(0, 1)) > 1e-9
            digit |= np.abs(jac[5::2] - jac[4::2]).max(axis=(0, 1)) > 1e-9
        return np.flatnonzero(digit & ~palm).astype(np.int64)

    def _params(self) -> np.ndarray:
        return np.array([self.regularization, self.smoothness, self.tol, self.ftol, self.damping])

    def _compile(self) -> bool:
        spec = self.spec
        try:
            tree = KinematicTree.from_model(self.kin.model, self.kin.transmission, self.kin.qpos0, self._bodies,
                                            self._offsets)
        except UnsupportedKinematics as exc:
            return self._fall_back(str(exc))
        self.tree = tree
        self._tree_args = tree.arrays()
        self._tree_i, self._tree_f = tree.packed()
        p = self.prior
        self._task_i, self._task_f = pack_direction_task(self.free_idx, self.directions.side_landmark,
                                                         self._h_tips, self._h_bases, self.directions._avg,
                                                         self._params(), spec.lower, spec.upper, p.weights,
                                                         p.human_reference, p.gain, p.mapped, spec.reference)
        rng = np.random.default_rng(0)
        for q in (spec.neutral, rng.uniform(spec.lower, spec.upper)):
            p_ref, j_ref = self.kin.tips(q, self._tm, jacobian=True)
            p = np.empty((tree.n_points, 3))
            jac = np.empty((tree.n_points, 3, spec.n_joints))
            tree_points(*self._tree_args, np.ascontiguousarray(q, dtype=float), p, jac)
            gap = max(float(np.max(np.abs(p - p_ref))), float(np.max(np.abs(jac - j_ref))))
            if not gap <= _SELF_CHECK_TOL:
                return self._fall_back(f"its compiled kinematics differ from MuJoCo's by {gap:.3g}")
        # compile / load the per-frame kernel now, not on the first frame
        q = spec.neutral.copy()
        direction_map_kernel(np.zeros((N_LANDMARKS, 3)), np.zeros(self.prior.weights.shape[1]), 1.0, False, 0,
                             self._tree_i, self._tree_f, self._task_i, self._task_f, q, self._info)
        return True

    def _fall_back(self, reason: str) -> bool:
        self.fallback_reason = reason
        self.tree = None
        log.warning("robot %r: direction retargeting runs the reference (uncompiled) solve: %s", self.spec.name,
                    reason)
        return False

    def _sync_params(self) -> None:
        self._task_f[:5] = self._params()

    def reset(self) -> None:
        self.q = None

    def person_directions(self, landmarks: np.ndarray, handedness: str | None = None) -> np.ndarray:
        """The person's unit directions (n_digits, 3) in their palm frame (mirrored for the other hand)."""
        return self.directions.person(landmarks, handedness)

    def robot_directions(self, q: np.ndarray) -> np.ndarray:
        """The robot's unit directions (n_digits, 3) in its palm frame at command ``q``."""
        return self.directions.from_command(q)

    def _status(self, status: int) -> None:
        if status == STATUS_DEGENERATE:
            raise InputError("hand landmarks are degenerate (digit directions undefined)")
        if status != STATUS_OK:
            raise np.linalg.LinAlgError("direction retargeting: the damped normal equations are singular")
        self.last_cosine = float(self._info[0])
        self.last_iterations = int(self._info[1])
        self.last_evaluations = int(self._info[2])

    def solve(self, person: np.ndarray, prior: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """Command (n_joints,) whose digit directions best match ``person`` (n_digits, 3), near ``prior``
        (n_joints,) and ``q0`` (n_joints,, the previous command: warm start and smoothness anchor).

        Compiled (:func:`~handsyn.robots._direction_kernels.direction_solve_kernel`) when :attr:`jit`, else
        :meth:`solve_reference`.
        """
        p = np.ascontiguousarray(person, dtype=float)
        nd = len(self.directions.digits)
        if p.shape != (nd, 3):
            raise InputError(f"person directions must have shape ({nd}, 3), got {p.shape}")
        prior = np.ascontiguousarray(prior, dtype=float).ravel()
        q = np.array(q0, dtype=float).ravel()
        n = self.spec.n_joints
        if prior.shape != (n,) or q.shape != (n,):
            raise InputError(f"prior and q0 must have shape ({n},), got {prior.shape} and {q.shape}")
        if not self.jit:
            return self.solve_reference(p, prior, q)
        self._sync_params()
        self._status(direction_solve_kernel(p, prior, self.iterations, self._tree_i, self._tree_f, self._task_i,
                                            self._task_f, q, self._info))
        return q

    def _residual(self, q: np.ndarray, frame: np.ndarray, person: np.ndarray,
                  J: np.ndarray | None) -> np.ndarray:
        """Robot unit directions minus ``person``, stacked (3 n_digits,); fills ``J`` (3 n_digits, n_free)."""
        pts, jac = self.kin.tips(q, self._tm, jacobian=J is not None)
        v = (pts[5::2] - pts[4::2]) @ frame                      # (nd, 3) palm frame
        nv = np.sqrt((v * v).sum(axis=1, keepdims=True))
        u = v / nv
        if J is not None:
            dv = np.einsum("rc,drk->dck", frame, (jac[5::2] - jac[4::2])[:, :, self.free_idx])   # (nd, 3, nf)
            du = (dv - u[:, :, None] * np.einsum("dc,dck->dk", u, dv)[:, None, :]) / nv[:, :, None]
            J[:] = du.reshape(J.shape)
        return (u - person).ravel()

    def solve_reference(self, person: np.ndarray, prior: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """:meth:`solve` in NumPy on MuJoCo's kinematics: the reference the compiled solve is tested against."""
        spec = self.spec
        lam, smooth = self.regularization, self.smoothness
        fi = self.free_idx
        lo, hi = spec.lower[fi], spec.upper[fi]
        qp = np.clip(prior, spec.lower, spec.upper)
        q_prev = np.clip(q0, spec.lower, spec.upper)
        q = qp.copy()
        q[fi] = q_prev[fi]
        pts, _ = self.kin.tips(q, self._tm)
        frame = palm_frame(pts[0], pts[1], pts[2], pts[3])
        m = 3 * len(self.directions.digits)
        J, J_new = np.empty((m, fi.size)), np.empty((m, fi.size))
        eye = np.eye(fi.size)

        def full_cost(r: np.ndarray, x: np.ndarray) -> float:
            return float(r @ r + lam * np.sum((x[fi] - qp[fi]) ** 2) + smooth * np.sum((x[fi] - q_prev[fi]) ** 2))

        r = self._residual(q, frame, person, J)
        cost = full_cost(r, q)
        evaluations = 1
        # start from the prior instead when it is the better point of the same cost: a warm start can sit in a
        # folded local minimum (a digit pointing right with its joints bent against each other) steps never leave
        if np.any(qp[fi] != q[fi]):
            r_p = self._residual(qp, frame, person, J_new)
            evaluations += 1
            cost_p = full_cost(r_p, qp)
            if cost_p < cost:
                q, r, cost = qp.copy(), r_p, cost_p
                J, J_new = J_new, J
        mu = self.damping
        done = 0
        for _ in range(self.iterations):
            done += 1
            g = J.T @ r + lam * (q[fi] - qp[fi]) + smooth * (q[fi] - q_prev[fi])
            act = ~(((q[fi] <= lo) & (g > 0)) | ((q[fi] >= hi) & (g < 0)))
            H = J.T @ J + (lam + smooth + mu) * eye
            step = np.zeros(fi.size)
            if act.any():
                step[act] = -np.linalg.solve(H[act][:, act], g[act])
            new = q.copy()
            new[fi] = np.clip(q[fi] + step, lo, hi)
            moved = float(np.max(np.abs(new[fi] - q[fi]), initial=0.0))
            r_new = self._residual(new, frame, person, J_new)
            cost_new = full_cost(r_new, new)
            if cost_new < cost:
                improved = cost - cost_new
                q, r, cost = new, r_new, cost_new
                J, J_new = J_new, J
                mu = max(mu * 0.3, 1e-10)
                if moved < self.tol or improved < self.ftol * (cost + improved):
                    break
            else:
                mu *= 10.0
                if mu > 1e3:
                    break
        self.last_cosine = float(np.mean(1.0 - 0.5 * np.sum(r.reshape(-1, 3) ** 2, axis=1)))
        self.last_iterations = done
        self.last_evaluations = done + evaluations
        return q

    def map_arrays(self, landmarks: np.ndarray, angles_deg: np.ndarray, handedness: str | None) -> np.ndarray:
        """:meth:`map` on bare arrays: landmarks (21, 3), angles (len(HUMAN_ANGLES),) deg; compiled when
        :attr:`jit`, else the NumPy reference solve.

        Returns the mapping's own command (n_joints,) rad, overwritten by the next call: copy it to keep it.
        """
        if not self.jit:
            prior = self.prior.map_angles(angles_deg)
            person = self.person_directions(landmarks, handedness)
            if not (np.all(np.isfinite(person)) and np.all(np.isfinite(prior))):
                raise InputError("hand landmarks are degenerate (digit directions undefined)")
            self.q = self.solve_reference(person, prior, prior if self.q is None else self.q)
            return self.q
        lm = np.ascontiguousarray(landmarks, dtype=float)
        if lm.shape != (N_LANDMARKS, 3):
            raise shape_error(lm.shape, name="hand landmarks", dims=(3,), lead=None)
        mirror = -1.0 if handedness and self.spec.handedness and handedness.lower() != self.spec.handedness else 1.0
        warm = self.q is not None
        q = self._buffer if warm else np.empty(self.spec.n_joints)
        if warm:
            q[:] = self.q
        self._sync_params()
        self._status(direction_map_kernel(lm, np.ascontiguousarray(angles_deg, dtype=float), mirror, warm,
                                          self.iterations, self._tree_i, self._tree_f, self._task_i,
                                          self._task_f, q, self._info))
        # two buffers in turn: self.q (the warm start) stays intact if the next solve fails half-way
        self._buffer, self.q = (self.q if warm else np.empty(self.spec.n_joints)), q
        return q
