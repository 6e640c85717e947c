r"""The live loop's synergy step, collapsed and compiled: end posture -> sparse code -> reconstructed posture.

The Eq. 1 profile of an end posture p is the outer product :math:`p\,\beta^\top` with the bell β (T,), so for a
bank B (n_bank, 11, T) the solver's inputs and the integrated reconstruction reduce to two (n_bank, 11) matrices:

.. math:: b = B\,\mathrm{vec}(p\beta^\top) = (B\beta)\,p, \qquad \lVert g\rVert^2 = \lVert p\rVert^2\lVert\beta\rVert^2,
          \qquad \textstyle\sum_t (c B)_{:,t} = \big(\sum_t B_{:,:,t}\big)^\top c.

The feature-sign search of :func:`handsyn.synergies.sparse.solve_l1_gram` (the NumPy reference, same steps) runs
compiled in :func:`handsyn.synergies._feature_sign.feature_sign_kernel`. ``tests/test_kernels.py`` compares both paths on real landmarks.
"""
from __future__ import annotations

import math

import numpy as np

from handsyn.errors import InputError
from handsyn.jit import jit_enabled
from handsyn.synergies._checks import as_vector
from handsyn.synergies._feature_sign import feature_sign_kernel
from handsyn.synergies.profiles import N_JOINTS, gaussian_bell, posture_to_velocity_profile, velocity_profile_to_posture
from handsyn.synergies.reconstruct import SparseSynergyReconstructor
from handsyn.synergies.sparse import solve_l1_gram, start_coefficients

__all__ = ["PostureCoder"]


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
        if self.jit:
            self.code(np.linspace(10.0, 60.0, N_JOINTS))   # compile or load the cached kernel now, not mid-stream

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
        p = np.asarray(posture_deg, dtype=float)
        if p.shape != (N_JOINTS,) or not np.isfinite(p).all():
            p = as_vector(posture_deg, N_JOINTS, "end_posture_deg")   # raises the reference's error
        rec = self.reconstructor
        b = self._to_b @ p
        if rec.l1_penalty_scale == "absolute":
            gamma = float(rec.l1_penalty)
        else:
            lmax = 2.0 * float(np.max(np.abs(b)))
            if not lmax > 0:
                raise InputError("profile: is orthogonal to every synergy in the bank (or all zero); "
                                 "nothing to encode")
            gamma = float(rec.l1_penalty) * lmax
        m = b.size
        x = start_coefficients(warm_start, m)
        _, viol = feature_sign_kernel(self._gram, b, gamma, x, float(rec.tol), self._max_iter)
        self.last_kkt_violation = float(viol)
        if not math.isfinite(viol):
            raise InputError("synergy code: the solver produced non-finite coefficients")
        return self._to_posture @ x, x
