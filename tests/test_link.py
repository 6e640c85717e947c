"""Command link: protocol round trips and a server that survives hostile clients (127.0.0.1 only)."""
from __future__ import annotations

import contextlib
import json
import socket
import threading
import time

import numpy as np
import pytest

from handsyn.errors import InputError
from handsyn.link import (
    MAX_LINE_BYTES, CommandClient, CommandServer, LinkError, ProtocolError, ServerThread, decode, encode,
    joint_command, task_command, validate_client_message,
)
from handsyn.robots import load_robot


@pytest.fixture
def mitra():
    return load_robot("mitra")


def _raw(port: int) -> socket.socket:
    s = socket.create_connection(("127.0.0.1", port), timeout=5)
    return s


def _replies(sock: socket.socket, n: int, timeout: float = 5.0) -> list[dict]:
    """Read n reply lines."""
    sock.settimeout(timeout)
    buf = b""
    out: list[dict] = []
    while len(out) < n:
        chunk = sock.recv(65536)
        if not chunk:
            break
        buf += chunk
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            out.append(json.loads(line))
    return out


def _wait(pred, timeout: float = 5.0) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return True
        time.sleep(0.01)
    return False


def test_protocol_round_trip_and_rejections():
    msg = joint_command(3, "mitra", np.array([0.1, 0.2, 0.3, 0.4, 0.5]), t=12.5)
    back = validate_client_message(decode(encode(msg)))
    assert back["positions"] == [0.1, 0.2, 0.3, 0.4, 0.5] and back["seq"] == 3 and back["v"] == 1
    assert encode(msg).endswith(b"\n") and encode(msg).count(b"\n") == 1
    with pytest.raises(ValueError):
        encode({"x": float("nan")})                   # NaN never goes on the wire
    with pytest.raises(ProtocolError) as e:
        decode(b"\xff\xfe garbage")
    assert e.value.code == "malformed"
    with pytest.raises(ProtocolError) as e:
        decode(b'{"v":1,"type":"joint_command","seq":1,"t":NaN}')
    assert e.value.code == "malformed"
    with pytest.raises(ProtocolError) as e:
        validate_client_message({"v": 1, "type": "joint_command", "seq": 1, "t": 0.0, "robot": "mitra",
                                 "positions": {"index": "0.3"}})
    assert e.value.code == "bad_field" and "index" in str(e.value)
    with pytest.raises(ProtocolError) as e:
        validate_client_message({"v": 2, "type": "status", "seq": 1, "t": 0.0})
    assert e.value.code == "version"
    with pytest.raises(ProtocolError) as e:
        validate_client_message({"v": 1, "type": "status", "seq": True, "t": 0.0})
    assert e.value.code == "bad_field"
    assert task_command(1, "next", 0.8)["name"] == "next"
    with pytest.raises(ValueError, match="unknown task"):
        task_command(1, "explode")


def test_client_commands_reach_the_robot_and_errors_are_counted(mitra):
    with ServerThread(CommandServer(mitra, stale_timeout=5.0)) as srv:
        with CommandClient(f"tcp://127.0.0.1:{srv.port}") as c:
            assert c.robot == "mitra" and c.joints == mitra.joints
            c.send_joint_command(np.full(5, 0.05))
            c.send_joint_command({"index": 0.1})
            c.send_task_command("home", score=0.9)
            c.send_joint_command({"index": 9.0})          # out of limits: rejected, robot unchanged
            c.send_joint_command({"elbow": 0.1})          # unknown joint
            with pytest.raises(InputError, match="5 joint targets"):
                c.send_joint_command(np.zeros(3))
            with pytest.raises(InputError, match="unknown task"):
                c.send_task_command("dance")
            st = c.status()
            assert st["counts"]["joint_command"] == 2 and st["counts"]["task:home"] == 1
            assert st["counts"]["out_of_limits"] == 1 and st["counts"]["unknown_joint"] == 1
            assert st["target"][1] == pytest.approx(0.1) and st["target"][0] == pytest.approx(0.05)
            assert _wait(lambda: c.errors["out_of_limits"] == 1 and c.errors["unknown_joint"] == 1)
            assert "index" in c.last_errors[0]["message"]


def test_out_of_order_and_wrong_robot(mitra):
    with ServerThread(CommandServer(mitra, stale_timeout=5.0)) as srv:
        s = _raw(srv.port)
        s.sendall(encode(joint_command(5, "mitra", [0.1] * 5)) + encode(joint_command(5, "mitra", [0.2] * 5))
                  + encode(joint_command(4, "mitra", [0.2] * 5)) + encode(joint_command(6, "allegro", [0.2] * 5)))
        r = _replies(s, 4)
        assert [m["type"] for m in r] == ["ack", "error", "error", "error"]
        assert [m.get("code") for m in r[1:]] == ["out_of_order", "out_of_order", "unknown_robot"]
        s.close()


def test_token_is_required_when_set(mitra):
    with ServerThread(CommandServer(mitra, token="s3cret", stale_timeout=5.0)) as srv:
        with pytest.raises(LinkError, match="refused"):
            CommandClient(f"tcp://127.0.0.1:{srv.port}", token="wrong", timeout=2)
        s = _raw(srv.port)   # no hello: the first command is refused and the connection closed
        s.sendall(encode(joint_command(1, "mitra", [0.1] * 5)))
        r = _replies(s, 1)
        assert r[0]["code"] == "unauthorized"
        assert s.recv(10) == b""
        s = _raw(srv.port)   # garbage before authenticating also ends the connection
        s.sendall(b"{not json}\n")
        assert _replies(s, 1)[0]["code"] == "malformed"
        assert s.recv(10) == b""
        with CommandClient(f"tcp://127.0.0.1:{srv.port}", token="s3cret") as c:
            c.send_joint_command(np.full(5, 0.1))
            assert c.status()["counts"]["joint_command"] == 1
            assert c.status()["counts"]["unauthorized"] == 2


def test_bind_default_is_loopback(mitra):
    server = CommandServer(mitra)
    assert server.host == "127.0.0.1"


@pytest.mark.slow
def test_server_survives_hostile_clients_and_keeps_serving_the_good_one(mitra):
    """Garbage, a 10 MB line, invalid JSON, wrong types, a client leaving mid-line, 100 clients at once,
    then a stalled stream: the good client is served throughout and the robot falls back to safety."""
    server = CommandServer(mitra, stale_timeout=1.0)   # a loaded machine may stall the 100 Hz streamer a while
    with ServerThread(server) as srv:
        port = srv.port
        good = CommandClient(f"tcp://127.0.0.1:{port}")
        stop = threading.Event()
        sent = []

        def stream():  # the good client: 100 Hz joint commands
            k = 0
            while not stop.is_set():
                k += 1
                sent.append(good.send_joint_command(np.full(5, 0.4 + 0.1 * np.sin(k / 10))))
                time.sleep(0.01)

        th = threading.Thread(target=stream)
        th.start()
        try:
            # garbage bytes, invalid JSON, wrong types, a JSON array
            s = _raw(port)
            s.sendall(b"\x00\xff\xfe\x80garbage\n" + b"{not json}\n"
                      + b'{"v":1,"type":"joint_command","seq":"one","t":0}\n'
                      + b'{"v":1,"type":"joint_command","seq":1,"t":0,"robot":"mitra","positions":"all"}\n'
                      + b'[1,2,3]\n' + b'{"v":1,"type":"fly","seq":2,"t":0}\n')
            codes = [m["code"] for m in _replies(s, 6)]
            assert codes == ["malformed", "malformed", "bad_field", "bad_field", "malformed", "unknown_type"]
            # a 10 MB line (no newline until the end), then a valid status request on the same connection
            s.sendall(b"x" * (10 * 1024 * 1024) + b"\n" + encode({"v": 1, "type": "status", "seq": 3, "t": 0.0}))
            r = _replies(s, 2, timeout=20)
            assert r[0]["code"] == "oversized" and str(MAX_LINE_BYTES) in r[0]["message"]
            assert r[1]["type"] == "status"
            s.close()
            # a client that disconnects mid-line
            s = _raw(port)
            s.sendall(b'{"v":1,"type":"joint_command","seq":1,"t":0,"robot":"mi')
            s.close()
            # 100 clients at once, each says hello and asks for status
            socks = [_raw(port) for _ in range(100)]
            for i, c in enumerate(socks):
                c.sendall(encode({"v": 1, "type": "hello", "seq": 0, "t": 0.0})
                          + encode({"v": 1, "type": "status", "seq": 1, "t": 0.0}))
            kinds = [[m["type"] for m in _replies(c, 2, timeout=20)] for c in socks]
            assert all(k == ["welcome", "status"] for k in kinds)
            for c in socks:
                c.close()
            n_before = len(sent)
            time.sleep(0.2)
            assert len(sent) > n_before                       # still streaming
            st = good.status()
            assert st["safe"] is False and st["stale_events"] == 0
            assert st["counts"]["incomplete_line"] == 1 and st["counts"]["oversized"] == 1
            assert st["clients_total"] >= 103
        finally:
            stop.set()
            th.join()
        # the good client's commands were all accepted
        assert _wait(lambda: good.acks >= len(sent))
        assert not good.errors
        # stalled stream -> safe posture (rate-limited, so give it time to arrive)
        assert _wait(lambda: srv.call(lambda: server.safe and np.allclose(server.filter.last, mitra.safe)), 10.0)
        st = good.status()
        assert st["stale_events"] == 1 and st["command"] == pytest.approx(list(mitra.safe))
        good.close()


def test_server_rate_limits_accepted_commands(mitra):
    server = CommandServer(mitra, stale_timeout=5.0)
    with ServerThread(server) as srv, CommandClient(f"tcp://127.0.0.1:{srv.port}") as c:
        c.send_joint_command(mitra.upper.copy())         # from the safe (open) posture straight to a fist
        st = c.status()
        step = np.array(st["command"]) - mitra.safe
        assert np.all(step <= mitra.velocity * server.filter.max_dt + 1e-9)
        assert np.any(np.array(st["command"]) < mitra.upper - 0.1)  # it did not jump


def test_server_never_commands_outside_limits_for_random_messages(mitra):
    """Random and adversarial joint commands (huge, negative, wrong types, NaN written as strings): whatever is
    accepted, the applied command stays inside the limits and inside the velocity bound."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    server = CommandServer(mitra, stale_timeout=5.0)
    with ServerThread(server) as srv:
        s = _raw(srv.port)
        seq = [0]
        values = st.one_of(st.floats(-1e300, 1e300), st.floats(-0.5, 2.0), st.sampled_from(["NaN", None, True, [1]]))

        # derandomized as the other link property tests: a CI run never meets a case no earlier run met
        @settings(max_examples=60, deadline=None, derandomize=True)
        @given(st.lists(values, min_size=4, max_size=6), st.booleans())
        def check(pos, as_dict):
            seq[0] += 1
            payload = dict(zip(mitra.joints, pos)) if as_dict else pos
            line = json.dumps({"v": 1, "type": "joint_command", "seq": seq[0], "t": 0.0, "robot": "mitra",
                               "positions": payload}).encode() + b"\n"
            # read command and time in one call: the watchdog may step the filter between two calls
            before, t_before = srv.call(lambda: (server.filter.last.copy(), server.last_applied_t))
            s.sendall(line)
            reply = _replies(s, 1)[0]
            after, t_after = srv.call(lambda: (server.filter.last.copy(), server.last_applied_t))
            assert np.all(after >= mitra.lower) and np.all(after <= mitra.upper)
            bound = mitra.velocity * (t_after - t_before) + 1e-9   # each step <= velocity * its dt
            assert np.all(np.abs(after - before) <= bound)
            sent = list(payload.values()) if as_dict else pos   # a dict names at most the robot's 5 joints
            ok = (len(pos) == 5 or as_dict) and all(isinstance(v, float) and mitra.lower[0] - 1 < v for v in sent)
            if reply["type"] == "ack":
                assert ok
        check()
        s.close()


def test_a_failing_robot_backend_is_reported_not_fatal(mitra):
    from handsyn.link import LogBackend

    class Flaky(LogBackend):
        fail = False

        def apply(self, positions, t):
            if self.fail:
                raise OSError("servo bus timeout")
            super().apply(positions, t)

    backend = Flaky(mitra)
    server = CommandServer(mitra, backend=backend, stale_timeout=0.3)
    with ServerThread(server) as srv, CommandClient(f"tcp://127.0.0.1:{srv.port}") as c:
        backend.fail = True
        c.send_joint_command({"index": 0.3})
        assert _wait(lambda: c.errors["robot_fault"] == 1)
        assert "servo bus timeout" in c.last_errors[-1]["message"]
        backend.fail = False
        c.send_joint_command({"index": 0.2})
        st = c.status()
        assert st["counts"]["robot_fault"] == 1 and st["counts"]["joint_command"] == 2
        # the watchdog survived any faults of its own and still takes the robot to safety
        assert _wait(lambda: srv.call(lambda: server.safe and np.allclose(backend.positions, mitra.safe)), 3.0)


# ---- review fixes: first command, one commander, slow and silent clients, bad URLs ---------------------------

@pytest.mark.parametrize("url", ["tcp://127.0.0.1:99999", "tcp://127.0.0.1:abc", "tcp://127.0.0.1:0", "tcp://:8765"])
def test_bad_link_urls_are_input_errors(url):
    with pytest.raises(InputError, match="link URL must look like tcp://"):
        CommandClient(url)


def test_first_command_starts_from_the_measured_posture(mitra):
    """A real hand may be anywhere when the server starts: the rate limiter starts from what the robot measures,
    so the first command cannot jump it (here: a fist commanded open)."""
    from handsyn.link import LogBackend

    class Sensing(LogBackend):
        def measured(self):
            return self.positions

    backend = Sensing(mitra)
    backend.positions = mitra.upper.copy()            # the robot was left closed
    server = CommandServer(mitra, backend=backend, stale_timeout=5.0)
    with ServerThread(server) as srv, CommandClient(f"tcp://127.0.0.1:{srv.port}") as c:
        c.send_joint_command(mitra.lower.copy())
        st = c.status()
        first = np.array(st["command"])
        assert np.all(mitra.upper - first <= mitra.velocity * server.filter.max_dt + 1e-9)
        assert np.all(first > mitra.lower + 0.5)         # still near the fist, moving open at the velocity limit


@pytest.mark.slow
def test_one_commander_at_a_time(mitra):
    """A second client's commands are refused ('busy') while the first commands; status still works; control
    passes on when the first disconnects, or when it falls silent for stale_timeout."""
    server = CommandServer(mitra, stale_timeout=2.0)   # generous: a loaded machine may pause for a while
    with ServerThread(server) as srv:
        url = f"tcp://127.0.0.1:{srv.port}"
        a, b = CommandClient(url), CommandClient(url)
        a.send_joint_command(np.full(5, 0.2))
        assert _wait(lambda: a.acks == 1)
        b.send_joint_command(np.full(5, 1.5))
        b.send_task_command("home")
        assert _wait(lambda: b.errors["busy"] == 2)
        assert "another client" in b.last_errors[-1]["message"]
        assert b.status()["target"] == pytest.approx([0.2] * 5)    # b moved nothing
        a.close()                                                 # a leaves: b may command at once
        assert _wait(lambda: srv.call(lambda: server.owner is None))
        b.send_joint_command(np.full(5, 0.3))
        assert _wait(lambda: b.acks == 1)
        c = CommandClient(url)
        c.send_joint_command(np.full(5, 0.9))
        assert _wait(lambda: c.errors["busy"] == 1)
        # b falls silent: after stale_timeout the robot goes safe and c may take over
        assert _wait(lambda: srv.call(lambda: server.owner is None), 10.0)
        c.send_joint_command(np.full(5, 0.4))
        assert _wait(lambda: c.acks == 1)
        assert c.status()["target"] == pytest.approx([0.4] * 5)
        b.close()
        c.close()


def test_slow_loris_and_silent_unauthenticated_clients_are_cut_off(mitra):
    server = CommandServer(mitra, stale_timeout=5.0, line_timeout=0.3)
    with ServerThread(server) as srv:
        s = _raw(srv.port)   # says hello, then dribbles a line that never ends
        s.sendall(encode({"v": 1, "type": "hello", "seq": 0, "t": 0.0}))
        assert _replies(s, 1)[0]["type"] == "welcome"
        line = encode({"v": 1, "type": "status", "seq": 1, "t": 0.0})
        replies = []
        for byte in line[:-1]:
            try:
                s.sendall(bytes([byte]))
            except OSError:
                break
            time.sleep(0.02)
        replies = _replies(s, 1)
        assert replies and replies[0]["code"] == "timeout" and "line not finished" in replies[0]["message"]
        assert s.recv(10) == b""                                   # closed
        s.close()
        with CommandClient(f"tcp://127.0.0.1:{srv.port}") as c:    # a well-behaved client is unaffected
            assert c.status()["counts"]["timeout"] == 1
    server = CommandServer(mitra, stale_timeout=5.0, line_timeout=0.3, token="s3cret")
    with ServerThread(server) as srv:
        s = _raw(srv.port)   # with a token: a connection that never says hello does not keep its slot
        r = _replies(s, 1)
        assert r[0]["code"] == "timeout" and "no hello" in r[0]["message"]
        s.close()


@pytest.mark.slow
def test_a_client_that_never_reads_replies_is_disconnected(mitra):
    """Replies the client does not read are not buffered without bound: the server cuts it off and keeps serving."""
    server = CommandServer(mitra, stale_timeout=5.0)
    with ServerThread(server) as srv:
        s = socket.socket()
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        s.connect(("127.0.0.1", srv.port))
        s.settimeout(30)
        burst = b"".join(encode({"v": 1, "type": "status", "seq": i, "t": 0.0}) for i in range(1, 40001))

        def flood():
            with contextlib.suppress(OSError):
                s.sendall(burst)

        th = threading.Thread(target=flood, daemon=True)
        th.start()
        with CommandClient(f"tcp://127.0.0.1:{srv.port}") as good:
            assert _wait(lambda: srv.call(lambda: server.counts["slow_reader"]) == 1, 30.0)
            good.send_joint_command(np.full(5, 0.1))
            assert good.status()["counts"]["joint_command"] == 1
        s.close()
        th.join(10)
