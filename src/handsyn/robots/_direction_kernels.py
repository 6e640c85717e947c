"""Compiled fingertip-direction retargeting: the person's digit directions and the whole per-frame solve.

The NumPy + MuJoCo reference is :class:`handsyn.robots.mapping.DirectionRetargeting` with ``jit=False``
(:meth:`~handsyn.robots.mapping.DirectionRetargeting.solve_reference`, a Python Levenberg-Marquardt loop on
MuJoCo's ``mj_kinematics``). Here one compiled call per frame (:func:`direction_map_kernel`) computes the person's
MCP->tip unit directions in their palm frame (as :meth:`handsyn.robots.mimicry.RobotFingerDirections.person` does)
and solves::

    min_q  sum_d |u_d(q) - p_d|^2 + lambda |q - q_prior|^2 + mu |q - q_prev|^2      s.t. lower <= q <= upper

with ``u_d(q)`` the robot digit's base->tip unit vector in its palm frame (the mimicry measure's robot side),
evaluated on a :class:`handsyn.robots.kinematic_tree.KinematicTree` by :func:`~handsyn.robots._vector_kernels.tree_fk`.
``|u - p|^2 = 2 - 2 cos``: the solve maximises the mimicry cosine, held near the joint mapping's command
(``q_prior``) and the previous frame's (``q_prev``). Tree points: 0-3 the palm (wrist, index, middle, side), then
per digit its base and tip. ``tests/test_direction_kernels.py`` compares kernel and reference on real frames.
"""
from __future__ import annotations

import math

import numpy as np

from handsyn.jit import njit
from handsyn.robots._vector_kernels import (STATUS_DEGENERATE, STATUS_OK, STATUS_SINGULAR, _clamped_step,
                                            _palm_frame, _point_velocity, _points, _solve_spd, _unpack_tree,
                                            tree_fk)

__all__ = ["person_directions_kernel", "joint_prior_kernel", "direction_solve_kernel", "direction_map_kernel",
           "pack_direction_task",
           "STATUS_OK", "STATUS_DEGENERATE", "STATUS_SINGULAR"]


@njit
def person_directions_kernel(lm: np.ndarray, mirror: float, side: int, h_tips: np.ndarray, h_bases: np.ndarray,
                             avg: np.ndarray, out: np.ndarray) -> bool:
    """The person's unit directions (n_digits, 3) into ``out``; False when they are not finite.

    ``lm`` (21, 3) m, x times ``mirror`` (+-1); palm frame from landmarks 0, 5, 9 and ``side``; per human digit
    ``h`` the unit vector ``lm[h_tips[h]] - lm[h_bases[h]]`` in that frame; robot digit ``d`` takes the normalised
    ``avg[d] @`` of them (:meth:`handsyn.robots.mimicry.RobotFingerDirections.person`).
    """
    o, i, m, s = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    for r in range(3):
        f = mirror if r == 0 else 1.0
        o[r], i[r], m[r], s[r] = lm[0, r] * f, lm[5, r] * f, lm[9, r] * f, lm[side, r] * f
    R = np.empty((3, 3))
    _palm_frame(o, i, m, s, R)
    nh = h_tips.size
    hd = np.empty((nh, 3))
    for h in range(nh):
        d0 = (lm[h_tips[h], 0] - lm[h_bases[h], 0]) * mirror
        d1 = lm[h_tips[h], 1] - lm[h_bases[h], 1]
        d2 = lm[h_tips[h], 2] - lm[h_bases[h], 2]
        n = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        for c in range(3):
            hd[h, c] = (d0 * R[0, c] + d1 * R[1, c] + d2 * R[2, c]) / n
    ok = True
    for d in range(avg.shape[0]):
        v0, v1, v2 = 0.0, 0.0, 0.0
        for h in range(nh):
            w = avg[d, h]
            v0 += w * hd[h, 0]
            v1 += w * hd[h, 1]
            v2 += w * hd[h, 2]
        n = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        out[d, 0], out[d, 1], out[d, 2] = v0 / n, v1 / n, v2 / n
        ok = ok and math.isfinite(out[d, 0]) and math.isfinite(out[d, 1]) and math.isfinite(out[d, 2])
    return ok


@njit
def _direction_residual(parent: np.ndarray, body_pose: np.ndarray, jnt_start: np.ndarray, jnt_type: np.ndarray,
                        jnt_geom: np.ndarray, tr_ptr: np.ndarray, tr_cmd: np.ndarray, tr_coef: np.ndarray,
                        pt_body: np.ndarray, pt_offset: np.ndarray, pt_ptr: np.ndarray, pt_jnt: np.ndarray,
                        col: np.ndarray, frame: np.ndarray, person: np.ndarray, q: np.ndarray, xpos: np.ndarray,
                        xquat: np.ndarray, xmat: np.ndarray, xanchor: np.ndarray, xaxis: np.ndarray,
                        pts: np.ndarray, jp: np.ndarray, u: np.ndarray, r: np.ndarray, J: np.ndarray) -> None:
    """Residual r (3 n_digits,) = robot unit directions u (n_digits, 3) - person, in the palm ``frame``, and its
    Jacobian transposed, J (n_free, 3 n_digits).

    With ``v = frame^T (tip - base)``: ``du/dq = (I - u u^T) / |v| frame^T d(tip - base)/dq``; ``jp`` (3, n_free)
    is scratch for d(tip - base)/dq in the world frame.
    """
    tree_fk(parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, q,
            xpos, xquat, xmat, xanchor, xaxis)
    _points(pt_body, pt_offset, xpos, xmat, pts)
    nd = person.shape[0]
    nf = J.shape[0]
    for a in range(nf):
        for i in range(3 * nd):
            J[a, i] = 0.0
    for d in range(nd):
        b, t = 4 + 2 * d, 5 + 2 * d
        w0, w1, w2 = pts[t, 0] - pts[b, 0], pts[t, 1] - pts[b, 1], pts[t, 2] - pts[b, 2]
        v0 = w0 * frame[0, 0] + w1 * frame[1, 0] + w2 * frame[2, 0]
        v1 = w0 * frame[0, 1] + w1 * frame[1, 1] + w2 * frame[2, 1]
        v2 = w0 * frame[0, 2] + w1 * frame[1, 2] + w2 * frame[2, 2]
        nv = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        u0, u1, u2 = v0 / nv, v1 / nv, v2 / nv
        u[d, 0], u[d, 1], u[d, 2] = u0, u1, u2
        r[3 * d] = u0 - person[d, 0]
        r[3 * d + 1] = u1 - person[d, 1]
        r[3 * d + 2] = u2 - person[d, 2]
        jp[:, :] = 0.0
        touched = False
        for p, sign in ((t, 1.0), (b, -1.0)):        # d(tip)/dq - d(base)/dq, world frame
            for a in range(pt_ptr[p], pt_ptr[p + 1]):
                j = pt_jnt[a]
                e0, e1, e2 = _point_velocity(jnt_type[j], xaxis[j], xanchor[j], pts, p)
                for k in range(tr_ptr[j], tr_ptr[j + 1]):
                    f = col[tr_cmd[k]]
                    if f >= 0:
                        c = sign * tr_coef[k]
                        jp[0, f] += c * e0
                        jp[1, f] += c * e1
                        jp[2, f] += c * e2
                        touched = True
        if not touched:
            continue
        for f in range(nf):
            e0, e1, e2 = jp[0, f], jp[1, f], jp[2, f]
            if e0 == 0.0 and e1 == 0.0 and e2 == 0.0:
                continue
            g0 = e0 * frame[0, 0] + e1 * frame[1, 0] + e2 * frame[2, 0]
            g1 = e0 * frame[0, 1] + e1 * frame[1, 1] + e2 * frame[2, 1]
            g2 = e0 * frame[0, 2] + e1 * frame[1, 2] + e2 * frame[2, 2]
            ug = u0 * g0 + u1 * g1 + u2 * g2
            J[f, 3 * d] = (g0 - u0 * ug) / nv
            J[f, 3 * d + 1] = (g1 - u1 * ug) / nv
            J[f, 3 * d + 2] = (g2 - u2 * ug) / nv


def pack_direction_task(free_idx: np.ndarray, side: int, h_tips: np.ndarray, h_bases: np.ndarray, avg: np.ndarray,
                        params: np.ndarray, lower: np.ndarray, upper: np.ndarray, weights: np.ndarray,
                        human_reference: np.ndarray, gain: np.ndarray, mapped: np.ndarray,
                        reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The direction task as (ints, reals) for :func:`direction_map_kernel` / :func:`direction_solve_kernel`.

    ints = (n_cmd, n_free, n_digits, n_human, side, n_angles, free_idx, col, h_tips, h_bases) with ``col[k]``
    command ``k``'s column among the free ones (-1: held at the prior); reals = (regularization, smoothness, tol,
    ftol, damping, lower (n_cmd), upper (n_cmd), avg (n_digits, n_human), then the joint mapping that gives the
    prior (:meth:`handsyn.robots.JointMapping.map_angles`): weights (n_cmd, n_angles) per deg, human_reference
    (n_cmd) deg, gain (n_cmd) rad/deg, mapped (n_cmd) 0/1, reference (n_cmd) rad), each row-major.
    ``params`` = reals[0:5].
    """
    n = lower.size
    col = np.full(n, -1, dtype=np.int64)
    col[free_idx] = np.arange(free_idx.size)
    avg = np.asarray(avg, dtype=float)
    weights = np.asarray(weights, dtype=float).reshape(n, -1)
    ints = np.concatenate([[n, free_idx.size, avg.shape[0], avg.shape[1], side, weights.shape[1]], free_idx, col,
                           h_tips, h_bases]).astype(np.int64)
    reals = np.concatenate([params, lower, upper, avg.ravel(), weights.ravel(), human_reference, gain,
                            np.asarray(mapped, dtype=float), reference]).astype(float)
    return ints, reals


@njit
def _unpack_direction_task(ki: np.ndarray, kf: np.ndarray) -> tuple:
    n, nf, nd, nh, side = ki[0], ki[1], ki[2], ki[3], ki[4]
    a = 6
    free_idx = ki[a:a + nf]
    a += nf
    col = ki[a:a + n]
    a += n
    h_tips = ki[a:a + nh]
    a += nh
    h_bases = ki[a:a + nh]
    return (free_idx, col, side, h_tips, h_bases, kf[0:5], kf[5:5 + n], kf[5 + n:5 + 2 * n],
            kf[5 + 2 * n:5 + 2 * n + nd * nh].reshape((nd, nh)))


@njit
def _unpack_prior(ki: np.ndarray, kf: np.ndarray) -> tuple:
    """The joint mapping's arrays of a packed task: weights (n, n_angles), human_reference, gain, mapped, reference."""
    n, nd, nh, na = ki[0], ki[2], ki[3], ki[5]
    b = 5 + 2 * n + nd * nh
    weights = kf[b:b + n * na].reshape((n, na))
    b += n * na
    return weights, kf[b:b + n], kf[b + n:b + 2 * n], kf[b + 2 * n:b + 3 * n], kf[b + 3 * n:b + 4 * n]


@njit
def joint_prior_kernel(angles: np.ndarray, task_i: np.ndarray, task_f: np.ndarray, prior: np.ndarray) -> None:
    """:meth:`handsyn.robots.JointMapping.map_angles` of ``angles`` (n_angles,) deg into ``prior`` (n_cmd,) rad."""
    weights, href, gain, mapped, reference = _unpack_prior(task_i, task_f)
    for j in range(prior.size):
        if mapped[j] != 0.0:
            s = 0.0
            for k in range(angles.size):
                s += angles[k] * weights[j, k]
            prior[j] = reference[j] + gain[j] * (s - href[j])
        else:
            prior[j] = reference[j]


@njit
def _full_cost(r: np.ndarray, q: np.ndarray, qp: np.ndarray, q_prev: np.ndarray, free_idx: np.ndarray, lam: float,
               smooth: float) -> float:
    """``|r|^2 + lam |q - qp|^2 + smooth |q - q_prev|^2`` over the free joints: the solve's objective."""
    cost = 0.0
    for i in range(r.size):
        cost += r[i] * r[i]
    for a in range(free_idx.size):
        k = free_idx[a]
        cost += lam * (q[k] - qp[k]) ** 2 + smooth * (q[k] - q_prev[k]) ** 2
    return cost


@njit
def direction_solve_kernel(person: np.ndarray, prior: np.ndarray, iterations: int, tree_i: np.ndarray,
                           tree_f: np.ndarray, task_i: np.ndarray, task_f: np.ndarray, q: np.ndarray,
                           info: np.ndarray) -> int:
    """Projected Levenberg-Marquardt toward the person's unit directions ``person`` (n_digits, 3).

    ``prior`` (n_cmd,) is the joint mapping's command (clipped to the limits here; held joints take it);
    ``q`` (n_cmd,) is the previous frame's command on entry (warm start and the smoothness anchor) and the result
    on return. The step rule, damping schedule and stopping rule of
    :meth:`~handsyn.robots.mapping.DirectionRetargeting.solve_reference`, which also starts from the prior when
    that costs less than the warm start. Writes info = (mean cosine over the
    digits, iterations, residual evaluations); returns a STATUS_* code.
    """
    free_idx, col, side, h_tips, h_bases, params, lower, upper, avg = _unpack_direction_task(task_i, task_f)
    (parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, pt_body, pt_offset, pt_ptr,
     pt_jnt) = _unpack_tree(tree_i, tree_f)
    lam, smooth, tol, ftol, mu = params[0], params[1], params[2], params[3], params[4]
    n, nf, nd = q.size, free_idx.size, person.shape[0]
    m = 3 * nd
    nb, nj, npt = parent.size, jnt_type.size, pt_body.size
    qp = np.empty(n)
    q_prev = np.empty(n)
    for k in range(n):
        qp[k] = min(max(prior[k], lower[k]), upper[k])
        q_prev[k] = min(max(q[k], lower[k]), upper[k])
        q[k] = q_prev[k] if col[k] >= 0 else qp[k]
    xpos, xquat, xmat = np.empty((nb, 3)), np.empty((nb, 4)), np.empty((nb, 3, 3))
    xanchor, xaxis = np.empty((nj, 3)), np.empty((nj, 3))
    pts = np.empty((npt, 3))
    # the palm frame: its points move with held joints only, which stay at the prior during the solve
    tree_fk(parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, q,
            xpos, xquat, xmat, xanchor, xaxis)
    _points(pt_body, pt_offset, xpos, xmat, pts)
    frame = np.empty((3, 3))
    _palm_frame(pts[0], pts[1], pts[2], pts[3], frame)
    new = q.copy()
    jp = np.empty((3, nf))
    u = np.empty((nd, 3))
    r, r_new = np.empty(m), np.empty(m)
    J, J_new = np.empty((nf, m)), np.empty((nf, m))
    g, H, L, step = np.empty(nf), np.empty((nf, nf)), np.empty((nf, nf)), np.empty(nf)
    act, first = np.empty(nf, dtype=np.int64), np.empty(nf, dtype=np.int64)
    _direction_residual(parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, pt_body,
                        pt_offset, pt_ptr, pt_jnt, col, frame, person, q, xpos, xquat, xmat, xanchor, xaxis, pts,
                        jp, u, r, J)
    evaluations = 1
    cost = _full_cost(r, q, qp, q_prev, free_idx, lam, smooth)
    # start from the prior instead when it is the better point of the same cost: a warm start can sit in a folded
    # local minimum (a digit pointing right with its joints bent against each other) the steps never leave
    far = False
    for a in range(nf):
        k = free_idx[a]
        new[k] = qp[k]
        if qp[k] != q[k]:
            far = True
    if far:
        _direction_residual(parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, pt_body,
                            pt_offset, pt_ptr, pt_jnt, col, frame, person, new, xpos, xquat, xmat, xanchor, xaxis,
                            pts, jp, u, r_new, J_new)
        evaluations += 1
        cost_new = _full_cost(r_new, new, qp, q_prev, free_idx, lam, smooth)   # its prior term is 0
        if cost_new < cost:
            for k in range(n):
                q[k] = new[k]
            r, r_new = r_new, r
            J, J_new = J_new, J
            cost = cost_new
    done = 0
    status = STATUS_OK
    for _ in range(iterations):
        done += 1
        n_act = 0
        for a in range(nf):
            k = free_idx[a]
            s = lam * (q[k] - qp[k]) + smooth * (q[k] - q_prev[k])
            for i in range(m):
                s += J[a, i] * r[i]
            g[a] = s
            if not ((q[k] <= lower[k] and s > 0.0) or (q[k] >= upper[k] and s < 0.0)):
                act[n_act] = a
                n_act += 1
        for a in range(nf):
            for b in range(a + 1):
                s = 0.0
                for i in range(m):
                    s += J[a, i] * J[b, i]
                H[a, b] = s
                H[b, a] = s
            H[a, a] += lam + smooth + mu
        if not _solve_spd(H, g, act[:n_act], L, first, step):
            status = STATUS_SINGULAR
            break
        moved = _clamped_step(q, step, free_idx, lower, upper, new)
        _direction_residual(parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, pt_body,
                            pt_offset, pt_ptr, pt_jnt, col, frame, person, new, xpos, xquat, xmat, xanchor, xaxis,
                            pts, jp, u, r_new, J_new)
        evaluations += 1
        cost_new = _full_cost(r_new, new, qp, q_prev, free_idx, lam, smooth)
        if cost_new < cost:
            for k in range(n):
                q[k] = new[k]
            r, r_new = r_new, r
            J, J_new = J_new, J
            improved = cost - cost_new
            cost = cost_new
            mu = max(mu * 0.3, 1e-10)
            if moved < tol or improved < ftol * (cost + improved):
                break
        else:
            mu *= 10.0
            if mu > 1e3:
                break
    c = 0.0
    for d in range(nd):     # cos = 1 - |u - p|^2 / 2 for unit vectors
        c += 1.0 - 0.5 * (r[3 * d] ** 2 + r[3 * d + 1] ** 2 + r[3 * d + 2] ** 2)
    info[0] = c / nd
    info[1] = done
    info[2] = evaluations
    return status


@njit
def direction_map_kernel(lm: np.ndarray, angles: np.ndarray, mirror: float, warm: bool, iterations: int,
                         tree_i: np.ndarray, tree_f: np.ndarray, task_i: np.ndarray, task_f: np.ndarray,
                         q: np.ndarray, info: np.ndarray) -> int:
    """One frame of :meth:`~handsyn.robots.mapping.DirectionRetargeting.map`: landmarks (21, 3) m and the person's
    angles (n_angles,) deg -> ``q`` in place. The prior is the joint mapping of ``angles``
    (:func:`joint_prior_kernel`); the solve starts from ``q`` (the previous command) when ``warm``, else from the
    prior; then :func:`person_directions_kernel` and :func:`direction_solve_kernel`. Returns STATUS_DEGENERATE
    (``q`` untouched) when the person's directions or the prior are not finite."""
    free_idx, col, side, h_tips, h_bases, params, lower, upper, avg = _unpack_direction_task(task_i, task_f)
    person = np.empty((avg.shape[0], 3))
    if not person_directions_kernel(lm, mirror, side, h_tips, h_bases, avg, person):
        return STATUS_DEGENERATE
    prior = np.empty(q.size)
    joint_prior_kernel(angles, task_i, task_f, prior)
    for k in range(q.size):
        if not math.isfinite(prior[k]):
            return STATUS_DEGENERATE
    if not warm:
        for k in range(q.size):
            q[k] = prior[k]
    return direction_solve_kernel(person, prior, iterations, tree_i, tree_f, task_i, task_f, q, info)
