"""The interface every human-to-robot mapping implements, and the moving-average smoother they share."""
from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque

import numpy as np

from handsyn.hand.state import HandState
from handsyn.robots.spec import RobotSpec

__all__ = ["Mapping", "MovingAverage"]


class Mapping(ABC):
    """Human hand state -> robot joint targets (rad, in ``spec.joints`` order).

    Targets are *raw*: they may leave the joint limits. Pass them through :class:`handsyn.robots.SafetyFilter`
    (the :class:`handsyn.robots.RobotCommander` does) before sending them to a robot.

    A mapping implements :meth:`map_arrays`, the per-frame call on bare arrays (compiled where the mapping has
    compiled code and ``jit`` is on); :meth:`map` reads a :class:`~handsyn.hand.HandState` through it.
    """

    name: str = ""
    spec: RobotSpec

    @abstractmethod
    def map_arrays(self, landmarks: np.ndarray, angles_deg: np.ndarray, handedness: str | None) -> np.ndarray:
        """Joint targets (n_joints,) rad of one hand: ``landmarks`` (21, 3) (as :attr:`HandState.landmarks`),
        ``angles_deg`` (len(HUMAN_ANGLES),) deg (as :attr:`HandState.angles_deg`), ``handedness`` "Right",
        "Left" or None.

        The result may be the mapping's own buffer, overwritten by the next call: copy it to keep it.
        """

    def map(self, state: HandState) -> np.ndarray:
        """Joint targets (n_joints,) for one hand state (a new array)."""
        return np.array(self.map_arrays(state.landmarks, state.angles_deg, state.handedness), dtype=float)

    def reset(self) -> None:
        """Forget any history (smoothing, warm start)."""


class MovingAverage:
    """Mean of the last ``window`` vectors (the paper's moving average); ``window <= 1`` passes through."""

    def __init__(self, window: int) -> None:
        self.window = max(int(window), 1)
        self._buf: deque[np.ndarray] = deque(maxlen=self.window)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if self.window == 1:
            return x
        self._buf.append(np.array(x, dtype=float))
        return np.mean(self._buf, axis=0)

    def reset(self) -> None:
        self._buf.clear()
