"""Compiled fingertip-vector retargeting: forward kinematics, point Jacobians and the whole per-frame solve.

The NumPy + MuJoCo reference is :class:`handsyn.robots.mapping.VectorRetargeting` with ``jit=False`` (MuJoCo's
``mj_kinematics`` and an analytic Jacobian in NumPy, a Python Levenberg-Marquardt loop). Here the same computation
runs in one compiled call per frame (:func:`vector_map_kernel`): the human palm frame and target vectors, then
projected Levenberg-Marquardt with kinematics evaluated on a :class:`handsyn.robots.kinematic_tree.KinematicTree`
exactly as ``mj_kinematics`` does. ``tests/test_vector_kernels.py`` compares the kinematics with MuJoCo and the solve
with the reference on every frame of the bundled video.
"""
from __future__ import annotations

import math

import numpy as np

from handsyn.jit import njit

__all__ = ["tree_fk", "tree_points", "human_vectors_kernel", "vector_solve_kernel", "vector_map_kernel", "pack_task",
           "STATUS_OK", "STATUS_DEGENERATE", "STATUS_SINGULAR"]

STATUS_OK = 0
STATUS_DEGENERATE = 1      # landmarks give no palm frame (non-finite target vectors)
STATUS_SINGULAR = 2        # the damped normal equations are not positive definite

_HINGE = 3                 # mujoco.mjtJoint.mjJNT_HINGE (kinematic_tree.HINGE)


@njit
def tree_fk(parent: np.ndarray, body_pose: np.ndarray, jnt_start: np.ndarray, jnt_type: np.ndarray,
            jnt_geom: np.ndarray, tr_ptr: np.ndarray, tr_cmd: np.ndarray, tr_coef: np.ndarray, cmd: np.ndarray,
            xpos: np.ndarray, xquat: np.ndarray, xmat: np.ndarray, xanchor: np.ndarray, xaxis: np.ndarray) -> None:
    """World poses of the tree's bodies at command ``cmd`` (n_cmd,), computed as MuJoCo's ``mj_kinematics`` does.

    Fills xpos (n_bodies, 3), xquat (n_bodies, 4), xmat (n_bodies, 3, 3), and the joints' world anchors and axes
    xanchor, xaxis (n_joints, 3). Tree arrays as in :class:`~handsyn.robots.kinematic_tree.KinematicTree`.
    Allocation-free: scalars only (it runs once per residual evaluation).
    """
    for i in range(parent.size):
        p = parent[i]
        bp = body_pose[i]
        if p >= 0:          # fixed offset from the parent: pos = xpos_p + xmat_p @ body_pos, quat = xquat_p * body_quat
            px = xpos[p, 0] + xmat[p, 0, 0] * bp[0] + xmat[p, 0, 1] * bp[1] + xmat[p, 0, 2] * bp[2]
            py = xpos[p, 1] + xmat[p, 1, 0] * bp[0] + xmat[p, 1, 1] * bp[1] + xmat[p, 1, 2] * bp[2]
            pz = xpos[p, 2] + xmat[p, 2, 0] * bp[0] + xmat[p, 2, 1] * bp[1] + xmat[p, 2, 2] * bp[2]
            a0, a1, a2, a3 = xquat[p, 0], xquat[p, 1], xquat[p, 2], xquat[p, 3]
            b0, b1, b2, b3 = bp[3], bp[4], bp[5], bp[6]
            w = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3
            x = a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2
            y = a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1
            z = a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0
        else:               # child of the world
            px, py, pz = bp[0], bp[1], bp[2]
            w, x, y, z = bp[3], bp[4], bp[5], bp[6]
        for j in range(jnt_start[i], jnt_start[i + 1]):
            g = jnt_geom[j]
            # rotation matrix of the running quaternion (mju_quat2Mat; mju_rotVecQuat assumes it is unit)
            ww, wx, wy, wz = w * w, w * x, w * y, w * z
            xx, xy, xz, yy, yz, zz = x * x, x * y, x * z, y * y, y * z, z * z
            r00, r01, r02 = ww + xx - yy - zz, 2.0 * (xy - wz), 2.0 * (xz + wy)
            r10, r11, r12 = 2.0 * (xy + wz), ww - xx + yy - zz, 2.0 * (yz - wx)
            r20, r21, r22 = 2.0 * (xz - wy), 2.0 * (yz + wx), ww - xx - yy + zz
            ox, oy, oz = g[3], g[4], g[5]
            xanchor[j, 0] = r00 * ox + r01 * oy + r02 * oz + px
            xanchor[j, 1] = r10 * ox + r11 * oy + r12 * oz + py
            xanchor[j, 2] = r20 * ox + r21 * oy + r22 * oz + pz
            xaxis[j, 0] = r00 * g[0] + r01 * g[1] + r02 * g[2]
            xaxis[j, 1] = r10 * g[0] + r11 * g[1] + r12 * g[2]
            xaxis[j, 2] = r20 * g[0] + r21 * g[1] + r22 * g[2]
            angle = g[6]
            for k in range(tr_ptr[j], tr_ptr[j + 1]):
                angle += tr_coef[k] * cmd[tr_cmd[k]]
            if jnt_type[j] == _HINGE:
                s = math.sin(0.5 * angle)
                c0, c1, c2, c3 = math.cos(0.5 * angle), g[0] * s, g[1] * s, g[2] * s
                w, x, y, z = (w * c0 - x * c1 - y * c2 - z * c3, w * c1 + x * c0 + y * c3 - z * c2,
                              w * c2 - x * c3 + y * c0 + z * c1, w * c3 + x * c2 - y * c1 + z * c0)
                px, py, pz = xanchor[j, 0], xanchor[j, 1], xanchor[j, 2]
                if ox != 0.0 or oy != 0.0 or oz != 0.0:   # rotation about the anchor, not the body origin
                    ww, wx, wy, wz = w * w, w * x, w * y, w * z
                    xx, xy, xz, yy, yz, zz = x * x, x * y, x * z, y * y, y * z, z * z
                    px -= (ww + xx - yy - zz) * ox + 2.0 * (xy - wz) * oy + 2.0 * (xz + wy) * oz
                    py -= 2.0 * (xy + wz) * ox + (ww - xx + yy - zz) * oy + 2.0 * (yz - wx) * oz
                    pz -= 2.0 * (xz - wy) * ox + 2.0 * (yz + wx) * oy + (ww - xx - yy + zz) * oz
            else:                           # slide
                px += xaxis[j, 0] * angle
                py += xaxis[j, 1] * angle
                pz += xaxis[j, 2] * angle
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / norm, x / norm, y / norm, z / norm
        xquat[i, 0], xquat[i, 1], xquat[i, 2], xquat[i, 3] = w, x, y, z
        xpos[i, 0], xpos[i, 1], xpos[i, 2] = px, py, pz
        ww, wx, wy, wz = w * w, w * x, w * y, w * z
        xx, xy, xz, yy, yz, zz = x * x, x * y, x * z, y * y, y * z, z * z
        xmat[i, 0, 0], xmat[i, 0, 1], xmat[i, 0, 2] = ww + xx - yy - zz, 2.0 * (xy - wz), 2.0 * (xz + wy)
        xmat[i, 1, 0], xmat[i, 1, 1], xmat[i, 1, 2] = 2.0 * (xy + wz), ww - xx + yy - zz, 2.0 * (yz - wx)
        xmat[i, 2, 0], xmat[i, 2, 1], xmat[i, 2, 2] = 2.0 * (xz - wy), 2.0 * (yz + wx), ww - xx - yy + zz


@njit
def _points(pt_body: np.ndarray, pt_offset: np.ndarray, xpos: np.ndarray, xmat: np.ndarray,
            pts: np.ndarray) -> None:
    """World positions (n_points, 3) of the points fixed in the tree's bodies (a body of -1 is the world)."""
    for t in range(pt_body.size):
        b = pt_body[t]
        o = pt_offset[t]
        for r in range(3):
            if b >= 0:
                pts[t, r] = xpos[b, r] + xmat[b, r, 0] * o[0] + xmat[b, r, 1] * o[1] + xmat[b, r, 2] * o[2]
            else:
                pts[t, r] = o[r]


@njit
def _point_velocity(jtype: int, ax: np.ndarray, anchor: np.ndarray, pts: np.ndarray,
                    t: int) -> tuple[float, float, float]:
    """World velocity (3,) of point ``t`` per unit of one joint's motion: ``axis x (point - anchor)`` per radian
    for a hinge, the axis itself for a slide."""
    if jtype == _HINGE:
        d0 = pts[t, 0] - anchor[0]
        d1 = pts[t, 1] - anchor[1]
        d2 = pts[t, 2] - anchor[2]
        return ax[1] * d2 - ax[2] * d1, ax[2] * d0 - ax[0] * d2, ax[0] * d1 - ax[1] * d0
    return ax[0], ax[1], ax[2]


@njit
def _point_jacobians(jnt_type: np.ndarray, tr_ptr: np.ndarray, tr_cmd: np.ndarray, tr_coef: np.ndarray,
                     pt_ptr: np.ndarray, pt_jnt: np.ndarray, col: np.ndarray, pts: np.ndarray,
                     xanchor: np.ndarray, xaxis: np.ndarray, jac: np.ndarray) -> None:
    """d(point)/d(cmd) into jac (n_points, 3, n_cols): command ``k`` goes to column ``col[k]`` (-1: dropped).

    A hinge moves a point by ``axis x (point - anchor)`` per radian, a slide along its axis.
    """
    jac[:] = 0.0
    for t in range(pt_ptr.size - 1):
        for a in range(pt_ptr[t], pt_ptr[t + 1]):
            j = pt_jnt[a]
            v0, v1, v2 = _point_velocity(jnt_type[j], xaxis[j], xanchor[j], pts, t)
            for k in range(tr_ptr[j], tr_ptr[j + 1]):
                c = col[tr_cmd[k]]
                if c >= 0:
                    w = tr_coef[k]
                    jac[t, 0, c] += w * v0
                    jac[t, 1, c] += w * v1
                    jac[t, 2, c] += w * v2


@njit
def tree_points(parent: np.ndarray, body_pose: np.ndarray, jnt_start: np.ndarray, jnt_type: np.ndarray,
                jnt_geom: np.ndarray, tr_ptr: np.ndarray, tr_cmd: np.ndarray, tr_coef: np.ndarray,
                pt_body: np.ndarray, pt_offset: np.ndarray, pt_ptr: np.ndarray, pt_jnt: np.ndarray,
                cmd: np.ndarray, pts: np.ndarray, jac: np.ndarray) -> None:
    """World positions pts (n_points, 3) m of the tree's points at ``cmd`` and d(point)/d(cmd) jac
    (n_points, 3, n_cmd), the quantities of :meth:`handsyn.robots.RobotKinematics.tips`."""
    nb, nj = parent.size, jnt_type.size
    xpos, xquat, xmat = np.empty((nb, 3)), np.empty((nb, 4)), np.empty((nb, 3, 3))
    xanchor, xaxis = np.empty((nj, 3)), np.empty((nj, 3))
    tree_fk(parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, cmd,
            xpos, xquat, xmat, xanchor, xaxis)
    _points(pt_body, pt_offset, xpos, xmat, pts)
    col = np.arange(cmd.size)
    _point_jacobians(jnt_type, tr_ptr, tr_cmd, tr_coef, pt_ptr, pt_jnt, col, pts, xanchor, xaxis, jac)


@njit
def _residual(parent: np.ndarray, body_pose: np.ndarray, jnt_start: np.ndarray, jnt_type: np.ndarray,
              jnt_geom: np.ndarray, tr_ptr: np.ndarray, tr_cmd: np.ndarray, tr_coef: np.ndarray,
              pt_body: np.ndarray, pt_offset: np.ndarray, pt_ptr: np.ndarray, pt_jnt: np.ndarray,
              col: np.ndarray, origin: np.ndarray, frame: np.ndarray, target: np.ndarray, q: np.ndarray,
              xpos: np.ndarray, xquat: np.ndarray, xmat: np.ndarray, xanchor: np.ndarray, xaxis: np.ndarray,
              pts: np.ndarray, r: np.ndarray, J: np.ndarray) -> None:
    """Stacked residual r (3 n_points,) = palm-frame robot vectors - target, and its Jacobian, transposed:
    J (n_free, 3 n_points) (rows contiguous for J^T r and J^T J).

    J is the point Jacobian of :func:`_point_jacobians` expressed in the palm frame, rows the free commands.
    """
    tree_fk(parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, q,
            xpos, xquat, xmat, xanchor, xaxis)
    _points(pt_body, pt_offset, xpos, xmat, pts)
    J[:] = 0.0
    for t in range(pt_body.size):
        d0 = pts[t, 0] - origin[0]
        d1 = pts[t, 1] - origin[1]
        d2 = pts[t, 2] - origin[2]
        for c in range(3):
            r[3 * t + c] = d0 * frame[0, c] + d1 * frame[1, c] + d2 * frame[2, c] - target[t, c]
        for a in range(pt_ptr[t], pt_ptr[t + 1]):
            j = pt_jnt[a]
            v0, v1, v2 = _point_velocity(jnt_type[j], xaxis[j], xanchor[j], pts, t)
            u0 = frame[0, 0] * v0 + frame[1, 0] * v1 + frame[2, 0] * v2
            u1 = frame[0, 1] * v0 + frame[1, 1] * v1 + frame[2, 1] * v2
            u2 = frame[0, 2] * v0 + frame[1, 2] * v1 + frame[2, 2] * v2
            for k in range(tr_ptr[j], tr_ptr[j + 1]):
                f = col[tr_cmd[k]]
                if f >= 0:
                    w = tr_coef[k]
                    J[f, 3 * t] += w * u0
                    J[f, 3 * t + 1] += w * u1
                    J[f, 3 * t + 2] += w * u2


@njit
def _clamped_step(q: np.ndarray, step: np.ndarray, free_idx: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                  new: np.ndarray) -> float:
    """``new`` (n,) = ``q`` with the free joints moved by ``step`` (nf,) and clamped to their limits; returns the
    largest joint move (rad), the solves' convergence test."""
    moved = 0.0
    for k in range(q.size):
        new[k] = q[k]
    for a in range(free_idx.size):
        k = free_idx[a]
        v = min(max(q[k] + step[a], lower[k]), upper[k])
        new[k] = v
        moved = max(moved, abs(v - q[k]))
    return moved


@njit
def _solve_spd(H: np.ndarray, g: np.ndarray, act: np.ndarray, L: np.ndarray, first: np.ndarray,
               step: np.ndarray) -> bool:
    """step[act] = -H[act][:, act]^-1 g[act] by Cholesky (other entries 0); False when not positive definite.

    Envelope (skyline) Cholesky: row ``a`` of the factor is zero left of the row's first non-zero in H (``first``),
    so independent fingers (a block-diagonal H) cost their blocks only; the skipped terms are exact zeros, the
    result that of the dense factorisation.
    """
    n = act.size
    for a in range(n):
        f = a
        for b in range(a):
            if H[act[a], act[b]] != 0.0:
                f = b
                break
        first[a] = f
    for a in range(n):
        for b in range(first[a], a + 1):
            s = H[act[a], act[b]]
            for k in range(max(first[a], first[b]), b):
                s -= L[a, k] * L[b, k]
            if a == b:
                if not s > 0.0:
                    return False
                L[a, a] = math.sqrt(s)
            else:
                L[a, b] = s / L[b, b]
    sol = np.empty(n)           # L sol = -g, then L^T sol = sol
    for a in range(n):
        s = -g[act[a]]
        for k in range(first[a], a):
            s -= L[a, k] * sol[k]
        sol[a] = s / L[a, a]
    for a in range(n - 1, -1, -1):
        s = sol[a]
        for k in range(a + 1, n):
            if first[k] <= a:
                s -= L[k, a] * sol[k]
        sol[a] = s / L[a, a]
    step[:] = 0.0
    for a in range(n):
        step[act[a]] = sol[a]
    return True


@njit
def _lm_solve(target: np.ndarray, params: np.ndarray, iterations: int, origin: np.ndarray,
              frame: np.ndarray, parent: np.ndarray, body_pose: np.ndarray, jnt_start: np.ndarray,
              jnt_type: np.ndarray, jnt_geom: np.ndarray, tr_ptr: np.ndarray, tr_cmd: np.ndarray,
              tr_coef: np.ndarray, pt_body: np.ndarray, pt_offset: np.ndarray, pt_ptr: np.ndarray,
              pt_jnt: np.ndarray, free_idx: np.ndarray, col: np.ndarray, lower: np.ndarray,
              upper: np.ndarray, q: np.ndarray, info: np.ndarray) -> int:
    """Projected Levenberg-Marquardt from ``q`` (n_cmd,, updated in place) toward tip vectors ``target`` (n, 3).

    The step rule, damping schedule and stopping rule of the reference
    :meth:`~handsyn.robots.mapping.VectorRetargeting.solve_reference`. params = (regularization, tol, ftol,
    damping); ``col[k]`` is command ``k``'s position in ``free_idx`` (-1 when held). Writes info = (mean tip-vector
    error m, iterations, residual evaluations); returns a STATUS_* code (``q`` is left clipped to the limits when
    not OK).
    """
    lam, tol, ftol, mu = params[0], params[1], params[2], params[3]
    n, nf = q.size, free_idx.size
    npt, nj, nb = pt_body.size, jnt_type.size, parent.size
    m = 3 * npt
    for k in range(n):
        q[k] = min(max(q[k], lower[k]), upper[k])
    q_prev = q.copy()
    new = q.copy()
    xpos, xquat, xmat = np.empty((nb, 3)), np.empty((nb, 4)), np.empty((nb, 3, 3))
    xanchor, xaxis = np.empty((nj, 3)), np.empty((nj, 3))
    pts = np.empty((npt, 3))
    r, r_new = np.empty(m), np.empty(m)
    J, J_new = np.empty((nf, m)), np.empty((nf, m))
    g, H, L, step = np.empty(nf), np.empty((nf, nf)), np.empty((nf, nf)), np.empty(nf)
    act, first = np.empty(nf, dtype=np.int64), np.empty(nf, dtype=np.int64)
    touch = np.zeros((nf, npt), dtype=np.bool_)      # free command a moves tip t
    for t in range(npt):
        for a in range(pt_ptr[t], pt_ptr[t + 1]):
            j = pt_jnt[a]
            for k in range(tr_ptr[j], tr_ptr[j + 1]):
                if col[tr_cmd[k]] >= 0:
                    touch[col[tr_cmd[k]], t] = True
    _residual(parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, pt_body, pt_offset,
              pt_ptr, pt_jnt, col, origin, frame, target, q, xpos, xquat, xmat, xanchor, xaxis, pts, r, J)
    evaluations = 1
    done = 0
    cost = 0.0
    for i in range(m):
        cost += r[i] * r[i]
    status = STATUS_OK
    for _ in range(iterations):
        done += 1
        total = cost
        n_act = 0
        for a in range(nf):
            k = free_idx[a]
            dq = q[k] - q_prev[k]
            total += lam * dq * dq
            s = lam * dq
            for i in range(m):
                s += J[a, i] * r[i]
            g[a] = s
            if not ((q[k] <= lower[k] and s > 0.0) or (q[k] >= upper[k] and s < 0.0)):
                act[n_act] = a
                n_act += 1
        for a in range(nf):             # J^T J over the tips both commands move (fingers are independent)
            for b in range(a + 1):
                s = 0.0
                for t in range(npt):
                    if touch[a, t] and touch[b, t]:
                        i = 3 * t
                        s += J[a, i] * J[b, i] + J[a, i + 1] * J[b, i + 1] + J[a, i + 2] * J[b, i + 2]
                H[a, b] = s
                H[b, a] = s
            H[a, a] += lam + mu
        if not _solve_spd(H, g, act[:n_act], L, first, step):
            status = STATUS_SINGULAR
            break
        moved = _clamped_step(q, step, free_idx, lower, upper, new)
        _residual(parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, pt_body, pt_offset,
                  pt_ptr, pt_jnt, col, origin, frame, target, new, xpos, xquat, xmat, xanchor, xaxis, pts,
                  r_new, J_new)
        evaluations += 1
        plain = 0.0
        for i in range(m):
            plain += r_new[i] * r_new[i]
        cost_new = plain
        for a in range(nf):
            dn = new[free_idx[a]] - q_prev[free_idx[a]]
            cost_new += lam * dn * dn
        if cost_new < total:
            for k in range(n):
                q[k] = new[k]
            r, r_new = r_new, r
            J, J_new = J_new, J
            cost = plain
            mu = max(mu * 0.3, 1e-10)
            if moved < tol or total - cost_new < ftol * total:
                break
        else:
            mu *= 10.0
            if mu > 1e3:
                break
    err = 0.0
    for t in range(npt):
        err += math.sqrt(r[3 * t] ** 2 + r[3 * t + 1] ** 2 + r[3 * t + 2] ** 2)
    info[0] = err / npt
    info[1] = done
    info[2] = evaluations
    return status


@njit
def _palm_frame(o: np.ndarray, i: np.ndarray, m: np.ndarray, s: np.ndarray, out: np.ndarray) -> None:
    """:func:`handsyn.robots.kinematics.palm_frame` (columns x, y, z) into ``out`` (3, 3)."""
    y = m - o
    y /= math.sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2])
    a, b = i - o, s - o
    n0 = a[1] * b[2] - a[2] * b[1]
    n1 = a[2] * b[0] - a[0] * b[2]
    n2 = a[0] * b[1] - a[1] * b[0]
    d = n0 * y[0] + n1 * y[1] + n2 * y[2]
    z0, z1, z2 = n0 - d * y[0], n1 - d * y[1], n2 - d * y[2]
    nz = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
    z0, z1, z2 = z0 / nz, z1 / nz, z2 / nz
    out[0, 0] = y[1] * z2 - y[2] * z1
    out[1, 0] = y[2] * z0 - y[0] * z2
    out[2, 0] = y[0] * z1 - y[1] * z0
    out[0, 1], out[1, 1], out[2, 1] = y[0], y[1], y[2]
    out[0, 2], out[1, 2], out[2, 2] = z0, z1, z2


@njit
def human_vectors_kernel(lm: np.ndarray, mirror: float, hidx: np.ndarray, scaling: float,
                         target: np.ndarray) -> bool:
    """:meth:`~handsyn.robots.mapping.VectorRetargeting.human_vectors` into target (n_tips, 3); False when not finite.

    ``lm`` (21, 3) m, x multiplied by ``mirror`` (+-1); hidx = (index, middle, side, tip landmarks...).
    """
    pts = np.empty((hidx.size + 1, 3))
    for r in range(3):
        pts[0, r] = lm[0, r]
    for a in range(hidx.size):
        for r in range(3):
            pts[a + 1, r] = lm[hidx[a], r]
    for a in range(hidx.size + 1):
        pts[a, 0] *= mirror
    R = np.empty((3, 3))
    _palm_frame(pts[0], pts[1], pts[2], pts[3], R)
    ok = True
    for t in range(hidx.size - 3):
        d0 = pts[t + 4, 0] - pts[0, 0]
        d1 = pts[t + 4, 1] - pts[0, 1]
        d2 = pts[t + 4, 2] - pts[0, 2]
        for c in range(3):
            v = scaling * (d0 * R[0, c] + d1 * R[1, c] + d2 * R[2, c])
            target[t, c] = v
            ok = ok and math.isfinite(v)
    return ok


# The per-frame kernels take the tree and the task packed into two arrays each: every array argument of a compiled
# call costs ~0.25 us to unbox, and the unpacked call had 26 of them.

@njit
def _unpack_tree(ti: np.ndarray, tf: np.ndarray) -> tuple:
    """Views of :meth:`KinematicTree.packed` arrays, in :meth:`KinematicTree.arrays` order."""
    nb, nj, npt, nnz, npj = ti[0], ti[1], ti[2], ti[3], ti[4]
    a = 5
    parent = ti[a:a + nb]
    a += nb
    jnt_start = ti[a:a + nb + 1]
    a += nb + 1
    jnt_type = ti[a:a + nj]
    a += nj
    tr_ptr = ti[a:a + nj + 1]
    a += nj + 1
    tr_cmd = ti[a:a + nnz]
    a += nnz
    pt_body = ti[a:a + npt]
    a += npt
    pt_ptr = ti[a:a + npt + 1]
    a += npt + 1
    pt_jnt = ti[a:a + npj]
    body_pose = tf[:7 * nb].reshape((nb, 7))
    b = 7 * nb
    jnt_geom = tf[b:b + 7 * nj].reshape((nj, 7))
    b += 7 * nj
    tr_coef = tf[b:b + nnz]
    b += nnz
    pt_offset = tf[b:b + 3 * npt].reshape((npt, 3))
    return (parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, pt_body, pt_offset,
            pt_ptr, pt_jnt)


def pack_task(free_idx: np.ndarray, hidx: np.ndarray, scaling: float, params: np.ndarray, origin: np.ndarray,
              frame: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The retargeting task as (ints, reals) for :func:`vector_map_kernel` / :func:`vector_solve_kernel`.

    ints = (n_cmd, n_free, n_hidx, free_idx, col, hidx) with ``col[k]`` command ``k``'s column among the free ones
    (-1: held); reals = (scaling, regularization, tol, ftol, damping, origin (3), palm frame (3, 3) row-major,
    lower (n_cmd), upper (n_cmd)). ``params`` = (regularization, tol, ftol, damping): reals[1:5].
    """
    n = lower.size
    col = np.full(n, -1, dtype=np.int64)
    col[free_idx] = np.arange(free_idx.size)
    ints = np.concatenate([[n, free_idx.size, hidx.size], free_idx, col, hidx]).astype(np.int64)
    reals = np.concatenate([[scaling], params, origin, np.asarray(frame).ravel(), lower, upper]).astype(float)
    return ints, reals


@njit
def _unpack_task(ki: np.ndarray, kf: np.ndarray) -> tuple:
    n, nf, nh = ki[0], ki[1], ki[2]
    free_idx = ki[3:3 + nf]
    col = ki[3 + nf:3 + nf + n]
    hidx = ki[3 + nf + n:3 + nf + n + nh]
    return (free_idx, col, hidx, kf[0], kf[1:5], kf[5:8], kf[8:17].reshape((3, 3)), kf[17:17 + n],
            kf[17 + n:17 + 2 * n])


@njit
def vector_solve_kernel(target: np.ndarray, iterations: int, tree_i: np.ndarray, tree_f: np.ndarray,
                        task_i: np.ndarray, task_f: np.ndarray, q: np.ndarray, info: np.ndarray) -> int:
    """:meth:`~handsyn.robots.mapping.VectorRetargeting.solve`: projected Levenberg-Marquardt from ``q`` (n_cmd,,
    updated in place) toward tip vectors ``target`` (n_tips, 3) m, on a packed tree (:meth:`KinematicTree.packed`)
    and task (:func:`pack_task`); see :func:`_lm_solve` for ``info`` and the returned status."""
    free_idx, col, hidx, scaling, params, origin, frame, lower, upper = _unpack_task(task_i, task_f)
    (parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, pt_body, pt_offset, pt_ptr,
     pt_jnt) = _unpack_tree(tree_i, tree_f)
    return _lm_solve(target, params, iterations, origin, frame, parent, body_pose, jnt_start, jnt_type, jnt_geom,
                     tr_ptr, tr_cmd, tr_coef, pt_body, pt_offset, pt_ptr, pt_jnt, free_idx, col, lower, upper, q,
                     info)


@njit
def vector_map_kernel(lm: np.ndarray, mirror: float, iterations: int, tree_i: np.ndarray, tree_f: np.ndarray,
                      task_i: np.ndarray, task_f: np.ndarray, q: np.ndarray, info: np.ndarray) -> int:
    """One frame of :meth:`~handsyn.robots.mapping.VectorRetargeting.map`: landmarks (21, 3) m -> ``q`` in place.

    Human target vectors (:func:`human_vectors_kernel`, x times ``mirror``), then :func:`vector_solve_kernel`
    warm-started at ``q``. Returns STATUS_DEGENERATE (``q`` untouched) when the landmarks give no palm frame.
    """
    free_idx, col, hidx, scaling, params, origin, frame, lower, upper = _unpack_task(task_i, task_f)
    target = np.empty((hidx.size - 3, 3))
    if not human_vectors_kernel(lm, mirror, hidx, scaling, target):
        return STATUS_DEGENERATE
    (parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, pt_body, pt_offset, pt_ptr,
     pt_jnt) = _unpack_tree(tree_i, tree_f)
    return _lm_solve(target, params, iterations, origin, frame, parent, body_pose, jnt_start, jnt_type, jnt_geom,
                     tr_ptr, tr_cmd, tr_coef, pt_body, pt_offset, pt_ptr, pt_jnt, free_idx, col, lower, upper, q,
                     info)
