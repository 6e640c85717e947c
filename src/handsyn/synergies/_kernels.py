r"""The live loop's synergy step, collapsed and compiled: end posture -> sparse code -> reconstructed posture.

The Eq. 1 profile of an end posture p is the outer product :math:`p\,\beta^\top` with the bell β (T,), so for a
bank B (n_bank, 11, T) the solver's inputs and the integrated reconstruction reduce to two (n_bank, 11) matrices:

.. math:: b = B\,\mathrm{vec}(p\beta^\top) = (B\beta)\,p, \qquad \lVert g\rVert^2 = \lVert p\rVert^2\lVert\beta\rVert^2,
          \qquad \textstyle\sum_t (c B)_{:,t} = \big(\sum_t B_{:,:,t}\big)^\top c.

The feature-sign search of :func:`handsyn.synergies.sparse.solve_l1_gram` (the NumPy reference, same steps) runs
compiled in :func:`feature_sign_kernel`. ``tests/test_kernels.py`` compares both paths on real landmarks.
"""
from __future__ import annotations

import math

import numpy as np

from handsyn.errors import InputError
from handsyn.jit import jit_enabled, njit
from handsyn.synergies._checks import as_vector
from handsyn.synergies.profiles import N_JOINTS, gaussian_bell, posture_to_velocity_profile, velocity_profile_to_posture
from handsyn.synergies.reconstruct import SparseSynergyReconstructor
from handsyn.synergies.sparse import _RANK_TOL

__all__ = ["PostureCoder", "feature_sign_kernel"]


@njit
def _objective(G: np.ndarray, b: np.ndarray, gamma: float, x: np.ndarray) -> float:
    m = x.size
    f = 0.0
    for i in range(m):
        if x[i] != 0.0:
            gi = 0.0
            for j in range(m):
                gi += G[i, j] * x[j]
            f += x[i] * gi - 2.0 * b[i] * x[i] + gamma * abs(x[i])
    return f


@njit
def _gradient(G: np.ndarray, b: np.ndarray, x: np.ndarray, grad: np.ndarray) -> None:
    m = x.size
    for i in range(m):
        gi = 0.0
        for j in range(m):
            if x[j] != 0.0:
                gi += G[i, j] * x[j]
        grad[i] = 2.0 * (gi - b[i])


@njit
def _kkt(grad: np.ndarray, x: np.ndarray, gamma: float) -> tuple[float, float]:
    v_nz, v_z = 0.0, 0.0
    for i in range(x.size):
        if x[i] != 0.0:
            v_nz = max(v_nz, abs(grad[i] + gamma * np.sign(x[i])))
        else:
            v_z = max(v_z, abs(grad[i]) - gamma)
    return v_nz, v_z


@njit
def _cd_sweep(G: np.ndarray, b: np.ndarray, gamma: float, x: np.ndarray) -> None:
    m = x.size
    Gx = np.zeros(m)
    for i in range(m):
        for j in range(m):
            Gx[i] += G[i, j] * x[j]
    for j in range(m):
        gjj = G[j, j]
        old = x[j]
        rho = b[j] - (Gx[j] - gjj * old)
        new = np.sign(rho) * max(abs(rho) - gamma / 2.0, 0.0) / gjj
        if new != old:
            for i in range(m):
                Gx[i] += G[i, j] * (new - old)
            x[j] = new


@njit
def _null_step(xs: np.ndarray, v: np.ndarray, out: np.ndarray) -> bool:
    k = xs.size
    for sgn in (1.0, -1.0):
        slope = 0.0
        for i in range(k):
            s = sgn * v[i]
            slope += np.sign(xs[i]) * s if xs[i] != 0.0 else abs(s)
        if slope < 0.0:
            j, t_min = -1, np.inf
            for i in range(k):
                s = sgn * v[i]
                if xs[i] != 0.0 and xs[i] * s < 0.0:
                    t = -xs[i] / s
                    if t < t_min:
                        j, t_min = i, t
            if j < 0:
                return False
            for i in range(k):
                out[i] = xs[i] + t_min * sgn * v[i]
            out[j] = 0.0
            return True
    return False


@njit
def feature_sign_kernel(G: np.ndarray, b: np.ndarray, gamma: float, x: np.ndarray, tol: float,
                        max_iter: int) -> tuple[int, float]:
    """Feature-sign search on ``x`` (n,) in place, as :func:`~handsyn.synergies.sparse.solve_l1_gram`.

    Returns (steps taken, largest KKT violation / gamma).
    """
    m = b.size
    tol_g = tol * gamma
    n_iter = 0
    f_cur = _objective(G, b, gamma, x)
    grad = np.empty(m)
    theta = np.empty(m)
    S = np.empty(m, dtype=np.int64)
    while n_iter < max_iter:
        _gradient(G, b, x, grad)
        v_nz, v_z = _kkt(grad, x, gamma)
        for i in range(m):
            theta[i] = np.sign(x[i])
        if v_nz <= tol_g:
            if v_z <= tol_g:
                break
            best, best_v = -1, -np.inf   # the zero coefficient that violates optimality most
            for i in range(m):
                if theta[i] == 0.0 and abs(grad[i]) > best_v:
                    best, best_v = i, abs(grad[i])
            theta[best] = -np.sign(grad[best])
        n_iter += 1
        k = 0
        for i in range(m):
            if theta[i] != 0.0:
                S[k] = i
                k += 1
        xs = np.empty(k)
        G_ss = np.empty((k, k))
        for p in range(k):
            xs[p] = x[S[p]]
            for q in range(k):
                G_ss[p, q] = G[S[p], S[q]]
        w, V = np.linalg.eigh(G_ss)
        thr = 1e-15 * max(1.0, abs(f_cur))
        if w[0] <= _RANK_TOL * max(w[k - 1], 0.0):
            step = np.empty(k)
            if _null_step(xs, np.ascontiguousarray(V[:, 0]), step):
                trial = x.copy()
                for p in range(k):
                    trial[S[p]] = step[p]
                f_trial = _objective(G, b, gamma, trial)
                if f_trial < f_cur - thr:
                    x[:] = trial
                    f_cur = f_trial
                    continue
            _cd_sweep(G, b, gamma, x)
            f_new = _objective(G, b, gamma, x)
            if f_new >= f_cur - thr:
                break
            f_cur = f_new
            continue
        # x_new = V diag(1/w) V^T (b_S - gamma/2 theta_S)
        proj = np.zeros(k)
        for q in range(k):
            acc = 0.0
            for p in range(k):
                acc += V[p, q] * (b[S[p]] - 0.5 * gamma * theta[S[p]])
            proj[q] = acc / w[q]
        x_new = np.zeros(k)
        for p in range(k):
            acc = 0.0
            for q in range(k):
                acc += V[p, q] * proj[q]
            x_new[p] = acc
        d = x_new - xs
        # candidate steps: every sign change of a non-zero coefficient in (0, 1], then the full step
        ts = np.empty(k + 1)
        which = np.empty(k + 1, dtype=np.int64)
        nc = 0
        for p in range(k):
            if xs[p] != 0.0 and np.sign(x_new[p]) != np.sign(xs[p]):
                t = -xs[p] / d[p]
                if t > 0.0 and t <= 1.0:
                    ts[nc] = t
                    which[nc] = p
                    nc += 1
        ts[nc] = 1.0
        which[nc] = -1
        best_f, best_c = np.inf, -1
        cand = np.empty(k)
        for c in range(nc + 1):
            for p in range(k):
                cand[p] = xs[p] + ts[c] * d[p]
            f = 0.0
            for p in range(k):
                gp = 0.0
                for q in range(k):
                    gp += G_ss[p, q] * cand[q]
                f += cand[p] * gp - 2.0 * cand[p] * b[S[p]] + gamma * abs(cand[p])
            if f < best_f:
                best_f, best_c = f, c
        if best_f < f_cur - thr:
            for p in range(k):
                x[S[p]] = xs[p] + ts[best_c] * d[p]
            if which[best_c] >= 0:   # stopped where a coefficient crosses zero: make it exactly zero
                x[S[which[best_c]]] = 0.0
            f_cur = _objective(G, b, gamma, x)
        else:
            # no progress from the sign guess: a coordinate-descent sweep always descends
            _cd_sweep(G, b, gamma, x)
            f_new = _objective(G, b, gamma, x)
            if f_new >= f_cur - thr:
                break
            f_cur = f_new
    _gradient(G, b, x, grad)
    v_nz, v_z = _kkt(grad, x, gamma)
    return n_iter, max(v_nz, v_z) / gamma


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
        """The NumPy path: Eq. 1 profile (11, T), :meth:`SparseSynergyReconstructor.encode`, decode, integrate."""
        rec = self.reconstructor
        code = rec.encode(posture_to_velocity_profile(posture_deg, rec.n_samples_), warm_start=warm_start)
        return velocity_profile_to_posture(rec.decode(code)), code

    def code(self, posture_deg: np.ndarray, warm_start: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
        """Reconstructed posture (11,) deg and its code (n_bank,) from an end posture (11,) deg.

        ``warm_start`` (n_bank,): a previous code, e.g. the last frame's.
        """
        if not self.jit:
            return self.reference(posture_deg, warm_start)
        p = as_vector(posture_deg, N_JOINTS, "end_posture_deg")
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
        if warm_start is None:
            x = np.zeros(m)
        else:
            x = np.array(warm_start, dtype=float)
            if x.shape != (m,) or not np.isfinite(x).all():
                raise InputError(f"warm_start: expected {m} finite coefficients, got shape {x.shape}")
        _, viol = feature_sign_kernel(self._gram, b, gamma, x, float(rec.tol), self._max_iter)
        self.last_kkt_violation = float(viol)
        if not math.isfinite(viol):
            raise InputError("synergy code: the solver produced non-finite coefficients")
        return self._to_posture @ x, x
