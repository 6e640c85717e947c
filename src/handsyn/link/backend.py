"""What the robot side does with accepted commands: drive a simulated robot, or just keep and log them."""
from __future__ import annotations

import json
import logging
import os
from typing import Any, Protocol

import numpy as np

from handsyn.robots.spec import RobotSpec

__all__ = ["RobotBackend", "LogBackend"]

log = logging.getLogger(__name__)


class RobotBackend(Protocol):
    """The robot behind a :class:`handsyn.link.CommandServer`. Write one of these to drive real hardware."""

    spec: RobotSpec

    def apply(self, positions: np.ndarray, t: float) -> None:
        """Send joint targets (n_joints,) rad, already checked and rate-limited, at server time ``t`` (s)."""

    def task(self, name: str, score: float | None) -> None:
        """Carry out a named task (``home``, ``hover``, ``next``, ``open``, ``previous``, ``stop``)."""

    def measured(self) -> np.ndarray | None:
        """Measured joint positions (n_joints,) rad, or None when the robot has no sensing."""

    def step(self, t: float) -> None:
        """Called about every 10 ms by the server (advance a simulation, poll hardware)."""


class LogBackend:
    """Keeps the last command; optionally appends every command to a JSON-lines file."""

    def __init__(self, spec: RobotSpec, log_path: str | os.PathLike[str] | None = None) -> None:
        self.spec = spec
        self.positions = spec.safe.copy()
        self.tasks: list[str] = []
        self._log = open(log_path, "a", encoding="utf-8") if log_path else None

    def apply(self, positions: np.ndarray, t: float) -> None:
        self.positions = np.array(positions, dtype=float)
        if self._log:
            self._log.write(json.dumps({"t": t, "positions": self.positions.tolist()}) + "\n")

    def task(self, name: str, score: float | None) -> None:
        self.tasks.append(name)
        log.info("task %s (score %s)", name, score)

    def measured(self) -> np.ndarray | None:
        return None

    def step(self, t: float) -> None:
        pass

    def close(self) -> None:
        if self._log:
            self._log.close()

    def info(self) -> dict[str, Any]:
        return {"backend": "log"}
