"""Benchmark of the Eq. (4) sparse-coding solvers on the synergy banks of the Olikkal reproduction.

In one run, on the same problems: our feature-sign solver (``handsyn.synergies.GramProblem``, bank factored once;
compiled, and its NumPy reference with ``jit=False``),
cvxpy with a parametrised problem (``cp.Parameter`` for the gesture and l, DPP so it is compiled once,
Clarabel; timed once per gesture after a first, untimed compile), and
scikit-learn ``Lasso`` (coordinate descent, Gram precomputed, tol 1e-12; Eq. 4 is Lasso with
alpha = l / (2 d)). Banks: the paper's (6 synergies x 5 shifts over 11 joints x 100 samples = 30 x 1100) and a
dense one (6 synergies x every shift -20..20 = 246 x 1100). Problems: the 28 synthetic gestures, l = 0.01 x l_max.

Prints median ms per gesture, the ratio to ours, and the worst relative objective gap to the best of the three.
Run: ``python benchmarks/bench_sparse.py [--repeats N]``.
"""
from __future__ import annotations

import argparse
import time
import warnings

import numpy as np


def _time(fn, repeats: int) -> tuple[float, object]:
    best = np.inf
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    import cvxpy as cp
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.linear_model import Lasso

    from handsyn.synergies import (
        GramProblem,
        build_bank,
        default_reconstructor,
        l1_objective,
        lambda_max,
        synthetic_gesture_profiles,
    )

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="timing repeats per gesture (best is kept)")
    ap.add_argument("--l", type=float, default=0.01, help="relative regularisation (default 0.01)")
    args = ap.parse_args()

    names, P = synthetic_gesture_profiles(100)
    model = default_reconstructor()
    banks = {
        "paper 30x1100 (6 syn x 5 shifts)": model.bank_,
        "dense 246x1100 (6 syn x shifts -20..20)": build_bank(model.synergies_, range(-20, 21))[0],
    }
    print(f"{'bank':<42} {'solver':<26} {'median ms/gesture':>18} {'x ours':>8} {'max rel. obj. gap':>18}")
    for bank_name, bank3 in banks.items():
        B = bank3.reshape(bank3.shape[0], -1)
        m, d = B.shape
        prob = GramProblem(B)
        c_var = cp.Variable(m)
        g_par = cp.Parameter(d)
        l_par = cp.Parameter(nonneg=True)
        # Eq. (4) times l (same minimiser), written so the problem is DPP: compiled once, re-solved per gesture
        cvx = cp.Problem(cp.Minimize(l_par * cp.norm1(c_var) + cp.sum_squares(B.T @ c_var - g_par)))
        lasso = Lasso(alpha=1.0, fit_intercept=False, precompute=prob.gram, tol=1e-12, max_iter=200_000,
                      selection="cyclic")
        times = {"ours (feature-sign)": [], "ours, NumPy (jit=False)": [], "cvxpy (Parameter, Clarabel)": [],
                 "sklearn Lasso (CD, Gram)": []}
        objs = {k: [] for k in times}
        g_par.value, l_par.value = P[0].ravel(), 1.0
        prob.solve(P[0].ravel(), 1.0)  # compile / load the cached kernel, untimed
        cvx.solve(solver=cp.CLARABEL)  # compile once, untimed
        for g3 in P:
            g = g3.ravel()
            l = args.l * lambda_max(B, g)

            def ours(g=g, l=l):
                return prob.solve(g, l).coef

            def ours_numpy(g=g, l=l):
                return prob.solve(g, l, jit=False).coef

            def via_cvxpy(g=g, l=l):
                g_par.value = g
                l_par.value = l
                cvx.solve(solver=cp.CLARABEL)
                return np.asarray(c_var.value)

            def via_lasso(g=g, l=l):
                lasso.set_params(alpha=l / (2 * d))
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", ConvergenceWarning)
                    lasso.fit(B.T, g)
                return lasso.coef_.copy()

            for key, fn in zip(times, (ours, ours_numpy, via_cvxpy, via_lasso)):
                t, c = _time(fn, 1 if fn is via_cvxpy else args.repeats)
                times[key].append(t)
                objs[key].append(l1_objective(c, B, g, l))
        assert cvx.is_dpp()
        best = np.min(np.array([objs[k] for k in objs]), axis=0)
        t_ours = np.median(times["ours (feature-sign)"])
        for key in times:
            med = np.median(times[key])
            gap = float(np.max((np.array(objs[key]) - best) / np.abs(best)))
            print(f"{bank_name:<42} {key:<26} {1e3 * med:>18.3f} {med / t_ours:>8.1f} {gap:>18.2e}")


if __name__ == "__main__":
    main()
