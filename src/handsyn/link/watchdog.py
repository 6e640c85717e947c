"""Stale-stream fallback: no accepted joint command for a while -> drive the robot to its safe posture."""
from __future__ import annotations

import logging

import numpy as np

from handsyn.link.actuator import Actuator

__all__ = ["StaleWatchdog"]

log = logging.getLogger(__name__)


class StaleWatchdog:
    """Watch the command stream of one robot; call :meth:`tick` periodically.

    Parameters
    ----------
    actuator : Actuator
    stale_timeout : float
        Seconds without an accepted joint command after which the robot goes (rate-limited) to its safe posture.

    Attributes
    ----------
    safe : bool
        At, or moving to, the safe posture.
    stale_events : int
        How many times the stream went stale while the robot was commanded.
    last_command_t : float or None
        Monotonic time of the last accepted joint command, s.
    """

    def __init__(self, actuator: Actuator, stale_timeout: float) -> None:
        self.actuator = actuator
        self.stale_timeout = float(stale_timeout)
        self.safe = True
        self.stale_events = 0
        self.last_command_t: float | None = None

    def command(self, target: np.ndarray, now: float) -> None:
        """An accepted joint command at monotonic time ``now``: move toward ``target`` (raises if the backend does)."""
        self.last_command_t = now
        self.safe = False
        self.actuator.target = target
        self.actuator.apply(target)

    def tick(self, now: float) -> None:
        """One watchdog step at monotonic time ``now``: fall back to safety when stale, else keep moving."""
        act = self.actuator
        if self.last_command_t is None or now - self.last_command_t > self.stale_timeout:
            if not self.safe:
                self.safe = True
                self.stale_events += 1
                log.warning("no command for %.2f s: robot %s goes to its safe posture", self.stale_timeout,
                            act.spec.name)
            if not np.allclose(act.filter.last, act.spec.safe):
                act.target = act.spec.safe.copy()
                act.apply(act.target)
        elif not act.at_target():
            act.apply(act.target)  # keep moving (rate-limited) toward the last target between commands
