r"""Exact solver of the paper's sparse-coding problem, Eq. (4) of Olikkal et al. (2024):

.. math:: \min_c\ \lVert c\rVert_1 + \tfrac{1}{l}\,\lVert cB - g\rVert_2^2,

with B the bank (one flattened, time-shifted synergy per row) and g the flattened gesture profile.

Multiplying by l gives the form of Lee et al. (2007), :math:`f(c) = c^\top G c - 2 b^\top c + \gamma\lVert c\rVert_1`
(+ const) with Gram matrix :math:`G = BB^\top`, :math:`b = Bg`, :math:`\gamma = l`. We solve it with
**feature-sign search** (Lee, Battle, Raina & Ng, NIPS 2007): guess the signs of the non-zero coefficients, solve
the resulting equality-constrained quadratic exactly (a small linear system on the active set), line-search
over the points where a coefficient changes sign, and repeat until the KKT conditions

.. math:: 2(Gc-b)_i + \gamma\,\mathrm{sign}(c_i) = 0 \ (c_i\ne 0), \qquad |2(Gc-b)_i| \le \gamma \ (c_i = 0)

hold to ``tol`` (relative to γ). The answer is the exact optimum up to round-off, not an approximation that
stops at an iteration count. Should a step fail to decrease the objective (possible with near-collinear banks),
a coordinate-descent sweep (always a descent step) is taken before feature-sign resumes. Everything works on the
Gram matrix, so a bank is factored once (:class:`GramProblem`) and each gesture costs O(n_bank²) plus small
solves. A previous solution (``warm_start``) starts the search on its support: streams converge in one or two steps.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handsyn.errors import InputError
from handsyn.jit import jit_enabled
from handsyn.synergies._feature_sign import RANK_TOL, feature_sign_kernel

__all__ = ["SparseCode", "GramProblem", "l1_objective", "lambda_max", "solve_l1", "solve_l1_gram"]


@dataclass(frozen=True)
class SparseCode:
    """Result of :func:`solve_l1`.

    Attributes
    ----------
    coef : ndarray, shape (n_bank,)
        The coefficients c.
    objective : float
        Eq. (4) at ``coef``: ‖c‖₁ + (1/l)‖cB − g‖².
    n_iter : int
        Feature-sign steps taken.
    kkt_violation : float
        Largest KKT violation divided by l (0 at the exact optimum).
    converged : bool
        ``kkt_violation <= tol``.
    """

    coef: np.ndarray
    objective: float
    n_iter: int
    kkt_violation: float
    converged: bool


def l1_objective(coef: np.ndarray, bank: np.ndarray, target: np.ndarray, l1_penalty: float) -> float:
    """Eq. (4): ``‖coef‖₁ + (1/l)‖coef @ bank − target‖²`` (bank (n_bank, d), target (d,))."""
    r = np.asarray(coef) @ np.asarray(bank) - np.asarray(target)
    return float(np.abs(coef).sum() + (r @ r) / l1_penalty)


def lambda_max(bank: np.ndarray, target: np.ndarray) -> float:
    """The smallest l for which c = 0 solves Eq. (4): ``2 max|B g|``."""
    return float(2.0 * np.max(np.abs(np.asarray(bank) @ np.asarray(target))))


class GramProblem:
    """A bank prepared for many solves: its Gram matrix ``G = B Bᵀ``.

    Parameters
    ----------
    bank : ndarray, shape (n_bank, d)
        One flattened synergy (or shifted synergy) per row; finite.
    """

    def __init__(self, bank: np.ndarray) -> None:
        B = np.asarray(bank, dtype=float)
        if B.ndim != 2 or B.shape[0] == 0 or B.shape[1] == 0:
            raise InputError(f"bank: expected a non-empty (n_bank, d) array, got shape {B.shape}")
        if not np.isfinite(B).all():
            raise InputError("bank: holds NaN or infinite values")
        norms = np.einsum("ij,ij->i", B, B)
        if np.any(norms <= 0):
            raise InputError(f"bank: rows {np.flatnonzero(norms <= 0)[:5].tolist()} are all zero")
        self.bank = B
        self.gram = B @ B.T

    def solve(self, target: np.ndarray, l1_penalty: float, warm_start: np.ndarray | None = None,
              tol: float = 1e-10, max_iter: int | None = None, jit: bool | None = None) -> SparseCode:
        """Solve Eq. (4) for one flattened target (d,); ``jit=False``: the NumPy reference solver."""
        g = np.asarray(target, dtype=float)
        if g.shape != (self.bank.shape[1],):
            raise InputError(f"target: expected shape ({self.bank.shape[1]},), got {g.shape}")
        if not np.isfinite(g).all():
            raise InputError("target: holds NaN or infinite values")
        return solve_l1_gram(self.gram, self.bank @ g, float(g @ g), l1_penalty, warm_start, tol, max_iter, jit)


def solve_l1(bank: np.ndarray, target: np.ndarray, l1_penalty: float, warm_start: np.ndarray | None = None,
             tol: float = 1e-10, max_iter: int | None = None) -> SparseCode:
    """Solve Eq. (4) exactly.

    Parameters
    ----------
    bank : ndarray, shape (n_bank, d)
    target : ndarray, shape (d,)
    l1_penalty : float
        Regularisation parameter (> 0); larger l gives sparser codes (c = 0 for l >= :func:`lambda_max`).
    warm_start : ndarray, shape (n_bank,), optional
        Starting coefficients (e.g. the previous frame's).
    tol : float
        KKT tolerance relative to l.
    max_iter : int, optional
        Feature-sign steps (default 50 n_bank + 100).
    """
    return GramProblem(bank).solve(target, l1_penalty, warm_start, tol, max_iter)


def _objective(G: np.ndarray, b: np.ndarray, gamma: float, x: np.ndarray) -> float:
    # f(x) = xᵀGx − 2bᵀx + γ‖x‖₁ (the constant ‖g‖² left out)
    return float(x @ (G @ x) - 2.0 * b @ x + gamma * np.abs(x).sum())


def _solve_active(G_ss: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    try:
        x = np.linalg.solve(G_ss, rhs)
        if np.all(np.isfinite(x)):
            return x
    except np.linalg.LinAlgError:
        pass
    return np.linalg.lstsq(G_ss, rhs, rcond=None)[0]


def _cd_sweep(G: np.ndarray, b: np.ndarray, gamma: float, x: np.ndarray) -> None:
    """One in-place cyclic coordinate-descent sweep (exact per-coordinate minimisation)."""
    Gx = G @ x
    for j in range(x.size):
        gjj = G[j, j]
        old = x[j]
        rho = b[j] - (Gx[j] - gjj * old)
        new = np.sign(rho) * max(abs(rho) - gamma / 2.0, 0.0) / gjj
        if new != old:
            Gx += G[:, j] * (new - old)
            x[j] = new


_RANK_TOL = RANK_TOL


def _null_step(xs: np.ndarray, theta: np.ndarray, v: np.ndarray) -> np.ndarray | None:
    """Move along ±v (a null vector of the active columns) to the first zero crossing, lowering ‖x‖₁."""
    nz = xs != 0
    for s in (v, -v):
        slope = float(np.sum(np.sign(xs[nz]) * s[nz]) + np.sum(np.abs(s[~nz])))
        if slope < 0:
            hit = nz & (xs * s < 0)
            if not hit.any():
                return None
            t = -xs[hit] / s[hit]
            j = np.flatnonzero(hit)[int(np.argmin(t))]
            out = xs + t.min() * s
            out[j] = 0.0
            # coefficients that were zero and were moved keep the sign they moved to
            return out
    return None


def _descend_by_cd(G: np.ndarray, b: np.ndarray, gamma: float, x: np.ndarray, f_cur: float) -> float | None:
    """A coordinate-descent sweep on ``x`` in place; the new objective, or None if it did not decrease."""
    _cd_sweep(G, b, gamma, x)
    f_new = _objective(G, b, gamma, x)
    if f_new >= f_cur - 1e-15 * max(1.0, abs(f_cur)):
        return None
    return f_new


def _kkt(grad: np.ndarray, x: np.ndarray, gamma: float) -> tuple[float, float]:
    nz = x != 0
    v_nz = float(np.max(np.abs(grad[nz] + gamma * np.sign(x[nz])), initial=0.0))
    v_z = float(np.max(np.abs(grad[~nz]) - gamma, initial=0.0))
    return v_nz, v_z


def start_coefficients(warm_start: np.ndarray | None, m: int) -> np.ndarray:
    """A fresh, writable starting code of ``m`` coefficients: zeros, or a checked copy of ``warm_start``."""
    if warm_start is None:
        return np.zeros(m)
    x = np.array(warm_start, dtype=float)
    if x.shape != (m,) or not np.isfinite(x).all():
        raise InputError(f"warm_start: expected {m} finite coefficients, got shape {x.shape}")
    return x


def solve_l1_gram(gram: np.ndarray, bank_target: np.ndarray, target_sq: float, l1_penalty: float,
                  warm_start: np.ndarray | None = None, tol: float = 1e-10, max_iter: int | None = None,
                  jit: bool | None = None) -> SparseCode:
    """Eq. (4) in Gram form: ``G = B Bᵀ`` (n, n), ``b = B g`` (n,), ``target_sq = g·g``. See :func:`solve_l1`.

    ``jit``: the compiled search (default, unless ``HANDSYN_NO_JIT`` is set) or, False, this module's NumPy
    implementation, the reference it is tested against; both take the same steps.
    """
    G = np.asarray(gram, dtype=float)
    b = np.asarray(bank_target, dtype=float)
    m = b.size
    if G.shape != (m, m):
        raise InputError(f"gram: expected shape ({m}, {m}), got {G.shape}")
    if isinstance(l1_penalty, bool) or not np.isfinite(l1_penalty) or l1_penalty <= 0:
        raise InputError(f"l1_penalty: the Eq. 4 penalty must be a positive number, got {l1_penalty!r}")
    gamma = float(l1_penalty)
    x = start_coefficients(warm_start, m)
    max_iter = 50 * m + 100 if max_iter is None else int(max_iter)
    if jit_enabled(jit):
        n_iter, viol = feature_sign_kernel(np.ascontiguousarray(G), np.ascontiguousarray(b), gamma, x, float(tol),
                                           max_iter)
        objective = float(np.abs(x).sum() + (x @ (G @ x) - 2.0 * b @ x + target_sq) / gamma)
        return SparseCode(coef=x, objective=objective, n_iter=int(n_iter), kkt_violation=float(viol),
                          converged=bool(viol <= tol))
    tol_g = tol * gamma
    n_iter = 0
    f_cur = _objective(G, b, gamma, x)
    while n_iter < max_iter:
        grad = 2.0 * (G @ x - b)
        v_nz, v_z = _kkt(grad, x, gamma)
        theta = np.sign(x)
        if v_nz <= tol_g:
            if v_z <= tol_g:
                break
            # activate the zero coefficient that violates optimality most
            zero = theta == 0
            score = np.where(zero, np.abs(grad), -np.inf)
            i = int(np.argmax(score))
            theta[i] = -np.sign(grad[i])
        n_iter += 1
        S = np.flatnonzero(theta)
        xs = x[S]
        G_ss = G[np.ix_(S, S)]
        w, V = np.linalg.eigh(G_ss)
        if w[0] <= _RANK_TOL * max(w[-1], 0.0):
            # the active columns are (numerically) dependent: move along a null direction of B_S, which leaves
            # the residual unchanged and lowers ‖c‖₁, until a coefficient reaches zero and leaves the set
            step = _null_step(xs, theta[S], V[:, 0])
            if step is not None:
                trial = x.copy()
                trial[S] = step
                f_trial = _objective(G, b, gamma, trial)
                if f_trial < f_cur - 1e-15 * max(1.0, abs(f_cur)):
                    x, f_cur = trial, f_trial
                    continue
            f_cur = _descend_by_cd(G, b, gamma, x, f_cur)
            if f_cur is None:
                break
            f_cur = _objective(G, b, gamma, x)
            continue
        x_new = V @ ((V.T @ (b[S] - 0.5 * gamma * theta[S])) / w)
        d = x_new - xs
        # candidate step lengths: the full step and every sign change of a currently non-zero coefficient
        with np.errstate(divide="ignore", invalid="ignore"):
            t_cross = -xs / d
        crossing = (xs != 0) & (np.sign(x_new) != np.sign(xs)) & (t_cross > 0) & (t_cross <= 1)
        ts = np.concatenate([t_cross[crossing], [1.0]])
        cand = xs[None, :] + ts[:, None] * d[None, :]
        f_cand = (np.einsum("ki,ij,kj->k", cand, G_ss, cand) - 2.0 * cand @ b[S]
                  + gamma * np.abs(cand).sum(axis=1))
        k = int(np.argmin(f_cand))
        if f_cand[k] < f_cur - 1e-15 * max(1.0, abs(f_cur)):
            new_s = cand[k]
            if k < crossing.sum():  # stopped where a coefficient crosses zero: make it exactly zero
                new_s[np.flatnonzero(crossing)[k]] = 0.0
            x[S] = new_s
            f_cur = _objective(G, b, gamma, x)
        else:
            # no progress from the sign guess (round-off near the optimum, near-collinear bank):
            # a coordinate-descent sweep always descends
            f_next = _descend_by_cd(G, b, gamma, x, f_cur)
            if f_next is None:
                break  # stationary to round-off
            f_cur = f_next
    grad = 2.0 * (G @ x - b)
    v_nz, v_z = _kkt(grad, x, gamma)
    viol = max(v_nz, v_z) / gamma
    objective = float(np.abs(x).sum() + (x @ (G @ x) - 2.0 * b @ x + target_sq) / gamma)
    return SparseCode(coef=x, objective=objective, n_iter=n_iter, kkt_violation=viol, converged=viol <= tol)
