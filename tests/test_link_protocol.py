"""The command-link decoder is strict and total: any bytes give a message or a ProtocolError, nothing else."""
from __future__ import annotations

import json
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handsyn.link import (
    MAX_DEPTH, MAX_LINE_BYTES, SEQ_MAX, ProtocolError, decode, encode, joint_command, task_command,
    validate_client_message,
)

VALID_LINES = [
    encode(joint_command(3, "mitra", np.array([0.1, 0.2, 0.3, 0.4, 0.5]), t=12.5)),
    encode(joint_command(4, "mitra", {"index": 0.9, "thumb": 0.2}, t=1765600000.03)),
    encode(task_command(5, "next", 0.93, t=3.0)),
    encode({"v": 1, "type": "hello", "seq": 0, "t": 0.0, "token": "s3cret", "client": "handsyn"}),
    encode({"v": 1, "type": "status", "seq": 7, "t": 1.5}),
]
# fragments that broke or could break a lenient decoder
NASTY = [b"1e400", b"-1e400", b"NaN", b"Infinity", b"-Infinity", b"1" * 400, b"-" + b"9" * 320, b"true", b"null",
         b'"\\ud800"', b'"\\udfff\\ud800"', b"[" * 40, b"{" * 40, b'{"a":' * 30, b"]" * 5, b'"' * 3, b"\\",
         b"\xff", b"\xc0\x80", b"\xed\xa0\x80", b"\x00", b"\r", b"\t", b"9" * 5000, b'"v":1', b'"seq":true',
         b"0.0000000000000000000000000001e-400", b"1E+308", b"-0", b"[]", b"{}"]


def _depth(value) -> int:
    """Nesting depth of a decoded JSON value (recursive; independent of the decoder's scan)."""
    if isinstance(value, dict):
        return 1 + max((_depth(v) for v in value.values()), default=0)
    if isinstance(value, list):
        return 1 + max((_depth(v) for v in value), default=0)
    return 0


def mutate(rng: random.Random, line: bytes, n_edits: int) -> bytes:
    """A line with random byte edits and splices of NASTY fragments; never contains a newline."""
    b = bytearray(line.rstrip(b"\n"))
    for _ in range(n_edits):
        op = rng.randrange(5)
        i = rng.randrange(len(b) + 1)
        if op == 0 and b:                                   # flip a byte
            b[min(i, len(b) - 1)] = rng.randrange(256)
        elif op == 1 and b:                                 # delete a run
            del b[i:i + rng.randrange(1, 8)]
        elif op == 2:                                       # splice a nasty fragment
            b[i:i] = rng.choice(NASTY)
        elif op == 3 and b:                                 # replace a run by a nasty fragment
            b[i:i + rng.randrange(1, 6)] = rng.choice(NASTY)
        else:                                               # duplicate a run
            j = rng.randrange(len(b) + 1)
            b[i:i] = b[j:j + rng.randrange(1, 12)]
    return bytes(b).replace(b"\n", b" ")


def decode_total(line: bytes):
    """decode + validate; returns the message or the ProtocolError (anything else fails the test)."""
    try:
        return validate_client_message(decode(line))
    except ProtocolError as err:
        assert err.code in ("malformed", "oversized", "version", "bad_field", "unknown_type")
        assert 0 < len(str(err)) <= 200, "error reasons are short"
        return err


def check_accepted(msg: dict) -> None:
    """What an accepted message guarantees, checked independently of the validator."""
    assert type(msg["v"]) is int and msg["v"] == 1
    assert type(msg["seq"]) is int and 0 <= msg["seq"] <= SEQ_MAX
    assert type(msg["t"]) in (int, float) and np.isfinite(float(msg["t"]))
    assert _depth(msg) <= MAX_DEPTH
    if msg["type"] == "joint_command":
        values = msg["positions"].values() if isinstance(msg["positions"], dict) else msg["positions"]
        assert all(type(v) in (int, float) and np.isfinite(float(v)) for v in values)
    json.dumps(msg, ensure_ascii=False, allow_nan=False).encode("utf-8")  # no NaN, no lone surrogate


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.binary(max_size=300))
def test_decode_is_total_on_arbitrary_bytes(line):
    out = decode_total(line)
    if isinstance(out, dict):
        check_accepted(out)


@settings(max_examples=400, deadline=None, derandomize=True)
@given(st.sampled_from(VALID_LINES), st.randoms(use_true_random=False), st.integers(1, 6))
def test_decode_is_total_on_mutated_valid_lines(line, rng, n_edits):
    out = decode_total(mutate(rng, line, n_edits))
    if isinstance(out, dict):
        check_accepted(out)


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-(10**400), 10**400) | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(alphabet=st.characters(codec="utf-8") | st.sampled_from('[]{}"\\'), max_size=12),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=40)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.sampled_from(VALID_LINES), st.sampled_from(["v", "type", "seq", "t", "positions", "robot", "name",
                                                      "score", "token", "extra"]), json_values)
def test_any_field_value_gives_a_message_or_a_protocol_error(line, field, value):
    msg = json.loads(line)
    msg[field] = value
    out = decode_total(json.dumps(msg).encode())  # json.dumps writes NaN/Infinity literals and huge integers
    if isinstance(out, dict):
        check_accepted(out)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(json_values)
def test_depth_limit_matches_the_structure(value):
    """Nested deeper than MAX_DEPTH <=> refused for depth; brackets inside strings never count."""
    line = json.dumps({"v": 1, "x": [[[[[[value]]]]]]}).encode()
    try:
        decode(line)
        refused_for_depth = False
    except ProtocolError as err:
        refused_for_depth = "nested" in str(err)
    assert refused_for_depth == (_depth({"x": [[[[[[value]]]]]]}) > MAX_DEPTH)


@pytest.mark.parametrize("line, reason", [
    (b'{"v":1,"positions":[' + b"1" * 400 + b"]}", "out of range"),             # OverflowError before the fix
    (b'{"v":1,"positions":[' + b"9" * 320 + b"]}", "out of range"),
    (b'{"v":1,"positions":[1e400]}', "out of range"),
    (b'{"v":1,"t":-Infinity}', "not allowed"),
    (b'{"v":1,"x":' + b"[" * 30000 + b"]" * 30000 + b"}", "nested 30001 deep"),  # RecursionError before the fix
    (b"[" * 60000, "nested"),
    (b'{"v":1,"seq":1,"seq":2}', "duplicate key 'seq'"),
    (b'{"v":1,"token":"\\udc00"}', "lone UTF-16 surrogate"),
    (b"\xef\xbb\xbf{}", "not valid JSON"),
    (b"[1,2]", "got an array"),
], ids=lambda x: repr(x)[:24])
def test_decode_refuses_with_a_short_reason(line, reason):
    assert len(line) <= MAX_LINE_BYTES
    with pytest.raises(ProtocolError, match=reason) as e:
        decode(line)
    assert e.value.code == "malformed" and len(str(e.value)) < 120


def test_decode_accepts_what_is_valid():
    assert decode(b'{"a":"[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[ \\" {{{{{{{{{{{{{{{{{{"}') == {
        "a": "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[ \" {{{{{{{{{{{{{{{{{{"}
    assert decode(b'{"t":"\\ud83d\\ude00","s":"\\\\ud800"}') == {"t": "\U0001F600", "s": "\\ud800"}
    assert decode(b'{"x":1.7976931348623157e308,"y":-5e-324,"z":' + b"9" * 308 + b"}")["y"] == -5e-324
    assert decode(b'{"n":[' + b"[" * (MAX_DEPTH - 2) + b"]" * (MAX_DEPTH - 2) + b"]}")["n"]
    assert decode(VALID_LINES[0]) == json.loads(VALID_LINES[0])


@pytest.mark.parametrize("field, value, code", [
    ("v", True, "version"), ("v", 1.0, "version"), ("v", "1", "version"), ("v", None, "version"),
    ("seq", True, "bad_field"), ("seq", -1, "bad_field"), ("seq", 2**63, "bad_field"), ("seq", 1.0, "bad_field"),
    ("t", False, "bad_field"), ("t", 10**400, "bad_field"), ("t", float("inf"), "bad_field"),
    ("type", ["status"], "bad_field"), ("type", "fly", "unknown_type"),
], ids=lambda x: repr(x)[:12])
def test_envelope_is_strict(field, value, code):
    msg = {"v": 1, "type": "status", "seq": 1, "t": 0.0, field: value}
    with pytest.raises(ProtocolError) as e:
        validate_client_message(msg)
    assert e.value.code == code
    assert validate_client_message({"v": 1, "type": "status", "seq": SEQ_MAX, "t": 0})["seq"] == SEQ_MAX


def test_command_fields_are_strict():
    base = {"v": 1, "seq": 1, "t": 0.0}
    for pos in ([0.1, True], [0.1, 10**400], {"index": None}, "all"):
        with pytest.raises(ProtocolError) as e:
            validate_client_message({**base, "type": "joint_command", "robot": "mitra", "positions": pos})
        assert e.value.code == "bad_field"
    for name, score in ((["next"], None), ("next", True), ("next", float("nan"))):
        with pytest.raises(ProtocolError) as e:
            validate_client_message({**base, "type": "task_command", "name": name, "score": score})
        assert e.value.code == "bad_field"
    with pytest.raises(ProtocolError, match="token"):
        validate_client_message({**base, "type": "hello", "token": 123})


def test_live_server_answers_every_mutated_line_and_keeps_the_connection():
    """~200 seeded mutations of valid lines on one connection: one reply per line, in order; a line the offline
    decoder refuses gets exactly that error code; the connection is still open at the end."""
    import socket

    from handsyn.link import CommandServer, ServerThread
    from handsyn.robots import load_robot

    rng = random.Random(20261215)
    lines = []
    while len(lines) < 200:
        line = mutate(rng, rng.choice(VALID_LINES), rng.randint(1, 4))
        if line.strip():                          # blank lines are ignored by the server (no reply)
            lines.append(line)
    expected = [decode_total(line) for line in lines]
    server = CommandServer(load_robot("mitra"), stale_timeout=5.0)
    with ServerThread(server) as srv, socket.create_connection(("127.0.0.1", srv.port), timeout=20) as sock:
        sock.sendall(encode({"v": 1, "type": "hello", "seq": 0, "t": 0.0}) + b"".join(ln + b"\n" for ln in lines)
                     + encode({"v": 1, "type": "status", "seq": SEQ_MAX, "t": 0.0}))
        f = sock.makefile("rb")
        replies = [json.loads(f.readline()) for _ in range(len(lines) + 2)]
        assert replies[0]["type"] == "welcome" and replies[-1]["type"] == "status"
        for line, exp, rep in zip(lines, expected, replies[1:-1]):
            assert rep["type"] in ("ack", "error", "status", "welcome"), (line, rep)
            if isinstance(exp, ProtocolError):
                assert rep["type"] == "error" and rep["code"] == exp.code, (line, rep)
            assert rep.get("code") not in ("internal_error", "timeout", "too_many_clients"), (line, rep)
        counts = replies[-1]["counts"]
        n_refused = sum(isinstance(e, ProtocolError) for e in expected)
        assert sum(counts.get(c, 0) for c in ("malformed", "version", "bad_field", "unknown_type")) == n_refused
        assert n_refused > 100                      # the mutations do reach the decoder's error paths
        sock.settimeout(0.2)
        with pytest.raises((TimeoutError, socket.timeout)):
            sock.recv(1)                            # still open: nothing more to read, no EOF
