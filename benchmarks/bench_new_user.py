"""Benchmark of the new-user synergy fit, in one run (python benchmarks/bench_new_user.py).

1. The exact L1 fit of the user's Tucker factor (Eq. 4): our screened dual LP and the full dual LP against the
   naive primal LP (all HiGHS) on
   the real problem (23 joints x 250 adaptation samples = 5750 residuals, 3 subject factors), and against cvxpy
   (if installed); the optimum of each.
2. The Tucker decomposition (HOOI from HOSVD) of the gallery tensor 23 x 4000 x 3: ours against tensorly's
   ``tucker`` (if installed), time and relative error at the same ranks.
3. New-user fit time per method (adapt one left-out user from 250 samples; ``auto`` includes its nested
   validation at fit).

Needs ../shared/data/cyberglove_grasps (or $HANDSYN_SHARED_DATA).
"""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from handsyn.synergies.l1_fit import l1_fit
from handsyn.evaluation import every_nth_splits
from handsyn.synergies.new_user import ADAPT_STEP, METHODS, NewUserSynergies, load_subject_recordings
from handsyn.synergies.tucker import hooi

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("HANDSYN_SHARED_DATA", ROOT.parent / "shared" / "data"))


def timed(fn, repeat: int = 3) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> int:
    X, labels, _ = load_subject_recordings(SHARED / "cyberglove_grasps" / "reach_to_grasp.npz")
    gallery, user = X[:-1], X[-1]
    [(ad, sc)] = every_nth_splits(X.shape[1], ADAPT_STEP)
    print(f"gallery: subjects {labels[:-1]}, new user {labels[-1]}; {len(ad)} adaptation samples, {len(sc)} scored")

    model = NewUserSynergies("tucker", 3).fit(gallery)
    D = np.einsum("ijs,nj->ins", model.core_, model.sample_factors_[ad]).reshape(-1, model.n_subjects_)
    f = user[ad].T.ravel()
    print(f"\n1. L1 fit of the user factor: D {D.shape}")
    rows = []
    for name, fn in (("screened dual LP (default)", lambda: l1_fit(D, f, "auto")),
                     ("dual LP (HiGHS)", lambda: l1_fit(D, f, "dual")),
                     ("primal LP (naive, HiGHS)", lambda: l1_fit(D, f, "primal"))):
        t, p = timed(fn)
        rows.append((name, t, float(np.abs(f - D @ p).sum())))
    try:
        import cvxpy as cp
        var = cp.Variable(D.shape[1])
        prob = cp.Problem(cp.Minimize(cp.norm1(f - D @ var)))
        t, _ = timed(lambda: prob.solve(), repeat=1)
        rows.append(("cvxpy (default solver)", t, float(np.abs(f - D @ var.value).sum())))
    except ImportError:
        print("   cvxpy not installed: that row is skipped")
    base = rows[0][1]
    for name, t, obj in rows:
        print(f"   {name:<26} {t * 1e3:9.2f} ms  ({t / base:6.1f}x)  objective {obj:.10g}")

    T = np.transpose(gallery, (2, 1, 0))
    ranks = (T.shape[0], 8, T.shape[2])
    print(f"\n2. Tucker decomposition of the gallery tensor {T.shape}, ranks {ranks}")
    t_ours, td = timed(lambda: hooi(T, ranks))
    print(f"   ours (HOSVD + HOOI)        {t_ours * 1e3:9.2f} ms  relative error {td.error:.6f}  ({td.n_iter} sweeps)")
    try:
        import tensorly as tl
        from tensorly.decomposition import tucker
        t_tl, (core, factors) = timed(lambda: tucker(tl.tensor(T), rank=list(ranks), init="svd", tol=1e-10,
                                                     n_iter_max=100))
        err = float(np.linalg.norm(T - tl.tucker_to_tensor((core, factors))) / np.linalg.norm(T))
        print(f"   tensorly tucker            {t_tl * 1e3:9.2f} ms  relative error {err:.6f}  ({t_tl / t_ours:.1f}x ours)")
    except ImportError:
        print("   tensorly not installed: that row is skipped (pip install tensorly)")

    print("\n3. New-user synergies, k = 3: fit on the gallery, adapt to the new user")
    print(f"   {'method':<10} {'fit (ms)':>10} {'adapt (ms)':>11} {'MAE (deg)':>10}")
    for m in METHODS:
        t_fit, est = timed(lambda: NewUserSynergies(m, 3).fit(gallery), repeat=1 if m == "auto" else 3)
        t_ad, syn = timed(lambda: est.adapt(user[ad], ad))
        print(f"   {m:<10} {t_fit * 1e3:10.1f} {t_ad * 1e3:11.2f} {np.degrees(syn.mean_absolute_error(user[sc])):10.3f}")
    return 0


if __name__ == "__main__":
    with threadpool_limits(1):
        raise SystemExit(main())
