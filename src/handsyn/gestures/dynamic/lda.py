"""Shrinkage linear discriminant analysis solved in sample space (exact, fast for long descriptors).

:func:`shrinkage_lda` returns the decision arrays of scikit-learn's
``LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto")`` -- the same numbers, to rounding -- without ever
forming the ``D x D`` covariance. scikit-learn's within-class covariance is the prior-weighted sum, over classes, of a
Ledoit-Wolf shrunk covariance of each class (computed on that class's standardised, centred samples and scaled back):

    Sigma = sum_k pi_k [(1 - l_k) / n_k  Xc_k' Xc_k  +  l_k mu_k diag(s_k^2)]  =  A + U' U,

a diagonal ``A`` plus a rank-``n`` part ``U' U`` (``U`` stacks the scaled centred samples). The Ledoit-Wolf
shrinkage ``l_k`` needs only ``||Z' Z||_F = ||Z Z'||_F``, so it comes from the ``n_k x n_k`` Gram matrix, and
``Sigma^-1 M`` comes from the Woodbury identity with one ``n x n`` solve. Cost ``O(n^2 D)`` instead of ``O(D^3)``:
on SHREC'17 (1540-1568 training sequences, 2020-value descriptors) 3-7 s instead of 52-103 s per fit on
loaded cores (docs/dynamic.md). With more samples than features (thousands of short trajectories, a few dozen
values each) the ``D x D`` system is the smaller one and is solved directly: ``O(n D^2)``, never ``O(n^3)``.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from handsyn.errors import InputError

__all__ = ["ledoit_wolf_shrinkage", "shrinkage_lda"]


def ledoit_wolf_shrinkage(z: np.ndarray) -> tuple[float, float]:
    """Ledoit-Wolf shrinkage of the covariance of centred samples, from their Gram matrix.

    Parameters
    ----------
    z : ndarray, shape (n, D)
        Centred samples (scikit-learn's ``ledoit_wolf_shrinkage`` with ``assume_centered=True``).

    Returns
    -------
    shrinkage : float
        In [0, 1]; the shrunk covariance is ``(1 - shrinkage) z'z / n + shrinkage * mu * I``.
    mu : float
        Mean variance, ``trace(z'z / n) / D``.
    """
    n, d = z.shape
    sq = np.einsum("ij,ij->i", z, z)                     # squared norm of each sample
    trace = sq.sum() / n
    mu = trace / d
    gram = z @ z.T if n <= d else z.T @ z                 # the smaller Gram matrix: same Frobenius norm
    delta_ = float(np.einsum("ij,ij->", gram, gram)) / n ** 2   # ||z'z||_F^2 / n^2 = ||z z'||_F^2 / n^2
    beta_ = float((sq ** 2).sum())                        # sum_ij ((z^2)'(z^2))_ij
    beta = (beta_ / n - delta_) / (d * n)
    delta = (delta_ - 2.0 * mu * trace + d * mu ** 2) / d
    beta = min(beta, delta)
    return (0.0 if beta == 0 else float(beta / delta)), float(mu)


def shrinkage_lda(X: np.ndarray, y: Sequence[Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fit a Ledoit-Wolf shrinkage LDA: scikit-learn's ``solver="lsqr", shrinkage="auto"``, class priors from the
    class frequencies.

    Parameters
    ----------
    X : ndarray, shape (n, D)
    y : sequence (n,)
        Labels (at least two classes, each with at least one sample).

    Returns
    -------
    classes : ndarray (M,)
        Sorted labels.
    coef : ndarray, shape (M, D), or (1, D) for two classes
    intercept : ndarray, shape (M,), or (1,) for two classes
        Decision function ``X @ coef.T + intercept``; for two classes a single column for the second class, as in
        scikit-learn (its probabilities are then ``expit``; for more, ``softmax``).
    """
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or len(X) != len(y):
        raise InputError(f"shrinkage_lda: X must be (n, D) with one label per row, got {X.shape} and {len(y)} labels")
    classes, yi = np.unique(np.asarray(y), return_inverse=True)
    if len(classes) < 2:
        raise InputError(f"shrinkage_lda: need at least 2 classes, got {classes.tolist()}")
    n, d = X.shape
    priors = np.bincount(yi) / n
    means = np.stack([X[yi == k].mean(0) for k in range(len(classes))])
    rows, diag = [], np.zeros(d)
    for k in range(len(classes)):
        xc = X[yi == k] - means[k]
        scale = xc.std(0)
        scale = np.where(scale < 10 * np.finfo(float).eps, 1.0, scale)   # as StandardScaler: constant -> 1
        shrink, mu = ledoit_wolf_shrinkage(xc / scale)
        rows.append(np.sqrt(priors[k] * (1.0 - shrink) / len(xc)) * xc)
        diag += priors[k] * shrink * mu * scale ** 2
    u = np.vstack(rows)                                   # Sigma = diag(diag) + u'u
    if not (diag > 0).all():   # no shrinkage anywhere (degenerate classes): least squares, as scikit-learn
        coef = np.linalg.lstsq(np.diag(diag) + u.T @ u, means.T, rcond=None)[0].T
        return _finish(classes, priors, means, coef)
    if len(u) > d:   # more samples than features (many short sequences): the D x D system is the smaller one
        return _finish(classes, priors, means, np.linalg.solve(np.diag(diag) + u.T @ u, means.T).T)
    inv = 1.0 / diag
    a_m = inv[:, None] * means.T                          # A^-1 M, (D, M)
    u_a = u * inv                                         # U A^-1, (m, D)
    core = np.eye(len(u)) + u_a @ u.T
    coef = (a_m - u_a.T @ np.linalg.solve(core, u @ a_m)).T   # (Sigma^-1 M)', (M, D)
    return _finish(classes, priors, means, coef)


def _finish(classes: np.ndarray, priors: np.ndarray, means: np.ndarray, coef: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    intercept = -0.5 * np.einsum("kd,kd->k", means, coef) + np.log(priors)
    if len(classes) == 2:
        coef = coef[1:] - coef[:1]
        intercept = intercept[1:] - intercept[:1]
    return classes, coef, intercept
