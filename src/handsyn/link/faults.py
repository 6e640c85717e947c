"""Log a fault that repeats (a robot driver failing 100 times a second) without flooding the log.

The first occurrence is logged with its traceback; later ones are counted and summarised in at most one line
per ``interval`` seconds ("N more in the last T s, M in all; last: ..."), and whatever is still pending when the
fault stops is summarised by :meth:`FaultLog.flush` (the server's watchdog calls :meth:`FaultLog.poll` every
tick and :meth:`FaultLog.flush` on stop).
"""
from __future__ import annotations

import logging
import time

__all__ = ["FaultLog"]


class FaultLog:
    """Rate-limited logging of one kind of fault.

    Parameters
    ----------
    logger : logging.Logger
    what : str
        What failed, for the messages (e.g. ``"robot backend failed to apply a command"``).
    interval : float
        At most one summary line per this many seconds (monotonic clock).

    Attributes
    ----------
    total : int
        Occurrences so far.
    pending : int
        Occurrences since the last line logged.
    lines : int
        Lines logged (the first occurrence and each summary).
    """

    def __init__(self, logger: logging.Logger, what: str, interval: float = 1.0) -> None:
        if not interval > 0:
            raise ValueError(f"interval must be > 0 s, got {interval}")
        self.logger, self.what, self.interval = logger, what, float(interval)
        self.total = self.pending = self.lines = 0
        self._since: float | None = None    # when the last line was logged
        self._last: BaseException | None = None

    def report(self, exc: BaseException, now: float | None = None) -> None:
        """Count one occurrence of ``exc`` at monotonic time ``now`` (default: the clock)."""
        now = time.monotonic() if now is None else now
        self.total += 1
        self._last = exc
        if self.total == 1:
            self.lines += 1
            self._since = now
            self.logger.error("%s: %s (repeats are counted and summarised at most every %g s)", self.what,
                              exc, self.interval, exc_info=exc)
            return
        self.pending += 1
        self.poll(now)

    def poll(self, now: float | None = None) -> None:
        """Log the summary of the pending occurrences once ``interval`` has passed since the last line."""
        if self.pending and self._since is not None:
            now = time.monotonic() if now is None else now
            if now - self._since >= self.interval:
                self._summary(now)

    def flush(self, now: float | None = None) -> None:
        """Log the pending occurrences now, whatever the interval (e.g. when the server stops)."""
        if self.pending:
            self._summary(time.monotonic() if now is None else now)

    def _summary(self, now: float) -> None:
        assert self._since is not None
        self.lines += 1
        self.logger.error("%s: %d more time(s) in the last %.1f s (%d in all); last: %s", self.what, self.pending,
                          now - self._since, self.total, self._last)
        self.pending = 0
        self._since = now
