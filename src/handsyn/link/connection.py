"""One client connection: framing of size- and time-limited lines, and replies with back-pressure."""
from __future__ import annotations

import asyncio
import time
from collections import deque
from typing import Any

from handsyn.link.protocol import MAX_LINE_BYTES, PROTOCOL_VERSION, encode

__all__ = ["Connection", "Oversized", "LineTimeout", "SlowReader"]

_READ_CHUNK = 65536


class LineTimeout(Exception):
    """A deadline passed while waiting for the next line; the message says which."""


class SlowReader(Exception):
    """The client did not read its replies within the drain timeout."""


class Oversized:
    """Stands in for a line longer than the limit (its bytes are dropped, never buffered)."""

    def __init__(self, size: int | None) -> None:
        self.size = size  # None when it was cut off while still arriving


class Connection:
    """Read lines from and send replies to one client.

    Parameters
    ----------
    conn_id : int
        Unique per server.
    reader, writer : asyncio streams
    line_timeout : float
        A started line must end within this many seconds.
    max_line_bytes : int
        Longer lines are reported as :class:`Oversized` and discarded up to their newline.
    drain_timeout : float
        A client that does not take its replies for this long is cut off (:class:`SlowReader`).

    Attributes
    ----------
    last_seq : int
        The last accepted ``seq`` (-1 before any).
    identified : bool
        The client sent a valid message (with a token set: a good ``hello``).
    authed : bool
        May command (True from the start when the server has no token).
    incomplete : bool
        The client closed the connection in the middle of a line.
    """

    def __init__(self, conn_id: int, reader: asyncio.StreamReader, writer: asyncio.StreamWriter,
                 line_timeout: float, authed: bool, max_line_bytes: int = MAX_LINE_BYTES,
                 drain_timeout: float = 2.0) -> None:
        self.id = conn_id
        self.reader, self.writer = reader, writer
        self.line_timeout = float(line_timeout)
        self.max_line_bytes = int(max_line_bytes)
        self.drain_timeout = float(drain_timeout)
        self.opened = self.last_line = time.monotonic()
        self.last_seq = -1
        self.identified = False
        self.authed = authed
        self.incomplete = False
        self._buf = bytearray()
        self._discarding = False           # inside an oversized line: drop bytes up to the next newline
        self._line_start: float | None = None  # when the unfinished line began
        self._ready: deque[bytes | Oversized] = deque()

    async def next_line(self, deadline: float | None = None, why: str = "") -> bytes | Oversized | None:
        """The next non-blank line (without ``\\n``), an :class:`Oversized` marker, or None at end of stream.

        Raises
        ------
        LineTimeout
            The monotonic ``deadline`` passed (message ``why``), or a started line was not finished in time.
        """
        while not self._ready:
            d, reason = deadline, why
            if self._line_start is not None and (d is None or self._line_start + self.line_timeout < d):
                d, reason = self._line_start + self.line_timeout, f"line not finished within {self.line_timeout} s"
            try:
                if d is None:
                    chunk = await self.reader.read(_READ_CHUNK)
                else:
                    chunk = await asyncio.wait_for(self.reader.read(_READ_CHUNK), max(d - time.monotonic(), 0.0))
            except (asyncio.TimeoutError, TimeoutError):
                raise LineTimeout(reason) from None
            if not chunk:
                self.incomplete = bool(self._buf) and not self._discarding
                return None
            self._split(chunk)
        return self._ready.popleft()

    def _split(self, chunk: bytes) -> None:
        start = 0
        while True:
            nl = chunk.find(b"\n", start)
            if nl < 0:
                if self._line_start is None and start < len(chunk):
                    self._line_start = time.monotonic()
                if not self._discarding:
                    self._buf += chunk[start:]
                    if len(self._buf) > self.max_line_bytes:
                        self._discarding = True
                        self._buf.clear()
                        self._ready.append(Oversized(None))
                return
            self._line_start = None
            self.last_line = time.monotonic()
            if self._discarding:
                self._discarding = False
            else:
                self._buf += chunk[start:nl]
                line = bytes(self._buf)
                self._buf.clear()
                if len(line) > self.max_line_bytes:
                    self._ready.append(Oversized(len(line)))
                elif line.strip():
                    self._ready.append(line)
            start = nl + 1

    async def send(self, msg: dict[str, Any]) -> None:
        """Send one reply (``v`` and ``t`` filled in); raises :class:`SlowReader` if the client does not take it."""
        msg.setdefault("v", PROTOCOL_VERSION)
        msg.setdefault("t", time.time())
        self.writer.write(encode(msg))
        # a client that stops reading replies is cut off rather than allowed to grow our buffers
        try:
            await asyncio.wait_for(self.writer.drain(), timeout=self.drain_timeout)
        except (asyncio.TimeoutError, TimeoutError):
            raise SlowReader(f"client did not read replies for {self.drain_timeout} s") from None

    def close(self) -> None:
        self.writer.close()
