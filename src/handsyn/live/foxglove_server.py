"""A Foxglove WebSocket server fed by the loop (``handsyn run --foxglove [[HOST:]PORT]``).

:class:`FoxgloveSink` is a :class:`handsyn.runtime.sinks.LatestOnlySink`: the loop hands it each frame and returns
at once; its worker thread computes the robot's link poses (MuJoCo ``mj_kinematics`` on a private ``MjData``,
:class:`handsyn.link.robot_frames.RobotFrames`) and logs the channels of :mod:`handsyn.link.channels` to a
foxglove-sdk server (``ws://127.0.0.1:8765`` by default, subprotocol ``foxglove.websocket.v1``): ``/joint_states``,
``/handsyn/joint_command``, ``/tf``, ``/robot_description``, ``/robot_scene``, ``/hand/landmarks``,
``/hand/gesture``. A slow client drops updates (the SDK's per-client queue, then this sink's mailbox), never
frames. The robot's description and scene are sent again whenever a client subscribes to them, so a panel opened
mid-run draws the robot.

The Foxglove protocol has no authentication: the server binds a loopback address only (:func:`parse_address`
refuses any other); forward the port to watch from another machine (``ssh -L 8765:127.0.0.1:8765 HOST``).
"""
from __future__ import annotations

import ipaddress
import re
import threading
import time
from pathlib import Path
from typing import Any

from handsyn.errors import InputError
from handsyn.link import channels as ch
from handsyn.link.auth import is_loopback_host
from handsyn.link.robot_frames import RobotFrames, robot_frames_or_none
from handsyn.robots import resolve_mjcf
from handsyn.runtime.sinks import FrameEvent, LatestOnlySink

__all__ = ["FoxgloveSink", "parse_address", "DEFAULT_PORT", "DEFAULT_HOST"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
_HOST_PORT = re.compile(r"^(?:\[(?P<v6>[0-9A-Fa-f:.]+)\]|(?P<host>[A-Za-z0-9._-]+)):(?P<port>[0-9]{1,5})$")


def parse_address(text: str | None) -> tuple[str, int]:
    """``--foxglove``'s value -> (host, port): ``""`` / None (the default), ``PORT``, ``HOST:PORT`` or
    ``[IPv6]:PORT``. Port 0 picks a free one. A host that is not loopback is refused (InputError): the protocol
    has no authentication."""
    s = (text or "").strip()
    shown = repr(s if len(s) <= 80 else s[:80] + "...")   # the message stays one short line
    if not s:
        return DEFAULT_HOST, DEFAULT_PORT
    m = _HOST_PORT.match(s)
    if s.isdigit() and len(s) <= 5:
        host, port = DEFAULT_HOST, int(s)
    elif m is not None:
        host, port = m.group("v6") or m.group("host"), int(m.group("port"))
    else:
        raise InputError(f"--foxglove {shown}: give PORT, HOST:PORT or [IPv6]:PORT (e.g. 8765 or 127.0.0.1:8765)")
    if not 0 <= port <= 65535:
        raise InputError(f"--foxglove {shown}: port {port} is not in 0..65535")
    v6 = m is not None and m.group("v6") is not None
    if v6:
        try:
            ipaddress.IPv6Address(host)
        except ValueError:
            raise InputError(f"--foxglove {shown}: {host[:80]!r} is not an IPv6 address") from None
    elif len(host) > 253 or any(not 0 < len(label) <= 63 for label in host.split(".")):
        raise InputError(f"--foxglove {shown}: {host[:80]!r} is not a host name")
    if not is_loopback_host(host):
        raise InputError(
            f"--foxglove {shown}: refusing to serve on {host}, which is not a loopback address: the Foxglove "
            f"WebSocket protocol has no authentication (no token), so anyone on the network could watch the person's "
            f"hand and the robot. Serve on 127.0.0.1 and forward the port, e.g. "
            f"ssh -L {port or DEFAULT_PORT}:127.0.0.1:{port or DEFAULT_PORT} THIS_HOST")
    return host, port


class _Listener:
    """foxglove-sdk server callbacks: count clients, and ask for the robot again when one subscribes to it."""

    def __init__(self) -> None:
        self.resend = threading.Event()
        self.subscriptions = 0
        self.clients: set[int] = set()

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self.subscriptions += 1
        self.clients.add(int(client.id))
        if channel.topic in (ch.ROBOT_SCENE, ch.ROBOT_DESCRIPTION):
            self.resend.set()

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        pass


class FoxgloveSink(LatestOnlySink):
    """Publish each frame to a Foxglove WebSocket server.

    Parameters
    ----------
    host, port : str, int
        Where to serve (a loopback host; port 0: a free one, see :attr:`port` after :meth:`open`).
    name : str
        The server name clients show.

    Attributes
    ----------
    port : int
        The port served, once open.
    url : str
        ``ws://HOST:PORT``, once open.
    """

    name = "foxglove"

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, server_name: str = "handsyn",
                 inline: bool = False) -> None:
        super().__init__()
        self.inline = inline
        if not is_loopback_host(host):
            parse_address(f"{host}:{port}")    # raises the one message
        self.host, self.port, self.server_name = host, int(port), server_name
        self.url = ""
        self.frames: RobotFrames | None = None
        self.robot_note: str | None = None
        self.messages = 0
        self._server: Any = None
        self._channels: dict[str, Any] = {}
        self._enc: ch.FrameEncoder
        self._listener = _Listener()
        self._mjcf_text: str | None = None

    # ---- LatestOnlySink ----------------------------------------------------------------------------------
    def start(self) -> None:
        import foxglove

        assert self.spec is not None
        self.frames, self.robot_note = robot_frames_or_none(self.spec, self.mjcf)
        if self.frames is not None:
            try:
                self._mjcf_text = Path(resolve_mjcf(self.spec, self.mjcf)).read_text()
            except (OSError, UnicodeDecodeError):
                self._mjcf_text = None
        self._ctx = foxglove.Context()
        self._enc = ch.FrameEncoder(self.spec.joints, self.spec.name, self.frames, self._mjcf_text)
        for topic in self._enc.topics:
            spec = ch.CHANNELS[topic]
            self._channels[topic] = foxglove.Channel(
                topic, schema=foxglove.Schema(name=spec.schema_name, encoding=spec.schema_encoding,
                                              data=spec.schema_data),
                message_encoding=spec.message_encoding, context=self._ctx)
        try:
            self._server = foxglove.start_server(name=self.server_name, host=self.host, port=self.port,
                                                 context=self._ctx, server_listener=self._listener)
        except Exception as exc:   # the SDK raises its own error types (port in use, bad address)
            raise InputError(f"--foxglove {self.host}:{self.port}: cannot start the Foxglove server: {exc}") from None
        self.port = int(self._server.port)
        self.url = f"ws://{self.host}:{self.port}"
        if self.frames is not None:
            self._enc.robot(time.time_ns())   # built here, before the first frame, not in the worker's first turn
            self._listener.resend.set()

    # ---- inline: the work on the loop's thread, errors counted as the worker counts them -------------------
    def open(self, spec: Any, mjcf: Any = None) -> None:
        if not self.inline:
            return super().open(spec, mjcf)
        self.spec, self.mjcf = spec, mjcf
        self.start()

    def publish(self, event: FrameEvent) -> None:
        if not self.inline:
            return super().publish(event)
        self.published += 1
        self.handle_counted(event)

    def _log(self, messages: list[tuple[str, bytes]], stamp_ns: int) -> None:
        for topic, data in messages:
            self._channels[topic].log(data, log_time=stamp_ns)
            self.messages += 1

    def handle(self, event: FrameEvent) -> None:
        ns, res = int(event.stamp_ns), event.result
        if self._listener.resend.is_set():
            self._listener.resend.clear()
            self._log(self._enc.robot(ns), ns)
        self._log(self._enc.command(res.command, ns), ns)
        hand = event.hands[0] if event.hands else None
        self._log(self._enc.hand(None if hand is None else hand.world_landmarks, res.gesture if res.ok else None,
                                 "" if hand is None else hand.handedness, ns, event.index), ns)

    def stop(self) -> dict[str, Any]:
        if self._server is not None:
            self._server.stop()
            self._server = None
        for channel in self._channels.values():
            channel.close()
        out: dict[str, Any] = {"url": self.url, "messages": self.messages, "clients": len(self._listener.clients),
                               "subscriptions": self._listener.subscriptions, "topics": sorted(self._channels)}
        if self.robot_note:
            out["robot_channels"] = f"no /tf or robot drawing: {self.robot_note}"
        return out
