r"""Exact least-absolute-deviations fit ``min_p |f - D p|_1`` as a linear programme (HiGHS).

The naive LP has one slack per residual (m + n variables, 2m inequality rows). Its dual,

.. math::  \max_u f^\top u \quad \text{s.t.} \quad D^\top u = 0, \; -1 \le u \le 1,

has m box-bounded variables and only n equality rows, and HiGHS solves it far faster; ``p`` is read off the
equality constraints' marginals (the dual of the dual). Both give the same optimum; ``method="primal"`` is kept as
the reference and for the benchmark.

The default, ``method="auto"``, is faster still and as exact: iteratively reweighted least squares finds the
neighbourhood of the optimum; the residuals far from zero keep their sign at the optimum, so their dual values
are fixed at ``sign(r_i)`` and the dual LP is solved over the few residuals nearest zero only. The result is
accepted only with a certificate (every fixed residual keeps its sign, so the combined dual point is feasible and
complementary, hence optimal); otherwise the screened set grows, and at half the data it falls back to the full
dual LP.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import csr_matrix, hstack, identity, vstack

from handsyn.errors import InputError

__all__ = ["l1_fit"]


def _dual_lp(D: np.ndarray, f: np.ndarray, rhs: np.ndarray, strict: bool = True) -> np.ndarray | None:
    """p of ``max f'u s.t. D'u = rhs, |u| <= 1`` (its equality marginals, sign flipped: linprog minimises -f'u).

    A failed solve raises (``strict``) or returns None.
    """
    res = linprog(-f, A_eq=D.T, b_eq=rhs, bounds=(-1.0, 1.0), method="highs")
    if res.status != 0:
        if not strict:
            return None
        raise InputError(f"l1_fit: the LP solver failed ({res.message})")
    return -np.asarray(res.eqlin.marginals, dtype=float)


def _screened(D: np.ndarray, f: np.ndarray, n_iter: int = 30) -> np.ndarray | None:
    """IRLS, then the dual LP over the residuals nearest zero only, the others' dual values fixed at their signs.

    Returns the solution when its optimality is certified (every fixed residual keeps its sign and stays non-zero,
    so the fixed dual values, with the small LP's, form an optimal dual point), else None.
    """
    m, n = D.shape
    p = np.linalg.lstsq(D, f, rcond=None)[0]
    scale = max(float(np.abs(f).max()), 1e-300)
    for it in range(n_iter):
        r = f - D @ p
        w = 1.0 / np.maximum(np.abs(r), scale * max(1e-3 * 0.7 ** it, 1e-9))
        p = np.linalg.solve(D.T @ (D * w[:, None]), D.T @ (w * f))
    r = f - D @ p
    order = np.argsort(np.abs(r))
    size = 16 * n
    while size < m // 2:
        U = order[:size]
        N = order[size:]
        s = np.sign(r[N])
        q = _dual_lp(D[U], f[U], -D[N].T @ s, strict=False)
        if q is not None:                               # None: the fixed signs admit no feasible dual point
            p = q
            rn = f[N] - D[N] @ p
            if np.all(np.sign(rn) == s) and np.all(np.abs(rn) > 1e-12 * scale):
                return p
            r = f - D @ p
            order = np.argsort(np.abs(r))
        size *= 4
    return None


def l1_fit(D: np.ndarray, f: np.ndarray, method: str = "auto") -> np.ndarray:
    """``argmin_p |f - D p|_1``.

    Parameters
    ----------
    D : ndarray (m, n)
        Design matrix.
    f : ndarray (m,)
        Targets.
    method : {"auto", "dual", "primal"}
        ``auto``: certified IRLS, else the dual LP (see the module docstring).

    Returns
    -------
    ndarray (n,)

    Raises
    ------
    InputError
        Shapes that do not match, non-finite values, or a solver failure.
    """
    D = np.asarray(D, dtype=float)
    f = np.asarray(f, dtype=float).ravel()
    if D.ndim != 2 or D.shape[0] != f.size:
        raise InputError(f"l1_fit: D must be (m, n) with m = len(f) = {f.size}, got {D.shape}")
    if not (np.all(np.isfinite(D)) and np.all(np.isfinite(f))):
        raise InputError("l1_fit: D or f holds NaN or infinite values")
    m, n = D.shape
    if method == "auto":
        p = _screened(D, f)
        if p is not None:
            return p
        method = "dual"
    if method == "dual":
        # d(optimum of max f'u s.t. D'u = b)/db = p*
        return _dual_lp(D, f, np.zeros(n))  # type: ignore[return-value]
    if method == "primal":
        # variables [p (free), t (>= 0)]: min sum t  s.t.  D p - t <= f,  -D p - t <= -f
        Ds = csr_matrix(D)
        I = identity(m, format="csr")
        A = vstack([hstack([Ds, -I]), hstack([-Ds, -I])], format="csr")
        c = np.concatenate([np.zeros(n), np.ones(m)])
        bounds = [(None, None)] * n + [(0, None)] * m
        res = linprog(c, A_ub=A, b_ub=np.concatenate([f, -f]), bounds=bounds, method="highs")
        if res.status != 0:
            raise InputError(f"l1_fit: the LP solver failed ({res.message})")
        return np.asarray(res.x[:n], dtype=float)
    raise InputError(f"l1_fit: method must be 'auto', 'dual' or 'primal', got {method!r}")
