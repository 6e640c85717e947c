r"""The live loop's synergy step, collapsed and compiled (called by :class:`handsyn.synergies.PostureCoder`): end posture -> sparse code -> reconstructed posture.

The Eq. 1 profile of an end posture p is the outer product :math:`p\,\beta^\top` with the bell β (T,), so for a
bank B (n_bank, 11, T) the solver's inputs and the integrated reconstruction reduce to two (n_bank, 11) matrices:

.. math:: b = B\,\mathrm{vec}(p\beta^\top) = (B\beta)\,p, \qquad \lVert g\rVert^2 = \lVert p\rVert^2\lVert\beta\rVert^2,
          \qquad \textstyle\sum_t (c B)_{:,t} = \big(\sum_t B_{:,:,t}\big)^\top c.

The feature-sign search of :func:`handsyn.synergies.sparse.solve_l1_gram` (the NumPy reference, same steps) runs
compiled in :func:`handsyn.synergies._feature_sign.feature_sign_kernel`; :func:`code_posture_kernel` is the whole
step (products, penalty, warm start, search, reconstruction, checks) in one compiled call, and
:func:`code_angles_kernel` the live loop's variant that reads the 11 paper joints out of a 20-angle vector and
writes the reconstruction back into a copy of it. ``tests/test_kernels.py`` compares both paths on real landmarks.
"""
from __future__ import annotations

import math

import numpy as np

from handsyn.jit import njit
from handsyn.synergies._feature_sign import feature_sign_kernel

__all__ = ["code_posture_kernel", "code_angles_kernel"]

# status codes of code_posture_kernel / code_angles_kernel
CODE_OK, POSTURE_NOT_FINITE, WARM_START_NOT_FINITE, NOTHING_TO_ENCODE, CODE_NOT_FINITE = 0, 1, 2, 3, 4
RECONSTRUCTION_NOT_FINITE = 5


@njit
def code_posture_kernel(p: np.ndarray, to_b: np.ndarray, to_posture: np.ndarray, gram: np.ndarray,
                        l1_penalty: float, absolute: bool, warm: np.ndarray, has_warm: bool, tol: float,
                        max_iter: int, x: np.ndarray, posture_out: np.ndarray) -> tuple[int, float]:
    """One end posture p (11,) deg -> code ``x`` (n_bank,) and reconstructed posture ``posture_out`` (11,), in place.

    ``to_b`` (n_bank, 11), ``to_posture`` (11, n_bank), ``gram`` (n_bank, n_bank); ``l1_penalty`` absolute or, if
    not ``absolute``, relative to ``2 max|b|``; ``warm`` (n_bank,) the starting code when ``has_warm``.
    Returns (status, KKT violation / gamma); status ``CODE_OK`` (0), else the :class:`InputError` the reference
    raises: ``POSTURE_NOT_FINITE``, ``WARM_START_NOT_FINITE``, ``NOTHING_TO_ENCODE``, ``CODE_NOT_FINITE``.
    """
    n, m = p.size, to_b.shape[0]
    for i in range(n):
        if not math.isfinite(p[i]):
            return POSTURE_NOT_FINITE, math.nan
    b = np.empty(m)
    bmax = 0.0
    for j in range(m):
        acc = 0.0
        for i in range(n):
            acc += to_b[j, i] * p[i]
        b[j] = acc
        bmax = max(bmax, abs(acc))
    if absolute:
        gamma = l1_penalty
    else:
        lmax = 2.0 * bmax
        if not lmax > 0:
            return NOTHING_TO_ENCODE, math.nan
        gamma = l1_penalty * lmax
    if has_warm:
        for j in range(m):
            if not math.isfinite(warm[j]):
                return WARM_START_NOT_FINITE, math.nan
            x[j] = warm[j]
    else:
        x[:] = 0.0
    _, viol = feature_sign_kernel(gram, b, gamma, x, tol, max_iter)
    if not math.isfinite(viol):
        return CODE_NOT_FINITE, viol
    for i in range(n):
        acc = 0.0
        for j in range(m):
            acc += to_posture[i, j] * x[j]
        posture_out[i] = acc
    return CODE_OK, viol


@njit
def code_angles_kernel(angles: np.ndarray, paper_idx: np.ndarray, to_b: np.ndarray, to_posture: np.ndarray,
                       gram: np.ndarray, l1_penalty: float, absolute: bool, warm: np.ndarray, has_warm: bool,
                       tol: float, max_iter: int, x: np.ndarray, posture_out: np.ndarray,
                       angles_out: np.ndarray) -> tuple[int, float]:
    """:func:`code_posture_kernel` on ``angles[paper_idx]``, then ``angles_out`` = ``angles`` with those 11 entries
    replaced by the reconstruction (:meth:`HandState.with_posture`); ``RECONSTRUCTION_NOT_FINITE``: it is not."""
    p = np.empty(paper_idx.size)
    for i in range(paper_idx.size):
        p[i] = angles[paper_idx[i]]
    status, viol = code_posture_kernel(p, to_b, to_posture, gram, l1_penalty, absolute, warm, has_warm, tol,
                                       max_iter, x, posture_out)
    if status != CODE_OK:
        return status, viol
    for i in range(posture_out.size):
        if not math.isfinite(posture_out[i]):
            return RECONSTRUCTION_NOT_FINITE, viol
    angles_out[:] = angles
    for i in range(paper_idx.size):
        angles_out[paper_idx[i]] = posture_out[i]
    return CODE_OK, viol
