"""A robot fault that repeats is logged once with its traceback, then summarised with a count at most once a
second, not once per command (a 100 Hz stream to a failing driver used to write 100 tracebacks a second)."""
from __future__ import annotations

import logging
import re
import time

import numpy as np
import pytest

from handsyn.link import CommandClient, CommandServer, FaultLog, LogBackend, ServerThread
from handsyn.robots import load_robot


def test_fault_log_first_with_traceback_then_one_summary_per_interval(caplog):
    logger = logging.getLogger("handsyn.test.faults")
    fl = FaultLog(logger, "driver failed", interval=1.0)
    with caplog.at_level(logging.ERROR, logger="handsyn.test.faults"):
        fl.report(RuntimeError("bus off"), now=0.0)
        for k in range(1, 100):                          # 99 more within the first second: counted, not logged
            fl.report(RuntimeError(f"bus off {k}"), now=k / 100)
        assert fl.lines == 1 and fl.pending == 99
        fl.report(RuntimeError("bus off 100"), now=1.0)  # the second is up: one summary
        fl.poll(now=5.0)                                 # nothing pending: nothing logged
        fl.report(RuntimeError("bus off 101"), now=5.1)  # back after a quiet spell: summarised at once
        fl.report(RuntimeError("bus off 102"), now=5.2)
        fl.poll(now=5.5)                                 # less than a second since that line: still pending
        fl.report(RuntimeError("bus off 103"), now=5.6)
        fl.flush(now=5.7)                                # the fault stopped: its last repeats are summarised
    msgs = [r.getMessage() for r in caplog.records]
    assert len(msgs) == fl.lines == 4 and fl.total == 104 and fl.pending == 0
    assert caplog.records[0].exc_info and "driver failed: bus off" in msgs[0]
    assert all(not r.exc_info for r in caplog.records[1:])
    assert msgs[1] == "driver failed: 100 more time(s) in the last 1.0 s (101 in all); last: bus off 100"
    assert msgs[2] == "driver failed: 1 more time(s) in the last 4.1 s (102 in all); last: bus off 101"
    assert msgs[3] == "driver failed: 2 more time(s) in the last 0.6 s (104 in all); last: bus off 103"
    with pytest.raises(ValueError, match="interval must be > 0"):
        FaultLog(logger, "x", interval=0)


def test_a_failing_driver_is_answered_every_time_and_logged_a_few_times(caplog):
    mitra = load_robot("mitra")

    class FailingDriver(LogBackend):
        def apply(self, positions, t):
            raise OSError("CAN bus off")

    n = 300
    with caplog.at_level(logging.ERROR, logger="handsyn.link"):
        t0 = time.monotonic()
        with ServerThread(CommandServer(mitra, backend=FailingDriver(mitra), stale_timeout=60.0)) as srv:
            with CommandClient(f"tcp://127.0.0.1:{srv.port}") as c:
                for _ in range(n):
                    c.send_joint_command(np.full(len(mitra.joints), 0.05))
                st = c.status(timeout=30)
                assert st["counts"]["robot_fault"] == n
                assert c.errors["robot_fault"] == n              # every command is still answered
        seconds = time.monotonic() - t0
    lines = [r for r in caplog.records if "failed to apply a command" in r.getMessage()]
    assert 2 <= len(lines) <= 2 + seconds                     # first + at most one a second + the one at stop
    assert sum(bool(r.exc_info) for r in lines) == 1 and "CAN bus off" in lines[0].getMessage()
    assert re.search(rf"\({n} in all\)", lines[-1].getMessage())   # the counts add up when the server stops
