"""The recurrent network of Eq. 23 compiled with numba (optional; :class:`RecurrentNetworkSolver` is the reference).

Same iteration, same preconditioning, same stopping rule (and the same Farkas test of an unreachable ``rdot``) as
the NumPy solver; compiled through :func:`handsyn.jit.njit` (cached on disk, so only the first call in a fresh
environment compiles). A problem the network cannot meet exactly goes to the NumPy solver, whose least-squares
fallback is the answer. With ``HANDSYN_NO_JIT`` (or ``jit=False``) every call is the NumPy solver's.
"""
from __future__ import annotations

import numpy as np

from handsyn.jit import jit_enabled, njit
from handsyn.robots.qp_ik import QPResult, RecurrentNetworkSolver

__all__ = ["network_solve_numba"]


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
    m, n = J.shape
    d = rdot - J @ x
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
