"""The live loops' end of the command link: one connection to the robot server, re-made after a loss.

A command that cannot be sent (link down, reconnect pending) is counted, never raised: the robot side sends the
robot to its safe posture when commands stop, and the loop keeps going. The moment the link goes down, and each
time it comes back, is said at once (``notify``, by default a logged warning), not only in the end report.
"""
from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np

from handsyn.errors import HandsynError
from handsyn.link import CommandClient

__all__ = ["RobotLink"]

log = logging.getLogger(__name__)


class RobotLink:
    """A :class:`~handsyn.link.CommandClient` that reconnects, with counters.

    Parameters
    ----------
    url : str
        ``tcp://HOST:PORT`` of the robot server.
    robot : str, optional
        The robot the loop commands; a server that serves another robot is refused (and a reconnect to one
        ignored). None: any robot (task commands).
    token : str, optional
    reconnect_s : float
        A lost connection is retried at most this often, s (connect timeout 0.25 s).
    timeout : float
        Connect / handshake timeout of the first connection, s.
    notify : callable, optional
        Called with one line of text the moment the link is lost and each time it is re-made (default: a logged
        warning); ``handsyn run`` prints it above its progress line.

    Raises
    ------
    LinkError, HandsynError
        The first connection fails, or the server serves another robot.
    """

    def __init__(self, url: str, robot: str | None = None, token: str | None = None, reconnect_s: float = 1.0,
                 timeout: float = 5.0, notify: Callable[[str], None] | None = None) -> None:
        self.url, self.robot, self.token, self.reconnect_s = url, robot, token, float(reconnect_s)
        self.notify: Callable[[str], None] = notify if notify is not None else _log_warning
        self.sent = 0          # commands handed to the socket
        self.lost = 0          # commands that could not be sent
        self.reconnects = 0
        self.losses = 0        # times the connection went down
        self._lost_at_loss = 0  # self.lost when it last went down
        self._refused = 0       # sends refused while connected
        self._acks = 0
        self._errors: Counter[str] = Counter()
        self._retry_at = 0.0
        client: CommandClient | None = CommandClient(url, token=token, timeout=timeout)
        if robot is not None and client.robot != robot:
            client.close()
            raise HandsynError(f"the robot at {url} is {client.robot!r}, not {robot!r}")
        self.client = client

    @property
    def connected(self) -> bool:
        return self.client is not None and self.client.connected

    @property
    def state(self) -> str:
        """``up``, or ``down`` (lost, a reconnect pending)."""
        return "up" if self.connected else "down"

    def _went_down(self, why: str) -> None:
        """The connection that was up is gone: close it and say so at once."""
        self._drop()
        self.losses += 1
        self._lost_at_loss = self.lost
        self.notify(f"link {self.url} lost: {why}; commands are not sent (the robot side goes to its safe "
                    f"posture); reconnecting every {self.reconnect_s:g} s")

    def _drop(self) -> None:
        """Keep the counters of the current connection and close it."""
        if self.client is not None:
            self._acks += self.client.acks
            self._errors.update(self.client.errors)
            self.client.close()
            self.client = None

    def maintain(self) -> None:
        """Reconnect if the connection is gone (at most every ``reconnect_s``); cheap when connected."""
        if self.connected:
            return
        if self.client is not None:     # it was up: the robot side hung up
            self._went_down("the robot server closed the connection")
        now = time.monotonic()
        if now < self._retry_at:
            return
        self._retry_at = now + self.reconnect_s
        try:
            new = CommandClient(self.url, token=self.token, timeout=0.25)
        except HandsynError:
            return
        if self.robot is not None and new.robot != self.robot:
            new.close()
            return
        self.client = new
        self.reconnects += 1
        self.notify(f"link {self.url} reconnected (reconnect {self.reconnects}; {self.lost - self._lost_at_loss} "
                    f"command(s) lost while it was down)")

    def _send(self, what: str, send: Any) -> bool:
        self.maintain()
        if self.client is None:
            self.lost += 1  # link down, reconnect pending: this command is lost
            return False
        try:
            send(self.client)
        except HandsynError as exc:
            if self.client is not None and not self.client.connected:   # once per loss, not 30 times a second
                self._went_down(f"{what} not sent: {exc}")
            else:
                if not self._refused:
                    log.warning("link: %s not sent: %s (further ones are only counted)", what, exc)
                self._refused += 1
            self.lost += 1
            return False
        self.sent += 1
        return True

    def send_joint_command(self, command: np.ndarray, t: float | None = None) -> bool:
        """Send joint targets (n_joints,) rad in the robot's joint order, sender time ``t`` (Unix s, default
        now); False (counted) when not sent."""
        return self._send("joint command", lambda c: c.send_joint_command(command, t=t))

    def send_task_command(self, name: str, score: float | None = None) -> bool:
        """Send a named task; False (counted) when not sent."""
        return self._send(f"task {name!r}", lambda c: c.send_task_command(name, score=score))

    def replies(self) -> dict[str, Any]:
        """Acks and error replies (by code) summed over every connection of this link."""
        errors = Counter(self._errors)
        acks = self._acks
        if self.client is not None:
            acks += self.client.acks
            errors.update(self.client.errors)
        return {"acks": acks, "errors": dict(errors)}

    def close(self) -> None:
        self._drop()


def _log_warning(message: str) -> None:
    log.warning("%s", message)
