"""The commanding side's reader: reply lines are capped at the link's line limit, and a quiet robot is waited for."""
from __future__ import annotations

import logging
import socket
import threading
import time

import numpy as np
import pytest

from handsyn.link import MAX_LINE_BYTES, CommandClient, CommandServer, LinkError, ServerThread, encode
from handsyn.robots import load_robot

WELCOME = {"v": 1, "type": "welcome", "seq": 0, "robot": "mitra", "joints": ["a", "b"]}


class ScriptedRobot:
    """A robot side on 127.0.0.1 that answers the hello with fixed bytes, then reads until the client hangs up."""

    def __init__(self, replies: list[bytes]) -> None:
        self._listener = socket.create_server(("127.0.0.1", 0))
        self.port = self._listener.getsockname()[1]
        self.replies = replies
        self.sent = 0
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        conn, _ = self._listener.accept()
        with conn:
            conn.settimeout(10)
            buf = b""
            while b"\n" not in buf:                # the hello
                buf += conn.recv(4096)
            for data in self.replies:
                for i in range(0, len(data), 50_000):      # large lines arrive in pieces, as over a network
                    conn.sendall(data[i:i + 50_000])
                self.sent += 1
            try:
                while conn.recv(4096):
                    pass
            except OSError:
                pass

    def close(self) -> None:
        self._listener.close()
        self._thread.join(5)


def test_the_reply_cap_is_the_servers_request_limit_and_a_line_at_the_limit_is_read():
    padded = encode({"type": "ack", "seq": 1}).rstrip(b"\n")
    at_limit = padded + b" " * (MAX_LINE_BYTES - len(padded)) + b"\n"      # MAX_LINE_BYTES bytes + newline
    robot = ScriptedRobot([encode(WELCOME), at_limit])
    try:
        with CommandClient(f"tcp://127.0.0.1:{robot.port}", timeout=5) as c:
            assert c.max_reply_bytes == MAX_LINE_BYTES
            deadline = time.monotonic() + 5
            while c.acks < 1 and time.monotonic() < deadline:
                time.sleep(0.01)
            assert c.acks == 1 and not c.errors
    finally:
        robot.close()


def test_an_oversized_reply_is_dropped_counted_and_logged_once_and_the_link_goes_on(caplog):
    huge = b'{"type": "ack", "pad": "' + b"x" * (3 * MAX_LINE_BYTES) + b'"}\n'
    robot = ScriptedRobot([encode(WELCOME), huge, encode({"type": "ack", "seq": 1}), huge,
                           encode({"type": "error", "code": "out_of_limits", "message": "m", "seq": 2})])
    try:
        with caplog.at_level(logging.WARNING, logger="handsyn.link.client"):
            with CommandClient(f"tcp://127.0.0.1:{robot.port}", timeout=5) as c:
                deadline = time.monotonic() + 5
                while c.errors["out_of_limits"] < 1 and time.monotonic() < deadline:
                    time.sleep(0.01)
                assert c.errors["oversized_reply"] == 2 and c.acks == 1 and c.errors["out_of_limits"] == 1
                assert "bad_reply" not in c.errors              # the tail of a dropped line is not parsed
                assert c.connected
        warnings = [r.getMessage() for r in caplog.records if "longer than" in r.getMessage()]
        assert len(warnings) == 1 and f"longer than {MAX_LINE_BYTES} bytes" in warnings[0]
    finally:
        robot.close()


def test_an_oversized_welcome_fails_the_handshake_at_once_naming_it():
    robot = ScriptedRobot([b"{" + b" " * (MAX_LINE_BYTES + 10) + b"}\n"])
    t0 = time.monotonic()
    try:
        with pytest.raises(LinkError, match=f"reply line longer than {MAX_LINE_BYTES} bytes"):
            CommandClient(f"tcp://127.0.0.1:{robot.port}", timeout=30)
        assert time.monotonic() - t0 < 20          # not the 30 s handshake timeout
    finally:
        robot.close()


def test_a_robot_that_stays_quiet_longer_than_the_timeout_keeps_the_link():
    mitra = load_robot("mitra")
    with ServerThread(CommandServer(mitra, stale_timeout=5.0)) as srv:
        with CommandClient(f"tcp://127.0.0.1:{srv.port}", timeout=0.3) as c:
            time.sleep(1.0)                        # no command, so no reply, for three timeouts
            assert c.connected
            c.send_joint_command(np.full(len(mitra.joints), 0.05))
            assert c.status(timeout=5)["counts"]["joint_command"] == 1


def test_a_bad_reply_cap_is_refused():
    from handsyn.errors import InputError
    with pytest.raises(InputError, match="max_reply_bytes must be at least 1"):
        CommandClient("tcp://127.0.0.1:9", max_reply_bytes=0)
