"""Dual-arm velocity QP (paper 004, Eqs. 18-23): exact solver vs the recurrent network vs mink, per control step.

Problems: ``N`` random feasible control steps of the ``dual_iiwa`` robot: a posture drawn uniformly inside 90 % of
the joint ranges, the QP bounds of Eq. 20 there (nu = 2), and hand velocities ``J v`` of a joint velocity ``v``
drawn inside those bounds (so a solution exists). Each solver solves every problem from a cold start; the table
gives the median time of one control step:

* ``qp only``: the QP solve (Jacobians given);
* ``step``: MuJoCo kinematics + the two hand Jacobians + the QP + the integration (``DualArmIK.step``), the
  same work as mink's ``solve_ik`` + ``integrate_inplace`` with two position-only frame tasks, a configuration
  limit and a velocity limit (mink's QP is a least-squares IK, not Eq. 18; it is the anchor for the step cost).

``--json`` ends with one line: problems, max_abs_diff (network vs exact, rad/s), limit_violations (solutions
outside their bounds, any solver), default_us, network_us, mink_us (medians per control step).

    python benchmarks/bench_dualarm.py [--problems 1000] [--json]
"""
from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from handsyn.robots.dual_arm import DualArmIK  # noqa: E402
from handsyn.robots.qp_ik import ExactQPSolver, RecurrentNetworkSolver, xi_bounds  # noqa: E402


def problems(ik: DualArmIK, n: int, seed: int = 0) -> list[tuple[np.ndarray, ...]]:
    rng = np.random.default_rng(seed)
    s = ik.spec
    out = []
    for _ in range(n):
        q = rng.uniform(0.9 * s.lower, 0.9 * s.upper)
        _, J = ik.jacobian(q)
        lo, hi = xi_bounds(q, s.lower, s.upper, s.velocity)
        v = rng.uniform(lo, hi)
        out.append((q, J, J @ v, lo, hi))
    return out


def timed(fn, reps: int = 1) -> float:
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t0) / reps * 1e6


def mink_step_us(probs: list[tuple[np.ndarray, ...]], ik: DualArmIK, dt: float) -> float | None:
    try:
        import mink
    except ImportError:
        print("mink is not installed (pip install 'handsyn[bench]'): its row is skipped")
        return None
    model = ik.kin.model
    cfg = mink.Configuration(model)
    tasks = [mink.FrameTask(s, "site", position_cost=1.0, orientation_cost=0.0) for s in ik.hand_sites]
    names = [model.joint(i).name for i in range(model.njnt)]
    limits = [mink.ConfigurationLimit(model),
              mink.VelocityLimit(model, dict(zip(names, ik.spec.velocity)))]
    times = []
    for q, J, rdot, _, _ in probs:
        cfg.update(q)
        p = ik.hands(q)
        goal = p + rdot.reshape(-1, 3) * dt   # the same hand displacement as the QP's velocity
        for t, g in zip(tasks, goal):
            t.set_target(mink.SE3.from_translation(g))
        t0 = time.perf_counter()
        cfg.update(q)
        vel = mink.solve_ik(cfg, tasks, dt, solver="daqp", damping=1e-6, limits=limits)
        cfg.integrate_inplace(vel, dt)
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", type=int, default=1000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    dt = 0.01
    with threadpool_limits(1):
        ik = DualArmIK("dual_iiwa")
        probs = problems(ik, args.problems)
        exact, qp = ExactQPSolver("daqp"), ExactQPSolver("quadprog")
        net = RecurrentNetworkSolver()
        plain = RecurrentNetworkSolver(precondition=False, max_steps=20000)
        rows: dict[str, list[float]] = {k: [] for k in ("daqp", "quadprog", "network", "network (plain)")}
        steps: list[int] = []
        plain_ok = 0
        diffs, qp_diffs, violations, infeasible = [], [], 0, 0
        for i, (q, J, rdot, lo, hi) in enumerate(probs):
            r_exact = exact.solve(J, rdot, lo, hi)
            rows["daqp"].append(timed(lambda: exact.solve(J, rdot, lo, hi), 3))
            r_qp = qp.solve(J, rdot, lo, hi)
            rows["quadprog"].append(timed(lambda: qp.solve(J, rdot, lo, hi), 3))
            t0 = time.perf_counter()
            r_net = net.solve(J, rdot, lo, hi)
            rows["network"].append((time.perf_counter() - t0) * 1e6)
            steps.append(r_net.iterations)
            if i < 100:   # the paper's network without preconditioning: slow, so on the first 100 only
                t0 = time.perf_counter()
                r_plain = plain.solve(J, rdot, lo, hi)
                rows["network (plain)"].append((time.perf_counter() - t0) * 1e6)
                plain_ok += bool(r_plain.feasible and np.abs(r_plain.velocity - r_exact.velocity).max() < 1e-6)
            infeasible += not r_exact.feasible
            diffs.append(float(np.abs(r_net.velocity - r_exact.velocity).max()))
            if r_qp.feasible:
                qp_diffs.append(float(np.abs(r_qp.velocity - r_exact.velocity).max()))
            for r in (r_exact, r_qp, r_net):
                violations += int(np.any(r.velocity < lo - 1e-12) or np.any(r.velocity > hi + 1e-12))
        # whole control steps
        step_rows: dict[str, list[float]] = {}
        for name in ("daqp", "network"):
            ctl = DualArmIK("dual_iiwa", solver=name)
            ts = []
            for q, J, rdot, _, _ in probs[: min(len(probs), 300)]:
                tg = ctl.hands(q) + rdot.reshape(-1, 3) / ctl.gain
                t0 = time.perf_counter()
                ctl.step(q, tg, dt)
                ts.append((time.perf_counter() - t0) * 1e6)
            step_rows[name] = ts
        mink_us = mink_step_us(probs[: min(len(probs), 300)], ik, dt)
        numba_us, numba_cold = network_numba(probs)

    med = {k: float(np.median(v)) for k, v in rows.items() if v}
    print(f"dual_iiwa, {len(probs)} random feasible control steps (14 joints, 6 hand velocities); "
          f"daqp called {infeasible} of them infeasible")
    print(f"{'solver':<28}{'QP only, us':>14}{'control step, us':>20}")
    print(f"{'daqp (default)':<28}{med['daqp']:>14.1f}{np.median(step_rows['daqp']):>20.1f}")
    print(f"{'quadprog':<28}{med['quadprog']:>14.1f}{'':>20}")
    print(f"{'network, Eq. 23 (NumPy)':<28}{med['network']:>14.1f}{np.median(step_rows['network']):>20.1f}"
          f"   Euler steps median {np.median(steps):.0f}, max {max(steps)}")
    if numba_us is not None:
        print(f"{'network, Eq. 23 (numba)':<28}{numba_us:>14.1f}{'':>20}   first call (compile/cache load) "
              f"{numba_cold:.2f} s")
    print(f"{'network, no precondition':<28}{med['network (plain)']:>14.1f}{'':>20}"
          f"   converged to 1e-6 in {plain_ok}/{len(rows['network (plain)'])} (20 000 steps max)")
    if mink_us is not None:
        print(f"{'mink solve_ik (anchor)':<28}{'':>14}{mink_us:>20.1f}")
    print(f"network vs daqp: max |diff| {max(diffs):.2e} rad/s; quadprog vs daqp {max(qp_diffs, default=0):.2e} "
          f"({len(qp_diffs)} solved by quadprog's hard QP); solutions outside their bounds: {violations}")
    if args.json:
        print(json.dumps({"problems": len(probs), "max_abs_diff": max(diffs), "limit_violations": violations,
                          "default_us": float(np.median(step_rows["daqp"])),
                          "network_us": float(np.median(step_rows["network"])),
                          "mink_us": mink_us}))


def network_numba(probs: list[tuple[np.ndarray, ...]]) -> tuple[float | None, float]:
    try:
        from handsyn.robots.qp_ik_numba import network_solve_numba
    except ImportError:
        print("numba is not installed: the compiled network row is skipped")
        return None, 0.0
    q, J, rdot, lo, hi = probs[0]
    t0 = time.perf_counter()
    network_solve_numba(J, rdot, lo, hi)
    cold = time.perf_counter() - t0
    ts, diff = [], 0.0
    exact = ExactQPSolver("daqp")
    for q, J, rdot, lo, hi in probs:
        t0 = time.perf_counter()
        r = network_solve_numba(J, rdot, lo, hi)
        ts.append((time.perf_counter() - t0) * 1e6)
        diff = max(diff, float(np.abs(r.velocity - exact.solve(J, rdot, lo, hi).velocity).max()))
    print(f"numba network vs daqp: max |diff| {diff:.2e} rad/s")
    return float(np.median(ts)), cold


if __name__ == "__main__":
    main()
