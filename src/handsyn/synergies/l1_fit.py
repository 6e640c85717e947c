r"""Exact least-absolute-deviations fit ``min_p |f - D p|_1`` as a linear programme (HiGHS).

The naive LP has one slack per residual (m + n variables, 2m inequality rows). Its dual,

.. math::  \max_u f^\top u \quad \text{s.t.} \quad D^\top u = 0, \; -1 \le u \le 1,

has m box-bounded variables and only n equality rows, and HiGHS solves it far faster; ``p`` is read off the
equality constraints' marginals (the dual of the dual). Both give the same optimum; ``method="primal"`` is kept as
the reference and for the benchmark.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import csr_matrix, hstack, identity, vstack

from handsyn.errors import InputError

__all__ = ["l1_fit"]


def l1_fit(D: np.ndarray, f: np.ndarray, method: str = "dual") -> np.ndarray:
    """``argmin_p |f - D p|_1``.

    Parameters
    ----------
    D : ndarray (m, n)
        Design matrix.
    f : ndarray (m,)
        Targets.
    method : {"dual", "primal"}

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
    if method == "dual":
        res = linprog(-f, A_eq=D.T, b_eq=np.zeros(n), bounds=(-1.0, 1.0), method="highs")
        if res.status != 0:
            raise InputError(f"l1_fit: the LP solver failed ({res.message})")
        # d(optimum of max f'u s.t. D'u = b)/db = p*; linprog minimised -f'u, so the marginals are -p*
        return -np.asarray(res.eqlin.marginals, dtype=float)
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
    raise InputError(f"l1_fit: method must be 'dual' or 'primal', got {method!r}")
