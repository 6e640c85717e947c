"""The live loop's synergy step, one frame at a time: end posture -> sparse synergy code -> reconstructed posture.

:class:`PostureCoder` runs it compiled (:mod:`handsyn.synergies._kernels`, one call per frame) or as the NumPy
reference (the full Eq. 1 profile through :class:`~handsyn.synergies.SparseSynergyReconstructor`);
``tests/test_kernels.py`` compares both on real landmarks.
"""
from __future__ import annotations

import numpy as np

from handsyn.errors import InputError
from handsyn.hand.state import HUMAN_ANGLES, PAPER_ANGLE_INDEX
from handsyn.jit import jit_enabled
from handsyn.synergies._checks import as_vector
from handsyn.synergies._kernels import (CODE_NOT_FINITE, CODE_OK, NOTHING_TO_ENCODE, POSTURE_NOT_FINITE,
                                        WARM_START_NOT_FINITE, code_angles_kernel)
from handsyn.synergies.profiles import N_JOINTS, gaussian_bell, posture_to_velocity_profile, velocity_profile_to_posture
from handsyn.synergies.reconstruct import SparseSynergyReconstructor
from handsyn.synergies.sparse import solve_l1_gram, start_coefficients

__all__ = ["PostureCoder"]

_MIN_ANGLES = int(PAPER_ANGLE_INDEX.max()) + 1
_IDENTITY = np.arange(N_JOINTS, dtype=np.int64)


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
            if not np.all(np.isfinite(posture)):     # as the kernel's check (HandState.with_posture's)
                raise InputError("posture_deg must be 11 finite angles (deg), got a non-finite reconstruction")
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
