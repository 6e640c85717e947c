"""The feature-sign search of :func:`handsyn.synergies.sparse.solve_l1_gram`, compiled (numba, cached).

The same steps as the NumPy reference (``solve_l1_gram(..., jit=False)``): activate the worst KKT violator, solve
the active set through its eigen-decomposition, line-search over sign changes, a null-direction step on
rank-deficient active sets and a coordinate-descent sweep when a step makes no progress. One shortcut: an active
set whose Cholesky factor proves it well-conditioned (:func:`_certified_solve`) is solved through that factor,
since the eigenvalue test would find it full-rank anyway; ``np.linalg.eigh`` (LAPACK ``dsyevd``, about 6 µs for
the 5-8 active synergies of a live frame, most of its solve) runs only for the others. Every active set of the
paper bank certifies (its Gram matrix has condition number ~220). ``tests/test_kernels.py``
and ``tests/test_sparse_solver.py`` compare it with the reference and with cvxpy.
"""
from __future__ import annotations

import numpy as np

from handsyn.jit import njit

__all__ = ["RANK_TOL", "feature_sign_kernel"]

RANK_TOL = 1e-11
"""Active sets whose smallest Gram eigenvalue is below this times the largest count as rank-deficient."""


@njit
def _certified_solve(A: np.ndarray, rhs: np.ndarray, out: np.ndarray) -> bool:
    """Solve ``A out = rhs`` by Cholesky if that proves ``A`` is not rank-deficient in :data:`RANK_TOL`'s sense.

    The proof: ``λmax / λmin <= trace(A) · ||L⁻¹||_F²`` (A = L Lᵀ), required below ``0.5 / RANK_TOL``; then the
    eigenvalue test of the search would also find the active set full-rank. Returns False (``out`` unspecified)
    when the factorisation fails or the bound is not met: the caller takes the eigen-decomposition.
    """
    k = A.shape[0]
    L = np.zeros((k, k))
    trace = 0.0
    for j in range(k):
        trace += A[j, j]
        s = A[j, j]
        for r in range(j):
            s -= L[j, r] * L[j, r]
        if not s > 0.0:
            return False
        ljj = np.sqrt(s)
        L[j, j] = ljj
        for i in range(j + 1, k):
            s = A[i, j]
            for r in range(j):
                s -= L[i, r] * L[j, r]
            L[i, j] = s / ljj
    inv_sq = 0.0                      # ||L^-1||_F^2, column by column of L^-1 (forward substitution on e_j)
    col = np.empty(k)
    for j in range(k):
        for i in range(k):
            if i < j:
                col[i] = 0.0
            else:
                s = 1.0 if i == j else 0.0
                for r in range(j, i):
                    s -= L[i, r] * col[r]
                col[i] = s / L[i, i]
                inv_sq += col[i] * col[i]
    if not trace * inv_sq < 0.5 / RANK_TOL:
        return False
    for i in range(k):                # L y = rhs, then Lᵀ out = y
        s = rhs[i]
        for r in range(i):
            s -= L[i, r] * out[r]
        out[i] = s / L[i, i]
    for i in range(k - 1, -1, -1):
        s = out[i]
        for r in range(i + 1, k):
            s -= L[r, i] * out[r]
        out[i] = s / L[i, i]
    return True


@njit
def _objective(G: np.ndarray, b: np.ndarray, gamma: float, x: np.ndarray) -> float:
    m = x.size
    f = 0.0
    for i in range(m):
        if x[i] != 0.0:
            gi = 0.0
            for j in range(m):
                gi += G[i, j] * x[j]
            f += x[i] * gi - 2.0 * b[i] * x[i] + gamma * abs(x[i])
    return f


@njit
def _gradient(G: np.ndarray, b: np.ndarray, x: np.ndarray, grad: np.ndarray) -> None:
    m = x.size
    for i in range(m):
        gi = 0.0
        for j in range(m):
            if x[j] != 0.0:
                gi += G[i, j] * x[j]
        grad[i] = 2.0 * (gi - b[i])


@njit
def _kkt(grad: np.ndarray, x: np.ndarray, gamma: float) -> tuple[float, float]:
    v_nz, v_z = 0.0, 0.0
    for i in range(x.size):
        if x[i] != 0.0:
            v_nz = max(v_nz, abs(grad[i] + gamma * np.sign(x[i])))
        else:
            v_z = max(v_z, abs(grad[i]) - gamma)
    return v_nz, v_z


@njit
def _cd_sweep(G: np.ndarray, b: np.ndarray, gamma: float, x: np.ndarray) -> None:
    m = x.size
    Gx = np.zeros(m)
    for i in range(m):
        for j in range(m):
            Gx[i] += G[i, j] * x[j]
    for j in range(m):
        gjj = G[j, j]
        old = x[j]
        rho = b[j] - (Gx[j] - gjj * old)
        new = np.sign(rho) * max(abs(rho) - gamma / 2.0, 0.0) / gjj
        if new != old:
            for i in range(m):
                Gx[i] += G[i, j] * (new - old)
            x[j] = new


@njit
def _null_step(xs: np.ndarray, v: np.ndarray, out: np.ndarray) -> bool:
    k = xs.size
    for sgn in (1.0, -1.0):
        slope = 0.0
        for i in range(k):
            s = sgn * v[i]
            slope += np.sign(xs[i]) * s if xs[i] != 0.0 else abs(s)
        if slope < 0.0:
            j, t_min = -1, np.inf
            for i in range(k):
                s = sgn * v[i]
                if xs[i] != 0.0 and xs[i] * s < 0.0:
                    t = -xs[i] / s
                    if t < t_min:
                        j, t_min = i, t
            if j < 0:
                return False
            for i in range(k):
                out[i] = xs[i] + t_min * sgn * v[i]
            out[j] = 0.0
            return True
    return False


@njit
def feature_sign_kernel(G: np.ndarray, b: np.ndarray, gamma: float, x: np.ndarray, tol: float,
                        max_iter: int) -> tuple[int, float]:
    """Feature-sign search on ``x`` (n,) in place, as :func:`~handsyn.synergies.sparse.solve_l1_gram`.

    Returns (steps taken, largest KKT violation / gamma).
    """
    m = b.size
    tol_g = tol * gamma
    n_iter = 0
    f_cur = _objective(G, b, gamma, x)
    grad = np.empty(m)
    theta = np.empty(m)
    S = np.empty(m, dtype=np.int64)
    while n_iter < max_iter:
        _gradient(G, b, x, grad)
        v_nz, v_z = _kkt(grad, x, gamma)
        for i in range(m):
            theta[i] = np.sign(x[i])
        if v_nz <= tol_g:
            if v_z <= tol_g:
                break
            best, best_v = -1, -np.inf   # the zero coefficient that violates optimality most
            for i in range(m):
                if theta[i] == 0.0 and abs(grad[i]) > best_v:
                    best, best_v = i, abs(grad[i])
            theta[best] = -np.sign(grad[best])
        n_iter += 1
        k = 0
        for i in range(m):
            if theta[i] != 0.0:
                S[k] = i
                k += 1
        xs = np.empty(k)
        G_ss = np.empty((k, k))
        for p in range(k):
            xs[p] = x[S[p]]
            for q in range(k):
                G_ss[p, q] = G[S[p], S[q]]
        thr = 1e-15 * max(1.0, abs(f_cur))
        rhs = np.empty(k)
        for p in range(k):
            rhs[p] = b[S[p]] - 0.5 * gamma * theta[S[p]]
        x_new = np.empty(k)
        if not _certified_solve(G_ss, rhs, x_new):
            w, V = np.linalg.eigh(G_ss)
            if w[0] <= RANK_TOL * max(w[k - 1], 0.0):
                step = np.empty(k)
                if _null_step(xs, np.ascontiguousarray(V[:, 0]), step):
                    trial = x.copy()
                    for p in range(k):
                        trial[S[p]] = step[p]
                    f_trial = _objective(G, b, gamma, trial)
                    if f_trial < f_cur - thr:
                        x[:] = trial
                        f_cur = f_trial
                        continue
                _cd_sweep(G, b, gamma, x)
                f_new = _objective(G, b, gamma, x)
                if f_new >= f_cur - thr:
                    break
                f_cur = f_new
                continue
            # x_new = V diag(1/w) V^T (b_S - gamma/2 theta_S)
            proj = np.zeros(k)
            for q in range(k):
                acc = 0.0
                for p in range(k):
                    acc += V[p, q] * rhs[p]
                proj[q] = acc / w[q]
            for p in range(k):
                acc = 0.0
                for q in range(k):
                    acc += V[p, q] * proj[q]
                x_new[p] = acc
        d = x_new - xs
        # candidate steps: every sign change of a non-zero coefficient in (0, 1], then the full step
        ts = np.empty(k + 1)
        which = np.empty(k + 1, dtype=np.int64)
        nc = 0
        for p in range(k):
            if xs[p] != 0.0 and np.sign(x_new[p]) != np.sign(xs[p]):
                t = -xs[p] / d[p]
                if t > 0.0 and t <= 1.0:
                    ts[nc] = t
                    which[nc] = p
                    nc += 1
        ts[nc] = 1.0
        which[nc] = -1
        best_f, best_c = np.inf, -1
        cand = np.empty(k)
        for c in range(nc + 1):
            for p in range(k):
                cand[p] = xs[p] + ts[c] * d[p]
            f = 0.0
            for p in range(k):
                gp = 0.0
                for q in range(k):
                    gp += G_ss[p, q] * cand[q]
                f += cand[p] * gp - 2.0 * cand[p] * b[S[p]] + gamma * abs(cand[p])
            if f < best_f:
                best_f, best_c = f, c
        if best_f < f_cur - thr:
            for p in range(k):
                x[S[p]] = xs[p] + ts[best_c] * d[p]
            if which[best_c] >= 0:   # stopped where a coefficient crosses zero: make it exactly zero
                x[S[which[best_c]]] = 0.0
            f_cur = _objective(G, b, gamma, x)
        else:
            # no progress from the sign guess: a coordinate-descent sweep always descends
            _cd_sweep(G, b, gamma, x)
            f_new = _objective(G, b, gamma, x)
            if f_new >= f_cur - thr:
                break
            f_cur = f_new
    _gradient(G, b, x, grad)
    v_nz, v_z = _kkt(grad, x, gamma)
    return n_iter, max(v_nz, v_z) / gamma
