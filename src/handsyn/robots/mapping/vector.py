"""Fingertip-vector retargeting for multi-joint hands, in the spirit of dex-retargeting's ``VectorOptimizer``.

Find command joints ``q`` so that the robot's origin->fingertip vectors match ``scaling`` times the human
wrist->fingertip vectors, both expressed in a palm frame built the same way (:func:`palm_frame`)::

    min_q  sum_i |v_i(q) - s * h_i|^2 + lambda * |q - q_prev|^2      s.t. lower <= q <= upper

solved by projected Levenberg-Marquardt (damped Gauss-Newton) on analytic point Jacobians, warm-started at the
previous solution. Two implementations give the same commands (``tests/test_vector_kernels.py``): the reference, a
Python loop over MuJoCo's ``mj_kinematics`` and a NumPy Jacobian (``jit=False`` or ``HANDSYN_NO_JIT=1``), and the
default, one compiled call per frame (:mod:`handsyn.robots._vector_kernels`) on the kinematic tree extracted once
from the MJCF (:class:`handsyn.robots.kinematic_tree.KinematicTree`).
"""
from __future__ import annotations

import logging
import os

import numpy as np

from handsyn.errors import InputError
from handsyn.hand_topology import N_LANDMARKS
from handsyn.jit import jit_enabled
from handsyn.landmark_checks import shape_error
from handsyn.robots._vector_kernels import (STATUS_DEGENERATE, STATUS_OK, pack_task, tree_points,
                                            vector_map_kernel, vector_solve_kernel)
from handsyn.robots.kinematic_tree import KinematicTree, UnsupportedKinematics
from handsyn.robots.kinematics import RobotKinematics, palm_frame
from handsyn.robots.mapping.base import Mapping
from handsyn.robots.spec import RobotSpec

__all__ = ["VectorRetargeting"]

log = logging.getLogger(__name__)

_SELF_CHECK_TOL = 1e-9    # m (and m/rad): compiled tips and Jacobians against MuJoCo's at construction


class VectorRetargeting(Mapping):
    """Match fingertip vectors by projected Gauss-Newton (settings from the YAML ``retarget`` block).

    Parameters
    ----------
    spec : RobotSpec
    kinematics : RobotKinematics, optional
        Shared kinematics (else built from the robot's MJCF, see ``mjcf``).
    mjcf : path, optional
    iterations : int, optional
        Gauss-Newton iterations per frame (default: YAML ``iterations``, else 8).
    regularization : float, optional
        ``lambda`` above (default: YAML ``regularization``, else 4e-3).
    tol : float
        Stop early when the largest joint step is below this, rad.
    ftol : float
        Stop early when a step lowers the cost by less than this fraction.
    damping : float
        Initial Levenberg-Marquardt damping (m^2 per rad^2).
    jit : bool, optional
        Solve each frame in one compiled call (default: yes unless ``HANDSYN_NO_JIT`` is set); False runs the
        reference (Python loop, MuJoCo kinematics), which gives the same commands.

    Attributes
    ----------
    jit : bool
        Whether the compiled solve is in use: False when asked, or when the robot's kinematics cannot be compiled
        (:attr:`fallback_reason` says why; logged as a warning).
    tree : KinematicTree or None
        The tips' kinematic tree the compiled solve evaluates.
    last_error : float
        Mean |robot vector - target| of the last solve, m.
    last_iterations, last_evaluations : int
        Levenberg-Marquardt iterations and residual evaluations of the last solve.
    """

    name = "vector"

    def __init__(self, spec: RobotSpec, kinematics: RobotKinematics | None = None,
                 mjcf: str | os.PathLike[str] | None = None, iterations: int | None = None,
                 regularization: float | None = None, tol: float = 1e-3, ftol: float = 1e-2,
                 damping: float = 1e-4, jit: bool | None = None) -> None:
        rt = spec.retarget
        if not rt:
            raise InputError(f"robot {spec.name!r} has no 'retarget' block in {spec.source}; vector "
                             "retargeting needs fingertip bodies (see docs/robots.md)")
        self.spec = spec
        self.kin = kinematics if kinematics is not None else RobotKinematics(spec, mjcf=mjcf)
        self.scaling = float(rt.get("scaling", 1.0))
        self.iterations = int(rt.get("iterations", 8) if iterations is None else iterations)
        self.regularization = float(rt.get("regularization", 4e-3) if regularization is None else regularization)
        self.tol = float(tol)
        self.damping = float(damping)
        self.ftol = float(ftol)
        fixed = set(rt.get("fixed", []) or [])
        self.free = np.array([j not in fixed for j in spec.joints])
        self.free_idx = np.flatnonzero(self.free)
        self._all_free = bool(self.free.all())
        tips = rt.get("tips") or []
        if not tips:
            raise InputError(f"{spec.source}: retarget.tips is empty")
        self.human_tips = np.array([int(t["landmark"]) for t in tips])
        self.tip_bodies = [self.kin.body_id(t["body"]) for t in tips]
        self.tip_offsets = [np.asarray(t.get("offset", [0, 0, 0]), dtype=float) for t in tips]
        origin = rt.get("origin", {})
        frame = rt.get("frame", {})
        try:
            self.human_frame = tuple(int(frame[k]["landmark"]) for k in ("index", "middle", "side"))
            frame_bodies = [self.kin.body_id(frame[k]["body"]) for k in ("index", "middle", "side")]
            origin_body = self.kin.body_id(origin["body"])
        except (KeyError, TypeError):
            raise InputError(f"{spec.source}: retarget needs origin.body and frame.index/middle/side "
                             "({landmark, body})") from None
        # the palm does not move with the retargeted joints: its frame is computed once at the neutral posture
        self.kin.set_command(spec.neutral)
        o = self.kin.point(origin_body, np.asarray(origin.get("offset", [0, 0, 0]), dtype=float))
        b = [self.kin.data.xpos[i].copy() for i in frame_bodies]
        self.robot_origin = o
        self.robot_frame = palm_frame(o, *b)                      # (3, 3) world <- palm
        self._tm = self.kin.tip_model(self.tip_bodies, np.array(self.tip_offsets))
        self.q = spec.neutral.copy()
        self.last_error = np.nan
        self.last_iterations = 0
        self.last_evaluations = 0
        self.fallback_reason: str | None = None
        self.tree: KinematicTree | None = None
        self.jit = jit_enabled(jit) and self._compile()

    def _compile(self) -> bool:
        """Extract the tips' kinematic tree and check the compiled kinematics against MuJoCo's; False (with
        :attr:`fallback_reason` set and logged) when they cannot stand in for it."""
        spec = self.spec
        try:
            tree = KinematicTree.from_model(self.kin.model, self.kin.transmission, self.kin.qpos0,
                                            self.tip_bodies, np.array(self.tip_offsets))
        except UnsupportedKinematics as exc:
            return self._fall_back(str(exc))
        self.tree = tree
        self._tree_args = tree.arrays()
        self._tree_i, self._tree_f = tree.packed()
        self._task_i, self._task_f = pack_task(
            np.asarray(self.free_idx, dtype=np.int64), np.concatenate([self.human_frame, self.human_tips]),
            self.scaling, np.array([self.regularization, self.tol, self.ftol, self.damping]), self.robot_origin,
            self.robot_frame, spec.lower, spec.upper)
        self._info = np.zeros(3)
        # self-check against MuJoCo at the neutral posture and one seeded posture inside the limits; then compile /
        # load the cache now, not on the first frame
        rng = np.random.default_rng(0)
        for q in (spec.neutral, rng.uniform(spec.lower, spec.upper)):
            p_ref, j_ref = self.kin.tips(q, self._tm, jacobian=True)
            p, jac = self._compiled_tips(q)
            gap = max(float(np.max(np.abs(p - p_ref))), float(np.max(np.abs(jac - j_ref))))
            if not gap <= _SELF_CHECK_TOL:
                return self._fall_back(f"its compiled tip kinematics differ from MuJoCo's by {gap:.3g}")
        q = spec.neutral.copy()
        # the per-frame kernel (solve() alone, not on the per-frame path, compiles or loads on its first call)
        vector_map_kernel(np.zeros((N_LANDMARKS, 3)), 1.0, 0, self._tree_i, self._tree_f, self._task_i, self._task_f, q,
                          self._info)
        return True

    def _sync_params(self) -> None:
        """Copy the solver settings into the packed task: they are attributes and may change between frames."""
        f = self._task_f
        f[1] = self.regularization
        f[2] = self.tol
        f[3] = self.ftol
        f[4] = self.damping

    def _fall_back(self, reason: str) -> bool:
        self.fallback_reason = reason
        self.tree = None
        log.warning("robot %r: vector retargeting runs the reference (uncompiled) solve: %s", self.spec.name, reason)
        return False

    def _compiled_tips(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Compiled :meth:`RobotKinematics.tips` with the Jacobian: (n_tips, 3) m, (n_tips, 3, n_joints)."""
        assert self.tree is not None
        p = np.empty((self.tree.n_points, 3))
        jac = np.empty((self.tree.n_points, 3, self.spec.n_joints))
        tree_points(*self._tree_args, np.ascontiguousarray(q, dtype=float), p, jac)
        return p, jac

    def _status(self, status: int, q: np.ndarray) -> np.ndarray:
        if status == STATUS_DEGENERATE:
            raise InputError("hand landmarks are degenerate (palm frame undefined)")
        if status != STATUS_OK:
            raise np.linalg.LinAlgError("vector retargeting: the damped normal equations are singular")
        self.last_error = float(self._info[0])
        self.last_iterations = int(self._info[1])
        self.last_evaluations = int(self._info[2])
        return q

    def reset(self) -> None:
        self.q = self.spec.neutral.copy()

    def human_vectors(self, landmarks: np.ndarray, handedness: str | None = None) -> np.ndarray:
        """Scaled human wrist->tip vectors in the palm frame, (n_tips, 3) m.

        A left hand is mirrored (x -> -x) when the robot is a right hand, and vice versa.
        """
        lm = np.asarray(landmarks, dtype=float)
        if handedness and self.spec.handedness and handedness.lower() != self.spec.handedness:
            lm = lm * np.array([-1.0, 1.0, 1.0])
        i, m, s = self.human_frame
        R = palm_frame(lm[0], lm[i], lm[m], lm[s])
        return self.scaling * (lm[self.human_tips] - lm[0]) @ R

    def robot_vectors(self, q: np.ndarray) -> np.ndarray:
        """Robot origin->tip vectors in the palm frame, (n_tips, 3) m, at command ``q``."""
        pts, _ = self.kin.tips(q, self._tm)
        return (pts - self.robot_origin) @ self.robot_frame

    def _residual(self, q: np.ndarray, J: np.ndarray | None) -> np.ndarray:
        """Stacked tip-vector residual (3 n_tips,) at ``q`` minus ``self._target``; fills ``J`` when given."""
        p, jac = self.kin.tips(q, self._tm, jacobian=J is not None)
        Rt = self.robot_frame.T
        if J is not None:
            J[:] = (Rt @ (jac if self._all_free else jac[:, :, self.free_idx])).reshape(J.shape)
        return ((p - self.robot_origin) @ self.robot_frame).ravel() - self._target

    def solve(self, target: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """Joint command (n_joints,) whose tip vectors best match ``target`` (n_tips, 3), from ``q0``.

        Projected Levenberg-Marquardt (Gauss-Newton with adaptive damping): joints on a bound pushed outward are
        held (active set); a step that does not lower the cost is refused and the damping raised. Compiled
        (:func:`~handsyn.robots._vector_kernels.vector_solve_kernel`) when :attr:`jit`, else :meth:`solve_reference`.
        """
        if not self.jit:
            return self.solve_reference(target, q0)
        t = np.ascontiguousarray(target, dtype=float)
        if t.shape != (len(self.tip_bodies), 3):
            raise InputError(f"target must have shape ({len(self.tip_bodies)}, 3), got {t.shape}")
        q = np.array(q0, dtype=float).ravel()
        if q.shape != (self.spec.n_joints,):
            raise InputError(f"q0 must have shape ({self.spec.n_joints},), got {q.shape}")
        self._sync_params()
        status = vector_solve_kernel(t, self.iterations, self._tree_i, self._tree_f, self._task_i, self._task_f, q,
                                     self._info)
        return self._status(status, q)

    def solve_reference(self, target: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """:meth:`solve` in NumPy on MuJoCo's kinematics: the reference the compiled solve is tested against."""
        spec = self.spec
        lam = self.regularization
        q = np.clip(np.asarray(q0, dtype=float).copy(), spec.lower, spec.upper)
        q_prev = q.copy()
        fi = self.free_idx
        lo, hi = spec.lower[fi], spec.upper[fi]
        self._target = np.asarray(target, dtype=float).ravel()
        J = np.empty((self._target.size, fi.size))
        J_new = np.empty_like(J)
        eye = np.eye(fi.size)
        r = self._residual(q, J)
        cost = r @ r
        mu = self.damping
        done = 0
        for _ in range(self.iterations):
            done += 1
            dq = q[fi] - q_prev[fi]
            g = J.T @ r + lam * dq
            free = ~(((q[fi] <= lo) & (g > 0)) | ((q[fi] >= hi) & (g < 0)))
            H = J.T @ J + (lam + mu) * eye
            step = np.zeros(fi.size)
            if free.all():
                step = -np.linalg.solve(H, g)
            else:
                step[free] = -np.linalg.solve(H[free][:, free], g[free])
            new = q.copy()
            new[fi] = np.clip(q[fi] + step, lo, hi)
            moved = np.max(np.abs(new[fi] - q[fi]))
            r_new = self._residual(new, J_new)
            dn = new[fi] - q_prev[fi]
            cost_new = r_new @ r_new + lam * dn @ dn
            total = cost + lam * dq @ dq
            if cost_new < total:
                q, r, cost = new, r_new, r_new @ r_new
                J, J_new = J_new, J
                mu = max(mu * 0.3, 1e-10)
                if moved < self.tol or total - cost_new < self.ftol * total:
                    break
            else:
                mu *= 10.0
                if mu > 1e3:
                    break
        self.last_error = float(np.mean(np.linalg.norm(r.reshape(-1, 3), axis=1)))
        self.last_iterations = done
        self.last_evaluations = done + 1
        return q

    def map_arrays(self, landmarks: np.ndarray, angles_deg: np.ndarray | None = None,
                   handedness: str | None = None) -> np.ndarray:
        """Command (n_joints,) rad for one hand's landmarks (21, 3) (the angles are not read): one compiled call
        when :attr:`jit`, else :meth:`human_vectors` + :meth:`solve_reference`."""
        if self.jit:
            lm = np.ascontiguousarray(landmarks, dtype=float)
            if lm.shape != (N_LANDMARKS, 3):
                raise shape_error(lm.shape, name="hand landmarks", dims=(3,), lead=None)
            h = handedness
            mirror = -1.0 if h and self.spec.handedness and h.lower() != self.spec.handedness else 1.0
            q = self.q.copy()
            self._sync_params()
            status = vector_map_kernel(lm, mirror, self.iterations, self._tree_i, self._tree_f, self._task_i,
                                       self._task_f, q, self._info)
            self.q = self._status(status, q)
            return q.copy()
        target = self.human_vectors(landmarks, handedness)
        if not np.all(np.isfinite(target)):
            raise InputError("hand landmarks are degenerate (palm frame undefined)")
        self.q = self.solve(target, self.q)
        return self.q.copy()
