"""Compiled per-frame robot kernels: the joint and synergy mappings with their moving average, the safety filter,
and both in one call for the live loop.

NumPy references: :class:`~handsyn.robots.mapping.JointMapping` (``map_angles`` + ``MovingAverage``),
:class:`~handsyn.robots.mapping.SynergyMapping` (``map_posture`` + ``MovingAverage``),
:class:`~handsyn.robots.SafetyFilter`, and :meth:`~handsyn.robots.RobotCommander.command` for a hand
(:func:`fast_command`); these subclasses keep their attributes and counters and only replace the per-frame call
(``tests/test_kernels.py`` compares them on real landmarks).
"""
from __future__ import annotations

import math

import numpy as np

from handsyn.errors import InputError
from handsyn.hand.state import _PAPER_IDX, HUMAN_ANGLES, HandState
from handsyn.jit import njit
from handsyn.robots.commander import RobotCommander
from handsyn.robots.mapping.joint import JointMapping
from handsyn.robots.mapping.synergy import SynergyMapping
from handsyn.robots.safety import SafetyFilter
from handsyn.robots.spec import RobotSpec

__all__ = ["FastJointMapping", "FastSynergyMapping", "FastSafetyFilter", "fast_command", "joint_map_kernel",
           "synergy_map_kernel", "safety_kernel", "joint_command_kernel", "synergy_command_kernel"]

_PAPER = np.ascontiguousarray(_PAPER_IDX, dtype=np.int64)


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
def _safe(target: np.ndarray, last: np.ndarray, lower: np.ndarray, upper: np.ndarray, velocity: np.ndarray,
          dt: float, max_dt: float, out: np.ndarray) -> tuple[int, int, int]:
    """:func:`safety_kernel` with the step ``velocity * min(dt, max_dt)`` (dt non-finite or negative: 0)."""
    dt = dt if math.isfinite(dt) and dt > 0 else 0.0
    h = min(dt, max_dt)
    step = np.empty(velocity.size)
    for i in range(velocity.size):
        step[i] = velocity[i] * h
    return safety_kernel(target, last, lower, upper, step, out)


@njit
def joint_command_kernel(angles: np.ndarray, weights: np.ndarray, href: np.ndarray, gain: np.ndarray,
                         mapped: np.ndarray, reference: np.ndarray, ring: np.ndarray, state: np.ndarray,
                         last: np.ndarray, lower: np.ndarray, upper: np.ndarray, velocity: np.ndarray, dt: float,
                         max_dt: float, out: np.ndarray) -> tuple[bool, int, int, int]:
    """:func:`joint_map_kernel` then, when every target is finite, :func:`safety_kernel` into ``out``.

    Returns (targets finite, non-finite values, clamped, rate-limited); ``out`` is untouched when not finite.
    """
    target = np.empty(weights.shape[0])
    joint_map_kernel(angles, weights, href, gain, mapped, reference, ring, state, target)
    if not _all_finite(target):
        return False, 0, 0, 0
    bad, clamped, limited = _safe(target, last, lower, upper, velocity, dt, max_dt, out)
    return True, bad, clamped, limited


@njit
def synergy_command_kernel(angles: np.ndarray, paper_idx: np.ndarray, human_mean: np.ndarray,
                           human_synergies: np.ndarray, robot_mean: np.ndarray, robot_synergies: np.ndarray,
                           ring: np.ndarray, state: np.ndarray, last: np.ndarray, lower: np.ndarray,
                           upper: np.ndarray, velocity: np.ndarray, dt: float, max_dt: float,
                           out: np.ndarray) -> tuple[bool, int, int, int]:
    """:func:`synergy_map_kernel` of ``angles[paper_idx]`` then, when finite, :func:`safety_kernel` into ``out``
    (returns as :func:`joint_command_kernel`)."""
    posture = np.empty(paper_idx.size)
    for i in range(paper_idx.size):
        posture[i] = angles[paper_idx[i]]
    target = np.empty(robot_mean.size)
    synergy_map_kernel(posture, human_mean, human_synergies, robot_mean, robot_synergies, ring, state, target)
    if not _all_finite(target):
        return False, 0, 0, 0
    bad, clamped, limited = _safe(target, last, lower, upper, velocity, dt, max_dt, out)
    return True, bad, clamped, limited


class FastJointMapping(JointMapping):
    """:class:`JointMapping` whose per-frame :meth:`map` (mapping + moving average) is one compiled call."""

    def __init__(self, spec: RobotSpec, smoothing: int | None = None) -> None:
        super().__init__(spec, smoothing)
        self._w = np.ascontiguousarray(self.weights)
        self._ring = np.zeros((self.smoother.window, spec.n_joints))
        self._state = np.zeros(2, dtype=np.int64)
        self.map(HandState(np.zeros((21, 3)), np.zeros(self._w.shape[1])))   # compile / load the caches now
        self.safe_command(np.zeros(self._w.shape[1]), FastSafetyFilter(spec), 0.0, np.empty(spec.n_joints))
        self.reset()

    def map(self, state: HandState) -> np.ndarray:
        a = np.ascontiguousarray(state.angles_deg, dtype=float)
        if a.shape != (self._w.shape[1],):
            raise InputError(f"angles_deg must have shape ({self._w.shape[1]},), got {a.shape}")
        out = np.empty(self._w.shape[0])
        joint_map_kernel(a, self._w, self.human_reference, self.gain, self.mapped, self.spec.reference,
                         self._ring, self._state, out)
        return out

    def safe_command(self, angles: np.ndarray, safety: FastSafetyFilter, dt: float, out: np.ndarray
                     ) -> tuple[bool, int, int, int]:
        """:func:`joint_command_kernel` of checked angles (len(HUMAN_ANGLES),) with ``safety``'s limits and
        last command (not updated: see :func:`fast_command`)."""
        return joint_command_kernel(angles, self._w, self.human_reference, self.gain, self.mapped,
                                    self.spec.reference, self._ring, self._state, safety.last, safety._lower,
                                    safety._upper, safety._velocity, float(dt), safety.max_dt, out)

    def reset(self) -> None:
        super().reset()
        self._state[:] = 0


class FastSynergyMapping(SynergyMapping):
    """:class:`SynergyMapping` whose per-frame :meth:`map` (Eq. 8 + moving average) is one compiled call."""

    def fit(self, human_postures: np.ndarray, robot_postures: np.ndarray) -> FastSynergyMapping:
        super().fit(human_postures, robot_postures)
        self._hm = np.ascontiguousarray(self.human_mean_, dtype=float)
        self._hs = np.ascontiguousarray(self.human_synergies_, dtype=float)
        self._rm = np.ascontiguousarray(self.robot_mean_, dtype=float)
        self._rs = np.ascontiguousarray(self.robot_synergies_, dtype=float)
        self._ring = np.zeros((self._smoother.window, self.spec.n_joints))
        self._state = np.zeros(2, dtype=np.int64)
        self.map(HandState(np.zeros((21, 3)), np.zeros(len(HUMAN_ANGLES))))  # compile / load the caches now
        self.safe_command(np.zeros(len(HUMAN_ANGLES)), FastSafetyFilter(self.spec), 0.0, np.empty(self.spec.n_joints))
        self.reset()
        return self

    def map(self, state: HandState) -> np.ndarray:
        if not hasattr(self, "_ring"):
            raise InputError("SynergyMapping is not fitted; call fit() or SynergyMapping.from_gestures()")
        p = np.ascontiguousarray(state.paper_posture(), dtype=float)
        out = np.empty(self.spec.n_joints)
        synergy_map_kernel(p, self._hm, self._hs, self._rm, self._rs, self._ring, self._state, out)
        return out

    def safe_command(self, angles: np.ndarray, safety: FastSafetyFilter, dt: float, out: np.ndarray
                     ) -> tuple[bool, int, int, int]:
        """:func:`synergy_command_kernel` (as :meth:`FastJointMapping.safe_command`)."""
        return synergy_command_kernel(angles, _PAPER, self._hm, self._hs, self._rm, self._rs, self._ring,
                                      self._state, safety.last, safety._lower, safety._upper, safety._velocity,
                                      float(dt), safety.max_dt, out)

    def reset(self) -> None:
        super().reset()
        if hasattr(self, "_state"):
            self._state[:] = 0


def _commanded(commander: RobotCommander, q: np.ndarray, bad: int, clamped: int, limited: int) -> np.ndarray:
    """Book a compiled safe command ``q`` (n_joints,) rad as :meth:`RobotCommander.command` would: the filter's
    counters and last command, the hand's hold timer."""
    f = commander.filter
    f.rejected_values += bad
    f.clamped += clamped
    f.rate_limited += limited
    f.last = q
    commander.since_hand = 0.0
    return q.copy()


def fast_command(commander: RobotCommander, angles: np.ndarray, dt: float) -> np.ndarray:
    """:meth:`RobotCommander.command` for a hand whose angles (len(HUMAN_ANGLES),) deg are already checked, as one
    compiled call: the same command, counters, hold timer and smoothing history.

    ``commander.mapping`` must be a :class:`FastJointMapping` or :class:`FastSynergyMapping` and
    ``commander.filter`` a :class:`FastSafetyFilter`.
    """
    f = commander.filter
    q = np.empty(f._lower.size)
    ok, bad, clamped, limited = commander.mapping.safe_command(angles, f, dt, q)
    if not ok:                                  # a non-finite target: the commander's no-target branch
        commander.mapping_errors += 1
        return commander.command(None, dt)
    return _commanded(commander, q, bad, clamped, limited)


def fast_direction_command(commander: RobotCommander, landmarks: np.ndarray, angles: np.ndarray,
                           handedness: str | None, dt: float) -> np.ndarray:
    """:meth:`RobotCommander.command` for the compiled direction mapping on bare arrays (landmarks (21, 3), checked
    angles (len(HUMAN_ANGLES),) deg): the compiled solve, then the compiled clamp and rate limit, with the same
    command, counters and hold timer, without building a :class:`~handsyn.hand.HandState` per frame.

    ``commander.mapping`` must be a :class:`~handsyn.robots.mapping.DirectionRetargeting` with ``jit`` on and
    ``commander.filter`` a :class:`FastSafetyFilter`.
    """
    f = commander.filter
    try:
        target = commander.mapping.map_arrays(landmarks, angles, handedness)
    except (InputError, np.linalg.LinAlgError, FloatingPointError):
        commander.mapping_errors += 1           # the commander's no-target branch: hold, then the safe posture
        return commander.command(None, dt)
    q = np.empty(f._lower.size)
    bad, clamped, limited = _safe(target, f.last, f._lower, f._upper, f._velocity, float(dt), f.max_dt, q)
    return _commanded(commander, q, bad, clamped, limited)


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
        q = np.empty(spec.n_joints)
        bad, clamped, limited = _safe(t, self.last, self._lower, self._upper, self._velocity, float(dt),
                                      self.max_dt, q)
        self.rejected_values += bad
        self.clamped += clamped
        self.rate_limited += limited
        self.last = q
        return q.copy()
