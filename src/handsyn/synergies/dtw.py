"""Dynamic time warping of joint-angle recordings (Kim et al., paper 003 §3: each grasp aligned to 100 frames by DTW).

:func:`dtw` is the classic DTW (steps (1, 0), (0, 1), (1, 1), Euclidean frame distance, optional Sakoe-Chiba band)
with its optimal path; :func:`align_to_template` puts a recording on a template's time axis (each template sample
gets the mean of the recording frames the path matches to it), which is how a new user's own recordings join the
gallery sample for sample. The dynamic programme runs compiled (:func:`handsyn.jit.njit`); the tests check it
against a brute-force minimum over every warping path.
"""
from __future__ import annotations

import math

import numpy as np

from handsyn.errors import InputError
from handsyn.jit import njit

__all__ = ["dtw", "align_to_template", "frame_distances"]


def frame_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distances (n, m) between the frames of ``a`` (n, d) and ``b`` (m, d)."""
    d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
    return np.sqrt(np.maximum(d2, 0.0))


@njit
def _accumulate(C: np.ndarray, band: int) -> np.ndarray:
    n, m = C.shape
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0.0
    for i in range(1, n + 1):
        # the band follows the diagonal of an n x m grid (|i/n - j/m| small), so unequal lengths still fit
        centre = (i * m) // n
        lo = max(1, centre - band)
        hi = min(m, centre + band)
        for j in range(lo, hi + 1):
            best = D[i - 1, j - 1]
            if D[i - 1, j] < best:
                best = D[i - 1, j]
            if D[i, j - 1] < best:
                best = D[i, j - 1]
            D[i, j] = C[i - 1, j - 1] + best
    return D


@njit
def _backtrack(D: np.ndarray) -> np.ndarray:
    i, j = D.shape[0] - 1, D.shape[1] - 1
    out = np.empty((i + j, 2), dtype=np.int64)
    k = 0
    while i > 0 and j > 0:
        out[k, 0] = i - 1
        out[k, 1] = j - 1
        k += 1
        diag, up, left = D[i - 1, j - 1], D[i - 1, j], D[i, j - 1]
        if diag <= up and diag <= left:
            i, j = i - 1, j - 1
        elif up <= left:
            i -= 1
        else:
            j -= 1
    return out[:k][::-1].copy()


def _check(x: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] < 1:
        raise InputError(f"{name} must be a (frames, values) array with at least one frame, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} holds NaN or infinite values (frame {int(np.argwhere(~np.isfinite(a))[0, 0])})")
    return np.ascontiguousarray(a)


def dtw(a: np.ndarray, b: np.ndarray, band: float | None = None) -> tuple[float, np.ndarray]:
    """Dynamic time warping of two recordings.

    Parameters
    ----------
    a : ndarray (n, d) or (n,)
    b : ndarray (m, d) or (m,)
        Same number of values per frame as ``a`` (any unit; the distance is Euclidean in it).
    band : float, optional
        Sakoe-Chiba band half-width as a fraction of ``m`` (0 < band <= 1), around the grid's diagonal; None: no
        band. It is widened to at least ``m / n + 1`` samples, so that a path always exists.

    Returns
    -------
    cost : float
        Sum of the frame distances along the optimal path (in the values' unit).
    path : ndarray (L, 2) of int
        Matched (index in a, index in b) pairs, from (0, 0) to (n - 1, m - 1), each step (1, 0), (0, 1) or (1, 1).
    """
    A, B = _check(a, "a"), _check(b, "b")
    if A.shape[1] != B.shape[1]:
        raise InputError(f"the recordings have {A.shape[1]} and {B.shape[1]} values per frame; they must match")
    n, m = A.shape[0], B.shape[0]
    if band is None:
        w = m
    else:
        if not 0 < band <= 1:
            raise InputError(f"band must be in (0, 1], got {band}")
        w = max(int(math.ceil(band * m)), int(math.ceil(m / n)) + 1)
    D = _accumulate(frame_distances(A, B), int(w))
    cost = float(D[n, m])
    if not np.isfinite(cost):   # cannot happen with the widened band; guards the invariant
        raise InputError(f"no warping path within a band of {w} samples for lengths {n} and {m}")
    return cost, _backtrack(D)


def align_to_template(recording: np.ndarray, template: np.ndarray, band: float | None = 0.25,
                      features: np.ndarray | None = None) -> np.ndarray:
    """A recording resampled onto a template's time axis by DTW.

    Parameters
    ----------
    recording : ndarray (n, d)
    template : ndarray (m, d)
    band : float, optional
        As in :func:`dtw` (default a quarter of the template: the same motion, not another one).
    features : ndarray (d,) of bool, optional
        Which values the warping compares (default all); every value is resampled.

    Returns
    -------
    ndarray (m, d)
        For each template sample, the mean of the recording frames the optimal path matches to it.
    """
    R, T = _check(recording, "recording"), _check(template, "template")
    if R.shape[1] != T.shape[1]:
        raise InputError(f"the recording has {R.shape[1]} values per frame, the template {T.shape[1]}")
    cols = slice(None) if features is None else np.asarray(features, dtype=bool)
    _, path = dtw(R[:, cols], T[:, cols], band)
    out = np.zeros_like(T)
    count = np.zeros(T.shape[0])
    np.add.at(out, path[:, 1], R[path[:, 0]])
    np.add.at(count, path[:, 1], 1.0)
    return out / count[:, None]
