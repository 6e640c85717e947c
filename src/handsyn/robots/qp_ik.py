"""Velocity-level dual-arm inverse kinematics as a QP (paper 004, Eqs. 18-23), solved two ways.

The QP of Eqs. 18-20, for the stacked joint vector of both arms ``theta`` (2n,) and the stacked hand velocities
``rdot`` (2m,)::

    minimise   |thetadot|^2 / 2
    subject to J(theta) thetadot = rdot                         (Eq. 19, J block-diagonal: J_L, J_R)
               xi_minus <= thetadot <= xi_plus                  (Eq. 20)
    xi_minus_i = max(-vmax_i, nu (lower_i - theta_i)),  xi_plus_i = min(vmax_i, nu (upper_i - theta_i)),  nu = 2

* :func:`solve_exact` — an exact active-set QP solver (DAQP by default, quadprog as an alternative), the default
  and the check;
* :class:`RecurrentNetworkSolver` — the simplified recurrent neural network of Eq. 23,
  ``du/dt = gamma (P_Omega(u - (Gamma u + q)) - u)``, integrated by explicit Euler steps until the residual of the
  piecewise-linear system of Eq. 22 is below a tolerance. Pure NumPy: the tested reference.
* :class:`ProjectionSolver` — the same projection equation of Eq. 22 (``thetadot = P_box(J^T lambda)``,
  ``J thetadot = rdot``: the network's equilibrium) solved for ``lambda`` by semismooth Newton steps with a line
  search on the dual, warm-started from the previous control step: ~3 Newton steps where the network takes ~160
  Euler steps, the same solution. Pure NumPy here; :mod:`handsyn.robots.qp_ik_numba` compiles it, fused with the
  kinematics, as the per-step kernel of :class:`handsyn.robots.dual_arm.DualArmIK`.

When no joint velocity inside the bounds gives ``rdot`` exactly (a target moving faster than the arm, or beyond
its reach), both fall back to the best effort inside the bounds: the least-squares velocity
``argmin |J thetadot - rdot|^2 + eps |thetadot|^2`` over the box, reported with ``feasible=False`` and its residual.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from handsyn.errors import InputError

__all__ = ["QPResult", "xi_bounds", "block_jacobian", "ExactQPSolver", "solve_exact", "RecurrentNetworkSolver", "SOLVERS",
           "unreachable", "ProjectionSolver", "dual_newton"]

SOLVERS = ("daqp", "quadprog")
_FALLBACK_EPS = 1e-3     # weight of |thetadot|^2 in the least-squares fallback (1/s^2 relative to m^2/s^2)
_FEAS_TOL = 1e-9         # |J x - rdot|_inf accepted as meeting Eq. 19


@dataclass(frozen=True)
class QPResult:
    """One control step's joint velocity.

    Attributes
    ----------
    velocity : ndarray (2n,)
        Joint velocities, rad/s, within ``[xi_minus, xi_plus]``.
    feasible : bool
        Whether Eq. 19 holds (``|J v - rdot|_inf <= 1e-9``); False: the least-squares best effort.
    residual : float
        ``|J v - rdot|_2``, m/s.
    iterations : int
        Solver iterations (active-set iterations, or Euler steps of the network).
    """

    velocity: np.ndarray
    feasible: bool
    residual: float
    iterations: int


def xi_bounds(theta: np.ndarray, lower: np.ndarray, upper: np.ndarray, vmax: np.ndarray,
              nu: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """The joint-velocity bounds of Eq. 20 (rad/s) from position limits, velocity limits and the posture.

    Parameters
    ----------
    theta, lower, upper : ndarray (2n,)
        Current joints and their position limits, rad.
    vmax : ndarray (2n,)
        Velocity limits, rad/s (symmetric: ``-vmax <= thetadot <= vmax``).
    nu : float
        The paper's feasible-region scale (2 per second): a joint ``d`` rad from a limit may move toward it at
        most ``nu * d`` rad/s, so it slows down and never crosses it.

    Returns
    -------
    xi_minus, xi_plus : ndarray (2n,)
        ``xi_minus <= 0 <= xi_plus`` whenever ``theta`` is within its limits.
    """
    theta = np.asarray(theta, dtype=float)
    lo = np.maximum(-vmax, nu * (lower - theta))
    hi = np.minimum(vmax, nu * (upper - theta))
    return lo, np.maximum(hi, lo)   # a posture outside its limits: the bounds collapse to the way back


def block_jacobian(jacobians: list[np.ndarray]) -> np.ndarray:
    """Block-diagonal stacking of per-arm Jacobians (m, n_i) -> (sum m, sum n_i), the ``J`` of Eq. 19."""
    rows = sum(j.shape[0] for j in jacobians)
    cols = sum(j.shape[1] for j in jacobians)
    out = np.zeros((rows, cols))
    r = c = 0
    for j in jacobians:
        out[r:r + j.shape[0], c:c + j.shape[1]] = j
        r += j.shape[0]
        c += j.shape[1]
    return out


def _check(J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, ...]:
    J = np.asarray(J, dtype=float)
    rdot = np.asarray(rdot, dtype=float)
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    if J.ndim != 2 or rdot.shape != (J.shape[0],) or lo.shape != (J.shape[1],) or hi.shape != lo.shape:
        raise InputError(f"QP shapes do not agree: J {J.shape}, rdot {rdot.shape}, bounds {lo.shape}/{hi.shape}; "
                         f"expected J (m, n), rdot (m,), bounds (n,)")
    return J, rdot, lo, hi


def _check_values(J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    """Raise on non-finite data or crossed bounds (called on the failure paths only: a NaN anywhere makes the
    residual NaN, so the per-step cost of checking is one ``isfinite``)."""
    for name, a in (("Jacobian", J), ("hand velocity", rdot), ("lower bound", lo), ("upper bound", hi)):
        if not np.all(np.isfinite(a)):
            raise InputError(f"QP data must be finite: the {name} holds NaN or inf")
    if (lo > hi).any():
        raise InputError(f"QP bounds are crossed at joints {np.flatnonzero(lo > hi).tolist()}")


def _fallback_qp(J: np.ndarray, rdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hessian and linear term of ``|J x - rdot|^2 / 2 + eps |x|^2 / 2`` (the best effort within the box)."""
    H = J.T @ J
    H[np.diag_indices_from(H)] += _FALLBACK_EPS
    return H, -(J.T @ rdot)


def _result(x: np.ndarray, J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray, it: int,
            hard: bool) -> QPResult:
    x = np.minimum(np.maximum(x, lo), hi)   # solvers meet the bounds to ~1e-12; make them exact
    r = J @ x - rdot
    if not np.isfinite(r @ r):
        _check_values(J, rdot, lo, hi)
        raise InputError("the QP solver returned a non-finite joint velocity")
    scale = max(1.0, float(np.abs(rdot).max())) if rdot.size else 1.0
    feasible = hard and (not r.size or float(np.abs(r).max()) <= _FEAS_TOL * scale)
    return QPResult(x, bool(feasible), float(np.sqrt(r @ r)), int(it))


class ExactQPSolver:
    """Solve Eqs. 18-20 exactly with an active-set QP solver; fall back to the least-squares best effort.

    Parameters
    ----------
    method : {"daqp", "quadprog"}
        quadprog calls a target reachable only at the velocity bounds "inconsistent" (it needs the equality
        rows and active bounds to be linearly independent); it then takes the fallback, like DAQP on a truly
        unreachable target.
    """

    def __init__(self, method: str = "daqp") -> None:
        if method not in SOLVERS:
            raise InputError(f"unknown QP solver {method!r}; expected one of {', '.join(SOLVERS)}")
        self.method = method
        self._shape: tuple[int, int] | None = None

    def _prepare(self, m: int, n: int) -> None:
        # buffers reused every control step (the step is ~10 us; allocations would be a third of it)
        self._shape = (m, n)
        self._H = np.eye(n)
        self._f = np.zeros(n)
        self._bu = np.empty(n + m)
        self._bl = np.empty(n + m)
        self._sense = np.zeros(n + m, dtype=np.int32)
        self._sense[n:] = 5          # DAQP: equality rows
        self._box_sense = np.zeros(n, dtype=np.int32)
        self._none = np.zeros((0, n))
        self._C = np.zeros((n, m + 2 * n))   # quadprog: C' x >= b
        self._C[:, m:m + n] = np.eye(n)
        self._C[:, m + n:] = -np.eye(n)
        self._b = np.empty(m + 2 * n)

    def solve(self, J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> QPResult:
        """Joint velocities for one control step.

        Parameters
        ----------
        J : ndarray (2m, 2n)
            Stacked Jacobian of Eq. 19 (m/rad).
        rdot : ndarray (2m,)
            Desired hand velocities, m/s.
        lo, hi : ndarray (2n,)
            ``xi_minus``, ``xi_plus`` of Eq. 20, rad/s.
        """
        J, rdot, lo, hi = _check(J, rdot, lo, hi)
        m, n = J.shape
        if self._shape != (m, n):
            self._prepare(m, n)
        if self.method == "daqp":
            import daqp  # optional compiled solver

            self._bu[:n] = hi
            self._bu[n:] = rdot
            self._bl[:n] = lo
            self._bl[n:] = rdot
            x, _, flag, info = daqp.solve(self._H, self._f, np.ascontiguousarray(J), self._bu, self._bl,
                                          self._sense)
            if flag >= 1:
                return _result(x, J, rdot, lo, hi, info["iterations"], hard=True)
            _check_values(J, rdot, lo, hi)
            H, f = _fallback_qp(J, rdot)
            x, _, flag, info = daqp.solve(H, f, self._none, hi, lo, self._box_sense)
            if flag < 1:
                raise InputError(f"DAQP could not solve the fallback QP (exit flag {flag})")
            return _result(x, J, rdot, lo, hi, info["iterations"], hard=False)
        import quadprog  # optional compiled solver

        self._C[:, :m] = J.T
        self._b[:m] = rdot
        self._b[m:m + n] = lo
        self._b[m + n:] = -hi
        try:
            x = quadprog.solve_qp(self._H, self._f, self._C, self._b, m)[0]
            return _result(x, J, rdot, lo, hi, 0, hard=True)
        except ValueError:   # "constraints are inconsistent, no solution"
            _check_values(J, rdot, lo, hi)
            H, f = _fallback_qp(J, rdot)
            x = quadprog.solve_qp(H, -f, self._C[:, m:], self._b[m:], 0)[0]
            return _result(x, J, rdot, lo, hi, 0, hard=False)


def solve_exact(J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                method: str = "daqp") -> QPResult:
    """One-off :meth:`ExactQPSolver.solve` (a loop should keep one :class:`ExactQPSolver`)."""
    return ExactQPSolver(method).solve(J, rdot, lo, hi)


class RecurrentNetworkSolver:
    """The simplified recurrent neural network of Eq. 23, integrated with explicit Euler steps (NumPy).

    State ``u = [thetadot; lambda]`` (2n + 2m,), ``Gamma = [[I, -J^T], [J, 0]]``, ``q = [0; -rdot]``, ``Omega``
    the box ``[xi_minus, xi_plus] x [-w, w]^{2m}`` with ``w = 1e10``. Each step
    ``u <- u + h (P_Omega(u - (Gamma u + q)) - u)`` with ``h = gamma * dt``; it stops when the residual of Eq. 22,
    ``|P_Omega(u - (Gamma u + q)) - u|_inf``, is below ``tol``.

    On an unreachable ``rdot`` the network never settles (``thetadot`` sits on its bounds while ``lambda`` grows
    without end), so every few steps the residual ``d = rdot - J thetadot`` is tried as a Farkas certificate:
    when ``max over the box of (J^T d)' x < d' rdot`` no joint velocity inside the bounds meets Eq. 19, and the
    network stops at once (exactly; a reachable ``rdot`` can never pass the test). The least-squares fallback is
    then solved by projected gradient steps with Nesterov momentum (restarted when it stops descending): the plain
    network needs ~10,000 steps on it, this a few hundred. Both phases are bounded by ``max_steps`` and all of one
    solve by ``max_seconds``; past a bound the answer is the best effort so far, inside the bounds, with
    ``feasible=False``.

    Parameters
    ----------
    step : float
        ``h = gamma * dt`` of one Euler step (dimensionless), 0 < h <= 1.
    tol : float
        Stopping residual of Eq. 22 (rad/s and m/s).
    max_steps : int
        Most steps of each phase (the network; the fallback).
    precondition : bool
        Replace Eq. 19 by the equivalent ``L^-1 J thetadot = L^-1 rdot`` with ``L L^T = J J^T`` (same feasible
        set, same solution): the network's convergence rate no longer depends on the conditioning of ``J``. The
        paper's plain network is ``precondition=False`` (far more steps near a singular posture).
    max_seconds : float or None
        Wall-clock bound of one solve, s (None: only ``max_steps``).
    """

    def __init__(self, step: float = 0.5, tol: float = 1e-10, max_steps: int = 20000,
                 precondition: bool = True, max_seconds: float | None = None) -> None:
        if not 0 < step <= 1:
            raise InputError(f"Euler step h = gamma * dt must be in (0, 1], got {step}")
        if not (isinstance(max_steps, (int, np.integer)) and 1 <= max_steps <= 10_000_000):
            raise InputError(f"max_steps must be an integer in [1, 10000000], got {max_steps!r}")
        if max_seconds is not None and not (np.isfinite(max_seconds) and max_seconds > 0):
            raise InputError(f"max_seconds must be a finite number > 0 (or None), got {max_seconds!r}")
        self.step = step
        self.tol = tol
        self.max_steps = int(max_steps)
        self.precondition = precondition
        self.max_seconds = max_seconds

    def solve(self, J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray,
              u0: np.ndarray | None = None, max_seconds: float | None = None) -> QPResult:
        """Joint velocities (2n,) solving Eqs. 18-20 (see :func:`solve_exact` for the arguments).

        ``u0`` (2n + 2m,) warm-starts the network from the previous control step's state; ``max_seconds``
        overrides the solver's wall-clock bound for this solve.
        """
        J, rdot, lo, hi = _check(J, rdot, lo, hi)
        _check_values(J, rdot, lo, hi)
        if not 0 < self.step <= 1:
            raise InputError(f"Euler step h = gamma * dt must be in (0, 1], got {self.step}")
        budget = self.max_seconds if max_seconds is None else max_seconds
        deadline = None if budget is None else time.monotonic() + budget
        Jw, rw = J, rdot
        if self.precondition:
            try:
                L = np.linalg.cholesky(J @ J.T)
                Jw = np.linalg.solve(L, J)
                rw = np.linalg.solve(L, rdot)
            except np.linalg.LinAlgError:   # rank-deficient J: keep the plain network
                pass
        x, it, ok = self._run_equality(Jw, rw, lo, hi, u0, deadline)
        if ok:
            return _result(x, J, rdot, lo, hi, it, hard=True)
        H, f = _fallback_qp(J, rdot)
        x, it2 = self._run_box(H, f, lo, hi, np.clip(x, lo, hi), deadline)
        return _result(x, J, rdot, lo, hi, it + it2, hard=False)

    def _run_equality(self, J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                      u0: np.ndarray | None, deadline: float | None = None) -> tuple[np.ndarray, int, bool]:
        n, m = J.shape[1], J.shape[0]
        w = 1e10
        x = np.zeros(n) if u0 is None else np.asarray(u0[:n], dtype=float).copy()
        lam = np.zeros(m) if u0 is None else np.asarray(u0[n:], dtype=float).copy()
        h = self.step
        for k in range(1, self.max_steps + 1):
            # P_Omega(u - (Gamma u + q)) - u, split into its theta-dot and lambda parts
            ex = np.clip(J.T @ lam, lo, hi) - x                # x - (x - J^T lam) = J^T lam
            el = np.clip(lam - (J @ x - rdot), -w, w) - lam
            if max(np.abs(ex).max(initial=0.0), np.abs(el).max(initial=0.0)) < self.tol:
                x += h * ex
                return x, k, True
            if k % 8 == 0:
                if unreachable(J, rdot, lo, hi, rdot - J @ x):   # Eq. 19 cannot hold within the bounds
                    return x, k, False
                if deadline is not None and k % 256 == 0 and time.monotonic() > deadline:
                    return x, k, False
            x += h * ex
            lam += h * el
            if np.abs(lam).max(initial=0.0) >= w:   # Eq. 19 unreachable within the bounds: lambda runs away
                return x, k, False
        return x, self.max_steps, False

    def _run_box(self, H: np.ndarray, f: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 x0: np.ndarray | None = None, deadline: float | None = None) -> tuple[np.ndarray, int]:
        """The box-constrained fallback ``min x'Hx/2 + f'x``: projected gradient steps of length ``1 / |H|_2``
        with Nesterov momentum, restarted whenever the objective would rise (a bounded, monotone descent)."""
        s = 1.0 / max(np.linalg.norm(H, 2), 1e-12)
        x = np.clip(np.zeros_like(f) if x0 is None else x0, lo, hi)
        y, t = x.copy(), 1.0
        for k in range(1, self.max_steps + 1):
            nxt = np.clip(y - s * (H @ y + f), lo, hi)
            if np.abs(nxt - y).max(initial=0.0) < self.tol * s and np.abs(nxt - x).max(initial=0.0) < self.tol * s:
                return nxt, k
            if (H @ y + f) @ (nxt - x) > 0:   # momentum overshot: restart from the last point
                y, t = x.copy(), 1.0
                continue
            t_next = (1.0 + np.sqrt(1.0 + 4.0 * t * t)) / 2.0
            y = nxt + ((t - 1.0) / t_next) * (nxt - x)
            x, t = nxt, t_next
            if deadline is not None and k % 256 == 0 and time.monotonic() > deadline:
                return x, k
        return x, self.max_steps


def unreachable(J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray, d: np.ndarray) -> bool:
    """Whether ``d`` proves that no ``lo <= x <= hi`` gives ``J x = rdot`` (Farkas: the largest ``(J^T d)' x``
    over the box is below ``d' rdot``, so ``d' (rdot - J x) > 0`` for every such ``x``).

    A margin of 1e-9 of the magnitudes involved keeps rounding from ever calling a reachable ``rdot`` unreachable.
    """
    g = J.T @ d
    top = float(np.maximum(g * lo, g * hi).sum())
    dr = float(d @ rdot)
    scale = float(np.abs(g) @ np.maximum(np.abs(lo), np.abs(hi))) + abs(dr)
    return dr - top > 1e-9 * scale and dr - top > 0.0


# ---- Eq. 22 by semismooth Newton on the dual ----------------------------------------------------------------------
NEWTON_OK, NEWTON_UNREACHABLE, NEWTON_STALLED = 0, 1, 2
NEWTON_TOL = 1e-12       # stopping |gradient|_inf of the dual, relative to max(1, |rdot|_inf)
NEWTON_MAX_ITER = 60
_NEWTON_REG = 1e-12      # Tikhonov term of the Newton matrix, relative to its largest diagonal entry
_ARMIJO = 1e-4


def _dual_value(J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray, lam: np.ndarray, eps: float,
                sigma: float) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    u = (J.T @ lam) / eps
    x = np.minimum(np.maximum(u, lo), hi)
    g = rdot - J @ x - sigma * lam
    val = float(lam @ rdot - 0.5 * sigma * (lam @ lam) - eps * (u @ x - 0.5 * (x @ x)))
    return val, u, x, g


def dual_newton(J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray, lam0: np.ndarray | None = None,
                eps: float = 1.0, sigma: float = 0.0, tol: float = NEWTON_TOL,
                max_iter: int = NEWTON_MAX_ITER) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Solve ``min eps |x|^2 / 2 + sigma |s|^2 / 2`` s.t. ``J x + sigma s = rdot``, ``lo <= x <= hi`` on its dual.

    ``sigma = 0, eps = 1`` is the QP of Eqs. 18-20; ``sigma = 1, eps = 1e-3`` the least-squares best effort
    (``|J x - rdot|^2 + eps |x|^2``, always solvable). The primal point is ``x = clip(J^T lambda / eps, lo, hi)``
    (for the QP: Eq. 22's projection equation), and ``lambda`` maximises the concave, piecewise-quadratic dual
    ``rdot' lambda - sigma |lambda|^2 / 2 - max_box(lambda' J x - eps |x|^2 / 2)``, whose gradient is
    ``rdot - J x - sigma lambda``. Each step solves ``(J_F J_F^T / eps + sigma I) d = gradient`` on the joints
    ``F`` strictly inside their bounds, then backtracks (Armijo) on the dual value; on the right active set one
    full step is exact.

    Parameters
    ----------
    J : ndarray (m, n)
    rdot : ndarray (m,)
    lo, hi : ndarray (n,)
    lam0 : ndarray (m,), optional
        Warm start (the previous control step's multipliers); default zeros.
    eps, sigma : float
    tol : float
        Stop when ``|gradient|_inf <= tol * max(1, |rdot|_inf)``.
    max_iter : int

    Returns
    -------
    x : ndarray (n,)
    lam : ndarray (m,)
    iterations : int
    status : int
        0 solved; 1 ``rdot`` unreachable within the bounds (the gradient passed :func:`unreachable`; only with
        ``sigma = 0``); 2 stalled (line search or ``max_iter`` exhausted).
    """
    m = J.shape[0]
    lam = np.zeros(m) if lam0 is None else np.array(lam0, dtype=float)
    scale = max(1.0, float(np.abs(rdot).max(initial=0.0)))
    val, u, x, g = _dual_value(J, rdot, lo, hi, lam, eps, sigma)
    for it in range(max_iter + 1):
        gn = float(np.abs(g).max(initial=0.0))
        if gn <= tol * scale:
            return x, lam, it, NEWTON_OK
        if it == max_iter:
            break
        # an unbounded dual: lambda runs off along a Farkas certificate; its gradient or itself proves it
        if sigma == 0.0 and (unreachable(J, rdot, lo, hi, g) or (it > 0 and unreachable(J, rdot, lo, hi, lam))):
            return x, lam, it, NEWTON_UNREACHABLE
        free = (u > lo) & (u < hi)
        Jf = J[:, free]
        M = (Jf @ Jf.T) / eps
        M[np.diag_indices(m)] += sigma + _NEWTON_REG * max(1.0, float(M.diagonal().max(initial=0.0)))
        d = np.linalg.solve(M, g)
        slope = float(g @ d)
        alpha = 1.0
        for _ in range(40):
            lam_n = lam + alpha * d
            val_n, u_n, x_n, g_n = _dual_value(J, rdot, lo, hi, lam_n, eps, sigma)
            # near the solution rounding hides the dual's increase: a halved gradient at an unchanged value counts
            if val_n >= val + _ARMIJO * alpha * slope or (val_n >= val - 1e-13 * max(1.0, abs(val))
                                                          and float(np.abs(g_n).max()) <= 0.5 * gn):
                break
            alpha *= 0.5
        else:
            return x, lam, it, NEWTON_STALLED
        lam, val, u, x, g = lam_n, val_n, u_n, x_n, g_n
    return x, lam, max_iter, NEWTON_STALLED


class ProjectionSolver:
    """Eqs. 18-20 through Eq. 22's projection equation, solved by semismooth Newton steps (NumPy reference).

    Same solution as :func:`solve_exact` (to ~1e-12 rad/s), same fallback (the least-squares best effort inside the
    bounds, solved by the same Newton method on its dual) when the network's Farkas test proves ``rdot``
    unreachable. Keeps the last multipliers as the next solve's warm start (:attr:`multipliers`), as a control loop
    would; ``warm_start=False`` starts every solve from zero.

    Parameters
    ----------
    tol : float
        Stopping gradient of the dual, relative to ``max(1, |rdot|_inf)``.
    max_iter : int
        Newton steps of each phase; a stalled solve (never seen on the benchmark's problems) is handed to
        :class:`RecurrentNetworkSolver`.
    warm_start : bool
    """

    def __init__(self, tol: float = NEWTON_TOL, max_iter: int = NEWTON_MAX_ITER, warm_start: bool = True) -> None:
        if not (isinstance(max_iter, (int, np.integer)) and 1 <= max_iter <= 100_000):
            raise InputError(f"max_iter must be an integer in [1, 100000], got {max_iter!r}")
        if not (np.isfinite(tol) and tol > 0):
            raise InputError(f"tol must be a finite number > 0, got {tol!r}")
        self.tol, self.max_iter, self.warm_start = float(tol), int(max_iter), bool(warm_start)
        self.multipliers: np.ndarray | None = None

    def solve(self, J: np.ndarray, rdot: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> QPResult:
        """Joint velocities (n,) solving Eqs. 18-20 (arguments as :func:`solve_exact`)."""
        J, rdot, lo, hi = _check(J, rdot, lo, hi)
        _check_values(J, rdot, lo, hi)
        lam0 = self.multipliers if self.warm_start and self.multipliers is not None \
            and self.multipliers.shape == rdot.shape else None
        x, lam, it, status = dual_newton(J, rdot, lo, hi, lam0, tol=self.tol, max_iter=self.max_iter)
        if status == NEWTON_OK:
            self.multipliers = lam
            return _result(x, J, rdot, lo, hi, it, hard=True)
        self.multipliers = None
        if status == NEWTON_STALLED:
            return RecurrentNetworkSolver().solve(J, rdot, lo, hi)
        xs, _, it2, st2 = dual_newton(J, rdot, lo, hi, None, eps=_FALLBACK_EPS, sigma=1.0, tol=self.tol,
                                      max_iter=self.max_iter)
        if st2 != NEWTON_OK:
            return RecurrentNetworkSolver().solve(J, rdot, lo, hi)
        return _result(xs, J, rdot, lo, hi, it + it2, hard=False)
