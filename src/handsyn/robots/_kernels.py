"""Compiled per-frame robot kernels: the joint mapping with its moving average, and the safety filter.

NumPy references: :class:`~handsyn.robots.mapping.JointMapping` (``map_angles`` + ``MovingAverage``) and
:class:`~handsyn.robots.SafetyFilter`; these subclasses keep their attributes and counters and only replace the
per-frame call (``tests/test_kernels.py`` compares them on real landmarks).
"""
from __future__ import annotations

import math

import numpy as np

from handsyn.errors import InputError
from handsyn.hand.state import HandState
from handsyn.jit import njit
from handsyn.robots.mapping.joint import JointMapping
from handsyn.robots.safety import SafetyFilter
from handsyn.robots.spec import RobotSpec

__all__ = ["FastJointMapping", "FastSafetyFilter", "joint_map_kernel", "safety_kernel"]


@njit
def joint_map_kernel(angles: np.ndarray, weights: np.ndarray, href: np.ndarray, gain: np.ndarray,
                     mapped: np.ndarray, reference: np.ndarray, ring: np.ndarray, state: np.ndarray,
                     out: np.ndarray) -> None:
    """Targets of one angle vector, averaged with the last ``len(ring) - 1`` ones.

    ring (window, n_joints) holds the last raw targets, state = (next slot, rows filled), both updated in place.
    """
    n, m = weights.shape
    window = ring.shape[0]
    slot = state[0]
    for j in range(n):
        if mapped[j]:
            drive = 0.0
            for k in range(m):
                drive += angles[k] * weights[j, k]
            ring[slot, j] = reference[j] + gain[j] * (drive - href[j])
        else:
            ring[slot, j] = reference[j]
    state[0] = (slot + 1) % window
    state[1] = min(state[1] + 1, window)
    filled = state[1]
    for j in range(n):
        s = 0.0
        for r in range(filled):
            s += ring[r, j]
        out[j] = s / filled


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


class FastJointMapping(JointMapping):
    """:class:`JointMapping` whose per-frame :meth:`map` (mapping + moving average) is one compiled call."""

    def __init__(self, spec: RobotSpec, smoothing: int | None = None) -> None:
        super().__init__(spec, smoothing)
        self._w = np.ascontiguousarray(self.weights)
        self._ring = np.zeros((self.smoother.window, spec.n_joints))
        self._state = np.zeros(2, dtype=np.int64)
        self.map(HandState(np.zeros((21, 3)), np.zeros(self._w.shape[1])))   # compile / load the cache now
        self.reset()

    def map(self, state: HandState) -> np.ndarray:
        a = np.ascontiguousarray(state.angles_deg, dtype=float)
        if a.shape != (self._w.shape[1],):
            raise InputError(f"angles_deg must have shape ({self._w.shape[1]},), got {a.shape}")
        out = np.empty(self._w.shape[0])
        joint_map_kernel(a, self._w, self.human_reference, self.gain, self.mapped, self.spec.reference,
                         self._ring, self._state, out)
        return out

    def reset(self) -> None:
        super().reset()
        self._state[:] = 0


class FastSafetyFilter(SafetyFilter):
    """:class:`SafetyFilter` with the per-command clamp and rate limit compiled (same counters, same result)."""

    def __init__(self, spec: RobotSpec, max_dt: float = 0.1, initial: np.ndarray | None = None) -> None:
        super().__init__(spec, max_dt, initial)
        self._lower = np.ascontiguousarray(spec.lower, dtype=float)
        self._upper = np.ascontiguousarray(spec.upper, dtype=float)
        self._velocity = np.ascontiguousarray(spec.velocity, dtype=float)
        last = self.last.copy()
        self(last, 0.0)                       # compile / load the cache now, not on the first frame
        self.rejected_values = self.clamped = self.rate_limited = 0
        self.last = last

    def __call__(self, target: np.ndarray, dt: float) -> np.ndarray:
        spec = self.spec
        t = np.ascontiguousarray(target, dtype=float)
        if t.shape != (spec.n_joints,):
            raise InputError(f"robot {spec.name!r} takes {spec.n_joints} joint targets, got shape {t.shape}")
        dt = float(dt) if math.isfinite(dt) and dt > 0 else 0.0
        step = self._velocity * min(dt, self.max_dt)
        q = np.empty(spec.n_joints)
        bad, clamped, limited = safety_kernel(t, self.last, self._lower, self._upper, step, q)
        self.rejected_values += bad
        self.clamped += clamped
        self.rate_limited += limited
        self.last = q
        return q.copy()
