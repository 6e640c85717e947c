"""The robot side of the command link: an asyncio TCP server speaking :mod:`handsyn.link.protocol`.

It never trusts a message: every line is size-limited, parsed, type-checked, sequence-checked and limit-checked;
a bad one gets an ``error`` reply and is counted, and the connection carries on. Accepted joint targets still pass
a rate limiter (the robot's velocity limits, server clock). When no accepted ``joint_command`` arrives for
``stale_timeout`` seconds the robot is driven (rate-limited) to its safe posture.

The parts, one job each: :mod:`~handsyn.link.connection` (framing, timeouts, back-pressure),
:mod:`~handsyn.link.auth` (token, bind rule), :mod:`~handsyn.link.arbiter` (one commander at a time),
:mod:`~handsyn.link.actuator` (rate limit, backend, recording), :mod:`~handsyn.link.watchdog` (stale stream);
this module wires them to the messages.
"""
from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections import Counter
from typing import Any

import numpy as np

from handsyn.link.actuator import Actuator
from handsyn.link.arbiter import CommandArbiter
from handsyn.link.auth import check_bind, token_matches
from handsyn.link.backend import LogBackend, RobotBackend
from handsyn.link.commands import joint_target
from handsyn.link.connection import Connection, LineTimeout, Oversized, SlowReader
from handsyn.link.faults import FaultLog
from handsyn.link.protocol import MAX_LINE_BYTES, ProtocolError, decode, validate_client_message
from handsyn.link.record import JointStateRecorder
from handsyn.link.watchdog import StaleWatchdog
from handsyn.robots.safety import SafetyFilter
from handsyn.robots.spec import RobotSpec

__all__ = ["CommandServer"]

log = logging.getLogger(__name__)


class CommandServer:
    """Serve one robot on TCP.

    Parameters
    ----------
    spec : RobotSpec
    backend : RobotBackend, optional
        Where accepted commands go (default :class:`LogBackend`).
    host : str
        Bind address; ``127.0.0.1`` by default. A non-loopback address (``0.0.0.0``, a LAN address) requires a
        ``token``, or ``insecure=True``.
    port : int
        0 picks a free port (see :attr:`port` after :meth:`start`).
    token : str, optional
        Shared secret; when set, a connection must send ``hello`` with it before anything else.
    stale_timeout : float
        Seconds without an accepted joint command before the robot goes to its safe posture.
    max_clients : int
        Connections beyond this are told ``too_many_clients`` and closed.
    recorder : JointStateRecorder, optional
        Every applied command is also written here (MCAP, ROS 2 JointState), stamped when it was applied.
    tick : float
        Period of the watchdog / backend step, s.
    line_timeout : float
        A started line must end within this many seconds (slow-loris clients), and a new connection must send a
        valid first message (with a token set: a good ``hello``) within it; otherwise it gets a ``timeout`` error
        and is closed, so silent connections do not hold client slots.
    idle_timeout : float, optional
        Also close connections that send no complete line for this long, s (default: never; the commanding loop
        sends nothing while no hand is seen).
    insecure : bool
        Allow a non-loopback ``host`` without a token (a warning is logged at :meth:`start`).

    Notes
    -----
    One commander at a time: the connection whose joint or task command was accepted last owns the robot until
    it disconnects or sends no command for ``stale_timeout`` s; commands from other connections meanwhile get a
    ``busy`` error (``status`` and ``hello`` are always answered).
    """

    def __init__(self, spec: RobotSpec, backend: RobotBackend | None = None, host: str = "127.0.0.1",
                 port: int = 0, token: str | None = None, stale_timeout: float = 0.5, max_clients: int = 128,
                 recorder: JointStateRecorder | None = None, tick: float = 0.01, line_timeout: float = 5.0,
                 idle_timeout: float | None = None, insecure: bool = False) -> None:
        self.spec = spec
        self.backend = backend if backend is not None else LogBackend(spec)
        self.host, self.port = host, port
        self.token = token
        self.insecure = bool(insecure)
        self.stale_timeout = float(stale_timeout)
        self.max_clients = int(max_clients)
        self.recorder = recorder
        self.tick = float(tick)
        self.line_timeout = float(line_timeout)
        self.idle_timeout = None if idle_timeout is None else float(idle_timeout)
        self.actuator = Actuator(spec, self.backend, recorder)
        self.watchdog = StaleWatchdog(self.actuator, self.stale_timeout)
        self.arbiter = CommandArbiter(self.stale_timeout)
        self.counts: Counter[str] = Counter()       # accepted message kinds and error codes
        self.clients_now = 0
        self.clients_total = 0
        self._next_conn = 0
        self._server: asyncio.base_events.Server | None = None
        self._watch_task: asyncio.Task[None] | None = None
        self._tasks: set[asyncio.Task[Any]] = set()
        self._writers: set[asyncio.StreamWriter] = set()   # open connections, closed for certain by stop()
        self._logged: set[str] = set()              # internal errors already logged with a traceback
        # backend faults repeat at the command or tick rate: first one with its traceback, then a summary a second
        self.faults = {"command": FaultLog(log, "robot backend failed to apply a command"),
                       "task": FaultLog(log, "robot backend failed a task"),
                       "watchdog": FaultLog(log, "robot backend failed in the watchdog")}

    # ---- state, as before the split (tests, status, in-process users) ------------------------------------------
    @property
    def filter(self) -> SafetyFilter:
        return self.actuator.filter

    @property
    def target(self) -> np.ndarray:
        return self.actuator.target

    @property
    def last_applied_t(self) -> float:
        return self.actuator.last_applied_t

    @property
    def safe(self) -> bool:
        return self.watchdog.safe

    @property
    def stale_events(self) -> int:
        return self.watchdog.stale_events

    @property
    def last_command_t(self) -> float | None:
        return self.watchdog.last_command_t

    @property
    def owner(self) -> int | None:
        return self.arbiter.owner

    # ---- lifecycle -------------------------------------------------------------------------------------------
    async def start(self) -> int:
        """Bind and start serving; returns the port.

        The rate limiter starts from the robot's measured posture when the backend has sensing (a real hand may
        be anywhere when the server starts), else from the safe posture.

        Raises
        ------
        InputError
            ``host`` is not a loopback address and neither a token nor ``insecure`` is set.
        OSError
            The address cannot be bound.
        """
        if check_bind(self.host, self.token, self.insecure, self.spec.name) and not self.token:
            log.warning("robot %s is served on %s without a token (insecure): anyone on the network can command it",
                        self.spec.name, self.host or "every interface")
        self.actuator.reset()
        self._server = await asyncio.start_server(self._client, self.host, self.port, limit=MAX_LINE_BYTES)
        self.port = self._server.sockets[0].getsockname()[1]
        self._watch_task = asyncio.create_task(self._watch())
        log.info("robot %s listening on %s:%d", self.spec.name, self.host, self.port)
        return self.port

    async def stop(self) -> None:
        """Stop listening, end every connection and the watchdog (quietly: no tracebacks for the cancellations)."""
        if self._server is None:
            return
        self._server.close()
        if self._watch_task is not None:
            self._watch_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._watch_task
        # Cancelled handlers close their connections, flushing the replies already written. A connection that does
        # not close within a second (a client that stops reading; wait_closed() waits for every one) is cut, so
        # stopping never hangs on a client and every client sees the robot hang up.
        writers = list(self._writers)
        tasks = list(self._tasks)
        for t in tasks:
            t.cancel()
        if tasks:
            _, pending = await asyncio.wait(tasks, timeout=1.0)
            for t in pending:
                t.cancel()
        try:
            await asyncio.wait_for(self._server.wait_closed(), timeout=1.0)
        except (asyncio.TimeoutError, TimeoutError):
            for w in writers:
                w.transport.abort()
            await asyncio.gather(*self._tasks, return_exceptions=True)
            await self._server.wait_closed()
        self._writers.clear()
        self._server = None
        for f in self.faults.values():
            f.flush()

    async def serve_forever(self) -> None:
        if self._server is None:
            await self.start()
        try:
            await asyncio.Event().wait()
        finally:
            await self.stop()

    def status(self) -> dict[str, Any]:
        """Counters and joint state (also the payload of a ``status`` reply); ``measured`` entries may be None."""
        measured = self.backend.measured()
        return {
            "robot": self.spec.name, "joints": list(self.spec.joints),
            "target": self.target.tolist(), "command": self.filter.last.tolist(),
            # JSON has no NaN: a joint the robot cannot measure right now is null
            "measured": None if measured is None else [float(x) if np.isfinite(x) else None for x in measured],
            "safe": self.safe, "stale_events": self.stale_events,
            "clients_now": self.clients_now, "clients_total": self.clients_total,
            "counts": dict(self.counts),
            "recorded": self.recorder.count if self.recorder is not None else 0,
        }

    async def _watch(self) -> None:
        """Watchdog: stale stream -> safe posture; a silent commander hands control back; steps the backend."""
        while True:
            await asyncio.sleep(self.tick)
            now = time.monotonic()
            self.arbiter.expire(now)
            try:  # a backend fault must never stop the watchdog that keeps the robot safe
                self.watchdog.tick(now)
                self.backend.step(now)
            except Exception as exc:
                self.faults["watchdog"].report(exc, now)
                self.counts["backend_error"] += 1
            for f in self.faults.values():   # a fault that stopped: its last repeats are summarised
                f.poll(now)

    # ---- one connection --------------------------------------------------------------------------------------
    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:
            self._tasks.add(task)
        self._writers.add(writer)
        self.clients_total += 1
        self._next_conn += 1
        conn = Connection(self._next_conn, reader, writer, self.line_timeout, authed=self.token is None)
        try:
            if self.clients_now >= self.max_clients:
                await self._error(conn, ProtocolError(
                    "too_many_clients", f"the robot serves at most {self.max_clients} clients"))
                return
            self.clients_now += 1
            try:
                await self._serve(conn)
            finally:
                self.clients_now -= 1
                self.arbiter.release(conn.id)
        except SlowReader:
            self.counts["slow_reader"] += 1
        except (ConnectionError, asyncio.IncompleteReadError):
            pass
        except asyncio.CancelledError:
            # stop() cancels the handlers. Ending normally instead of cancelled keeps Python 3.10/3.11's stream
            # callback from logging a CancelledError traceback per open connection on every shutdown.
            pass
        except Exception as exc:  # a bug outside one line's handling costs this connection, never the server
            self._log_internal("connection handler", exc)
            self.counts["internal_error"] += 1
        finally:
            with contextlib.suppress(Exception):
                conn.close()
            self._writers.discard(writer)
            if task is not None:
                self._tasks.discard(task)

    def _deadline(self, conn: Connection) -> tuple[float | None, str]:
        if not conn.identified:
            what = "hello with the token" if self.token is not None else "valid message (send hello first)"
            return conn.opened + self.line_timeout, f"no {what} within {self.line_timeout} s"
        if self.idle_timeout is not None:
            return conn.last_line + self.idle_timeout, f"no message for {self.idle_timeout} s"
        return None, ""

    async def _serve(self, conn: Connection) -> None:
        while True:
            try:
                line = await conn.next_line(*self._deadline(conn))
            except LineTimeout as exc:
                with contextlib.suppress(Exception):
                    await self._error(conn, ProtocolError("timeout", f"{exc}; closing the connection"))
                return
            if line is None:
                if conn.incomplete:
                    self.counts["incomplete_line"] += 1  # client left mid-line: nothing to answer
                return
            if isinstance(line, Oversized):
                size = f"of {line.size} bytes " if line.size is not None else ""
                await self._error(conn, ProtocolError(
                    "oversized", f"line {size}exceeds {MAX_LINE_BYTES} bytes; dropped up to its newline"))
            elif not await self._handle(line, conn):
                return

    async def _error(self, conn: Connection, err: ProtocolError) -> None:
        self.counts[err.code] += 1
        await conn.send({"type": "error", "code": err.code, "seq": err.seq, "message": str(err)})

    def _log_internal(self, where: str, exc: Exception) -> None:
        """Log an unexpected exception with its traceback the first time its kind is seen, later at debug level."""
        key = f"{where}:{type(exc).__name__}"
        if key in self._logged:
            log.debug("command link: %s failed again: %r", where, exc)
        else:
            self._logged.add(key)
            log.error("command link: %s failed (further %s failures there are counted in internal_error, "
                      "not logged)", where, type(exc).__name__, exc_info=exc)

    async def _handle(self, line: bytes, conn: Connection) -> bool:
        """Answer one line; returns False to close the connection."""
        seq: int | None = None
        try:
            msg = validate_client_message(decode(line))
            seq = msg["seq"]
            await self._dispatch(msg, conn)
        except ProtocolError as err:
            await self._error(conn, err)
            if err.code == "unauthorized":
                return False
        except (ConnectionError, SlowReader):
            raise
        except Exception as exc:  # a bug: answer it, count it, keep serving
            self._log_internal("message handler", exc)
            await self._error(conn, ProtocolError(
                "internal_error", f"the robot side failed on this message ({type(exc).__name__}); see the "
                "robot's log", seq))
        # with a token set, anything but a good hello ends an unauthenticated connection
        return conn.authed

    async def _dispatch(self, msg: dict[str, Any], conn: Connection) -> None:
        kind, seq = msg["type"], msg["seq"]
        if kind == "hello":
            if self.token is not None:
                if not token_matches(self.token, msg.get("token")):
                    raise ProtocolError("unauthorized", "wrong or missing token", seq)
                conn.authed = True
            conn.identified = True
            conn.last_seq = max(conn.last_seq, seq)
            self.counts["hello"] += 1
            spec = self.spec
            await conn.send({"type": "welcome", "seq": seq, "robot": spec.name, "joints": list(spec.joints),
                             "lower": spec.lower.tolist(), "upper": spec.upper.tolist(),
                             "velocity": spec.velocity.tolist(), "stale_timeout": self.stale_timeout,
                             "max_line_bytes": MAX_LINE_BYTES})
            return
        if not conn.authed:
            raise ProtocolError("unauthorized", "send hello with the token first", seq)
        conn.identified = True
        if seq <= conn.last_seq:
            raise ProtocolError("out_of_order", f"seq {seq} is not after the last accepted seq {conn.last_seq}", seq)
        if kind in ("joint_command", "task_command") and not self.arbiter.may_command(conn.id):
            raise ProtocolError("busy", f"another client commands robot {self.spec.name!r}; commands are "
                                f"accepted again {self.stale_timeout} s after it stops", seq)
        if kind == "joint_command":
            target = joint_target(self.spec, msg, self.actuator.target)
            conn.last_seq = seq
            now = time.monotonic()
            self.arbiter.claim(conn.id, now)
            self.counts["joint_command"] += 1
            try:
                self.watchdog.command(target, now)
            except Exception as exc:  # the robot backend (hardware driver) failed
                self.faults["command"].report(exc, now)
                raise ProtocolError("robot_fault", f"the robot failed to apply the command: {exc}", seq) from None
            await conn.send({"type": "ack", "seq": seq})
        elif kind == "task_command":
            conn.last_seq = seq
            self.arbiter.claim(conn.id, time.monotonic())
            self.counts["task_command"] += 1
            self.counts[f"task:{msg['name']}"] += 1
            try:
                self.backend.task(msg["name"], msg.get("score"))
            except Exception as exc:
                self.faults["task"].report(exc)
                raise ProtocolError("robot_fault", f"the robot failed task {msg['name']!r}: {exc}", seq) from None
            await conn.send({"type": "ack", "seq": seq})
        elif kind == "status":
            conn.last_seq = seq
            self.counts["status"] += 1
            await conn.send({"type": "status", "seq": seq, **self.status()})
