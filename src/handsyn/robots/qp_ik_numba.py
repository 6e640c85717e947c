"""The dual-arm QP compiled with numba: the recurrent network of Eq. 23, and the fused per-control-step kernel.

* :func:`network_solve_numba` — :class:`RecurrentNetworkSolver` compiled (the Euler network; the reference is NumPy).
* :func:`arm_step_kernel` — one whole control step of :class:`handsyn.robots.dual_arm.DualArmIK` in one call:
  forward kinematics and the hand Jacobians on a :class:`~handsyn.robots.kinematic_tree.KinematicTree` (as MuJoCo's
  ``mj_kinematics`` + ``mj_jacSite``), the hand velocities, the bounds of Eq. 20, Eq. 22 solved by
  :func:`handsyn.robots.qp_ik.dual_newton`'s semismooth Newton steps (warm-started multipliers; the same iterates),
  the least-squares fallback on an unreachable target, and the integration. Its NumPy reference is the same step
  with MuJoCo and :class:`handsyn.robots.qp_ik.ProjectionSolver` (``DualArmIK(..., jit=False)``).

The network:

Same iteration, same preconditioning, same stopping rule (and the same Farkas test of an unreachable ``rdot``) as
the NumPy solver; compiled through :func:`handsyn.jit.njit` (cached on disk, so only the first call in a fresh
environment compiles). A problem the network cannot meet exactly goes to the NumPy solver, whose least-squares
fallback is the answer. With ``HANDSYN_NO_JIT`` (or ``jit=False``) every call is the NumPy solver's.
"""
from __future__ import annotations

import numpy as np

from handsyn.jit import jit_enabled, njit
from handsyn.robots._vector_kernels import _unpack_tree, tree_fk
from handsyn.robots.qp_ik import _ARMIJO, _NEWTON_REG, QPResult, RecurrentNetworkSolver

__all__ = ["network_solve_numba", "arm_step_kernel", "dual_newton_kernel", "pack_arm_task", "STEP_OK",
           "STEP_UNREACHABLE", "STEP_STALLED", "STEP_NONFINITE"]

STEP_OK, STEP_UNREACHABLE, STEP_STALLED, STEP_NONFINITE = 0, 1, 2, 3


@njit
def _kernel(J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray, h: float, tol: float,
            max_steps: int) -> tuple[np.ndarray, int, bool]:   # pragma: no cover (compiled)
    m, n = J.shape
    L = np.linalg.cholesky(J @ J.T)
    Jw = np.linalg.solve(L, J)
    rw = np.linalg.solve(L, rdot)
    x = np.zeros(n)
    lam = np.zeros(m)
    ex = np.empty(n)
    el = np.empty(m)
    w = 1e10
    for k in range(1, max_steps + 1):
        err = 0.0
        for j in range(n):
            s = 0.0
            for i in range(m):
                s += Jw[i, j] * lam[i]
            s = min(max(s, lo[j]), hi[j])
            ex[j] = s - x[j]
            err = max(err, abs(ex[j]))
        big = 0.0
        for i in range(m):
            s = 0.0
            for j in range(n):
                s += Jw[i, j] * x[j]
            v = min(max(lam[i] - (s - rw[i]), -w), w)
            el[i] = v - lam[i]
            err = max(err, abs(el[i]))
        for j in range(n):
            x[j] += h * ex[j]
        for i in range(m):
            lam[i] += h * el[i]
            big = max(big, abs(lam[i]))
        if err < tol:
            return x, k, True
        if big >= w:
            return x, k, False
        if k % 8 == 0 and _unreachable(Jw, rw, lo, hi, x):
            return x, k, False
    return x, max_steps, False


@njit
def _unreachable(J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 x: np.ndarray) -> bool:   # pragma: no cover (compiled)
    """:func:`handsyn.robots.qp_ik.unreachable` with ``d = rdot - J x``."""
    return _unreachable_d(J, rdot, lo, hi, rdot - J @ x)


_REFERENCE = RecurrentNetworkSolver()


def network_solve_numba(J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                        step: float = 0.5, tol: float = 1e-10, max_steps: int = 20000,
                        jit: bool | None = None) -> QPResult:
    """:meth:`RecurrentNetworkSolver.solve` (preconditioned), compiled. Shapes as there.

    ``jit`` False (or ``HANDSYN_NO_JIT``): the NumPy solver itself.
    """
    if not jit_enabled(jit):
        return RecurrentNetworkSolver(step=step, tol=tol, max_steps=max_steps).solve(J, rdot, lo, hi)
    J = np.ascontiguousarray(J, dtype=float)
    rdot = np.asarray(rdot, dtype=float)
    x, it, ok = _kernel(J, rdot, np.asarray(lo, dtype=float), np.asarray(hi, dtype=float), step, tol, max_steps)
    if not ok:
        return _REFERENCE.solve(J, rdot, lo, hi)
    x = np.minimum(np.maximum(x, lo), hi)
    r = J @ x - rdot
    return QPResult(x, True, float(np.sqrt(r @ r)), int(it))


# ---- the fused control step ---------------------------------------------------------------------------------------
@njit
def _unreachable_d(J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                   d: np.ndarray) -> bool:   # pragma: no cover (compiled)
    """:func:`handsyn.robots.qp_ik.unreachable` (certificate ``d`` given)."""
    m, n = J.shape
    dr = 0.0
    for i in range(m):
        dr += d[i] * rdot[i]
    top = 0.0
    scale = abs(dr)
    for j in range(n):
        g = 0.0
        for i in range(m):
            g += J[i, j] * d[i]
        top += max(g * lo[j], g * hi[j])
        scale += abs(g) * max(abs(lo[j]), abs(hi[j]))
    return dr - top > 1e-9 * scale and dr - top > 0.0


@njit
def _dual_value(J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray, lam: np.ndarray, eps: float,
                sigma: float, u: np.ndarray, x: np.ndarray, g: np.ndarray) -> float:   # pragma: no cover
    """:func:`handsyn.robots.qp_ik._dual_value` into u, x, g (n,), (n,), (m,); returns the dual value."""
    m, n = J.shape
    ux = 0.0
    xx = 0.0
    for j in range(n):
        s = 0.0
        for i in range(m):
            s += J[i, j] * lam[i]
        s /= eps
        u[j] = s
        v = min(max(s, lo[j]), hi[j])
        x[j] = v
        ux += s * v
        xx += v * v
    lr = 0.0
    ll = 0.0
    for i in range(m):
        s = 0.0
        for j in range(n):
            s += J[i, j] * x[j]
        g[i] = rdot[i] - s - sigma * lam[i]
        lr += lam[i] * rdot[i]
        ll += lam[i] * lam[i]
    return lr - 0.5 * sigma * ll - eps * (ux - 0.5 * xx)


@njit
def _spd_solve(M: np.ndarray, b: np.ndarray, out: np.ndarray) -> bool:   # pragma: no cover (compiled)
    """Solve ``M out = b`` for a small symmetric positive definite M (m, m), by Cholesky in place of M's lower
    triangle. False when M is not positive definite."""
    m = b.size
    for j in range(m):
        s = M[j, j]
        for k in range(j):
            s -= M[j, k] * M[j, k]
        if not s > 0.0:
            return False
        s = np.sqrt(s)
        M[j, j] = s
        for i in range(j + 1, m):
            t = M[i, j]
            for k in range(j):
                t -= M[i, k] * M[j, k]
            M[i, j] = t / s
    for i in range(m):
        t = b[i]
        for k in range(i):
            t -= M[i, k] * out[k]
        out[i] = t / M[i, i]
    for i in range(m - 1, -1, -1):
        t = out[i]
        for k in range(i + 1, m):
            t -= M[k, i] * out[k]
        out[i] = t / M[i, i]
    return True


@njit
def dual_newton_kernel(J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray, lam: np.ndarray,
                       eps: float, sigma: float, tol: float, max_iter: int,
                       x: np.ndarray) -> tuple[int, int]:   # pragma: no cover (compiled)
    """:func:`handsyn.robots.qp_ik.dual_newton` compiled: the same steps. ``lam`` (m,) is the warm start and is
    updated in place; ``x`` (n,) receives the primal point. Returns (iterations, status)."""
    m, n = J.shape
    u, g = np.empty(n), np.empty(m)
    lam_n, u_n, x_n, g_n = np.empty(m), np.empty(n), np.empty(n), np.empty(m)
    d, M = np.empty(m), np.empty((m, m))
    scale = 1.0
    for i in range(m):
        scale = max(scale, abs(rdot[i]))
    val = _dual_value(J, rdot, lo, hi, lam, eps, sigma, u, x, g)
    for it in range(max_iter + 1):
        gn = 0.0
        for i in range(m):
            gn = max(gn, abs(g[i]))
        if gn <= tol * scale:
            return it, 0
        if it == max_iter:
            break
        if sigma == 0.0 and (_unreachable_d(J, rdot, lo, hi, g) or (it > 0 and _unreachable_d(J, rdot, lo, hi, lam))):
            return it, 1
        dmax = 0.0
        for a in range(m):
            for b in range(a + 1):
                s = 0.0
                for j in range(n):
                    if u[j] > lo[j] and u[j] < hi[j]:
                        s += J[a, j] * J[b, j]
                M[a, b] = s / eps
            dmax = max(dmax, M[a, a])
        reg = sigma + _NEWTON_REG * max(1.0, dmax)
        for a in range(m):
            M[a, a] += reg
        if not _spd_solve(M, g, d):
            return it, 2
        slope = 0.0
        for i in range(m):
            slope += g[i] * d[i]
        alpha = 1.0
        ok = False
        val_n = val
        for _ in range(40):
            for i in range(m):
                lam_n[i] = lam[i] + alpha * d[i]
            val_n = _dual_value(J, rdot, lo, hi, lam_n, eps, sigma, u_n, x_n, g_n)
            gn_n = 0.0
            for i in range(m):
                gn_n = max(gn_n, abs(g_n[i]))
            if val_n >= val + _ARMIJO * alpha * slope or (val_n >= val - 1e-13 * max(1.0, abs(val))
                                                          and gn_n <= 0.5 * gn):
                ok = True
                break
            alpha *= 0.5
        if not ok:
            return it, 2
        val = val_n
        lam[:] = lam_n
        u[:] = u_n
        x[:] = x_n
        g[:] = g_n
    return max_iter, 2


def pack_arm_task(n_cmd: int, qp_idx: np.ndarray, arms: int, gain: float, max_speed: float, nu: float,
                  tol: float, fallback_eps: float, max_iter: int, lower: np.ndarray, upper: np.ndarray,
                  vmax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The control task as (ints, reals) for :func:`arm_step_kernel`.

    ints = (n_cmd, n_arms, n_qp, max_iter, qp_idx (n_qp), col (n_cmd): command ``k``'s QP column or -1,
    arm_of_col (n_qp)); reals = (gain, max_speed, nu, tol, fallback_eps, lower, upper, vmax (n_cmd each)).
    Arm ``a`` moves the QP columns ``a * k : (a + 1) * k`` with ``k = n_qp / n_arms``.
    """
    qp_idx = np.asarray(qp_idx, dtype=np.int64)
    col = np.full(n_cmd, -1, dtype=np.int64)
    col[qp_idx] = np.arange(qp_idx.size)
    arm_of = np.repeat(np.arange(arms), qp_idx.size // arms)
    ints = np.concatenate([[n_cmd, arms, qp_idx.size, max_iter], qp_idx, col, arm_of]).astype(np.int64)
    reals = np.concatenate([[gain, max_speed, nu, tol, fallback_eps], lower, upper, vmax]).astype(float)
    return ints, reals


@njit
def arm_step_kernel(tree_i: np.ndarray, tree_f: np.ndarray, task_i: np.ndarray, task_f: np.ndarray,
                    q: np.ndarray, targets: np.ndarray, tvel: np.ndarray, dt: float, lam: np.ndarray,
                    out: np.ndarray) -> int:   # pragma: no cover (compiled)
    """One control step of :meth:`handsyn.robots.dual_arm.DualArmIK.step` (see the module docstring).

    ``q`` (n_cmd,) rad, ``targets`` and ``tvel`` (n_arms, 3) m and m/s, ``lam`` (3 n_arms,) the warm-start
    multipliers (updated; zeroed after an unreachable step). ``out`` (2 n_cmd + 4 n_arms + 3,) receives
    posture (n_cmd), velocity (n_cmd, 0 for joints outside the QP), hands (n_arms, 3), errors (n_arms),
    residual, iterations, feasible (1.0 / 0.0). Returns STEP_OK, STEP_UNREACHABLE (the least-squares best
    effort), STEP_STALLED (nothing written: the caller takes the reference path) or STEP_NONFINITE.
    """
    (parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, pt_body, pt_offset, pt_ptr,
     pt_jnt) = _unpack_tree(tree_i, tree_f)
    nc, na, nq, max_iter = task_i[0], task_i[1], task_i[2], task_i[3]
    qp_idx = task_i[4:4 + nq]
    col = task_i[4 + nq:4 + nq + nc]
    arm_of = task_i[4 + nq + nc:4 + 2 * nq + nc]
    gain, max_speed, nu, tol, fb_eps = task_f[0], task_f[1], task_f[2], task_f[3], task_f[4]
    lower, upper, vmax = task_f[5:5 + nc], task_f[5 + nc:5 + 2 * nc], task_f[5 + 2 * nc:5 + 3 * nc]
    for k in range(nc):
        if not np.isfinite(q[k]):
            return STEP_NONFINITE
    for a in range(na):
        for r in range(3):
            if not (np.isfinite(targets[a, r]) and np.isfinite(tvel[a, r])):
                return STEP_NONFINITE
    nb, nj = parent.size, jnt_type.size
    xpos, xquat, xmat = np.empty((nb, 3)), np.empty((nb, 4)), np.empty((nb, 3, 3))
    xanchor, xaxis = np.empty((nj, 3)), np.empty((nj, 3))
    tree_fk(parent, body_pose, jnt_start, jnt_type, jnt_geom, tr_ptr, tr_cmd, tr_coef, q, xpos, xquat, xmat,
            xanchor, xaxis)
    m = 3 * na
    hands = out[2 * nc:2 * nc + m]
    for t in range(na):
        b = pt_body[t]
        o = pt_offset[t]
        for r in range(3):
            if b >= 0:
                hands[3 * t + r] = xpos[b, r] + xmat[b, r, 0] * o[0] + xmat[b, r, 1] * o[1] + xmat[b, r, 2] * o[2]
            else:
                hands[3 * t + r] = o[r]
    J = np.zeros((m, nq))
    for t in range(na):
        for s in range(pt_ptr[t], pt_ptr[t + 1]):
            j = pt_jnt[s]
            ax = xaxis[j]
            if jnt_type[j] == 3:   # hinge: axis x (point - anchor) per radian
                d0 = hands[3 * t] - xanchor[j, 0]
                d1 = hands[3 * t + 1] - xanchor[j, 1]
                d2 = hands[3 * t + 2] - xanchor[j, 2]
                v0, v1, v2 = ax[1] * d2 - ax[2] * d1, ax[2] * d0 - ax[0] * d2, ax[0] * d1 - ax[1] * d0
            else:
                v0, v1, v2 = ax[0], ax[1], ax[2]
            for e in range(tr_ptr[j], tr_ptr[j + 1]):
                c = col[tr_cmd[e]]
                if c >= 0 and arm_of[c] == t:   # each hand's rows keep only its own arm's joints (Eq. 19)
                    w = tr_coef[e]
                    J[3 * t, c] += w * v0
                    J[3 * t + 1, c] += w * v1
                    J[3 * t + 2, c] += w * v2
    # hand velocities: gain * (target - hand) + feed-forward, each capped at max_speed
    rdot = np.empty(m)
    err = out[2 * nc + m:2 * nc + m + na]
    for t in range(na):
        sp = 0.0
        e2 = 0.0
        for r in range(3):
            e = targets[t, r] - hands[3 * t + r]
            e2 += e * e
            v = gain * e + tvel[t, r]
            rdot[3 * t + r] = v
            sp += v * v
        err[t] = np.sqrt(e2)
        f = min(1.0, max_speed / max(np.sqrt(sp), 1e-12))
        for r in range(3):
            rdot[3 * t + r] *= f
    lo, hi = np.empty(nq), np.empty(nq)
    for c in range(nq):
        k = qp_idx[c]
        a = max(-vmax[k], nu * (lower[k] - q[k]))
        b = min(vmax[k], nu * (upper[k] - q[k]))
        lo[c] = a
        hi[c] = max(b, a)
    x = np.empty(nq)
    it, status = dual_newton_kernel(J, rdot, lo, hi, lam, 1.0, 0.0, tol, max_iter, x)
    hard = status == 0
    if status == 1:
        lam[:] = 0.0
        soft = np.zeros(m)
        it2, st2 = dual_newton_kernel(J, rdot, lo, hi, soft, fb_eps, 1.0, tol, max_iter, x)
        if st2 != 0:
            return STEP_STALLED
        it += it2
    elif status != 0:
        lam[:] = 0.0
        return STEP_STALLED
    # clip to the bounds, residual, integrate
    res2 = 0.0
    rmax = 0.0
    scale = 1.0
    for i in range(m):
        scale = max(scale, abs(rdot[i]))
    for c in range(nq):
        x[c] = min(max(x[c], lo[c]), hi[c])
    for i in range(m):
        s = -rdot[i]
        for c in range(nq):
            s += J[i, c] * x[c]
        res2 += s * s
        rmax = max(rmax, abs(s))
    post = out[:nc]
    vel = out[nc:2 * nc]
    for k in range(nc):
        post[k] = q[k]
        vel[k] = 0.0
    for c in range(nq):
        k = qp_idx[c]
        vel[k] = x[c]
        post[k] = min(max(q[k] + x[c] * dt, lower[k]), upper[k])
    base = 2 * nc + m + na
    out[base] = np.sqrt(res2)
    out[base + 1] = it
    out[base + 2] = 1.0 if hard and rmax <= 1e-9 * scale else 0.0
    return STEP_OK if hard else STEP_UNREACHABLE
