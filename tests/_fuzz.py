"""Helpers of the parser fuzz tests: byte mutations as hypothesis strategies and the "clean or valid" check."""
from __future__ import annotations

import io
import zipfile
from collections.abc import Callable
from typing import Any

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from handsyn.errors import HandsynError

# seeded, bounded, no timing: the fuzz tests must be fast and give the same cases on every run
FUZZ = settings(derandomize=True, deadline=None, max_examples=60, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                       HealthCheck.data_too_large])
MAX_MESSAGE = 1000  # what the CLI prints at most (handsyn.cli.main.MAX_ERROR_CHARS)

SPECIAL = (b"\xff\xfe", b"\xc3\x28", b"\x00", b"1e400", b"1" + b"0" * 400, b"nan", b"-inf", b"[" * 200,
           b"{a: " * 100, b"&x", b"*x", b"'", b'"', b",", b"\n", b"A" * 100_000)


@st.composite
def mutated(draw: Any, data: bytes) -> bytes:
    """``data`` with 1-3 edits: bit flips, deletions, truncation, insertions of special or random bytes."""
    b = bytearray(data)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(("flip", "delete", "truncate", "insert", "special", "duplicate")))
        i = draw(st.integers(0, max(0, len(b) - 1)))
        if op == "flip" and b:
            b[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "delete":
            del b[i:i + draw(st.integers(1, 32))]
        elif op == "truncate":
            del b[i:]
        elif op == "insert":
            b[i:i] = draw(st.binary(min_size=1, max_size=16))
        elif op == "special":
            b[i:i] = draw(st.sampled_from(SPECIAL))
        else:
            b[i:i] = b[i:i + draw(st.integers(1, 64))] * draw(st.integers(1, 4))
    return bytes(b)


def clean_or_valid(fn: Callable[[], Any]) -> Any:
    """Run ``fn``; a :class:`HandsynError` with a short message is fine, any other exception fails the test."""
    try:
        return fn()
    except HandsynError as exc:
        assert len(str(exc)) <= MAX_MESSAGE, f"error message of {len(str(exc))} characters"
        return exc


def zip_members(path: Any) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as zf:
        return {n: zf.read(n) for n in zf.namelist()}


def write_zip(members: dict[str, bytes], compression: int = zipfile.ZIP_DEFLATED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=compression) as zf:
        for n, b in members.items():
            zf.writestr(n, b)
    return buf.getvalue()
