"""The last gate before a robot: clamp every command to the joint limits and rate-limit it to the velocity limits."""
from __future__ import annotations

import importlib

import numpy as np

from handsyn.errors import InputError
from handsyn.jit import jit_enabled
from handsyn.robots.spec import RobotSpec

__all__ = ["SafetyFilter"]


class SafetyFilter:
    """Clamp joint targets to ``[lower, upper]`` and limit their change to ``velocity * dt``.

    Non-finite target entries (NaN, inf) are replaced by the previous command (the joint holds) and counted in
    :attr:`rejected_values`. The filter never raises on a bad target; it raises only on a wrong shape.

    Parameters
    ----------
    spec : RobotSpec
    max_dt : float
        Longest time step credited to the rate limiter, s: after a pause the robot still moves at most
        ``velocity * max_dt`` in one command.
    initial : ndarray (n_joints,), optional
        Current robot posture (rad); defaults to the safe posture.
    jit : bool, optional
        Each step as one compiled call (default: yes unless ``HANDSYN_NO_JIT`` is set); False runs the NumPy
        reference. Both give the same commands and counters (``tests/test_kernels.py``).
    """

    def __init__(self, spec: RobotSpec, max_dt: float = 0.1, initial: np.ndarray | None = None,
                 jit: bool | None = None) -> None:
        self.spec = spec
        self.max_dt = float(max_dt)
        self.rejected_values = 0
        self.clamped = 0
        self.rate_limited = 0
        self.reset(initial)
        self.jit = jit_enabled(jit)
        if self.jit:    # imported here: a filter alone (the command server's) loads no compiler without jit
            kernels = importlib.import_module("handsyn.robots._kernels")
            self._step, self._finite_step = kernels.safe_step_kernel, kernels.finite_step_kernel
            self._limits = np.ascontiguousarray(np.stack([spec.lower, spec.upper, spec.velocity]), dtype=float)
            q = np.empty(spec.n_joints)         # compile / load the kernels now, not on the first frame
            self._step(self.last, self.last, self._limits, 0.0, self.max_dt, q)
            self._finite_step(self.last, self.last, self._limits, 0.0, self.max_dt, q)

    def reset(self, posture: np.ndarray | None = None) -> None:
        """Forget the history; the robot is at ``posture`` (default: its safe posture)."""
        q = self.spec.safe if posture is None else np.asarray(posture, dtype=float)
        if q.shape != (self.spec.n_joints,):
            raise InputError(f"posture must have shape ({self.spec.n_joints},), got {q.shape}")
        q = np.where(np.isfinite(q), q, self.spec.safe)
        self.last = np.clip(q, self.spec.lower, self.spec.upper)

    def __call__(self, target: np.ndarray, dt: float) -> np.ndarray:
        """The safe command nearest to ``target`` reachable in ``dt`` seconds.

        Parameters
        ----------
        target : ndarray (n_joints,)
            Desired joint positions, rad.
        dt : float
            Time since the previous command, s (non-finite or negative counts as 0).

        Returns
        -------
        ndarray (n_joints,)
            Within limits and within ``velocity * min(dt, max_dt)`` of the previous command.
        """
        spec = self.spec
        t = np.asarray(target, dtype=float)
        if t.shape != (spec.n_joints,):
            raise InputError(f"robot {spec.name!r} takes {spec.n_joints} joint targets, got shape {t.shape}")
        if self.jit:
            q = np.empty(spec.n_joints)
            bad_n, clamped, limited = self._step(np.ascontiguousarray(t), self.last, self._limits, float(dt),
                                                 self.max_dt, q)
            return self._book(q, bad_n, clamped, limited)
        bad = ~np.isfinite(t)
        if bad.any():
            self.rejected_values += int(bad.sum())
            t = np.where(bad, self.last, t)
        c = np.clip(t, spec.lower, spec.upper)
        self.clamped += int(np.count_nonzero(c != t))
        dt = float(dt) if np.isfinite(dt) and dt > 0 else 0.0
        step = spec.velocity * min(dt, self.max_dt)
        d = c - self.last
        limited = np.clip(d, -step, step)
        self.rate_limited += int(np.count_nonzero(limited != d))
        q = np.clip(self.last + limited, spec.lower, spec.upper)
        self.last = q
        return q.copy()

    def follow(self, target: np.ndarray, dt: float) -> np.ndarray | None:
        """:meth:`__call__` for a target whose every entry is finite; None, with nothing changed, when one is not.

        The call a :class:`~handsyn.robots.RobotCommander` makes for a mapping's target (a non-finite target is
        a mapping error there: the robot holds, then goes to the safe posture).
        """
        if not self.jit:
            t = np.asarray(target, dtype=float)
            return self(t, dt) if np.all(np.isfinite(t)) else None
        spec = self.spec
        t = np.ascontiguousarray(target, dtype=float)
        if t.shape != (spec.n_joints,):
            raise InputError(f"robot {spec.name!r} takes {spec.n_joints} joint targets, got shape {t.shape}")
        q = np.empty(spec.n_joints)
        ok, bad, clamped, limited = self._finite_step(t, self.last, self._limits, float(dt), self.max_dt, q)
        return self._book(q, bad, clamped, limited) if ok else None

    def _book(self, q: np.ndarray, bad: int, clamped: int, limited: int) -> np.ndarray:
        """Count a compiled step's events and make ``q`` the last command."""
        self.rejected_values += bad
        self.clamped += clamped
        self.rate_limited += limited
        self.last = q
        return q.copy()

    def toward_safe(self, dt: float) -> np.ndarray:
        """One rate-limited step toward the safe posture (for a stale stream or a lost hand)."""
        return self(self.spec.safe, dt)
