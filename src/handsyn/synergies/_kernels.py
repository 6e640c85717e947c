r"""The live loop's synergy step, collapsed and compiled: end posture -> sparse code -> reconstructed posture.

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

from handsyn.errors import InputError
from handsyn.hand.state import _PAPER_IDX, HUMAN_ANGLES
from handsyn.jit import jit_enabled, njit
from handsyn.synergies._checks import as_vector
from handsyn.synergies._feature_sign import feature_sign_kernel
from handsyn.synergies.profiles import N_JOINTS, gaussian_bell, posture_to_velocity_profile, velocity_profile_to_posture
from handsyn.synergies.reconstruct import SparseSynergyReconstructor
from handsyn.synergies.sparse import solve_l1_gram, start_coefficients

__all__ = ["PostureCoder", "code_posture_kernel", "code_angles_kernel"]

PAPER_ANGLE_INDEX = np.ascontiguousarray(_PAPER_IDX, dtype=np.int64)
"""Where the 11 paper joints sit in a :data:`handsyn.hand.HUMAN_ANGLES` vector."""
_MIN_ANGLES = int(PAPER_ANGLE_INDEX.max()) + 1
_IDENTITY = np.arange(N_JOINTS, dtype=np.int64)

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


class PostureCoder:
    """End posture -> sparse synergy code -> reconstructed end posture, one frame at a time.

    The same result as ``velocity_profile_to_posture(rec.decode(rec.encode(posture_to_velocity_profile(p))))``
    (the NumPy reference, :meth:`reference`), from two precomputed (n_bank, 11) matrices and the compiled solver.

    Parameters
    ----------
    reconstructor : SparseSynergyReconstructor
        Fitted on 11-joint profiles.
    jit : bool, optional
        False: the NumPy reference path (also when ``HANDSYN_NO_JIT`` is set).
    """

    def __init__(self, reconstructor: SparseSynergyReconstructor, jit: bool | None = None) -> None:
        rec = reconstructor
        if rec.bank_.shape[1] != N_JOINTS:
            raise InputError(f"PostureCoder needs a reconstructor of {N_JOINTS}-joint profiles, "
                             f"got {rec.bank_.shape[1]}")
        self.reconstructor = rec
        self.jit = jit_enabled(jit)
        bell = gaussian_bell(rec.n_samples_)
        self._to_b = np.ascontiguousarray(rec.bank_ @ bell)                # (n_bank, 11): b = to_b @ p
        self._to_posture = np.ascontiguousarray(rec.bank_.sum(axis=2).T)  # (11, n_bank): posture = . @ c
        self._bell_sq = float(bell @ bell)
        self._gram = np.ascontiguousarray(rec._problem.gram)
        m = self._gram.shape[0]
        self._max_iter = 50 * m + 100
        self.last_kkt_violation = 0.0
        self._absolute = rec.l1_penalty_scale == "absolute"
        self._l1 = float(rec.l1_penalty)
        self._tol = float(rec.tol)
        self._no_warm = np.zeros(m)
        if self.jit:   # compile or load the cached kernel now, not mid-stream
            self.code_angles(np.linspace(10.0, 60.0, len(HUMAN_ANGLES)))

    def reference(self, posture_deg: np.ndarray, warm_start: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
        """The NumPy path: Eq. 1 profile (11, T), :meth:`SparseSynergyReconstructor.encode` with the NumPy solver
        (``jit=False``), decode, integrate."""
        rec = self.reconstructor
        g = posture_to_velocity_profile(posture_deg, rec.n_samples_).ravel()
        b = rec._problem.bank @ g          # SparseSynergyReconstructor.encode, with the NumPy solver
        code = solve_l1_gram(rec._problem.gram, b, float(g @ g), rec._l_for(b), warm_start, rec.tol, jit=False)
        return velocity_profile_to_posture(rec.decode(code.coef)), code.coef

    def code(self, posture_deg: np.ndarray, warm_start: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
        """Reconstructed posture (11,) deg and its code (n_bank,) from an end posture (11,) deg.

        ``warm_start`` (n_bank,): a previous code, e.g. the last frame's.
        """
        if not self.jit:
            return self.reference(posture_deg, warm_start)
        p = np.ascontiguousarray(posture_deg, dtype=float)
        if p.shape != (N_JOINTS,):
            p = as_vector(posture_deg, N_JOINTS, "end_posture_deg")   # raises the reference's error
        m = self._gram.shape[0]
        warm = self._warm(warm_start, m)
        x, posture, out = np.empty(m), np.empty(N_JOINTS), np.empty(N_JOINTS)
        # the angle-vector kernel with the identity index: one compiled kernel (one cache load) serves both calls
        status, viol = code_angles_kernel(p, _IDENTITY, self._to_b, self._to_posture, self._gram, self._l1,
                                          self._absolute, warm, warm is not self._no_warm, self._tol,
                                          self._max_iter, x, posture, out)
        if status != CODE_OK:
            self._raise(status, p)
        self.last_kkt_violation = viol
        return posture, x

    def code_angles(self, angles_deg: np.ndarray, warm_start: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`code` of the 11 paper joints of a full angle vector (20,) deg (:data:`handsyn.hand.HUMAN_ANGLES`
        order), compiled in one call.

        Returns
        -------
        angles : ndarray (20,)
            ``angles_deg`` with the paper joints replaced by the reconstruction (:meth:`HandState.with_posture`).
        posture : ndarray (11,)
            The reconstructed posture, deg.
        code : ndarray (n_bank,)
        """
        a = np.ascontiguousarray(angles_deg, dtype=float)
        if not self.jit:
            posture, code = self.reference(a[PAPER_ANGLE_INDEX], warm_start)
            out = a.copy()
            out[PAPER_ANGLE_INDEX] = posture
            return out, posture, code
        if a.ndim != 1 or a.size < _MIN_ANGLES:
            raise InputError(f"angles_deg: expected a vector of {len(HUMAN_ANGLES)} angles, got shape {a.shape}")
        m = self._gram.shape[0]
        warm = self._warm(warm_start, m)
        x, posture, out = np.empty(m), np.empty(N_JOINTS), np.empty(a.size)
        status, viol = code_angles_kernel(a, PAPER_ANGLE_INDEX, self._to_b, self._to_posture, self._gram, self._l1,
                                          self._absolute, warm, warm is not self._no_warm, self._tol,
                                          self._max_iter, x, posture, out)
        if status != CODE_OK:
            self._raise(status, a[PAPER_ANGLE_INDEX])
        self.last_kkt_violation = viol
        return out, posture, x

    def _warm(self, warm_start: np.ndarray | None, m: int) -> np.ndarray:
        if warm_start is None:
            return self._no_warm
        w = np.ascontiguousarray(warm_start, dtype=float)
        if w.shape != (m,):
            start_coefficients(w, m)                                   # raises the reference's error
        return w

    def _raise(self, status: int, posture: np.ndarray) -> None:
        """The reference's :class:`InputError` for a non-zero kernel status."""
        if status == POSTURE_NOT_FINITE:
            as_vector(posture, N_JOINTS, "end_posture_deg")
        if status == WARM_START_NOT_FINITE:
            raise InputError(f"warm_start: expected {self._gram.shape[0]} finite coefficients, got non-finite values")
        if status == NOTHING_TO_ENCODE:
            raise InputError("profile: is orthogonal to every synergy in the bank (or all zero); nothing to encode")
        if status == CODE_NOT_FINITE:
            raise InputError("synergy code: the solver produced non-finite coefficients")
        raise InputError("posture_deg must be 11 finite angles (deg), got a non-finite reconstruction")
