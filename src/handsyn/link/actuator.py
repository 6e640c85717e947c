"""The last step before the robot: rate-limit a target, send it to the backend and record it, on one clock."""
from __future__ import annotations

import logging
import time

import numpy as np

from handsyn.link.backend import RobotBackend
from handsyn.link.record import JointStateRecorder
from handsyn.robots.safety import SafetyFilter
from handsyn.robots.spec import RobotSpec

__all__ = ["Actuator"]

log = logging.getLogger(__name__)


class Actuator:
    """Drive a :class:`RobotBackend` through the robot's :class:`SafetyFilter`.

    Every applied command is taken at one instant of the monotonic clock: the rate limiter's time step, the
    backend's ``t`` and the recording's stamp all come from it, so the recorded stamps are exactly as far apart
    as the rate limiter was told (consecutive recorded positions respect the velocity limits).

    Parameters
    ----------
    spec : RobotSpec
    backend : RobotBackend
    recorder : JointStateRecorder, optional
        Every applied command is written here, stamped with the Unix time at which it was applied (the
        monotonic instant plus a fixed offset to the wall clock, taken once).

    Attributes
    ----------
    filter : SafetyFilter
        ``filter.last`` is the command last sent to the backend, (n_joints,) rad.
    target : ndarray (n_joints,)
        The last accepted target, rad (the filter moves toward it).
    """

    def __init__(self, spec: RobotSpec, backend: RobotBackend, recorder: JointStateRecorder | None = None) -> None:
        self.spec = spec
        self.backend = backend
        self.recorder = recorder
        self.filter = SafetyFilter(spec)
        self.target = spec.safe.copy()
        self._last_ns = time.monotonic_ns()
        self._unix_offset_ns = time.time_ns() - time.monotonic_ns()

    @property
    def last_applied_t(self) -> float:
        """Monotonic time of the last applied command (or of :meth:`reset`), s."""
        return self._last_ns / 1e9

    def reset(self) -> None:
        """Start from where the robot is: its measured posture when the backend senses one, else the safe one."""
        measured = self.backend.measured()
        if measured is not None:
            q = np.asarray(measured, dtype=float)
            if q.shape == (self.spec.n_joints,) and np.all(np.isfinite(q)):
                self.filter.reset(q)
                self.target = self.filter.last.copy()
            else:
                log.warning("robot %s: ignoring a measured posture of shape %s (non-finite or wrong size)",
                            self.spec.name, q.shape)
        self._last_ns = time.monotonic_ns()
        self._unix_offset_ns = time.time_ns() - time.monotonic_ns()

    def apply(self, target: np.ndarray) -> np.ndarray:
        """One rate-limited step toward ``target`` (n_joints,) rad, sent now; returns the command sent."""
        now_ns = time.monotonic_ns()
        q = self.filter(target, (now_ns - self._last_ns) / 1e9)
        self._last_ns = now_ns
        self.backend.apply(q, now_ns / 1e9)
        if self.recorder is not None:
            self.recorder.write_ns(self.spec.joints, q, self._unix_offset_ns + now_ns)
        return q

    def at_target(self) -> bool:
        return bool(np.array_equal(self.filter.last, self.target))
