"""Command-link server hardening: every bad line is answered on a connection that stays open, silent
connections give their slot back, and a robot is not exposed to the network without a token (127.0.0.1 only)."""
from __future__ import annotations

import json
import logging
import socket

import numpy as np
import pytest

from handsyn.errors import InputError
from handsyn.link import CommandClient, CommandServer, LogBackend, ServerThread, encode
from handsyn.link.auth import check_bind, is_loopback_host, token_matches
from handsyn.robots import load_robot


@pytest.fixture
def mitra():
    return load_robot("mitra")


class Reader:
    """Reply lines of one raw connection."""

    def __init__(self, port: int, host: str = "127.0.0.1") -> None:
        self.sock = socket.create_connection((host, port), timeout=10)
        self.buf = b""

    def send(self, *lines: bytes) -> None:
        self.sock.sendall(b"".join(line if line.endswith(b"\n") else line + b"\n" for line in lines))

    def replies(self, n: int, timeout: float = 10.0) -> list[dict]:
        self.sock.settimeout(timeout)
        out: list[dict] = []
        while len(out) < n:
            while b"\n" in self.buf and len(out) < n:
                line, self.buf = self.buf.split(b"\n", 1)
                out.append(json.loads(line))
            if len(out) < n:
                chunk = self.sock.recv(65536)
                if not chunk:
                    break
                self.buf += chunk
        return out

    def closed_by_server(self, timeout: float = 5.0) -> bool:
        self.sock.settimeout(timeout)
        try:
            return self.sock.recv(1) == b""
        except (TimeoutError, socket.timeout):
            return False

    def close(self) -> None:
        self.sock.close()


HELLO = encode({"v": 1, "type": "hello", "seq": 0, "t": 0.0})


def _status(seq: int) -> bytes:
    return encode({"v": 1, "type": "status", "seq": seq, "t": 0.0})


def test_overflow_deep_nesting_and_bool_version_are_answered_and_the_connection_kept(mitra):
    """Each of these used to close the connection without a reply (OverflowError, RecursionError) or be accepted
    (v=true); now each gets its own error and the same connection keeps working."""
    with ServerThread(CommandServer(mitra, stale_timeout=5.0)) as srv:
        r = Reader(srv.port)
        huge = b"1" * 400
        r.send(HELLO,
               b'{"v":1,"type":"joint_command","seq":1,"t":0,"robot":"mitra","positions":[' + huge + b',0,0,0,0]}',
               b'{"v":1,"type":"joint_command","seq":2,"t":0,"robot":"mitra","positions":{"index":' + b"9" * 309
               + b"}}",
               b'{"v":1,"type":"status","seq":3,"t":0,"x":' + b"[" * 30000 + b"]" * 30000 + b"}",
               b'{"v":true,"type":"status","seq":4,"t":0}',
               b'{"v":1,"type":"status","seq":true,"t":0}',
               b'{"v":1,"type":"joint_command","seq":6,"t":0,"robot":"mitra","positions":[1e400,0,0,0,0]}',
               _status(7))
        rep = r.replies(8)
        assert [m["type"] for m in rep] == ["welcome"] + ["error"] * 6 + ["status"]
        assert [m["code"] for m in rep[1:7]] == ["malformed", "malformed", "malformed", "version", "bad_field",
                                                "malformed"]
        assert "out of range" in rep[1]["message"] and "nested 30001 deep" in rep[3]["message"]
        assert rep[7]["counts"]["malformed"] == 4 and "joint_command" not in rep[7]["counts"]
        assert rep[7]["target"] == pytest.approx(list(mitra.safe))         # nothing was applied
        assert "internal_error" not in rep[7]["counts"]
        r.close()


def test_an_unexpected_failure_is_answered_counted_and_logged_once(mitra, caplog):
    """A robot backend with a bug (its measured() raises): status lines get internal_error replies, the
    connection stays open and commands still work; the traceback is logged once."""
    class Buggy(LogBackend):
        broken = False

        def measured(self):
            if self.broken:
                raise TypeError("driver bug")
            return None

    backend = Buggy(mitra)
    with ServerThread(CommandServer(mitra, backend=backend, stale_timeout=5.0)) as srv, \
            caplog.at_level(logging.ERROR, logger="handsyn.link"):
        backend.broken = True
        r = Reader(srv.port)
        r.send(HELLO, _status(1), _status(2),
               encode({"v": 1, "type": "joint_command", "seq": 3, "t": 0.0, "robot": "mitra",
                       "positions": {"index": 0.2}}))
        rep = r.replies(4)
        assert [m.get("code", m["type"]) for m in rep] == ["welcome", "internal_error", "internal_error", "ack"]
        assert rep[1]["seq"] == 1 and "TypeError" in rep[1]["message"]
        assert not r.closed_by_server(0.2)
        logged = [rec for rec in caplog.records if rec.exc_info and "TypeError" in rec.getMessage()]
        assert len(logged) == 1
        r.close()


def test_status_with_an_unmeasurable_joint_is_still_answered(mitra):
    """A sensing backend reporting NaN for a joint (a sensor dropout) made every status reply unencodable."""
    class Dropout(LogBackend):
        def measured(self):
            return np.array([0.1, np.nan, 0.2, 0.3, 0.4])

    with ServerThread(CommandServer(mitra, backend=Dropout(mitra), stale_timeout=5.0)) as srv:
        with CommandClient(f"tcp://127.0.0.1:{srv.port}") as c:
            assert c.status()["measured"] == [0.1, None, 0.2, 0.3, 0.4]


def test_silent_connections_give_their_slots_back(mitra):
    """Without a token, max_clients silent connections used to lock every new client out for good. Now each must
    send a valid message within line_timeout or is told 'timeout' and closed; then a new client is served.
    A client that said hello may stay silent (the commanding loop sends nothing while no hand is seen)."""
    server = CommandServer(mitra, stale_timeout=5.0, max_clients=4, line_timeout=1.5)  # slack for a loaded machine
    with ServerThread(server) as srv:
        url = f"tcp://127.0.0.1:{srv.port}"
        polite = CommandClient(url)                                 # says hello, then nothing
        silent = [Reader(srv.port) for _ in range(3)]
        garbage = silent[0]
        garbage.send(b"{not json}")                                 # an answered bad line does not identify it
        assert garbage.replies(1)[0]["code"] == "malformed"
        assert srv.call(lambda: server.clients_now) == 4
        extra = Reader(srv.port)
        assert extra.replies(1)[0]["code"] == "too_many_clients"    # full ...
        extra.close()
        for s in silent:                                            # ... until the silent ones are cut off
            rep = s.replies(1)
            assert rep[0]["code"] == "timeout" and "no valid message" in rep[0]["message"]
            assert s.closed_by_server()
            s.close()
        with CommandClient(url) as late:
            late.send_joint_command({"index": 0.3})
            assert late.status()["counts"]["timeout"] == 3
        assert polite.connected and polite.status()["counts"]["joint_command"] == 1
        polite.close()


def test_idle_timeout_closes_identified_connections_when_set(mitra):
    server = CommandServer(mitra, stale_timeout=5.0, line_timeout=5.0, idle_timeout=0.3)
    with ServerThread(server) as srv:
        r = Reader(srv.port)
        r.send(HELLO)
        assert r.replies(1)[0]["type"] == "welcome"
        rep = r.replies(1)
        assert rep[0]["code"] == "timeout" and "no message for 0.3 s" in rep[0]["message"]
        assert r.closed_by_server()
        r.close()


@pytest.mark.parametrize("host, loopback", [
    ("127.0.0.1", True), ("127.0.0.53", True), ("::1", True), ("localhost", True), ("::ffff:127.0.0.1", True),
    ("0.0.0.0", False), ("::", False), ("", False), (None, False), ("192.168.1.20", False), ("10.0.0.1", False),
])
def test_loopback_hosts(host, loopback):
    assert is_loopback_host(host) is loopback


@pytest.mark.parametrize("host, why", [
    ("a" * 64, "label too long"), ("a..b", "label empty or too long"), ("x\udcff", "Invalid character"),
    ("lo\x00calhost", "NUL character"),
])
def test_a_bind_host_that_is_no_host_name_is_one_input_error(host, why):
    # getaddrinfo raises UnicodeError (not OSError) for these: never called safe, never a traceback
    assert is_loopback_host(host) is False
    with pytest.raises(InputError, match=rf"host '.*' is not a host name or an IP address.*{why}"):
        check_bind(host, token="secret")
    check_bind("127.0.0.1", token=None)  # an IP literal and a plain name still pass the check
    check_bind("localhost", token=None)


def test_non_loopback_bind_needs_a_token_or_insecure(mitra, caplog):
    with pytest.raises(InputError, match=r"refusing to serve robot mitra on 0\.0\.0\.0 without a token"):
        ServerThread(CommandServer(mitra, host="0.0.0.0")).start()
    with ServerThread(CommandServer(mitra, host="0.0.0.0", token="s3cret", stale_timeout=5.0)) as srv:
        with CommandClient(f"tcp://127.0.0.1:{srv.port}", token="s3cret") as c:
            assert c.status()["robot"] == "mitra"
    with caplog.at_level(logging.WARNING, logger="handsyn.link"):
        with ServerThread(CommandServer(mitra, host="0.0.0.0", insecure=True, stale_timeout=5.0)) as srv:
            with CommandClient(f"tcp://127.0.0.1:{srv.port}") as c:
                assert c.status()["robot"] == "mitra"
    assert any("without a token" in rec.getMessage() for rec in caplog.records)


def test_ipv6_loopback_serves_without_a_token(mitra):
    try:
        socket.socket(socket.AF_INET6).close()
    except OSError:
        pytest.skip("no IPv6 on this machine")
    with ServerThread(CommandServer(mitra, host="::1", stale_timeout=5.0)) as srv:
        with CommandClient(f"tcp://[::1]:{srv.port}") as c:
            c.send_joint_command(np.full(5, 0.1))
            assert c.status()["counts"]["joint_command"] == 1


def test_a_wrong_token_in_a_later_hello_closes_the_connection(mitra):
    with ServerThread(CommandServer(mitra, token="s3cret", stale_timeout=5.0)) as srv:
        r = Reader(srv.port)
        r.send(encode({"v": 1, "type": "hello", "seq": 0, "t": 0.0, "token": "s3cret"}),
               encode({"v": 1, "type": "hello", "seq": 1, "t": 0.0, "token": "s3cre"}))
        rep = r.replies(2)
        assert rep[0]["type"] == "welcome" and rep[1]["code"] == "unauthorized"
        assert r.closed_by_server()
        r.close()
    # any string compares without raising (str.encode() raised on a lone surrogate before)
    assert not token_matches("s3cret", "\udc00") and not token_matches("s3cret", 7)
    assert token_matches("s3cret", "s3cret") and token_matches("\u00e9t\u00e9", "\u00e9t\u00e9")
