"""Eq. 22 by semismooth Newton steps (qp_ik.ProjectionSolver, NumPy) and the fused compiled control step
(qp_ik_numba.arm_step_kernel) against DAQP and against each other: same solutions, same limits, same refusals."""
from __future__ import annotations

import numpy as np
import pytest

from handsyn.errors import InputError
from handsyn.jit import jit_enabled
from handsyn.robots.dual_arm import DualArmIK
from handsyn.robots.qp_ik import ExactQPSolver, ProjectionSolver, dual_newton, unreachable, xi_bounds

RIGHT = tuple(f"right_j{i}" for i in range(1, 8))
compiled_only = pytest.mark.skipif(not jit_enabled(), reason="HANDSYN_NO_JIT: no compiled kernel to compare")


@pytest.fixture(scope="module")
def ik() -> DualArmIK:
    return DualArmIK("dual_iiwa", solver="daqp")


def problems(ik: DualArmIK, n: int, seed: int) -> list[tuple[np.ndarray, ...]]:
    """Random postures; rdot = J v for v inside the bounds, one in three scaled 1-20x (mostly unreachable)."""
    rng = np.random.default_rng(seed)
    s = ik.spec
    out = []
    for k in range(n):
        q = rng.uniform(0.9 * s.lower, 0.9 * s.upper)
        _, J = ik.jacobian(q)
        lo, hi = xi_bounds(q, s.lower, s.upper, s.velocity)
        r = J @ rng.uniform(lo, hi)
        out.append((J, r * (rng.uniform(1, 20) if k % 3 == 0 else 1.0), lo, hi))
    return out


def test_newton_equals_daqp_on_600_problems_feasible_and_unreachable(ik):
    exact, newton = ExactQPSolver("daqp"), ProjectionSolver(warm_start=False)
    worst = {True: 0.0, False: 0.0}
    n_feasible, iters = 0, []
    for J, rdot, lo, hi in problems(ik, 600, seed=11):
        a, b = exact.solve(J, rdot, lo, hi), newton.solve(J, rdot, lo, hi)
        assert a.feasible == b.feasible
        assert np.all(b.velocity >= lo) and np.all(b.velocity <= hi)
        if b.feasible:
            assert np.abs(J @ b.velocity - rdot).max() < 1e-9
            n_feasible += 1
            iters.append(b.iterations)
        else:   # proven unreachable: the certificate holds
            assert unreachable(J, rdot, lo, hi, rdot - J @ b.velocity) or b.residual > 1e-6
        worst[b.feasible] = max(worst[b.feasible], float(np.abs(a.velocity - b.velocity).max()))
    assert 300 < n_feasible < 600                   # both kinds were exercised
    assert worst[True] < 1e-9 and worst[False] < 1e-8, worst
    assert max(iters) <= 8 and np.median(iters) <= 3   # ~160 Euler steps for the network on the same problems


def test_newton_warm_start_and_the_soft_phase():
    rng = np.random.default_rng(3)
    J = rng.normal(size=(3, 7))
    lo, hi = -np.ones(7), np.ones(7)
    r = J @ rng.uniform(-0.5, 0.5, 7)
    x, lam, it, status = dual_newton(J, r, lo, hi)
    assert status == 0 and np.abs(J @ x - r).max() < 1e-12
    x2, _, it2, status2 = dual_newton(J, r, lo, hi, lam0=lam)   # warm: already solved
    assert status2 == 0 and it2 == 0 and np.allclose(x2, x)
    far = 100 * r
    assert dual_newton(J, far, lo, hi)[3] == 1                 # unreachable, certified
    xs, s, _, st = dual_newton(J, far, lo, hi, eps=1e-3, sigma=1.0)
    assert st == 0 and np.all(np.abs(xs) <= 1)
    np.testing.assert_allclose(s, far - J @ xs, atol=1e-10)    # the soft multipliers are the residual


def test_projection_solver_rejects_bad_input():
    with pytest.raises(InputError, match="Jacobian holds NaN"):
        J = np.zeros((6, 14))
        J[0, 0] = np.nan
        ProjectionSolver().solve(J, np.zeros(6), -np.ones(14), np.ones(14))
    with pytest.raises(InputError, match="max_iter"):
        ProjectionSolver(max_iter=0)


@compiled_only
def test_compiled_step_equals_reference_and_daqp_on_random_steps(ik):
    comp = DualArmIK("dual_iiwa")
    ref = DualArmIK("dual_iiwa", jit=False)
    assert comp.compiled and not ref.compiled
    s = ik.spec
    rng = np.random.default_rng(5)
    feasible = 0
    for k in range(300):
        q = rng.uniform(0.9 * s.lower, 0.9 * s.upper)
        tg = ik.hands(q) + rng.normal(0, 0.005 if k % 2 else 0.5, (2, 3))   # near, or far (unreachable this step)
        a, b, c = comp.step(q, tg, 0.01), ref.step(q, tg, 0.01), ik.step(q, tg, 0.01)
        assert a.qp.feasible == b.qp.feasible == c.qp.feasible
        feasible += a.qp.feasible
        np.testing.assert_allclose(a.velocity, c.velocity, atol=1e-8)
        np.testing.assert_allclose(a.velocity, b.velocity, atol=1e-9)
        np.testing.assert_allclose(a.hands, c.hands, atol=1e-12)   # the tree kinematics = MuJoCo's
        np.testing.assert_allclose(a.error, c.error, atol=1e-12)
        assert s.within_limits(a.posture)
        lo, hi = xi_bounds(q, s.lower, s.upper, s.velocity)
        assert np.all(a.velocity >= lo) and np.all(a.velocity <= hi)
        assert abs(a.qp.residual - c.qp.residual) < 1e-8
    assert 50 < feasible < 300


@compiled_only
def test_compiled_tracking_loop_is_warm_started_and_matches_daqp(ik):
    comp = DualArmIK("dual_iiwa")
    cold = DualArmIK("dual_iiwa", jit=False)
    cold._solver.warm_start = False
    s = ik.spec
    qa, qc = s.safe.copy(), s.safe.copy()
    center = ik.hands(s.safe) + np.array([0.12, 0.0, 0.08])
    iters, cold_iters = [], []
    for i in range(300):
        tg = center + 0.08 * np.array([0.0, np.cos(0.03 * i), np.sin(0.03 * i)])
        a, c = comp.step(qa, tg, 0.01), ik.step(qc, tg, 0.01)
        assert a.qp.feasible == c.qp.feasible   # (a joint may reach its speed limit on the circle)
        cold_iters.append(cold.step(qa, tg, 0.01).qp.iterations)
        qa, qc = a.posture, c.posture
        iters.append(a.qp.iterations)
    assert np.abs(qa - qc).max() < 1e-9
    # the previous step's multipliers are nearly this step's: fewer Newton steps than from zero
    assert sum(iters) < 0.85 * sum(cold_iters) and max(iters) <= 6


@compiled_only
def test_one_arm_of_the_dual_arm_robot_moves_only_its_joints():
    one = DualArmIK("dual_iiwa", hand_sites=("right_palm",), joints=RIGHT)
    ref = DualArmIK("dual_iiwa", hand_sites=("right_palm",), joints=RIGHT, solver="daqp")
    s = one.spec
    q = s.safe.copy()
    q[:7] += 0.1                                # the left arm somewhere else: held there
    tg = np.array([[0.45, -0.2, 1.05]])
    for _ in range(300):
        a, b = one.step(q, tg, 0.01), ref.step(q, tg, 0.01)
        np.testing.assert_allclose(a.posture, b.posture, atol=1e-9)
        assert np.all(a.velocity[:7] == 0) and np.all(a.posture[:7] == q[:7])
        q = a.posture
    assert np.linalg.norm(one.hands(q)[0] - tg[0]) < 1e-3
    _, J = ref.jacobian(q)
    assert J.shape == (3, 14) and np.all(J[:, :7] == 0) and np.abs(J[:, 7:]).max() > 0.1
    with pytest.raises(InputError, match="unknown"):
        DualArmIK("dual_iiwa", hand_sites=("right_palm",), joints=("right_j1", "elbow"))


def test_compiled_and_reference_refuse_non_finite_input():
    for jit in (None, False):
        ik = DualArmIK("dual_iiwa", jit=jit)
        q = ik.spec.safe.copy()
        with pytest.raises(InputError, match="targets must be finite"):
            ik.step(q, np.full((2, 3), np.nan), 0.01)
        with pytest.raises(InputError, match="target_velocity must be finite"):
            ik.step(q, ik.hands(q), 0.01, target_velocity=np.full((2, 3), np.inf))
        bad = q.copy()
        bad[3] = np.nan
        with pytest.raises(InputError):
            ik.step(bad, ik.hands(q), 0.01)


@compiled_only
def test_changing_the_gain_reaches_the_compiled_step(ik):
    comp, ref = DualArmIK("dual_iiwa"), DualArmIK("dual_iiwa", jit=False)
    q = ik.spec.safe + 0.05
    tg = ik.hands(q) + 0.01
    for c in (comp, ref):
        c.gain, c.max_speed = 9.0, 0.8
    a, b = comp.step(q, tg, 0.01), ref.step(q, tg, 0.01)
    np.testing.assert_allclose(a.velocity, b.velocity, atol=1e-9)
    assert np.abs(a.velocity - DualArmIK("dual_iiwa").step(q, tg, 0.01).velocity).max() > 1e-3   # it did change
    with pytest.raises(InputError, match="gain must be"):
        comp.gain = 0.0
