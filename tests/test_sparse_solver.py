"""The exact Eq. (4) solver against cvxpy, KKT conditions, warm starts and bad input."""
from __future__ import annotations

import cvxpy as cp   # the independent reference; in the test extra, so a missing one fails, never skips
import numpy as np
import pytest

from handsyn.errors import InputError
from handsyn.synergies import (
    GramProblem,
    SparseSynergyReconstructor,
    build_bank,
    l1_objective,
    lambda_max,
    solve_l1,
    synthetic_gesture_profiles,
)
from handsyn.evaluation import cyclic_splits


def _cvxpy_objective(B: np.ndarray, g: np.ndarray, l: float) -> float:
    c = cp.Variable(B.shape[0])
    prob = cp.Problem(cp.Minimize(cp.norm1(c) + cp.sum_squares(B.T @ c - g) / l))
    prob.solve(solver=cp.CLARABEL)
    return min(prob.value, l1_objective(c.value, B, g, l))


def _random_problem(rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray, float]:
    m, d = int(rng.integers(2, 25)), int(rng.integers(4, 50))
    B = rng.normal(size=(m, d))
    if k % 3 == 0:  # strongly correlated rows, like time-shifted synergies
        B += 3 * rng.normal(size=(1, d))
    g = rng.normal(size=d) * rng.uniform(0.1, 10)
    l = float(rng.uniform(0.02, 1.0) * lambda_max(B, g))
    return B, g, l


def test_equals_cvxpy_on_150_random_problems():
    rng = np.random.default_rng(20240601)
    worst = 0.0
    for k in range(150):
        B, g, l = _random_problem(rng, k)
        ours = solve_l1(B, g, l)
        ref = _cvxpy_objective(B, g, l)
        rel = (ours.objective - ref) / abs(ref)
        worst = max(worst, rel)
        assert ours.converged, (k, ours.kkt_violation)
        assert rel <= 1e-6, (k, B.shape, rel)
    assert worst <= 1e-6


def test_equals_cvxpy_on_the_reproduced_problems():
    names, P = synthetic_gesture_profiles(100)
    train, test = next(cyclic_splits(28, 8))
    model = SparseSynergyReconstructor(n_synergies=6).fit(P[train])
    B = model.bank_.reshape(model.bank_.shape[0], -1)
    for i in test:
        g = P[i].ravel()
        c = model.encode(P[i])
        l = 0.01 * lambda_max(B, g)
        ours = l1_objective(c, B, g, l)
        ref = _cvxpy_objective(B, g, l)
        assert (ours - ref) / abs(ref) <= 1e-6, names[i]


def test_equals_cvxpy_on_a_dense_shift_bank():
    names, P = synthetic_gesture_profiles(100)
    model = SparseSynergyReconstructor(n_synergies=6).fit(P)
    bank, _ = build_bank(model.synergies_, range(-20, 21))
    B = bank.reshape(bank.shape[0], -1)
    for name in ("7", "E"):
        g = P[names.index(name)].ravel()
        l = 0.01 * lambda_max(B, g)
        ours = solve_l1(B, g, l)
        ref = _cvxpy_objective(B, g, l)
        assert (ours.objective - ref) / abs(ref) <= 1e-6, name


def test_kkt_conditions_hold_at_the_solution():
    rng = np.random.default_rng(3)
    B = rng.normal(size=(30, 200))
    g = rng.normal(size=200)
    l = 0.05 * lambda_max(B, g)
    res = solve_l1(B, g, l)
    grad = (2.0 / l) * B @ (res.coef @ B - g)  # gradient of the smooth part of Eq. (4)
    nz = res.coef != 0
    assert 0 < nz.sum() < 30
    np.testing.assert_allclose(grad[nz], -np.sign(res.coef[nz]), atol=1e-8)
    assert np.all(np.abs(grad[~nz]) <= 1 + 1e-8)


def test_regularisation_limits():
    rng = np.random.default_rng(4)
    B = rng.normal(size=(8, 40))
    g = rng.normal(size=40)
    lmax = lambda_max(B, g)
    assert np.all(solve_l1(B, g, lmax * 1.0001).coef == 0)
    assert np.count_nonzero(solve_l1(B, g, lmax * 0.99).coef) == 1
    # l -> 0: the least-squares solution
    ls = np.linalg.lstsq(B.T, g, rcond=None)[0]
    np.testing.assert_allclose(solve_l1(B, g, 1e-9 * lmax).coef, ls, rtol=1e-5, atol=1e-6)


def test_warm_start_gives_the_same_optimum_in_fewer_steps():
    names, P = synthetic_gesture_profiles(100)
    model = SparseSynergyReconstructor(n_synergies=6, l1_penalty=0.01, l1_penalty_scale="absolute").fit(P)
    prob = GramProblem(model.bank_.reshape(model.bank_.shape[0], -1))
    g0 = P[names.index("S")].ravel()
    cold0 = prob.solve(g0, 0.5)
    g1 = g0 * 1.02 + 0.001 * np.random.default_rng(0).normal(size=g0.size)
    cold = prob.solve(g1, 0.5)
    warm = prob.solve(g1, 0.5, warm_start=cold0.coef)
    assert warm.objective == pytest.approx(cold.objective, rel=1e-10)
    np.testing.assert_allclose(warm.coef, cold.coef, atol=1e-8)
    assert warm.n_iter < cold.n_iter
    code = model.encode(P[names.index("S")], warm_start=model.encode(P[names.index("S")]))
    assert model.last_code_.n_iter <= 1 and np.count_nonzero(code) > 0


def test_solver_bad_input():
    B = np.eye(3)
    with pytest.raises(InputError, match="positive number"):
        solve_l1(B, np.ones(3), 0.0)
    with pytest.raises(InputError, match="NaN"):
        solve_l1(B, np.array([1.0, np.nan, 0]), 1.0)
    with pytest.raises(InputError, match=r"expected shape \(3,\)"):
        solve_l1(B, np.ones(4), 1.0)
    with pytest.raises(InputError, match="all zero"):
        solve_l1(np.zeros((2, 3)), np.ones(3), 1.0)
    with pytest.raises(InputError, match="warm_start"):
        solve_l1(B, np.ones(3), 1.0, warm_start=np.ones(2))
