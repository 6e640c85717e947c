"""The commanding side of the link: a small blocking client, safe to call from any thread."""
from __future__ import annotations

import itertools
import json
import logging
import queue
import socket
import threading
import time
from collections import Counter, deque
from collections.abc import Iterator, Mapping
from typing import Any
from urllib.parse import urlparse

import numpy as np

from handsyn.errors import HandsynError, InputError
from handsyn.link.protocol import MAX_LINE_BYTES, PROTOCOL_VERSION, encode, joint_command, task_command

__all__ = ["CommandClient", "LinkError", "parse_url"]

log = logging.getLogger(__name__)

_READ_CHUNK = 65536


class LinkError(HandsynError):
    """The command link is down or the robot refused the connection."""


def parse_url(url: str) -> tuple[str, int]:
    """``tcp://HOST:PORT`` -> (host, port); raises :class:`InputError` naming the problem."""
    u = urlparse(url)
    try:
        port = u.port
    except ValueError:  # urllib: a port that is not a number, or past 65535
        port = None
    if u.scheme != "tcp" or not u.hostname or port is None or port == 0:
        raise InputError(f"link URL must look like tcp://127.0.0.1:8765 (port 1-65535), got {url!r}")
    return u.hostname, port


class CommandClient:
    """Send joint and task commands to a robot over the command link.

    A background thread reads the robot's replies: acks, errors (counted in :attr:`errors`, the last ones kept
    in :attr:`last_errors`) and status answers. Sending never waits for a reply. A reply line longer than
    ``max_reply_bytes`` is dropped unread up to its newline (never buffered whole), counted as
    ``errors["oversized_reply"]`` and logged once per connection with a warning.

    Parameters
    ----------
    url : str
        ``tcp://HOST:PORT``.
    token : str, optional
        Shared secret, if the robot requires one.
    timeout : float
        Connect / handshake / send timeout, s.
    max_reply_bytes : int
        Longest reply line read, bytes without the newline (default: the server's request limit,
        :data:`~handsyn.link.protocol.MAX_LINE_BYTES`).

    Raises
    ------
    LinkError
        When the robot cannot be reached or refuses the handshake.
    """

    def __init__(self, url: str = "tcp://127.0.0.1:8765", token: str | None = None, timeout: float = 5.0,
                 max_reply_bytes: int = MAX_LINE_BYTES) -> None:
        self.url = url
        if max_reply_bytes < 1:
            raise InputError(f"max_reply_bytes must be at least 1, got {max_reply_bytes}")
        self.max_reply_bytes = int(max_reply_bytes)
        self.host, self.port = parse_url(url)
        self.timeout = float(timeout)
        self._seq = itertools.count(1)
        self._lock = threading.Lock()
        self.errors: Counter[str] = Counter()
        self.last_errors: deque[dict[str, Any]] = deque(maxlen=20)
        self.acks = 0
        self.sent = 0
        self._status: queue.Queue[dict[str, Any]] = queue.Queue()
        self._welcome: queue.Queue[dict[str, Any]] = queue.Queue()
        self._closed = False
        self._got_welcome = False           # set by the reader thread
        try:
            self._sock = socket.create_connection((self.host, self.port), timeout=self.timeout)
        except OSError as exc:
            raise LinkError(f"cannot reach the robot at {url}: {exc.strerror or exc}") from None
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._reader = threading.Thread(target=self._read_replies, name="handsyn-link-reader", daemon=True)
        self._reader.start()
        hello: dict[str, Any] = {"v": PROTOCOL_VERSION, "type": "hello", "seq": 0, "t": time.time(),
                                 "client": "handsyn"}
        if token is not None:
            hello["token"] = token
        self._send(hello)
        try:
            self.welcome = self._welcome.get(timeout=self.timeout)
        except queue.Empty:
            self.welcome = {"type": "timeout"}
        if self.welcome.get("type") != "welcome":
            err = self.last_errors[-1]["message"] if self.last_errors else "no welcome reply"
            self.close()
            raise LinkError(f"robot at {url} refused the connection: {err}")
        self.robot: str = self.welcome["robot"]
        self.joints: tuple[str, ...] = tuple(self.welcome["joints"])

    def _send(self, msg: Mapping[str, Any]) -> None:
        data = encode(msg)
        with self._lock:
            if self._closed:
                raise LinkError(f"link to {self.url} is closed")
            try:
                self._sock.sendall(data)
            except OSError as exc:
                self._closed = True
                raise LinkError(f"link to {self.url} lost: {exc.strerror or exc}") from None
            self.sent += 1

    def _reply_lines(self) -> Iterator[bytes | None]:
        """The robot's reply lines (without ``\\n``) until it hangs up; None stands for a line longer than
        :attr:`max_reply_bytes`, whose bytes are dropped as they arrive (never buffered whole).

        Reads the socket itself rather than through ``makefile``: the socket keeps the send timeout, and a
        file object is unusable after one timed-out read, whereas here a quiet robot is simply waited for.
        """
        buf = bytearray()
        discarding = False                  # inside an oversized line: drop bytes up to the next newline
        while True:
            try:
                chunk = self._sock.recv(_READ_CHUNK)
            except TimeoutError:            # no reply for `timeout` s: normal between commands
                if self._closed:
                    return
                continue
            if not chunk:
                if buf and not discarding:
                    yield bytes(buf)
                return
            start = 0
            while True:
                nl = chunk.find(b"\n", start)
                if nl < 0:
                    if not discarding:
                        buf += chunk[start:]
                        if len(buf) > self.max_reply_bytes:
                            discarding = True
                            buf.clear()
                            yield None
                    break
                if discarding:
                    discarding = False
                else:
                    buf += chunk[start:nl]
                    yield None if len(buf) > self.max_reply_bytes else bytes(buf)
                    buf.clear()
                start = nl + 1

    def _oversized_reply(self) -> None:
        self.errors["oversized_reply"] += 1
        msg = (f"the robot at {self.url} sent a reply line longer than {self.max_reply_bytes} bytes "
               "(the link's line limit); it was dropped")
        self.last_errors.append({"type": "error", "code": "oversized_reply", "message": msg})
        if self.errors["oversized_reply"] == 1:
            log.warning("%s (further ones are only counted in errors['oversized_reply'])", msg)
        if not self._got_welcome:
            self._welcome.put({"type": "oversized_reply"})  # a handshake still waiting fails now, naming why

    def _read_replies(self) -> None:
        try:
            for line in self._reply_lines():
                if line is None:
                    self._oversized_reply()
                    continue
                try:
                    msg = json.loads(line)
                except ValueError:
                    self.errors["bad_reply"] += 1
                    continue
                if not isinstance(msg, dict):  # a broken robot side must not kill the reader thread
                    self.errors["bad_reply"] += 1
                    continue
                kind = msg.get("type")
                if kind == "ack":
                    self.acks += 1
                elif kind == "error":
                    self.errors[str(msg.get("code"))] += 1
                    self.last_errors.append(msg)
                    log.debug("robot error: %s", msg)
                elif kind == "status":
                    self._status.put(msg)
                elif kind == "welcome":
                    self._got_welcome = True
                    self._welcome.put(msg)
        except (OSError, ValueError):
            pass
        finally:
            with self._lock:
                self._closed = True                 # the robot hung up: the next send fails at once
            self._welcome.put({"type": "closed"})  # a handshake still waiting fails at once

    @property
    def connected(self) -> bool:
        """False once the connection is closed (by us, or by the robot side)."""
        return not self._closed

    def send_joint_command(self, positions: Mapping[str, float] | np.ndarray, robot: str | None = None,
                           t: float | None = None) -> int:
        """Send joint targets (rad); an array is in the robot's joint order. Returns the message's seq.

        ``t`` is the message's sender time, Unix s (default: now); ``handsyn run`` gives the stamp it records.

        Raises
        ------
        LinkError
            The connection is gone.
        InputError
            An array of the wrong length for the robot.
        """
        if not isinstance(positions, Mapping):
            arr = np.asarray(positions, dtype=float).ravel()
            if arr.size != len(self.joints):
                raise InputError(f"robot {self.robot!r} takes {len(self.joints)} joint targets, got {arr.size}")
            positions = arr
        seq = next(self._seq)
        self._send(joint_command(seq, robot or self.robot, positions, t=t))
        return seq

    def send_task_command(self, name: str, score: float | None = None) -> int:
        """Send a named task (``home``, ``hover``, ``next``, ``open``, ``previous``, ``stop``). Returns its seq."""
        try:
            msg = task_command(next(self._seq), name, score)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        self._send(msg)
        return msg["seq"]

    def status(self, timeout: float | None = None) -> dict[str, Any]:
        """Ask the robot for its counters and joint state (blocks for the reply)."""
        seq = next(self._seq)
        self._send({"v": PROTOCOL_VERSION, "type": "status", "seq": seq, "t": time.time()})
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while True:
            try:
                msg = self._status.get(timeout=max(deadline - time.monotonic(), 0.001))
            except queue.Empty:
                raise LinkError(f"no status reply from {self.url}") from None
            if msg.get("seq") == seq:
                return msg

    def close(self) -> None:
        with self._lock:
            self._closed = True
        try:
            self._sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self._sock.close()
        if self._reader.is_alive() and threading.current_thread() is not self._reader:
            self._reader.join(2)

    def __enter__(self) -> CommandClient:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
