"""Contact from actuator effort, and a hold (paper 001: the supernumerary fingers stop when they meet the object).

A position-controlled finger that meets an object keeps pushing: its servo's effort climbs to its limit while the
joint stays short of the command. :class:`ContactHold` watches each joint's measured effort and position: a joint
whose effort has reached ``effort_fraction`` of its limit for ``confirm_s`` while it lags its command by more than
``lag_rad`` *in the direction it is pushing* is in contact; from then on its command is held where the joint met
the object plus a small ``squeeze_rad`` (a steady grip instead of the servo's full torque), until the command turns
back (opens) past that point, which releases it at once. Joints not in contact pass through unchanged, so the hold
sits before the robot's :class:`~handsyn.robots.SafetyFilter` and never widens its limits.

Inputs are what a real servo bus reports (present position and load) or what MuJoCo's position actuators give
(``qpos``, ``actuator_force``); efforts in the actuator's unit (N m for a hinge).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from handsyn.errors import InputError

__all__ = ["ContactHold", "ContactEvent"]


@dataclass(frozen=True)
class ContactEvent:
    """A joint met (``kind="contact"``) or left (``"release"``) an object at time ``t`` s, position ``q`` rad."""

    t: float
    joint: int
    kind: str
    q: float
    effort: float


@dataclass
class ContactHold:
    """Per-joint contact detection from effort and lag, and a hold at the contact.

    Parameters
    ----------
    effort_limit : ndarray (n_joints,)
        Each actuator's effort limit (e.g. stall torque, N m), > 0.
    effort_fraction : float
        Share of the limit that counts as pushing against something (default 0.8).
    lag_rad : float
        Least lag of the joint behind its command, rad, for a contact (default 0.05): a free joint tracks closely.
    confirm_s : float
        How long both must hold before the contact is declared, s (default 0.05).
    squeeze_rad : float
        The held command's offset past the contact point, towards the old command, rad (default 0.05).
    """

    effort_limit: np.ndarray
    effort_fraction: float = 0.8
    lag_rad: float = 0.05
    confirm_s: float = 0.05
    squeeze_rad: float = 0.05
    events: list[ContactEvent] = field(default_factory=list)

    def __post_init__(self) -> None:
        lim = np.asarray(self.effort_limit, dtype=float)
        if lim.ndim != 1 or not np.all(np.isfinite(lim)) or np.any(lim <= 0):
            raise InputError(f"effort_limit must be positive finite numbers, one per joint, got {self.effort_limit!r}")
        if not (0 < self.effort_fraction <= 1 and self.lag_rad >= 0 and self.confirm_s >= 0
                and self.squeeze_rad >= 0):
            raise InputError("contact hold: effort_fraction in (0, 1], lag_rad, confirm_s, squeeze_rad >= 0")
        self.effort_limit = lim
        n = len(lim)
        self._since = np.full(n, np.nan)          # when each joint began pushing at its limit
        self.held = np.zeros(n, dtype=bool)
        self.hold_at = np.full(n, np.nan)         # the held command, rad
        self._direction = np.zeros(n)             # +1 / -1: the way the joint was pushing at contact

    def __call__(self, command: np.ndarray, position: np.ndarray, effort: np.ndarray, t: float) -> np.ndarray:
        """The command to send (n_joints,) rad, given the wanted ``command``, the measured ``position`` (rad) and
        ``effort`` (actuator units) at time ``t`` s."""
        cmd = np.asarray(command, dtype=float)
        q = np.asarray(position, dtype=float)
        e = np.asarray(effort, dtype=float)
        n = len(self.effort_limit)
        if cmd.shape != (n,) or q.shape != (n,) or e.shape != (n,):
            raise InputError(f"contact hold: command, position and effort must have shape ({n},), got "
                             f"{cmd.shape}, {q.shape}, {e.shape}")
        out = cmd.copy()
        lag = cmd - q
        pushing = (np.abs(e) >= self.effort_fraction * self.effort_limit) & (np.abs(lag) > self.lag_rad) \
            & np.isfinite(e) & np.isfinite(q)
        for j in range(n):
            if self.held[j]:
                d = self._direction[j]
                if d * (cmd[j] - self.hold_at[j]) < 0:      # the command opens past the hold: release at once
                    self.held[j] = False
                    self.events.append(ContactEvent(t, j, "release", float(q[j]), float(e[j])))
                else:
                    out[j] = self.hold_at[j]
                continue
            if not pushing[j]:
                self._since[j] = np.nan
                continue
            if np.isnan(self._since[j]):
                self._since[j] = t
            if t - self._since[j] >= self.confirm_s - 1e-12:
                d = float(np.sign(lag[j]))
                self._direction[j] = d
                self.hold_at[j] = float(q[j] + d * min(self.squeeze_rad, abs(lag[j])))
                self.held[j] = True
                self._since[j] = np.nan
                out[j] = self.hold_at[j]
                self.events.append(ContactEvent(t, j, "contact", float(q[j]), float(e[j])))
        return out
