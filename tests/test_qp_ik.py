"""The dual-arm velocity QP of paper 004 (Eqs. 18-23): exact solvers, the recurrent network, the IK controller."""
from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from handsyn.errors import InputError
from handsyn.robots import SafetyFilter
from handsyn.robots.dual_arm import DualArmIK
from handsyn.robots.qp_ik import ExactQPSolver, RecurrentNetworkSolver, block_jacobian, solve_exact, xi_bounds


@pytest.fixture(scope="module")
def ik() -> DualArmIK:
    return DualArmIK("dual_iiwa")


def random_problems(ik: DualArmIK, n: int, seed: int) -> list[tuple[np.ndarray, ...]]:
    """Feasible control steps: a posture inside the limits, rdot = J v for a v inside the Eq. 20 bounds."""
    rng = np.random.default_rng(seed)
    s = ik.spec
    out = []
    for _ in range(n):
        q = rng.uniform(0.9 * s.lower, 0.9 * s.upper)
        _, J = ik.jacobian(q)
        lo, hi = xi_bounds(q, s.lower, s.upper, s.velocity)
        out.append((J, J @ rng.uniform(lo, hi), lo, hi))
    return out


def test_network_equals_exact_solver_on_1000_random_feasible_problems(ik):
    exact, net = ExactQPSolver("daqp"), RecurrentNetworkSolver()
    worst = 0.0
    for J, rdot, lo, hi in random_problems(ik, 1000, seed=1):
        a, b = exact.solve(J, rdot, lo, hi), net.solve(J, rdot, lo, hi)
        assert a.feasible and b.feasible
        for r in (a, b):
            assert np.all(r.velocity >= lo) and np.all(r.velocity <= hi)
            assert np.abs(J @ r.velocity - rdot).max() < 1e-8
        worst = max(worst, float(np.abs(a.velocity - b.velocity).max()))
    assert worst < 1e-6


def test_exact_solvers_match_cvxpy(ik):
    """An independent solver on the same problems (the QP written out in cvxpy)."""
    qp = ExactQPSolver("quadprog")
    for J, rdot, lo, hi in random_problems(ik, 15, seed=2):
        x = cp.Variable(J.shape[1])
        cp.Problem(cp.Minimize(cp.sum_squares(x) / 2), [J @ x == rdot, x >= lo, x <= hi]).solve(solver=cp.CLARABEL)
        ref = x.value
        assert np.abs(solve_exact(J, rdot, lo, hi).velocity - ref).max() < 1e-5
        r = qp.solve(J, rdot, lo, hi)
        if r.feasible:
            assert np.abs(r.velocity - ref).max() < 1e-5


def test_xi_bounds_follow_eq_20():
    lower, upper, vmax = np.array([-1.0, -1.0]), np.array([1.0, 1.0]), np.array([0.5, 0.5])
    lo, hi = xi_bounds(np.array([0.0, 0.9]), lower, upper, vmax, nu=2.0)
    np.testing.assert_allclose(lo, [-0.5, -0.5])
    np.testing.assert_allclose(hi, [0.5, 0.2])    # 0.1 rad from the limit: at most nu * 0.1 rad/s toward it
    lo, hi = xi_bounds(np.array([1.0, -1.0]), lower, upper, vmax)
    assert hi[0] == 0.0 and lo[1] == 0.0          # at a limit: cannot move past it


def test_unreachable_velocity_gives_least_squares_best_effort_within_bounds(ik):
    J, _, lo, hi = random_problems(ik, 1, seed=3)[0]
    rdot = np.array([5.0, 0, 0, 0, 0, -5.0])     # 5 m/s: far beyond the joint speed limits
    x = cp.Variable(J.shape[1])
    cp.Problem(cp.Minimize(cp.sum_squares(J @ x - rdot) / 2 + 1e-3 * cp.sum_squares(x) / 2),
               [x >= lo, x <= hi]).solve(solver=cp.CLARABEL)
    for solver in (ExactQPSolver("daqp"), ExactQPSolver("quadprog"), RecurrentNetworkSolver()):
        r = solver.solve(J, rdot, lo, hi)
        assert not r.feasible and r.residual > 1.0
        assert np.all(r.velocity >= lo) and np.all(r.velocity <= hi)
        assert np.abs(r.velocity - x.value).max() < 1e-3


def test_target_reachable_only_at_the_velocity_bounds(ik):
    """rdot = J * xi_plus: the only solutions sit on the bounds; the default solver finds it exactly."""
    J, _, lo, hi = random_problems(ik, 1, seed=4)[0]
    rdot = J @ hi
    r = solve_exact(J, rdot, lo, hi)
    assert r.feasible and np.abs(J @ r.velocity - rdot).max() < 1e-8
    q = ExactQPSolver("quadprog").solve(J, rdot, lo, hi)   # may call it inconsistent and fall back
    assert np.all(q.velocity >= lo) and np.all(q.velocity <= hi) and q.residual < 1e-3


def test_bad_qp_input_is_named():
    J = np.zeros((6, 14))
    with pytest.raises(InputError, match="shapes do not agree"):
        solve_exact(J, np.zeros(5), -np.ones(14), np.ones(14))
    J[0, 0] = np.nan
    with pytest.raises(InputError, match="Jacobian holds NaN"):
        solve_exact(J, np.zeros(6), -np.ones(14), np.ones(14))
    with pytest.raises(InputError, match="Jacobian holds NaN"):
        RecurrentNetworkSolver().solve(J, np.zeros(6), -np.ones(14), np.ones(14))
    with pytest.raises(InputError, match="unknown QP solver"):
        ExactQPSolver("osqp")


def test_block_jacobian_is_block_diagonal():
    a, b = np.ones((3, 7)), 2 * np.ones((3, 7))
    J = block_jacobian([a, b])
    assert J.shape == (6, 14) and J[:3, 7:].sum() == 0 and J[3:, :7].sum() == 0 and J[3:, 7:].sum() == 42


def test_jacobian_matches_finite_differences(ik):
    q = ik.spec.safe + 0.1
    p, J = ik.jacobian(q)
    eps = 1e-6
    for j in range(ik.spec.n_joints):
        dq = np.zeros_like(q)
        dq[j] = eps
        fd = (ik.hands(q + dq) - ik.hands(q - dq)).ravel() / (2 * eps)
        np.testing.assert_allclose(J[:, j], fd, atol=1e-6)


@pytest.mark.parametrize("solver", ["daqp", "network"])
def test_ik_reaches_a_target_and_every_command_passes_the_safety_filter_unchanged(solver):
    ik = DualArmIK("dual_iiwa", solver=solver)
    q = ik.spec.safe.copy()
    target = ik.hands(q)
    target[1] = [0.45, -0.2, 1.05]              # right hand forward, as for a handshake
    safety = SafetyFilter(ik.spec, initial=q)
    dt = 0.01
    for _ in range(400):
        st = ik.step(q, target, dt)
        assert ik.spec.within_limits(st.posture)
        safe = safety(st.posture, dt)
        np.testing.assert_allclose(safe, st.posture, atol=1e-12)   # already inside joint and velocity limits
        q = st.posture
    assert np.linalg.norm(ik.hands(q)[1] - target[1]) < 1e-3
    assert safety.clamped == 0   # (a joint at its speed limit may be "rate-limited" by a rounding ulp)


def test_ik_unreachable_target_is_best_effort_within_limits():
    ik = DualArmIK("dual_iiwa")
    q = ik.spec.safe.copy()
    target = ik.hands(q)
    target[1] = [2.5, -0.2, 1.2]                 # 2.5 m in front: beyond the arm's 0.77 m reach
    start = np.linalg.norm(ik.hands(q)[1] - target[1])
    infeasible = 0
    for _ in range(400):
        st = ik.step(q, target, 0.01)
        infeasible += not st.qp.feasible
        assert ik.spec.within_limits(st.posture)
        q = st.posture
    end = np.linalg.norm(ik.hands(q)[1] - target[1])
    assert end < start - 0.3 and infeasible > 0


def test_ik_rejects_bad_targets_and_steps():
    ik = DualArmIK("dual_iiwa")
    with pytest.raises(InputError, match="targets must be finite"):
        ik.step(ik.spec.safe, np.full((2, 3), np.nan), 0.01)
    with pytest.raises(InputError, match="control step dt"):
        ik.step(ik.spec.safe, ik.hands(ik.spec.safe), 1.0)
    with pytest.raises(InputError, match="no site"):
        DualArmIK("dual_iiwa", hand_sites=("left_palm", "nose"))
