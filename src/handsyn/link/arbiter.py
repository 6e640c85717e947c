"""One commander at a time: the connection whose command was accepted last owns the robot for a while."""
from __future__ import annotations

__all__ = ["CommandArbiter"]


class CommandArbiter:
    """Grant the robot to one connection at a time.

    The owner keeps the robot until it disconnects (:meth:`release`) or sends no accepted command for
    ``hold`` seconds (:meth:`expire`); meanwhile other connections may not command.

    Parameters
    ----------
    hold : float
        Seconds of silence after which the owner loses the robot (the server's ``stale_timeout``).
    """

    def __init__(self, hold: float) -> None:
        self.hold = float(hold)
        self.owner: int | None = None   # connection id
        self._owner_t = 0.0             # monotonic time of its last accepted command, s

    def may_command(self, conn_id: int) -> bool:
        """Whether connection ``conn_id`` may command now."""
        return self.owner is None or self.owner == conn_id

    def claim(self, conn_id: int, now: float) -> None:
        """Connection ``conn_id`` had a command accepted at monotonic time ``now`` (s)."""
        self.owner, self._owner_t = conn_id, now

    def release(self, conn_id: int) -> None:
        """Connection ``conn_id`` is gone; the robot keeps its target (the watchdog takes it to safety)."""
        if self.owner == conn_id:
            self.owner = None

    def expire(self, now: float) -> None:
        """A silent owner hands control back after ``hold`` s."""
        if self.owner is not None and now - self._owner_t > self.hold:
            self.owner = None
