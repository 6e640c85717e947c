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
def joint_map_kernel(angles: np.ndarray, weights: np.ndarray, href: np.ndarray, gain: np.ndarray,
                     mapped: np.ndarray, reference: np.ndarray, ring: np.ndarray, state: np.ndarray,
                     out: np.ndarray) -> None:
    """Targets of one angle vector, averaged with the last ``len(ring) - 1`` ones.

    ring (window, n_joints) holds the last raw targets, state = (next slot, rows filled), both updated in place.
    """
    n, m = weights.shape
    slot = state[0]
    for j in range(n):
        if mapped[j]:
            drive = 0.0
            for k in range(m):
                drive += angles[k] * weights[j, k]
            ring[slot, j] = reference[j] + gain[j] * (drive - href[j])
        else:
            ring[slot, j] = reference[j]
    _ring_average(ring, state, out)


@njit
def synergy_map_kernel(posture: np.ndarray, human_mean: np.ndarray, human_synergies: np.ndarray,
                       robot_mean: np.ndarray, robot_synergies: np.ndarray, ring: np.ndarray, state: np.ndarray,
                       out: np.ndarray) -> None:
    """:meth:`SynergyMapping.map_posture` of one 11-joint posture, averaged with the last ``len(ring) - 1`` ones
    (ring and state as in :func:`joint_map_kernel`)."""
    k, n = human_synergies.shape
    c = np.empty(k)
    for i in range(k):
        acc = 0.0
        for j in range(n):
            acc += human_synergies[i, j] * (posture[j] - human_mean[j])
        c[i] = acc
    slot = state[0]
    for j in range(robot_mean.size):
        acc = 0.0
        for i in range(k):
            acc += robot_synergies[j, i] * c[i]
        ring[slot, j] = robot_mean[j] + acc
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
def safe_step_kernel(target: np.ndarray, last: np.ndarray, lower: np.ndarray, upper: np.ndarray, velocity: np.ndarray,
          dt: float, max_dt: float, out: np.ndarray) -> tuple[int, int, int]:
    """:func:`safety_kernel` with the step ``velocity * min(dt, max_dt)`` (dt non-finite or negative: 0): the
    filter's ``__call__``."""
    dt = dt if math.isfinite(dt) and dt > 0 else 0.0
    h = min(dt, max_dt)
    step = np.empty(velocity.size)
    for i in range(velocity.size):
        step[i] = velocity[i] * h
    return safety_kernel(target, last, lower, upper, step, out)


@njit
def finite_step_kernel(target: np.ndarray, last: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                       velocity: np.ndarray, dt: float, max_dt: float, out: np.ndarray) -> tuple[bool, int, int, int]:
    """:func:`safe_step_kernel` of a target whose every entry is finite (the filter's ``follow``): returns (all
    finite, non-finite values, clamped, rate-limited); ``out`` is untouched when a value is not finite."""
    if not _all_finite(target):
        return False, 0, 0, 0
    bad, clamped, limited = safe_step_kernel(target, last, lower, upper, velocity, dt, max_dt, out)
    return True, bad, clamped, limited
