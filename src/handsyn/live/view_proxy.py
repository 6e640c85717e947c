"""The token gate of a view reachable off this machine: a small HTTP + WebSocket relay in front of viser.

viser itself has no access control, so a view bound to a non-loopback host runs viser on 127.0.0.1 (an ephemeral
port) and this relay on the host asked for. Every request from off loopback must carry the token, in the URL
(``/?token=TOKEN``; the reply sets a cookie) or in that cookie (the page's WebSocket and later loads); others get
403. Requests are relayed unchanged, WebSocket messages both ways as they come.
"""
from __future__ import annotations

import asyncio
import http
import threading
from typing import Any
from urllib.parse import quote

from handsyn.errors import InputError
from handsyn.live.view_address import TOKEN_COOKIE, ViewAddress, request_allowed

__all__ = ["TokenProxy"]

_MAX_MESSAGE = 50 * 1024 * 1024   # as viser's own server allows
_FORBIDDEN = ("handsyn view: this view needs its token: open http://HOST:PORT/?token=TOKEN "
              "(the run's --view-token or $HANDSYN_VIEW_TOKEN)\n")


class TokenProxy:
    """Listen on ``address`` and relay allowed requests to viser at ``upstream`` (host, port).

    Attributes
    ----------
    forbidden : int
        Requests refused for a missing or wrong token.
    """

    def __init__(self, address: ViewAddress, upstream: tuple[str, int], token: str,
                 trust_loopback: bool = True) -> None:
        if not token:
            raise InputError("view: the token gate needs a token")
        self.address, self.upstream, self.token = address, upstream, token
        self.trust_loopback = trust_loopback
        self.forbidden = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="handsyn-view-gate", daemon=True)
        self._thread.start()
        self._ready.wait(10.0)
        if self._error is not None:
            a = self.address
            raise InputError(f"--view {a.host}:{a.port}: cannot listen there: {self._error}") from None

    def stop(self) -> None:
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def _run(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._main())
        except BaseException as exc:   # a bind failure: start() reports it
            self._error = exc
            self._ready.set()
        finally:
            loop.close()

    async def _main(self) -> None:
        from websockets.asyncio.server import serve

        self._stop = asyncio.Event()
        async with serve(self._relay_ws, self.address.host, self.address.port, process_request=self._gate,
                         max_size=_MAX_MESSAGE, compression=None,
                         select_subprotocol=lambda _c, offered: next(
                             (p for p in offered if p.startswith("viser-v")), None)):
            self._ready.set()
            await self._stop.wait()

    async def _gate(self, connection: Any, request: Any) -> Any:
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        peer = connection.remote_address[0] if connection.remote_address else None
        ok, from_url = request_allowed(self.token, peer, request.path, request.headers.get("Cookie"),
                                       self.trust_loopback)
        if not ok:
            self.forbidden += 1
            return connection.respond(http.HTTPStatus.FORBIDDEN, _FORBIDDEN)
        if request.headers.get("Upgrade", "").lower() == "websocket":
            return None                       # the handshake goes on; _relay_ws takes the connection
        status, reason, headers, body = await self._fetch(request)
        out = Headers(headers)
        if from_url:
            out["Set-Cookie"] = f"{TOKEN_COOKIE}={quote(self.token, safe='')}; Path=/; HttpOnly; SameSite=Strict"
        return Response(status, reason, out, body)

    async def _fetch(self, request: Any) -> tuple[int, str, list[tuple[str, str]], bytes]:
        """Relay one plain HTTP GET to viser; returns its status, reason, headers and body."""
        host, port = self.upstream
        reader, writer = await asyncio.open_connection(host, port)
        try:
            enc = request.headers.get("Accept-Encoding", "identity")
            writer.write(f"GET {request.path} HTTP/1.1\r\nHost: {host}:{port}\r\nAccept-Encoding: {enc}\r\n"
                         f"Connection: close\r\n\r\n".encode("latin-1"))
            await writer.drain()
            head = await reader.readuntil(b"\r\n\r\n")
            lines = head.decode("latin-1").split("\r\n")
            _, code, *reason = lines[0].split(" ", 2)
            headers = [(k.strip(), v.strip()) for k, _, v in (ln.partition(":") for ln in lines[1:] if ln)]
            length = next((int(v) for k, v in headers if k.lower() == "content-length"), None)
            body = await (reader.readexactly(length) if length is not None else reader.read())
            keep = [(k, v) for k, v in headers if k.lower() not in ("connection", "transfer-encoding")]
            return int(code), reason[0] if reason else "", keep, body
        finally:
            writer.close()

    async def _relay_ws(self, client: Any) -> None:
        from websockets.asyncio.client import connect

        host, port = self.upstream
        protocols = [client.subprotocol] if client.subprotocol else None
        async with connect(f"ws://{host}:{port}", subprotocols=protocols, max_size=_MAX_MESSAGE,
                           compression=None, open_timeout=10) as up:
            async def pump(src: Any, dst: Any) -> None:
                async for message in src:
                    await dst.send(message)

            tasks = [asyncio.ensure_future(pump(client, up)), asyncio.ensure_future(pump(up, client))]
            done, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            for t in pending:
                t.cancel()
            for t in done:
                if t.exception() is not None and not _closed(t.exception()):
                    raise t.exception()  # type: ignore[misc]


def _closed(exc: BaseException | None) -> bool:
    from websockets.exceptions import ConnectionClosed

    return isinstance(exc, ConnectionClosed)
