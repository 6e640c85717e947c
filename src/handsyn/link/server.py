"""The robot side of the command link: an asyncio TCP server speaking :mod:`handsyn.link.protocol`.

It never trusts a message: every line is size-limited, parsed, type-checked, sequence-checked and limit-checked;
a bad one gets an ``error`` reply and is counted, and the connection carries on. Accepted joint targets still pass
a rate limiter (the robot's velocity limits, server clock). When no accepted ``joint_command`` arrives for
``stale_timeout`` seconds the robot is driven (rate-limited) to its safe posture.
"""
from __future__ import annotations

import asyncio
import contextlib
import hmac
import logging
import threading
import time
from collections import Counter
from typing import Any

import numpy as np

from handsyn.link.backend import LogBackend, RobotBackend
from handsyn.link.protocol import (
    MAX_LINE_BYTES, PROTOCOL_VERSION, ProtocolError, decode, encode, validate_client_message,
)
from handsyn.link.record import JointStateRecorder
from handsyn.robots.safety import SafetyFilter
from handsyn.robots.spec import RobotSpec

__all__ = ["CommandServer", "ServerThread"]

log = logging.getLogger(__name__)
_LIMIT_TOL = 1e-6  # rad; commands this far past a limit still count as inside (float round trips)


class CommandServer:
    """Serve one robot on TCP.

    Parameters
    ----------
    spec : RobotSpec
    backend : RobotBackend, optional
        Where accepted commands go (default :class:`LogBackend`).
    host : str
        Bind address; ``127.0.0.1`` by default (pass ``0.0.0.0`` deliberately to expose the robot).
    port : int
        0 picks a free port (see :attr:`port` after :meth:`start`).
    token : str, optional
        Shared secret; when set, a connection must send ``hello`` with it before anything else.
    stale_timeout : float
        Seconds without an accepted joint command before the robot goes to its safe posture.
    max_clients : int
        Connections beyond this are told ``too_many_clients`` and closed.
    recorder : JointStateRecorder, optional
        Every applied command is also written here (MCAP, ROS 2 JointState).
    tick : float
        Period of the watchdog / backend step, s.
    line_timeout : float
        A started line must end within this many seconds (slow-loris clients), and with a token set a connection
        must authenticate within it; otherwise it gets a ``timeout`` error and is closed.
    idle_timeout : float, optional
        Close connections that send no complete line for this long, s (default: never; the commanding loop sends
        nothing while no hand is seen).

    Notes
    -----
    One commander at a time: the connection whose joint or task command was accepted last owns the robot until
    it disconnects or sends no command for ``stale_timeout`` s; commands from other connections meanwhile get a
    ``busy`` error (``status`` and ``hello`` are always answered).
    """

    def __init__(self, spec: RobotSpec, backend: RobotBackend | None = None, host: str = "127.0.0.1",
                 port: int = 0, token: str | None = None, stale_timeout: float = 0.5, max_clients: int = 128,
                 recorder: JointStateRecorder | None = None, tick: float = 0.01, line_timeout: float = 5.0,
                 idle_timeout: float | None = None) -> None:
        self.spec = spec
        self.backend = backend if backend is not None else LogBackend(spec)
        self.host, self.port = host, port
        self.token = token
        self.stale_timeout = float(stale_timeout)
        self.max_clients = int(max_clients)
        self.recorder = recorder
        self.tick = float(tick)
        self.line_timeout = float(line_timeout)
        self.idle_timeout = None if idle_timeout is None else float(idle_timeout)
        self.filter = SafetyFilter(spec)
        self.counts: Counter[str] = Counter()       # accepted message kinds and error codes
        self.clients_now = 0
        self.clients_total = 0
        self.safe = True                            # at (or moving to) the safe posture
        self.stale_events = 0
        self.last_command_t: float | None = None
        self.last_applied_t = time.monotonic()
        self.target = spec.safe.copy()
        self.owner: int | None = None               # id of the connection commanding the robot
        self._owner_t = 0.0                         # monotonic time of its last accepted command
        self._next_conn = 0
        self._server: asyncio.base_events.Server | None = None
        self._tasks: set[asyncio.Task[Any]] = set()

    # ---- lifecycle -------------------------------------------------------------------------------------------
    async def start(self) -> int:
        """Bind and start serving; returns the port.

        The rate limiter starts from the robot's measured posture when the backend has sensing (a real hand may
        be anywhere when the server starts), else from the safe posture.
        """
        measured = self.backend.measured()
        if measured is not None:
            q = np.asarray(measured, dtype=float)
            if q.shape == (self.spec.n_joints,) and np.all(np.isfinite(q)):
                self.filter.reset(q)
                self.target = self.filter.last.copy()
            else:
                log.warning("robot %s: ignoring a measured posture of shape %s (non-finite or wrong size)",
                            self.spec.name, q.shape)
        self.last_applied_t = time.monotonic()
        self._server = await asyncio.start_server(self._client, self.host, self.port, limit=MAX_LINE_BYTES)
        self.port = self._server.sockets[0].getsockname()[1]
        self._watchdog = asyncio.create_task(self._watch())
        log.info("robot %s listening on %s:%d", self.spec.name, self.host, self.port)
        return self.port

    async def stop(self) -> None:
        if self._server is not None:
            self._server.close()
            self._watchdog.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._watchdog
            for t in list(self._tasks):
                t.cancel()
            await asyncio.gather(*self._tasks, return_exceptions=True)
            await self._server.wait_closed()
            self._server = None

    async def serve_forever(self) -> None:
        if self._server is None:
            await self.start()
        try:
            await asyncio.Event().wait()
        finally:
            await self.stop()

    # ---- state -----------------------------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        """Counters and joint state (also the payload of a ``status`` reply)."""
        measured = self.backend.measured()
        return {
            "robot": self.spec.name, "joints": list(self.spec.joints),
            "target": self.target.tolist(), "command": self.filter.last.tolist(),
            "measured": None if measured is None else [float(x) for x in measured],
            "safe": self.safe, "stale_events": self.stale_events,
            "clients_now": self.clients_now, "clients_total": self.clients_total,
            "counts": dict(self.counts),
            "recorded": self.recorder.count if self.recorder is not None else 0,
        }

    def _apply(self, target: np.ndarray) -> None:
        now = time.monotonic()
        q = self.filter(target, now - self.last_applied_t)
        self.last_applied_t = now
        self.backend.apply(q, now)
        if self.recorder is not None:
            self.recorder.write(self.spec.joints, q, time.time())

    async def _watch(self) -> None:
        """Watchdog: stale stream -> safe posture; also steps the backend."""
        while True:
            await asyncio.sleep(self.tick)
            now = time.monotonic()
            stale = self.last_command_t is None or now - self.last_command_t > self.stale_timeout
            if self.owner is not None and now - self._owner_t > self.stale_timeout:
                self.owner = None                   # a silent commander hands control back
            # a backend fault must never stop the watchdog that keeps the robot safe
            try:
                if stale:
                    if not self.safe:
                        self.safe = True
                        self.stale_events += 1
                        log.warning("no command for %.2f s: robot %s goes to its safe posture",
                                    self.stale_timeout, self.spec.name)
                    if not np.allclose(self.filter.last, self.spec.safe):
                        self.target = self.spec.safe.copy()
                        self._apply(self.target)
                elif not np.array_equal(self.filter.last, self.target):
                    self._apply(self.target)  # keep moving (rate-limited) toward the last target between commands
                self.backend.step(now)
            except Exception:
                log.exception("robot backend failed in the watchdog")
                self.counts["backend_error"] += 1

    # ---- one connection --------------------------------------------------------------------------------------
    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:
            self._tasks.add(task)
        self.clients_total += 1
        self._next_conn += 1
        conn = {"id": self._next_conn, "last_seq": -1, "authed": self.token is None, "opened": time.monotonic()}
        try:
            if self.clients_now >= self.max_clients:
                self.counts["too_many_clients"] += 1
                await self._send(writer, {"type": "error", "code": "too_many_clients", "seq": None,
                                          "message": f"the robot serves at most {self.max_clients} clients"})
                return
            self.clients_now += 1
            try:
                await self._serve(reader, writer, conn)
            finally:
                self.clients_now -= 1
                if self.owner == conn["id"]:
                    self.owner = None               # the robot keeps its target; stale_timeout takes it to safety
        except (ConnectionError, asyncio.IncompleteReadError, TimeoutError):
            pass
        except Exception:  # a bug must cost one connection, never the server
            log.exception("command link: connection handler failed")
            self.counts["internal_error"] += 1
        finally:
            with contextlib.suppress(Exception):
                writer.close()
            if task is not None:
                self._tasks.discard(task)

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, conn: dict[str, Any]) -> None:
        buf = bytearray()
        discarding = False  # inside an oversized line: drop bytes up to the next newline
        line_start: float | None = None  # when the unfinished line began
        last_line = time.monotonic()
        while True:
            deadline, why = None, ""
            if line_start is not None:
                deadline, why = line_start + self.line_timeout, f"line not finished within {self.line_timeout} s"
            elif not conn["authed"]:
                deadline, why = conn["opened"] + self.line_timeout, f"no hello within {self.line_timeout} s"
            elif self.idle_timeout is not None:
                deadline, why = last_line + self.idle_timeout, f"no message for {self.idle_timeout} s"
            try:
                if deadline is None:
                    chunk = await reader.read(65536)
                else:
                    chunk = await asyncio.wait_for(reader.read(65536), max(deadline - time.monotonic(), 0.0))
            except TimeoutError:
                with contextlib.suppress(Exception):
                    await self._error(writer, ProtocolError("timeout", f"{why}; closing the connection"))
                return
            if not chunk:
                if buf and not discarding:
                    self.counts["incomplete_line"] += 1  # client left mid-line: nothing to answer
                return
            start = 0
            while True:
                nl = chunk.find(b"\n", start)
                if nl < 0:
                    if line_start is None and start < len(chunk):
                        line_start = time.monotonic()
                    if not discarding:
                        buf += chunk[start:]
                        if len(buf) > MAX_LINE_BYTES:
                            discarding = True
                            buf.clear()
                            await self._error(writer, ProtocolError(
                                "oversized", f"line exceeds {MAX_LINE_BYTES} bytes; dropped up to the next newline"))
                    break
                line_start = None
                last_line = time.monotonic()
                if discarding:
                    discarding = False
                else:
                    buf += chunk[start:nl]
                    line = bytes(buf)
                    buf.clear()
                    if line.strip():
                        if len(line) > MAX_LINE_BYTES:
                            await self._error(writer, ProtocolError(
                                "oversized", f"line of {len(line)} bytes exceeds {MAX_LINE_BYTES}"))
                        elif not await self._handle(line, writer, conn):
                            return
                start = nl + 1

    async def _send(self, writer: asyncio.StreamWriter, msg: dict[str, Any]) -> None:
        msg.setdefault("v", PROTOCOL_VERSION)
        msg.setdefault("t", time.time())
        writer.write(encode(msg))
        # a client that stops reading replies is cut off rather than allowed to grow our buffers
        try:
            await asyncio.wait_for(writer.drain(), timeout=2.0)
        except TimeoutError:
            self.counts["slow_reader"] += 1
            raise

    async def _error(self, writer: asyncio.StreamWriter, err: ProtocolError) -> None:
        self.counts[err.code] += 1
        await self._send(writer, {"type": "error", "code": err.code, "seq": err.seq, "message": str(err)})

    async def _handle(self, line: bytes, writer: asyncio.StreamWriter, conn: dict[str, Any]) -> bool:
        """Handle one line; returns False to close the connection."""
        try:
            msg = validate_client_message(decode(line))
            kind, seq = msg["type"], msg["seq"]
            if kind == "hello":
                if self.token is not None:
                    tok = msg.get("token")
                    if not (isinstance(tok, str) and hmac.compare_digest(tok.encode(), self.token.encode())):
                        await self._error(writer, ProtocolError("unauthorized", "wrong or missing token", seq))
                        return False
                    conn["authed"] = True
                conn["last_seq"] = max(conn["last_seq"], seq)
                self.counts["hello"] += 1
                await self._send(writer, {"type": "welcome", "seq": seq, "robot": self.spec.name,
                                          "joints": list(self.spec.joints), "lower": self.spec.lower.tolist(),
                                          "upper": self.spec.upper.tolist(),
                                          "velocity": self.spec.velocity.tolist(),
                                          "stale_timeout": self.stale_timeout, "max_line_bytes": MAX_LINE_BYTES})
                return True
            if not conn["authed"]:
                await self._error(writer, ProtocolError("unauthorized", "send hello with the token first", seq))
                return False
            if seq <= conn["last_seq"]:
                raise ProtocolError("out_of_order", f"seq {seq} is not after the last accepted seq "
                                    f"{conn['last_seq']}", seq)
            if kind in ("joint_command", "task_command"):
                if self.owner is not None and self.owner != conn["id"]:
                    raise ProtocolError("busy", f"another client commands robot {self.spec.name!r}; commands are "
                                        f"accepted again {self.stale_timeout} s after it stops", seq)
            if kind == "joint_command":
                target = self._check_joint_command(msg)
                conn["last_seq"] = seq
                self.owner, self._owner_t = conn["id"], time.monotonic()
                self.counts["joint_command"] += 1
                self.last_command_t = time.monotonic()
                self.safe = False
                self.target = target
                try:
                    self._apply(target)
                except Exception as exc:  # the robot backend (hardware driver) failed
                    log.exception("robot backend failed to apply a command")
                    raise ProtocolError("robot_fault", f"the robot failed to apply the command: {exc}", seq) from None
                await self._send(writer, {"type": "ack", "seq": seq})
            elif kind == "task_command":
                conn["last_seq"] = seq
                self.owner, self._owner_t = conn["id"], time.monotonic()
                self.counts["task_command"] += 1
                self.counts[f"task:{msg['name']}"] += 1
                try:
                    self.backend.task(msg["name"], msg.get("score"))
                except Exception as exc:
                    log.exception("robot backend failed a task")
                    raise ProtocolError("robot_fault", f"the robot failed task {msg['name']!r}: {exc}", seq) from None
                await self._send(writer, {"type": "ack", "seq": seq})
            elif kind == "status":
                conn["last_seq"] = seq
                self.counts["status"] += 1
                await self._send(writer, {"type": "status", "seq": seq, **self.status()})
        except ProtocolError as err:
            await self._error(writer, err)
            if not conn["authed"]:
                return False  # with a token set, anything but a good hello ends an unauthenticated connection
        return True

    def _check_joint_command(self, msg: dict[str, Any]) -> np.ndarray:
        spec, seq = self.spec, msg["seq"]
        if msg["robot"] != spec.name:
            raise ProtocolError("unknown_robot", f"this is robot {spec.name!r}, not {msg['robot']!r}", seq)
        pos = msg["positions"]
        if isinstance(pos, list):
            if len(pos) != spec.n_joints:
                raise ProtocolError("unknown_joint", f"positions list has {len(pos)} values; robot {spec.name!r} "
                                    f"has {spec.n_joints} joints", seq)
            target = np.array(pos, dtype=float)
        else:
            unknown = [k for k in pos if k not in spec.joints]
            if unknown:
                raise ProtocolError("unknown_joint", f"unknown joints {', '.join(unknown[:5])}; robot "
                                    f"{spec.name!r} has {', '.join(spec.joints)}", seq)
            target = self.target.copy()  # joints not named keep their current target
            for k, v in pos.items():
                target[spec.index(k)] = float(v)
        bad = [spec.joints[i] for i in np.flatnonzero(~np.isfinite(target) | (target < spec.lower - _LIMIT_TOL)
                                                       | (target > spec.upper + _LIMIT_TOL))]
        if bad:
            raise ProtocolError("out_of_limits", f"targets outside the joint limits at {', '.join(bad[:5])}", seq)
        return np.clip(target, spec.lower, spec.upper)


class ServerThread:
    """Run a :class:`CommandServer` on its own event loop in a background thread (tests, in-process sims).

    Examples
    --------
    >>> with ServerThread(CommandServer(load_robot("mitra"))) as srv:   # doctest: +SKIP
    ...     client = CommandClient(f"tcp://127.0.0.1:{srv.port}")
    """

    def __init__(self, server: CommandServer) -> None:
        self.server = server
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name="handsyn-robot-server", daemon=True)
        self._error: BaseException | None = None

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._loop.run_until_complete(self.server.start())
        except BaseException as exc:  # report bind errors to the starting thread
            self._error = exc
            self._ready.set()
            return
        self._ready.set()
        self._loop.run_forever()
        self._loop.run_until_complete(self.server.stop())
        self._loop.close()

    @property
    def port(self) -> int:
        return self.server.port

    def start(self) -> ServerThread:
        self._thread.start()
        self._ready.wait(10)
        if self._error is not None:
            raise self._error
        return self

    def call(self, fn: Any, *args: Any) -> Any:
        """Run ``fn(*args)`` on the server's loop and return its result (thread-safe access to the state)."""
        async def run() -> Any:
            return fn(*args)
        return asyncio.run_coroutine_threadsafe(run(), self._loop).result(10)

    def stop(self) -> None:
        if self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(10)

    def __enter__(self) -> ServerThread:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()
