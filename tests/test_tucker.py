"""Tucker (HOSVD/HOOI), the exact L1 fit and robust PCA, each against an independent reference."""
from __future__ import annotations

import numpy as np
import pytest

from handsyn.errors import InputError
from handsyn.synergies.l1_fit import l1_fit
from handsyn.synergies.rpca import principal_component_pursuit
from handsyn.synergies.tucker import hooi, hosvd, mode_product, unfold


def _tucker_tensor(shape=(7, 30, 4), ranks=(3, 4, 2), seed=0):
    rng = np.random.default_rng(seed)
    core = rng.normal(size=ranks)
    factors = [np.linalg.qr(rng.normal(size=(i, j)))[0] for i, j in zip(shape, ranks)]
    T = core
    for m, A in enumerate(factors):
        T = mode_product(T, A, m)
    return T


def test_mode_product_and_unfolding_agree_with_einsum():
    rng = np.random.default_rng(1)
    T, M = rng.normal(size=(3, 4, 5)), rng.normal(size=(6, 4))
    np.testing.assert_allclose(mode_product(T, M, 1), np.einsum("ijk,lj->ilk", T, M))
    np.testing.assert_allclose(unfold(T, 2), T.transpose(2, 0, 1).reshape(5, -1))


def test_exact_multilinear_rank_is_recovered():
    T = _tucker_tensor()
    for td in (hosvd(T, (3, 4, 2)), hooi(T, (3, 4, 2))):
        assert td.error < 1e-7      # from |T|^2 - |G|^2: rounding leaves ~sqrt(machine epsilon)
        np.testing.assert_allclose(td.full(), T, atol=1e-10)
        for A in td.factors:
            np.testing.assert_allclose(A.T @ A, np.eye(A.shape[1]), atol=1e-10)


def test_hooi_is_optimal_when_only_one_mode_is_truncated():
    """Full ranks in modes 1 and 3: the best fit keeps mode 2's leading singular subspace (Eckart-Young)."""
    T = np.random.default_rng(2).normal(size=(6, 40, 3))
    td = hooi(T, (6, 5, 3))
    s = np.linalg.svd(unfold(T, 1), compute_uv=False)
    assert td.error == pytest.approx(np.sqrt(np.sum(s[5:] ** 2) / np.sum(s ** 2)), rel=1e-9)


def test_hooi_improves_on_hosvd_for_a_general_truncation():
    T = _tucker_tensor(ranks=(5, 8, 4), shape=(8, 30, 4)) + 0.3 * np.random.default_rng(3).normal(size=(8, 30, 4))
    a, b = hosvd(T, (2, 3, 2)), hooi(T, (2, 3, 2))
    assert b.error <= a.error + 1e-12 and b.n_iter >= 1
    np.testing.assert_allclose(np.linalg.norm(T - b.full()) / np.linalg.norm(T), b.error, rtol=1e-9)


def test_bad_tensors_and_ranks_are_named():
    with pytest.raises(InputError, match="3-way tensor"):
        hooi(np.zeros((3, 3)), (1, 1))
    with pytest.raises(InputError, match="rank of mode 2 must be in 1..4"):
        hooi(np.ones((3, 4, 2)), (1, 5, 1))


@pytest.mark.parametrize("seed", range(6))
def test_l1_fit_matches_cvxpy(seed):
    import cvxpy as cp   # in the test extra: a missing cvxpy fails here, it does not skip the reference check
    rng = np.random.default_rng(seed)
    m, n = (40, 3) if seed % 2 else (300, 4)
    D = rng.normal(size=(m, n))
    f = D @ rng.normal(size=n) + rng.laplace(size=m) * (1 + 5 * (rng.random(m) < 0.1))
    p = cp.Variable(n)
    cp.Problem(cp.Minimize(cp.norm1(f - D @ p))).solve()
    ref = float(np.abs(f - D @ p.value).sum())
    for method in ("auto", "dual", "primal"):
        ours = l1_fit(D, f, method)
        assert float(np.abs(f - D @ ours).sum()) == pytest.approx(ref, rel=1e-7, abs=1e-9)


def test_l1_fit_is_robust_to_gross_outliers_and_checks_its_input():
    rng = np.random.default_rng(7)
    D = rng.normal(size=(200, 3))
    truth = np.array([1.0, -2.0, 0.5])
    f = D @ truth
    f[:30] += 100 * rng.normal(size=30)            # 15 % of the residuals grossly wrong
    np.testing.assert_allclose(l1_fit(D, f), truth, atol=1e-9)
    with pytest.raises(InputError, match="D must be"):
        l1_fit(D, f[:-1])
    with pytest.raises(InputError, match="method must be"):
        l1_fit(D, f, "simplex")


def test_principal_component_pursuit_separates_low_rank_and_sparse_parts():
    rng = np.random.default_rng(0)
    L0 = rng.normal(size=(200, 2)) @ rng.normal(size=(2, 50))
    S0 = np.where(rng.random((200, 50)) < 0.05, 10 * rng.choice([-1.0, 1.0], size=(200, 50)), 0.0)
    L, S, it = principal_component_pursuit(L0 + S0)
    assert np.linalg.norm(L - L0) / np.linalg.norm(L0) < 1e-5
    assert np.linalg.norm(S - S0) / np.linalg.norm(S0) < 1e-5
    pca_err = np.linalg.svd(L0 + S0 - (L0 + S0).mean(0), compute_uv=False)[2:].sum()
    assert pca_err > 100      # plain PCA could not have done it: the outliers spread over every direction
    assert np.linalg.matrix_rank(L, tol=1e-3 * np.linalg.norm(L, 2)) == 2
    assert 1 <= it < 500

