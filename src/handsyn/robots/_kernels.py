"""Compiled per-frame robot kernels: the joint and synergy mappings with their moving average, and the safety
filter's clamp and rate limit.

Only :class:`~handsyn.robots.mapping.JointMapping`, :class:`~handsyn.robots.mapping.SynergyMapping` and
:class:`~handsyn.robots.SafetyFilter` call them (``jit``); their NumPy code is the reference (``map_angles`` +
``MovingAverage``, ``map_posture`` + ``MovingAverage``, the filter's NumPy step), and ``tests/test_kernels.py``
compares both on real landmarks and hostile values.
"""
from __future__ import annotations

import math

import numpy as np

from handsyn.jit import njit

__all__ = ["joint_map_kernel", "synergy_map_kernel", "safety_kernel", "safe_step_kernel", "finite_step_kernel"]


@njit
def _ring_average(ring: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """Advance the ring (window, n) whose slot ``state[0]`` was just written; ``out`` = mean of its filled rows."""
    window = ring.shape[0]
    state[0] = (state[0] + 1) % window
    state[1] = min(state[1] + 1, window)
    filled = state[1]
    for j in range(ring.shape[1]):
        s = 0.0
        for r in range(filled):
            s += ring[r, j]
        out[j] = s / filled


@njit
def _all_finite(x: np.ndarray) -> bool:
    for i in range(x.size):
        if not math.isfinite(x[i]):
            return False
    return True


@njit
def joint_map_kernel(angles: np.ndarray, weights: np.ndarray, params: np.ndarray, ring: np.ndarray,
                     state: np.ndarray, out: np.ndarray) -> None:
    """Targets of one angle vector, averaged with the last ``len(ring) - 1`` ones.

    weights (n_joints, n_angles) per deg; params (4, n_joints): the human reference (deg), the gain (rad per deg),
    the robot reference (rad) and 1 where the joint is mapped (else it stays at the reference); ring (window,
    n_joints) holds the last raw targets, state = (next slot, rows filled), both updated in place.
    """
    n, m = weights.shape
    slot = state[0]
    for j in range(n):
        if params[3, j] != 0.0:
            drive = 0.0
            for k in range(m):
                drive += angles[k] * weights[j, k]
            ring[slot, j] = params[2, j] + params[1, j] * (drive - params[0, j])
        else:
            ring[slot, j] = params[2, j]
    _ring_average(ring, state, out)


@njit
def synergy_map_kernel(angles: np.ndarray, paper_idx: np.ndarray, human: np.ndarray, robot: np.ndarray,
                       ring: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """:meth:`SynergyMapping.map_posture` of the 11-joint posture ``angles[paper_idx]``, averaged with the last
    ``len(ring) - 1`` ones (ring and state as in :func:`joint_map_kernel`).

    human (1 + k, 11): the mean human posture (deg), then the k human synergies (rows); robot (n_joints, 1 + k):
    the mean robot posture (rad), then the k robot synergies (columns).
    """
    k, n = human.shape[0] - 1, human.shape[1]
    c = np.empty(k)
    for i in range(k):
        acc = 0.0
        for j in range(n):
            acc += human[1 + i, j] * (angles[paper_idx[j]] - human[0, j])
        c[i] = acc
    slot = state[0]
    for j in range(robot.shape[0]):
        acc = 0.0
        for i in range(k):
            acc += robot[j, 1 + i] * c[i]
        ring[slot, j] = robot[j, 0] + acc
    _ring_average(ring, state, out)


@njit
def safety_kernel(target: np.ndarray, last: np.ndarray, lower: np.ndarray, upper: np.ndarray, step: np.ndarray,
                  out: np.ndarray) -> tuple[int, int, int]:
    """:meth:`SafetyFilter.__call__` on one target; returns (non-finite values, clamped, rate-limited)."""
    bad = clamped = limited = 0
    for i in range(target.size):
        t = target[i]
        if not math.isfinite(t):
            t = last[i]
            bad += 1
        c = min(max(t, lower[i]), upper[i])
        if c != t:
            clamped += 1
        d = c - last[i]
        lim = min(max(d, -step[i]), step[i])
        if lim != d:
            limited += 1
        out[i] = min(max(last[i] + lim, lower[i]), upper[i])
    return bad, clamped, limited


@njit
def safe_step_kernel(target: np.ndarray, last: np.ndarray, limits: np.ndarray, dt: float, max_dt: float,
                     out: np.ndarray) -> tuple[int, int, int]:
    """:func:`safety_kernel` with the step ``velocity * min(dt, max_dt)`` (dt non-finite or negative: 0): the
    filter's ``__call__``. limits (3, n_joints): lower, upper (rad), velocity (rad/s)."""
    dt = dt if math.isfinite(dt) and dt > 0 else 0.0
    h = min(dt, max_dt)
    n = limits.shape[1]
    step = np.empty(n)
    for i in range(n):
        step[i] = limits[2, i] * h
    return safety_kernel(target, last, limits[0], limits[1], step, out)


@njit
def finite_step_kernel(target: np.ndarray, last: np.ndarray, limits: np.ndarray, dt: float, max_dt: float,
                       out: np.ndarray) -> tuple[bool, int, int, int]:
    """:func:`safe_step_kernel` of a target whose every entry is finite (the filter's ``follow``): returns (all
    finite, non-finite values, clamped, rate-limited); ``out`` is untouched when a value is not finite."""
    if not _all_finite(target):
        return False, 0, 0, 0
    bad, clamped, limited = safe_step_kernel(target, last, limits, dt, max_dt, out)
    return True, bad, clamped, limited
