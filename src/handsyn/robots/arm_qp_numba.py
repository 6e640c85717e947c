"""The arm's palm-pose QP compiled with numba: one whole control step of :class:`handsyn.robots.arm_qp.ArmPoseIK`.

* :func:`box_qp_kernel` — ``min 0.5 v^T H v + f^T v`` subject to ``lo <= v <= hi`` (H symmetric positive
  definite, n <= a few dozen) by a primal active-set method: each iteration solves the free variables' equality
  problem (Cholesky of ``H_FF``), steps to it or to the first bound in the way (which joins the active set), and at
  a subspace minimum releases the bound whose multiplier has the wrong sign. Finite and exact (the KKT point, as
  DAQP's dual active set finds it), warm-started from the previous solve's active set (1-2 Cholesky solves per
  substep on a tracking arm).
* :func:`arm_pose_step_kernel` — all ``substeps`` of one control step in one call: forward kinematics of the palm's
  chain on a :class:`~handsyn.robots.kinematic_tree.KinematicTree` (as MuJoCo's ``mj_kinematics``), the palm point's
  translational and rotational Jacobians (as ``mj_jac``), the orientation error (``mju_mat2Quat`` +
  ``mju_quat2Vel``), the QP and the bounds of Eq. 20, the integration, and the errors after the step.

The NumPy reference is :meth:`ArmPoseIK.step` with MuJoCo and DAQP (``ArmPoseIK(..., solver="daqp")`` or
``jit=False``); ``tests/test_arm_qp.py`` compares them on real arm postures.
"""
from __future__ import annotations

import numpy as np

from handsyn.jit import njit
from handsyn.robots._vector_kernels import _unpack_tree, tree_fk
from handsyn.robots.qp_ik_numba import _spd_solve

__all__ = ["box_qp_kernel", "arm_pose_step_kernel", "pack_pose_task", "rotation_error_kernel", "QP_OK", "QP_FAILED",
           "STEP_OK", "STEP_FAILED", "MODE_POSITION", "MODE_FRAME", "MODE_AXIS"]

QP_OK, QP_FAILED = 0, 1
STEP_OK, STEP_FAILED = 0, 1
MODE_POSITION, MODE_FRAME, MODE_AXIS = 0, 1, 2


@njit
def _chol_solve(H: np.ndarray, free: np.ndarray, nf: int, L: np.ndarray, b: np.ndarray,
                y: np.ndarray) -> bool:   # pragma: no cover (compiled)
    """Solve ``H[F, F] y = b`` (F = ``free[:nf]``) by Cholesky in ``L``; False when not positive definite."""
    for a in range(nf):
        for c in range(a + 1):
            L[a, c] = H[free[a], free[c]]
    return _spd_solve(L[:nf, :nf], b[:nf], y[:nf])


@njit
def box_qp_kernel(H: np.ndarray, f: np.ndarray, lo: np.ndarray, hi: np.ndarray, active: np.ndarray,
                  x: np.ndarray, max_iter: int) -> tuple[int, int]:   # pragma: no cover (compiled)
    """``min 0.5 x^T H x + f^T x, lo <= x <= hi`` by a primal active-set method (see the module docstring).

    ``H`` (n, n) symmetric positive definite, ``f``, ``lo``, ``hi`` (n,) with ``lo <= hi``. ``active`` (n,) int64:
    -1 at the lower bound, +1 at the upper, 0 free; read as the warm start and updated to the solution's. ``x`` (n,)
    receives the solution. Returns (iterations, QP_OK or QP_FAILED: H not positive definite on a free set, or no
    convergence in ``max_iter`` iterations).
    """
    n = f.size
    return _box_qp(H, f, lo, hi, active, x, max_iter, np.empty(n, dtype=np.int64), np.empty((n, n)), np.empty(n),
                   np.empty(n))


@njit
def _box_qp(H: np.ndarray, f: np.ndarray, lo: np.ndarray, hi: np.ndarray, active: np.ndarray, x: np.ndarray,
            max_iter: int, free: np.ndarray, L: np.ndarray, b: np.ndarray,
            y: np.ndarray) -> tuple[int, int]:   # pragma: no cover (compiled)
    """:func:`box_qp_kernel` with its workspace given: free (n,) int64, L (n, n), b, y (n,)."""
    n = f.size
    scale = 1.0
    for i in range(n):
        scale = max(scale, abs(f[i]))
        if lo[i] >= hi[i]:          # a fixed variable (a joint at a collapsed bound) stays active
            active[i] = -1
        if active[i] < 0:
            x[i] = lo[i]
        elif active[i] > 0:
            x[i] = hi[i]
        else:
            x[i] = min(max(0.0, lo[i]), hi[i])
    tol = 1e-13 * scale
    for it in range(1, max_iter + 1):
        nf = 0
        for i in range(n):
            if active[i] == 0:
                free[nf] = i
                nf += 1
        for a in range(nf):
            i = free[a]
            s = -f[i]
            for j in range(n):
                if active[j] != 0:
                    s -= H[i, j] * x[j]
            b[a] = s
        if not _chol_solve(H, free, nf, L, b, y):
            return it, QP_FAILED
        alpha = 1.0
        block = -1
        side = 0
        for a in range(nf):
            i = free[a]
            d = y[a] - x[i]
            if y[a] < lo[i] and d < 0.0:
                t = (lo[i] - x[i]) / d
                if t < alpha:
                    alpha, block, side = t, i, -1
            elif y[a] > hi[i] and d > 0.0:
                t = (hi[i] - x[i]) / d
                if t < alpha:
                    alpha, block, side = t, i, 1
        alpha = max(alpha, 0.0)
        for a in range(nf):
            i = free[a]
            x[i] += alpha * (y[a] - x[i])
        if block >= 0:
            active[block] = side
            x[block] = lo[block] if side < 0 else hi[block]
            continue
        # a minimum on this active set: the worst multiplier of a bound (g = H x + f; >= 0 at lo, <= 0 at hi)
        worst = tol
        rel = -1
        for i in range(n):
            if active[i] == 0 or lo[i] >= hi[i]:
                continue
            g = f[i]
            for j in range(n):
                g += H[i, j] * x[j]
            v = -g if active[i] < 0 else g
            if v > worst:
                worst, rel = v, i
        if rel < 0:
            return it, QP_OK
        active[rel] = 0
    return max_iter, QP_FAILED


@njit
def rotation_error_kernel(Rt: np.ndarray, R: np.ndarray, out: np.ndarray) -> None:   # pragma: no cover (compiled)
    """:func:`handsyn.robots.arm_qp.rotation_error` into ``out`` (3,): MuJoCo's ``mju_mat2Quat`` of
    ``Rt R^T`` then ``mju_quat2Vel`` (dt 1), step for step."""
    m0, m1, m2, m3, m4, m5, m6, m7, m8 = (Rt[0, 0] * R[0, 0] + Rt[0, 1] * R[0, 1] + Rt[0, 2] * R[0, 2],
                                          Rt[0, 0] * R[1, 0] + Rt[0, 1] * R[1, 1] + Rt[0, 2] * R[1, 2],
                                          Rt[0, 0] * R[2, 0] + Rt[0, 1] * R[2, 1] + Rt[0, 2] * R[2, 2],
                                          Rt[1, 0] * R[0, 0] + Rt[1, 1] * R[0, 1] + Rt[1, 2] * R[0, 2],
                                          Rt[1, 0] * R[1, 0] + Rt[1, 1] * R[1, 1] + Rt[1, 2] * R[1, 2],
                                          Rt[1, 0] * R[2, 0] + Rt[1, 1] * R[2, 1] + Rt[1, 2] * R[2, 2],
                                          Rt[2, 0] * R[0, 0] + Rt[2, 1] * R[0, 1] + Rt[2, 2] * R[0, 2],
                                          Rt[2, 0] * R[1, 0] + Rt[2, 1] * R[1, 1] + Rt[2, 2] * R[1, 2],
                                          Rt[2, 0] * R[2, 0] + Rt[2, 1] * R[2, 1] + Rt[2, 2] * R[2, 2])
    m = (m0, m1, m2, m3, m4, m5, m6, m7, m8)
    if m[0] + m[4] + m[8] > 0.0:
        w = 0.5 * np.sqrt(1.0 + m[0] + m[4] + m[8])
        x, y, z = 0.25 * (m[7] - m[5]) / w, 0.25 * (m[2] - m[6]) / w, 0.25 * (m[3] - m[1]) / w
    elif m[0] > m[4] and m[0] > m[8]:
        x = 0.5 * np.sqrt(1.0 + m[0] - m[4] - m[8])
        w, y, z = 0.25 * (m[7] - m[5]) / x, 0.25 * (m[1] + m[3]) / x, 0.25 * (m[2] + m[6]) / x
    elif m[4] > m[8]:
        y = 0.5 * np.sqrt(1.0 - m[0] + m[4] - m[8])
        w, x, z = 0.25 * (m[2] - m[6]) / y, 0.25 * (m[1] + m[3]) / y, 0.25 * (m[5] + m[7]) / y
    else:
        z = 0.5 * np.sqrt(1.0 - m[0] - m[4] + m[8])
        w, x, y = 0.25 * (m[3] - m[1]) / z, 0.25 * (m[2] + m[6]) / z, 0.25 * (m[5] + m[7]) / z
    nq = np.sqrt(w * w + x * x + y * y + z * z)
    if nq < 1e-15:
        w, x, y, z = 1.0, 0.0, 0.0, 0.0
    elif abs(nq - 1.0) > 1e-15:
        w, x, y, z = w / nq, x / nq, y / nq, z / nq
    s = np.sqrt(x * x + y * y + z * z)
    if s < 1e-15:
        x, y, z = 1.0, 0.0, 0.0
    else:
        x, y, z = x / s, y / s, z / s
    speed = 2.0 * np.arctan2(s, w)
    if speed > np.pi:
        speed -= 2.0 * np.pi
    out[0], out[1], out[2] = x * speed, y * speed, z * speed


def pack_pose_task(n_cmd: int, arm_idx: np.ndarray, substeps: int, max_iter: int, closing: float, wo: float,
                   lam: float, kp: float, max_speed: float, max_rotation: float, nu: float, palm_rot: np.ndarray,
                   posture: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                   vmax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The control task as (ints, reals) for :func:`arm_pose_step_kernel`.

    ints = (n_cmd, n, substeps, max_iter, arm_idx (n), col (n_cmd): command ``k``'s QP column or -1); reals =
    (closing, wo, lam, kp, max_speed, max_rotation, nu, palm_rot (3, 3) row-major: the palm frame in the palm
    body's frame, posture, lower, upper, vmax (n each): the arm's).
    """
    arm_idx = np.asarray(arm_idx, dtype=np.int64)
    col = np.full(n_cmd, -1, dtype=np.int64)
    col[arm_idx] = np.arange(arm_idx.size)
    ints = np.concatenate([[n_cmd, arm_idx.size, substeps, max_iter], arm_idx, col]).astype(np.int64)
    reals = np.concatenate([[closing, wo, lam, kp, max_speed, max_rotation, nu],
                            np.asarray(palm_rot, dtype=float).ravel(), posture, lower, upper, vmax]).astype(float)
    return ints, reals


@njit
def _palm(tree_i: np.ndarray, tree_f: np.ndarray, col: np.ndarray, rb: np.ndarray, cmd: np.ndarray, p: np.ndarray,
          R: np.ndarray, Jp: np.ndarray, Jr: np.ndarray, jac: bool, xpos: np.ndarray, xquat: np.ndarray,
          xmat: np.ndarray, xanchor: np.ndarray, xaxis: np.ndarray) -> None:   # pragma: no cover (compiled)
    """Palm point p (3,), palm frame R (3, 3) and (``jac``) the Jacobians Jp, Jr (3, n) at the command ``cmd``
    (xpos ... xaxis: :func:`tree_fk`'s buffers)."""
    (parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, pt_body, pt_offset, pt_ptr,
     pt_jnt) = _unpack_tree(tree_i, tree_f)
    tree_fk(parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, cmd, xpos, xquat, xmat,
            xanchor, xaxis)
    bd = pt_body[0]
    o = pt_offset[0]
    for r in range(3):
        p[r] = xpos[bd, r] + xmat[bd, r, 0] * o[0] + xmat[bd, r, 1] * o[1] + xmat[bd, r, 2] * o[2]
        for c in range(3):
            R[r, c] = xmat[bd, r, 0] * rb[c] + xmat[bd, r, 1] * rb[3 + c] + xmat[bd, r, 2] * rb[6 + c]
    if not jac:
        return
    Jp[:, :] = 0.0
    Jr[:, :] = 0.0
    for s in range(pt_ptr[0], pt_ptr[1]):
        j = pt_jnt[s]
        ax = xaxis[j]
        if jnt_type[j] == 3:   # hinge: axis x (point - anchor) per radian, and the axis itself
            d0, d1, d2 = p[0] - xanchor[j, 0], p[1] - xanchor[j, 1], p[2] - xanchor[j, 2]
            v0, v1, v2 = ax[1] * d2 - ax[2] * d1, ax[2] * d0 - ax[0] * d2, ax[0] * d1 - ax[1] * d0
            w0, w1, w2 = ax[0], ax[1], ax[2]
        else:                  # slide: translation along the axis, no rotation
            v0, v1, v2 = ax[0], ax[1], ax[2]
            w0 = w1 = w2 = 0.0
        for e in range(tr_ptr[j], tr_ptr[j + 1]):
            c = col[tr_cmd[e]]
            if c >= 0:
                k = tr_coef[e]
                Jp[0, c] += k * v0
                Jp[1, c] += k * v1
                Jp[2, c] += k * v2
                Jr[0, c] += k * w0
                Jr[1, c] += k * w1
                Jr[2, c] += k * w2


@njit
def arm_pose_step_kernel(tree_i: np.ndarray, tree_f: np.ndarray, task_i: np.ndarray, task_f: np.ndarray,
                         command: np.ndarray, target: np.ndarray, mode: int, goal: np.ndarray, dt: float,
                         active: np.ndarray, out: np.ndarray) -> int:   # pragma: no cover (compiled)
    """One control step of :meth:`handsyn.robots.arm_qp.ArmPoseIK.step` (see the module docstring).

    ``command`` (n_cmd,) rad (not changed), ``target`` (3,) m, ``mode`` MODE_POSITION / MODE_FRAME (``goal`` (3, 3)
    the palm frame's target) / MODE_AXIS (``goal[0]`` (3,) the finger axis' target), ``active`` (n,) the QP's
    warm start (updated). ``out`` (2 n + 5,) receives posture (n), mean velocity (n), position error m,
    orientation error deg (NaN in MODE_POSITION), at position limit, at velocity limit (1.0 / 0.0), QP
    iterations. Returns STEP_OK, or STEP_FAILED (a non-finite input, ``dt`` outside (0, substeps / nu], or a QP
    that did not solve: nothing written, the caller takes the reference path).
    """
    nc, n, subs, max_iter = task_i[0], task_i[1], task_i[2], task_i[3]
    arm_idx = task_i[4:4 + n]
    col = task_i[4 + n:4 + n + nc]
    closing, wo, lam, kp = task_f[0], task_f[1], task_f[2], task_f[3]
    max_speed, max_rot, nu = task_f[4], task_f[5], task_f[6]
    rb = task_f[7:16]
    posture, lower = task_f[16:16 + n], task_f[16 + n:16 + 2 * n]
    upper, vmax = task_f[16 + 2 * n:16 + 3 * n], task_f[16 + 3 * n:16 + 4 * n]
    if not (dt > 0.0 and nu * dt / subs <= 1.0):
        return STEP_FAILED
    for k in range(nc):
        if not np.isfinite(command[k]):
            return STEP_FAILED
    for r in range(3):
        if not np.isfinite(target[r]):
            return STEP_FAILED
    if mode != MODE_POSITION:
        for r in range(goal.shape[0]):
            for c in range(3):
                if not np.isfinite(goal[r, c]):
                    return STEP_FAILED
    nb, nj = tree_i[0], tree_i[1]
    # the workspace: one allocation of each kind per call
    fw = np.empty(nc + 16 * n + 2 * n * n + 30 + 16 * nb + 6 * nj)
    a0 = 0
    cmd = fw[a0:a0 + nc]
    a0 += nc
    q0, f, lo, hi = fw[a0:a0 + n], fw[a0 + n:a0 + 2 * n], fw[a0 + 2 * n:a0 + 3 * n], fw[a0 + 3 * n:a0 + 4 * n]
    v, bq, yq = fw[a0 + 4 * n:a0 + 5 * n], fw[a0 + 5 * n:a0 + 6 * n], fw[a0 + 6 * n:a0 + 7 * n]
    a0 += 7 * n
    Jp = fw[a0:a0 + 3 * n].reshape((3, n))
    Jr = fw[a0 + 3 * n:a0 + 6 * n].reshape((3, n))
    JrW = fw[a0 + 6 * n:a0 + 9 * n].reshape((3, n))
    a0 += 9 * n
    H, Lq = fw[a0:a0 + n * n].reshape((n, n)), fw[a0 + n * n:a0 + 2 * n * n].reshape((n, n))
    a0 += 2 * n * n
    p, vp, w, Ww = fw[a0:a0 + 3], fw[a0 + 3:a0 + 6], fw[a0 + 6:a0 + 9], fw[a0 + 9:a0 + 12]
    R, W = fw[a0 + 12:a0 + 21].reshape((3, 3)), fw[a0 + 21:a0 + 30].reshape((3, 3))
    a0 += 30
    xpos, xquat = fw[a0:a0 + 3 * nb].reshape((nb, 3)), fw[a0 + 3 * nb:a0 + 7 * nb].reshape((nb, 4))
    xmat = fw[a0 + 7 * nb:a0 + 16 * nb].reshape((nb, 3, 3))
    a0 += 16 * nb
    xanchor, xaxis = fw[a0:a0 + 3 * nj].reshape((nj, 3)), fw[a0 + 3 * nj:a0 + 6 * nj].reshape((nj, 3))
    free = np.empty(n, dtype=np.int64)
    for k in range(nc):
        cmd[k] = command[k]
    for c in range(n):
        q0[c] = cmd[arm_idx[c]]
    h = dt / subs
    iters = 0
    at_vel = False
    wo2 = wo * wo
    for _ in range(subs):
        _palm(tree_i, tree_f, col, rb, cmd, p, R, Jp, Jr, True, xpos, xquat, xmat, xanchor, xaxis)
        sp = 0.0
        for r in range(3):
            vp[r] = closing * (target[r] - p[r]) / h
            sp += vp[r] * vp[r]
        sp = np.sqrt(sp)
        if sp > max_speed:
            for r in range(3):
                vp[r] *= max_speed / sp
        for a in range(n):
            s = 0.0
            for r in range(3):
                s += Jp[r, a] * vp[r]
            f[a] = -s
            for c in range(a + 1):
                s = 0.0
                for r in range(3):
                    s += Jp[r, a] * Jp[r, c]
                H[a, c] = s
        if mode != MODE_POSITION:
            if mode == MODE_FRAME:
                rotation_error_kernel(goal, R, w)
                for r in range(3):
                    for c in range(3):
                        W[r, c] = 1.0 if r == c else 0.0
            else:
                y0, y1, y2 = R[0, 1], R[1, 1], R[2, 1]
                a0, a1, a2 = goal[0, 0], goal[0, 1], goal[0, 2]
                c0, c1, c2 = y1 * a2 - y2 * a1, y2 * a0 - y0 * a2, y0 * a1 - y1 * a0
                s = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
                ang = np.arctan2(s, y0 * a0 + y1 * a1 + y2 * a2)
                if s > 1e-9:
                    w[0], w[1], w[2] = c0 / s * ang, c1 / s * ang, c2 / s * ang
                else:
                    w[0] = w[1] = w[2] = 0.0
                yy = (y0, y1, y2)
                for r in range(3):
                    for c in range(3):
                        W[r, c] = (1.0 if r == c else 0.0) - yy[r] * yy[c]
            sw = 0.0
            for r in range(3):
                w[r] = closing * w[r] / h
                sw += w[r] * w[r]
            sw = np.sqrt(sw)
            if sw > max_rot:
                for r in range(3):
                    w[r] *= max_rot / sw
            for r in range(3):
                s = 0.0
                for k in range(3):
                    s += W[r, k] * w[k]
                Ww[r] = s
                for a in range(n):
                    s = 0.0
                    for k in range(3):
                        s += W[r, k] * Jr[k, a]
                    JrW[r, a] = s
            for a in range(n):
                s = 0.0
                for r in range(3):
                    s += JrW[r, a] * Ww[r]
                f[a] -= wo2 * s
                for c in range(a + 1):
                    s = 0.0
                    for r in range(3):
                        s += JrW[r, a] * JrW[r, c]
                    H[a, c] += wo2 * s
        for a in range(n):
            H[a, a] += lam
            for c in range(a):
                H[c, a] = H[a, c]
            q = cmd[arm_idx[a]]
            f[a] -= lam * kp * (posture[a] - q)
            lo_a = max(-vmax[a], nu * (lower[a] - q))
            hi_a = min(vmax[a], nu * (upper[a] - q))
            lo[a] = lo_a
            hi[a] = max(hi_a, lo_a)
        it, st = _box_qp(H, f, lo, hi, active, v, max_iter, free, Lq, bq, yq)
        iters += it
        if st != QP_OK:
            active[:] = 0
            return STEP_FAILED
        for a in range(n):
            va = min(max(v[a], lo[a]), hi[a])
            if abs(va) >= vmax[a] * (1 - 1e-6):
                at_vel = True
            k = arm_idx[a]
            cmd[k] = min(max(cmd[k] + va * h, lower[a]), upper[a])
    _palm(tree_i, tree_f, col, rb, cmd, p, R, Jp, Jr, False, xpos, xquat, xmat, xanchor, xaxis)
    e = 0.0
    for r in range(3):
        e += (target[r] - p[r]) ** 2
    at_pos = False
    for a in range(n):
        qa = cmd[arm_idx[a]]
        out[a] = qa
        out[n + a] = (qa - q0[a]) / dt
        if qa - lower[a] < 0.01 or upper[a] - qa < 0.01:
            at_pos = True
    out[2 * n] = np.sqrt(e)
    if mode == MODE_FRAME:
        rotation_error_kernel(goal, R, w)
        out[2 * n + 1] = np.degrees(np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]))
    elif mode == MODE_AXIS:
        a0, a1, a2 = goal[0, 0], goal[0, 1], goal[0, 2]
        na = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        cth = (R[0, 1] * a0 + R[1, 1] * a1 + R[2, 1] * a2) / na
        out[2 * n + 1] = np.degrees(np.arccos(min(max(cth, -1.0), 1.0)))
    else:
        out[2 * n + 1] = np.nan
    out[2 * n + 2] = 1.0 if at_pos else 0.0
    out[2 * n + 3] = 1.0 if at_vel else 0.0
    out[2 * n + 4] = iters
    return STEP_OK
