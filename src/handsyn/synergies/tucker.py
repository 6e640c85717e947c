r"""Tucker decomposition of a 3-way tensor by HOSVD and HOOI (alternating least squares), in NumPy.

Kim et al. (paper 003) Eqs. (1)–(2): ``Y ≈ G ×1 A1 ×2 A2 ×3 A3`` with orthonormal factor matrices
``A_k`` (I_k, J_k) and core ``G`` (J1, J2, J3), minimising the Frobenius error. HOSVD (the leading left singular
vectors of each unfolding) starts higher-order orthogonal iteration: each factor in turn is the leading subspace of
the tensor projected on the other two factors, until the relative fit stops improving.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from handsyn.errors import InputError

__all__ = ["TuckerDecomposition", "unfold", "mode_product", "hosvd", "hooi"]


@dataclass(frozen=True)
class TuckerDecomposition:
    """``core`` (J1, J2, J3) and ``factors`` [A1 (I1, J1), A2 (I2, J2), A3 (I3, J3)], orthonormal columns.

    ``error`` is the relative Frobenius error ``|Y - Ŷ| / |Y|``, ``n_iter`` the HOOI sweeps done.
    """

    core: np.ndarray
    factors: tuple[np.ndarray, np.ndarray, np.ndarray]
    error: float
    n_iter: int

    def full(self) -> np.ndarray:
        """The reconstructed tensor (I1, I2, I3)."""
        out = self.core
        for mode, A in enumerate(self.factors):
            out = mode_product(out, A, mode)
        return out


def unfold(T: np.ndarray, mode: int) -> np.ndarray:
    """Mode-``mode`` unfolding (I_mode, product of the other sizes)."""
    return np.moveaxis(T, mode, 0).reshape(T.shape[mode], -1)


def mode_product(T: np.ndarray, M: np.ndarray, mode: int) -> np.ndarray:
    """``T ×_mode M``: multiplies mode ``mode`` (size J) of ``T`` by ``M`` (I, J)."""
    return np.moveaxis(np.tensordot(M, T, axes=(1, mode)), 0, mode)


def _leading(M: np.ndarray, r: int) -> np.ndarray:
    """Leading ``r`` left singular vectors of ``M``, with a deterministic sign (largest entry positive)."""
    # through the Gram matrix of the small side: much cheaper than an SVD of a long unfolding
    if M.shape[0] <= M.shape[1]:
        U = np.linalg.eigh(M @ M.T)[1][:, ::-1][:, :r]
    else:
        w, V = np.linalg.eigh(M.T @ M)
        w, V = w[::-1][:r], V[:, ::-1][:, :r]
        if w[-1] > 1e-10 * max(w[0], 1e-300):
            U = np.linalg.qr((M @ V) / np.sqrt(w))[0]     # re-orthonormalised against rounding
        else:                                     # rank-deficient: the SVD is the safe route
            U = np.linalg.svd(M, full_matrices=False)[0][:, :r]
    sign = np.sign(U[np.argmax(np.abs(U), axis=0), np.arange(U.shape[1])])
    return U * np.where(sign == 0, 1.0, sign)


def _check(T: np.ndarray, ranks: Sequence[int]) -> tuple[np.ndarray, tuple[int, int, int]]:
    T = np.asarray(T, dtype=float)
    if T.ndim != 3:
        raise InputError(f"the Tucker model takes a 3-way tensor, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise InputError("the tensor holds NaN or infinite values")
    if len(ranks) != 3:
        raise InputError(f"give three Tucker ranks (J1, J2, J3), got {list(ranks)}")
    r = tuple(int(x) for x in ranks)
    for mode, (j, i) in enumerate(zip(r, T.shape)):
        if not 1 <= j <= i:
            raise InputError(f"Tucker rank of mode {mode + 1} must be in 1..{i} (the tensor's size), got {j}")
    return T, r  # type: ignore[return-value]


def hosvd(T: np.ndarray, ranks: Sequence[int]) -> TuckerDecomposition:
    """Truncated higher-order SVD of ``T`` (I1, I2, I3) at ``ranks`` (J1, J2, J3)."""
    T, r = _check(T, ranks)
    factors = tuple(_leading(unfold(T, m), r[m]) for m in range(3))
    core = _project(T, factors)
    return TuckerDecomposition(core, factors, _rel_error(T, core), 0)  # type: ignore[arg-type]


def _project(T: np.ndarray, factors: Sequence[np.ndarray]) -> np.ndarray:
    out = T
    for m, A in enumerate(factors):
        out = mode_product(out, A.T, m)
    return out


def _rel_error(T: np.ndarray, core: np.ndarray) -> float:
    # orthonormal factors: |T - Ŷ|^2 = |T|^2 - |G|^2
    nt = float(np.sum(T ** 2))
    return float(np.sqrt(max(nt - float(np.sum(core ** 2)), 0.0) / nt)) if nt > 0 else 0.0


def hooi(T: np.ndarray, ranks: Sequence[int], max_iter: int = 100, tol: float = 1e-10) -> TuckerDecomposition:
    """Tucker decomposition by higher-order orthogonal iteration (ALS), started from HOSVD.

    With at most one mode truncated (the new-user model keeps every joint and subject) the HOSVD is optimal and is
    returned as is (``n_iter`` 0).

    Parameters
    ----------
    T : ndarray (I1, I2, I3)
    ranks : (J1, J2, J3)
    max_iter : int
        Most sweeps over the three modes.
    tol : float
        Stop when the squared core norm (the explained sum of squares) grows by less than this fraction.
    """
    T, r = _check(T, ranks)
    if sum(r[m] < T.shape[m] for m in range(3)) <= 1:
        return hosvd(T, r)   # one truncated mode: HOSVD is already the optimum (Eckart-Young on that unfolding)
    factors = [_leading(unfold(T, m), r[m]) for m in range(3)]
    fit = float(np.sum(_project(T, factors) ** 2))
    it = 0
    for it in range(1, max_iter + 1):
        for m in range(3):
            Y = T
            for o in range(3):
                if o != m:
                    Y = mode_product(Y, factors[o].T, o)
            factors[m] = _leading(unfold(Y, m), r[m])
        core = _project(T, factors)
        new = float(np.sum(core ** 2))
        done = new - fit <= tol * max(new, 1e-300)
        fit = new
        if done:
            break
    core = _project(T, factors)
    return TuckerDecomposition(core, tuple(factors), _rel_error(T, core), it)  # type: ignore[arg-type]
