"""Normalised paths of moving-gesture trajectories: what an unseen person's swipe has in common with yours.

Another person's mid-air gesture differs from the training ones in size, speed, position, duration, sampling rate,
depth unit, tremor and idle time before and after the movement. :func:`normalize_path` removes those and keeps
what carries the meaning -- the shape *and its orientation and direction* (swipe left vs right, up vs down, CW vs
CCW: rotation is never normalised away):

1. smooth: a centred moving average over ``~T/20`` samples (tremor; a window relative to the length, so a
   different sampling rate gives the same path);
2. trim idle ends: drop leading / trailing samples where the hand moves slower than ``idle_fraction`` of its peak
   speed (speed measured over a centred chord of ``~T/10`` samples, so jitter does not read as movement);
3. resample by arc length to ``n_points`` points (the speed profile and the sampling rate no longer matter);
4. centre on the centroid and divide by the largest side of the bounding box (the unit and size no longer
   matter; the aspect ratio stays);
5. optionally append the time share: the normalised time (0..1) at which each resampled point is reached, which
   keeps the speed profile along the path (a fast flick vs a slow stroke) free of unit and duration.

An optional third coordinate is scaled with x and y (one isotropic scale, so a push in depth stays a push).
"""
from __future__ import annotations

import numpy as np

from handsyn.gestures.dynamic.features import check_trajectory

__all__ = ["smooth_path", "trim_idle", "resample_arclength", "normalize_path", "DEFAULT_POINTS"]

DEFAULT_POINTS = 32


def _window(n: int, divisor: int) -> int:
    """An odd window of about ``n / divisor`` samples (at least 1)."""
    return max(1, int(n // divisor) | 1)


def smooth_path(points: np.ndarray, window: int | None = None) -> np.ndarray:
    """Centred moving average of a path (T, d); the window shrinks at the ends (no padding artefacts).

    Parameters
    ----------
    points : ndarray, shape (T, d)
    window : int, optional
        Odd number of samples; default about T / 20.

    Returns
    -------
    ndarray, shape (T, d)
    """
    p = np.asarray(points, dtype=float)
    w = _window(len(p), 20) if window is None else int(window)
    h = w // 2
    if h < 1:
        return p.copy()
    c = np.vstack([np.zeros((1, p.shape[1])), np.cumsum(p, axis=0)])
    i = np.arange(len(p))
    lo, hi = np.maximum(i - h, 0), np.minimum(i + h + 1, len(p))
    return (c[hi] - c[lo]) / (hi - lo)[:, None]


def trim_idle(points: np.ndarray, idle_fraction: float = 0.1) -> np.ndarray:
    """Drop the still start and end of a path (T, d): samples slower than ``idle_fraction`` x the peak speed.

    Speed at sample i is the chord from i - h to i + h (2h about T / 10) divided by 2h, so tremor does not look
    like movement. At least 2 samples are kept; a path that never moves is returned unchanged.

    Returns
    -------
    ndarray, shape (T', d), T' <= T
    """
    p = np.asarray(points, dtype=float)
    if idle_fraction <= 0 or len(p) < 4:
        return p
    h = max(1, len(p) // 20)
    chord = np.linalg.norm(p[2 * h:] - p[:-2 * h], axis=1)    # movement over [i - h, i + h], i = h .. T - h - 1
    peak = chord.max()
    if not peak > 0:
        return p
    moving = np.flatnonzero(chord > idle_fraction * peak)
    a, b = int(moving[0]), int(moving[-1]) + 2 * h           # the chords' centres +- h: a margin of h
    return p[a + h // 2:b - h // 2 + 1]


def resample_arclength(points: np.ndarray, n: int = DEFAULT_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Resample a path (T, d) to ``n`` points equally spaced along its length.

    Returns
    -------
    path : ndarray, shape (n, d)
    time : ndarray, shape (n,)
        Normalised time (0 at the first sample, 1 at the last) at which each point is reached. A path of zero
        length gives its first point ``n`` times and a uniform time.
    """
    p = np.asarray(points, dtype=float)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    u = np.arange(len(p), dtype=float) / (len(p) - 1)
    if not s[-1] > 0:
        return np.repeat(p[:1], n, axis=0), np.linspace(0.0, 1.0, n)
    dst = np.linspace(0.0, s[-1], n)
    i = np.clip(np.searchsorted(s, dst, side="right") - 1, 0, len(p) - 2)
    ds = s[i + 1] - s[i]
    w = np.where(ds > 0, (dst - s[i]) / np.where(ds > 0, ds, 1.0), 0.0)
    return p[i] * (1 - w[:, None]) + p[i + 1] * w[:, None], u[i] * (1 - w) + u[i + 1] * w


def normalize_path(points: np.ndarray, n_points: int = DEFAULT_POINTS, idle_fraction: float = 0.1,
                   smooth: bool = True, time_share: bool = True, name: str = "trajectory") -> np.ndarray:
    """The normalised path of a trajectory (see the module docstring).

    Parameters
    ----------
    points : ndarray, shape (T, d), d = 2 or 3
        Positions in any unit, samples in time order.
    n_points : int
        Points along the path.
    idle_fraction : float
        Idle trimming threshold (fraction of the peak speed); 0 keeps every sample.
    smooth : bool
        Moving-average smoothing first.
    time_share : bool
        Append the normalised time of each point as a last column.

    Returns
    -------
    ndarray, shape (n_points, d + time_share)
        Centred positions in units of the bounding box's largest side (values within -1..1), then the time share.

    Raises
    ------
    InputError
        Not (T, 2 | 3), fewer than 2 samples, or a non-finite value.
    """
    p = check_trajectory(points, name)
    if smooth:
        p = smooth_path(p)
    p = trim_idle(p, idle_fraction)
    path, time = resample_arclength(p, n_points)
    path = path - path.mean(axis=0)
    extent = float(np.ptp(path, axis=0).max())
    if extent > 0:
        path = path / extent
    return np.column_stack([path, time]) if time_share else path
