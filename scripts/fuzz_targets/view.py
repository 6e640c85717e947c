"""Fuzz targets of the live view (issue 22 §1):

* ``view-address``: a ``--view [HOST:]PORT`` value (the file's text) through the parser and the token rule;
* ``view-mcap``, ``view-table``: a recording through ``handsyn view RECORDING --check`` (an MCAP of JointState
  and the person's hand written by ``JointStateRecorder``; a landmark table with world landmarks from tests/fixtures), mutated as bytes;
* ``view-gate``: a fake peer sends the mutated bytes as an HTTP request to a real token gate
  (:class:`handsyn.live.view_proxy.TokenProxy`, every peer held to the token) in front of a small loopback server;
  the gate must then still refuse a request without the token and let one with it through.
"""
from __future__ import annotations

import http.server
import socket
import threading
from pathlib import Path
from typing import Any

_ADDRESSES = ("8080", "127.0.0.1:8080", "[::1]:8081", "0.0.0.0:9000", "localhost:65535", "1")
_REQUESTS = (b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n",
             b"GET /?token=s3cret HTTP/1.1\r\nHost: 127.0.0.1\r\nAccept-Encoding: gzip\r\n\r\n",
             b"GET / HTTP/1.1\r\nHost: x\r\nCookie: handsyn_view_token=s3cret\r\n\r\n",
             b"GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
             b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Protocol: viser-v1\r\n\r\n")


def _address(p: Path) -> Any:
    from handsyn.live.view_address import check_view_bind, parse_view_address

    a = parse_view_address(p.read_bytes().decode("utf-8", "replace"))
    check_view_bind(a, None)
    return a


class _Ok(http.server.BaseHTTPRequestHandler):
    def do_GET(self) -> None:  # noqa: N802
        body = b"ok"
        self.send_response(200)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args: Any) -> None:
        pass


def _get(port: int, path: str) -> int:
    import urllib.error
    import urllib.request

    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=5) as r:
            return int(r.status)
    except urllib.error.HTTPError as exc:
        return int(exc.code)


def _gate(p: Path) -> Any:
    from handsyn.live.view_address import parse_view_address
    from handsyn.live.view_proxy import TokenProxy

    upstream = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Ok)
    threading.Thread(target=upstream.serve_forever, daemon=True).start()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    gate = TokenProxy(parse_view_address(str(port)), ("127.0.0.1", upstream.server_address[1]), "s3cret",
                      trust_loopback=False)
    gate.start()
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=3) as c:
            c.sendall(p.read_bytes())
            c.shutdown(socket.SHUT_WR)
            try:
                while c.recv(65536):
                    pass
            except OSError:      # the gate may hang up on a bad request: that is its answer
                pass
        if _get(port, "/") != 403 or _get(port, "/?token=s3cret") != 200:
            raise RuntimeError("the gate stopped guarding or serving after a bad request")
    finally:
        gate.stop()
        upstream.shutdown()
    return None


def targets(harness: Any, work: Path) -> list:
    seeds = work / "view"
    seeds.mkdir(parents=True, exist_ok=True)
    addrs, reqs = [], []
    for i, text in enumerate(_ADDRESSES):
        f = seeds / f"address{i}.txt"
        f.write_text(text)
        addrs.append(str(f))
    for i, data in enumerate(_REQUESTS):
        f = seeds / f"request{i}.http"
        f.write_bytes(data)
        reqs.append(str(f))
    mcaps = []
    mcap = seeds / "run.mcap"
    if not mcap.exists():
        try:
            import numpy as np

            from handsyn.link import JointStateRecorder
            from handsyn.robots import load_robot

            spec = load_robot("mitra")
            with JointStateRecorder(mcap, frame_id="mitra") as rec:
                for k in range(20):
                    rec.write_ns(spec.joints, spec.lower + 0.5 * (spec.upper - spec.lower) * (1 + np.sin(k / 4)) / 2,
                                 1_700_000_000_000_000_000 + k * 33_333_333)
                    # the person's hand and gesture beside the command, as handsyn run --record writes them
                    rec.write_hand(None if k % 7 == 3 else np.full((21, 3), 0.01 * k), "open_palm", "Right",
                                   frame=k)
        except ImportError:
            pass
    if mcap.exists():
        mcaps.append(str(mcap))
    table = seeds / "hands.csv"
    if not table.exists():
        lines = (harness.FIX / "hand_media_landmarks.csv").read_text().splitlines()
        table.write_text("\n".join(lines[:6]) + "\n")
    tables = [str(table)]
    gen = lambda rng, data, path: harness.text_mutate(rng, data)  # noqa: E731
    return [
        harness.Target("view-address", addrs, lambda p, s: [], gen, ".txt", call=_address),
        *([harness.Target("view-mcap", mcaps, lambda p, s: ["view", str(p), "--check"], gen, ".mcap")]
          if mcaps else []),
        harness.Target("view-table", tables, lambda p, s: ["view", str(p), "--check"], gen, ".csv"),
        harness.Target("view-gate", reqs, lambda p, s: [], gen, ".http", call=_gate),
    ]
