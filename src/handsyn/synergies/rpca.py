r"""Robust PCA by principal component pursuit (Candès, Li, Ma & Wright 2011), inexact augmented Lagrangian.

``M = L + S`` with ``L`` low rank and ``S`` sparse: ``min |L|_* + lambda |S|_1`` s.t. ``L + S = M``, solved by
alternating singular-value thresholding (L) and soft thresholding (S) with a growing penalty ``mu``.
"""
from __future__ import annotations

import numpy as np

from handsyn.errors import InputError

__all__ = ["principal_component_pursuit"]


def principal_component_pursuit(M: np.ndarray, lam: float | None = None, tol: float = 1e-7,
                                max_iter: int = 500) -> tuple[np.ndarray, np.ndarray, int]:
    """Split ``M`` (n, p) into low-rank ``L`` and sparse ``S``.

    Parameters
    ----------
    M : ndarray (n, p)
    lam : float, optional
        Sparsity weight (default ``1 / sqrt(max(n, p))``, the paper's universal choice).
    tol : float
        Stop when ``|M - L - S|_F <= tol |M|_F``.
    max_iter : int

    Returns
    -------
    L, S : ndarray (n, p)
    n_iter : int
    """
    M = np.asarray(M, dtype=float)
    if M.ndim != 2 or M.size == 0:
        raise InputError(f"robust PCA needs a non-empty (samples, joints) matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise InputError("robust PCA: the data hold NaN or infinite values")
    n, p = M.shape
    lam = 1.0 / np.sqrt(max(n, p)) if lam is None else float(lam)
    norm_m = np.linalg.norm(M)
    if norm_m == 0:
        return M.copy(), np.zeros_like(M), 0
    spec = np.linalg.norm(M, 2)
    Y = M / max(spec, np.abs(M).max() / lam)       # dual start (Lin, Chen & Ma's inexact ALM)
    mu, rho = 1.25 / spec, 1.5
    L = np.zeros_like(M)
    S = np.zeros_like(M)
    it = 0
    for it in range(1, max_iter + 1):
        U, sv, Vt = np.linalg.svd(M - S + Y / mu, full_matrices=False)
        sv = np.maximum(sv - 1.0 / mu, 0.0)
        r = int(np.count_nonzero(sv))
        L = (U[:, :r] * sv[:r]) @ Vt[:r]
        T = M - L + Y / mu
        S = np.sign(T) * np.maximum(np.abs(T) - lam / mu, 0.0)
        Z = M - L - S
        Y = Y + mu * Z
        mu = min(mu * rho, 1e7 / spec)
        if np.linalg.norm(Z) <= tol * norm_m:
            break
    return L, S, it
