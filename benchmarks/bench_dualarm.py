"""Dual-arm velocity QP (paper 004, Eqs. 18-23): exact solver vs the recurrent network vs mink, per control step.

Part 1, the control step for one and for two 7-DoF arms (``dual_iiwa``; one arm = its right arm, ``joints=right
j1-j7``): ``DualArmIK.step`` with DAQP (main's default before), the Eq. 22 Newton solver in NumPy + MuJoCo (the
reference) and compiled (the default), and mink's ``solve_ik`` + ``integrate_inplace`` (position-only frame tasks,
configuration and velocity limits), interleaved problem by problem (each method in turn, rotating the order), on
random steps (a random posture, a feasible target) and on a tracking loop (a target circling in front, 0.5 Hz,
r = 8 cm, 12 cm ahead of and 8 cm above the rest pose: reachable; warm-started as in a real loop). Medians and p90 of one control step, µs; the load average is printed.

Part 2, the QP alone (two arms):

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

    python benchmarks/bench_dualarm.py [--problems 1000] [--steps 600] [--json]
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


RIGHT = tuple(f"right_j{i}" for i in range(1, 8))


def _controllers(arms: int) -> dict[str, DualArmIK]:
    kw = {} if arms == 2 else {"hand_sites": ("right_palm",), "joints": RIGHT}
    return {"daqp (main's default)": DualArmIK("dual_iiwa", solver="daqp", **kw),
            "Newton, NumPy reference": DualArmIK("dual_iiwa", solver="projection", jit=False, **kw),
            "Newton, compiled (default)": DualArmIK("dual_iiwa", solver="projection", **kw)}


class _Mink:
    """mink's solve_ik + integrate_inplace with the hands of ``ik`` as position-only frame tasks."""

    def __init__(self, ik: DualArmIK) -> None:
        import mink

        self.mink, model = mink, ik.kin.model
        self.cfg = mink.Configuration(model)
        self.tasks = [mink.FrameTask(s, "site", position_cost=1.0, orientation_cost=0.0) for s in ik.hand_sites]
        names = [model.joint(i).name for i in range(model.njnt)]
        self.limits = [mink.ConfigurationLimit(model), mink.VelocityLimit(model, dict(zip(names, ik.spec.velocity)))]

    def step(self, q: np.ndarray, goals: np.ndarray, dt: float) -> np.ndarray:
        self.cfg.update(q)
        for t, g in zip(self.tasks, goals):
            t.set_target(self.mink.SE3.from_translation(g))
        vel = self.mink.solve_ik(self.cfg, self.tasks, dt, solver="daqp", damping=1e-6, limits=self.limits)
        self.cfg.integrate_inplace(vel, dt)
        return self.cfg.q.copy()


def control_steps(arms: int, n_random: int, n_track: int, dt: float = 0.01) -> dict[str, object]:
    """Part 1 for ``arms`` arms: per-step times (µs) of each controller and mink, and their agreement."""
    ctl = _controllers(arms)
    ref = ctl["daqp (main's default)"]
    try:
        mk = _Mink(ref)
    except ImportError:
        print("mink is not installed (pip install 'handsyn[bench]'): its rows are skipped")
        mk = None
    names = list(ctl) + (["mink solve_ik (anchor)"] if mk is not None else [])
    s = ref.spec
    rng = np.random.default_rng(arms)
    for c in ctl.values():   # compile / load the kernel, warm MuJoCo
        c.step(s.safe, c.hands(s.safe), dt)
    times = {w: {k: [] for k in names} for w in ("random", "tracking")}
    diff, violations, feasible = 0.0, 0, 0
    # random steps: a posture inside 90 % of the ranges, a target the hand can reach in one step at the gain
    for i in range(n_random):
        q = rng.uniform(0.9 * s.lower, 0.9 * s.upper)
        hands = ref.hands(q)
        tg = hands + rng.normal(0.0, 0.004, hands.shape)
        order = names[i % len(names):] + names[:i % len(names)]
        got = {}
        for k in order:
            if k.startswith("mink"):
                goal = hands + (tg - hands) * ref.gain * dt   # the QP's hand displacement of this step
                t0 = time.perf_counter()
                mk.step(q, goal, dt)
                times["random"][k].append((time.perf_counter() - t0) * 1e6)
                continue
            t0 = time.perf_counter()
            got[k] = ctl[k].step(q, tg, dt)
            times["random"][k].append((time.perf_counter() - t0) * 1e6)
        v0 = got["daqp (main's default)"].velocity
        feasible += got["daqp (main's default)"].qp.feasible
        for k, st in got.items():
            diff = max(diff, float(np.abs(st.velocity - v0).max()))
            violations += int(not s.within_limits(st.posture))
    # tracking: each controller runs its own loop on the same moving target (warm-started, as live)
    center = ref.hands(s.safe) + np.array([0.12, 0.0, 0.08])
    state = {k: s.safe.copy() for k in names}
    track_err = {k: [] for k in ctl}
    for i in range(n_track):
        t = i * dt
        off = 0.08 * np.array([0.0, np.cos(np.pi * t), np.sin(np.pi * t)])
        tg = center + off
        order = names[i % len(names):] + names[:i % len(names)]
        for k in order:
            q = state[k]
            if k.startswith("mink"):
                hands = ref.hands(q)
                goal = hands + np.clip((tg - hands) * ref.gain * dt, -ref.max_speed * dt, ref.max_speed * dt)
                t0 = time.perf_counter()
                state[k] = mk.step(q, goal, dt)
                times["tracking"][k].append((time.perf_counter() - t0) * 1e6)
                continue
            t0 = time.perf_counter()
            st = ctl[k].step(q, tg, dt)
            times["tracking"][k].append((time.perf_counter() - t0) * 1e6)
            state[k] = st.posture
            violations += int(not s.within_limits(st.posture))
            if i >= n_track // 2:
                track_err[k].append(float(st.error.max()))
    last = {k: state[k] for k in ctl}
    drift = max(float(np.abs(last[k] - last["daqp (main's default)"]).max()) for k in ctl)
    return {"arms": arms, "names": names, "times": times, "diff": diff, "violations": violations,
            "feasible": feasible, "n_random": n_random, "n_track": n_track, "drift": drift,
            "track_err_mm": {k: 1000 * float(np.median(v)) for k, v in track_err.items()}}


def print_control(res: dict[str, object]) -> None:
    arms = res["arms"]
    print(f"\n{arms} arm{'s' if arms > 1 else ''} ({7 * arms} joints, {3 * arms} hand velocities): one control step, "
          f"us (median / p90), interleaved")
    print(f"{'':<30}{'random steps':>18}{'tracking loop':>18}{'per arm, tracking':>20}")
    for k in res["names"]:
        r, t = res["times"]["random"][k], res["times"]["tracking"][k]
        print(f"{k:<30}{np.median(r):>9.1f} / {np.percentile(r, 90):>6.1f}{np.median(t):>9.1f} / "
              f"{np.percentile(t, 90):>6.1f}{np.median(t) / arms:>20.1f}")
    print(f"  {res['n_random']} random steps ({res['feasible']} feasible for daqp), {res['n_track']} tracking steps; "
          f"max |velocity - daqp's| {res['diff']:.1e} rad/s; joints after {res['n_track']} tracking steps differ "
          f"from daqp's by at most {res['drift']:.1e} rad; postures outside the limits: {res['violations']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=600, help="random and tracking control steps per arm count")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    dt = 0.01
    load0 = os.getloadavg()
    with threadpool_limits(1):
        control = [control_steps(a, args.steps, args.steps, dt) for a in (1, 2)]
    for c in control:
        print_control(c)
    print(f"load average (1 min) {load0[0]:.2f} at the start, {os.getloadavg()[0]:.2f} after part 1 "
          f"({os.cpu_count()} CPUs)\n")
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
        newton_np, newton_c, newton_it, newton_diff = newton_qp(probs)

    med = {k: float(np.median(v)) for k, v in rows.items() if v}
    print(f"dual_iiwa, {len(probs)} random feasible control steps (14 joints, 6 hand velocities); "
          f"daqp called {infeasible} of them infeasible")
    print(f"{'solver':<28}{'QP only, us':>14}{'control step, us':>20}")
    print(f"{'daqp':<28}{med['daqp']:>14.1f}{np.median(step_rows['daqp']):>20.1f}")
    print(f"{'quadprog':<28}{med['quadprog']:>14.1f}{'':>20}")
    print(f"{'network, Eq. 23 (NumPy)':<28}{med['network']:>14.1f}{np.median(step_rows['network']):>20.1f}"
          f"   Euler steps median {np.median(steps):.0f}, max {max(steps)}")
    print(f"{'Newton, Eq. 22 (NumPy)':<28}{newton_np:>14.1f}{'':>20}   Newton steps median "
          f"{np.median(newton_it):.0f}, max {max(newton_it)} (cold start)")
    if newton_c is not None:
        print(f"{'Newton, Eq. 22 (numba)':<28}{newton_c:>14.1f}{'':>20}   max |diff| vs daqp {newton_diff:.1e} rad/s")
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
        step_us = {f"{c['arms']}_arm": {k: float(np.median(c["times"]["tracking"][k])) for k in c["names"]}
                   for c in control}
        print(json.dumps({"problems": len(probs), "max_abs_diff": max(diffs), "limit_violations": violations,
                          "default_us": float(np.median(step_rows["daqp"])),
                          "network_us": float(np.median(step_rows["network"])),
                          "mink_us": mink_us, "control_step_us": step_us,
                          "newton_qp_us": {"numpy": newton_np, "numba": newton_c}, "newton_max_abs_diff": newton_diff,
                          "control_max_abs_diff": max(c["diff"] for c in control),
                          "control_limit_violations": sum(c["violations"] for c in control)}))


def newton_qp(probs: list[tuple[np.ndarray, ...]]) -> tuple[float, float | None, list[int], float]:
    """QP-only times (µs, median) of Eq. 22's Newton solver: NumPy (ProjectionSolver, cold) and the compiled
    kernel (cold: zero multipliers), their Newton steps and the compiled one's largest difference from DAQP."""
    from handsyn.jit import jit_enabled
    from handsyn.robots.qp_ik import NEWTON_MAX_ITER, NEWTON_TOL, ProjectionSolver

    ref = ProjectionSolver(warm_start=False)
    exact = ExactQPSolver("daqp")
    t_np, t_c, its, diff = [], [], [], 0.0
    kernel = None
    if jit_enabled():
        from handsyn.robots.qp_ik_numba import dual_newton_kernel as kernel
    for q, J, rdot, lo, hi in probs:
        t0 = time.perf_counter()
        r = ref.solve(J, rdot, lo, hi)
        t_np.append((time.perf_counter() - t0) * 1e6)
        its.append(r.iterations)
        if kernel is not None:
            x, lam = np.empty(J.shape[1]), np.zeros(J.shape[0])
            Jc = np.ascontiguousarray(J)
            kernel(Jc, rdot, lo, hi, lam, 1.0, 0.0, NEWTON_TOL, NEWTON_MAX_ITER, x)   # compiled / loaded
            lam[:] = 0.0
            t0 = time.perf_counter()
            kernel(Jc, rdot, lo, hi, lam, 1.0, 0.0, NEWTON_TOL, NEWTON_MAX_ITER, x)
            t_c.append((time.perf_counter() - t0) * 1e6)
            diff = max(diff, float(np.abs(x - exact.solve(J, rdot, lo, hi).velocity).max()))
    return float(np.median(t_np)), (float(np.median(t_c)) if t_c else None), its, diff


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
