"""Fuzz targets for ``handsyn run --foxglove`` (issue 22 §2):

* ``foxglove-address``: the ``--foxglove [[HOST:]PORT]`` value (:func:`handsyn.live.parse_address`): a valid result
  must be a loopback host and a port in 0..65535, anything else an InputError.
* ``foxglove-client``: a fake peer on a real :class:`handsyn.live.FoxgloveSink` server (robot mitra): the mutated
  case is sent line by line as WebSocket frames (text when it decodes as UTF-8, else binary: the client ops of the
  Foxglove protocol, subscribe / unsubscribe / advertise / client message data / parameters / assets, with bad ids,
  types, sizes and nesting); afterwards the server must still serve a fresh client (``serverInfo``, ``advertise``
  of every channel, the next frame's ``/tf``) and the sink must have counted no error. Seeds need no data.
"""
from __future__ import annotations

import asyncio
import json
import random
import struct
from pathlib import Path
from typing import Any

SEEDS_ADDRESS = ["8765", "127.0.0.1:8765", "localhost:0", "[::1]:9000", ""]
SEED_CLIENT = [
    {"op": "subscribe", "subscriptions": [{"id": 0, "channelId": 1}, {"id": 1, "channelId": 3}]},
    {"op": "unsubscribe", "subscriptionIds": [0]},
    {"op": "advertise", "channels": [{"id": 7, "topic": "/x", "encoding": "json", "schemaName": "X"}]},
    {"op": "unadvertise", "channelIds": [7]},
    {"op": "getParameters", "parameterNames": ["a"], "id": "q"},
    {"op": "setParameters", "parameters": [{"name": "a", "value": 1}]},
    {"op": "subscribeConnectionGraph"},
    {"op": "fetchAsset", "uri": "package://robot/mesh.stl", "requestId": 1},
    {"op": "subscribe", "subscriptions": [{"id": 4294967295, "channelId": 4294967295}]},
]
BAD = [None, -1, 2 ** 64, 1e308, "x", "", [], {}, True, "\ud800", "9" * 5000, [[[[[[[[[[[[0]]]]]]]]]]]]]


def _client_seed() -> bytes:
    lines = [json.dumps(m) for m in SEED_CLIENT]
    binary = (struct.pack("<BI", 1, 7) + b'{"x": 1}').hex()   # client message data on the advertised channel
    return ("\n".join(lines) + "\nhex:" + binary + "\n").encode()


def _json_mutate(rng: random.Random, data: bytes, harness: Any) -> tuple[str, bytes]:
    lines = data.decode("utf-8", "replace").splitlines()
    if not lines or rng.random() < 0.3:
        return harness.text_mutate(rng, data)
    i = rng.randrange(len(lines))
    try:
        msg = json.loads(lines[i])
    except ValueError:
        return harness.text_mutate(rng, data)
    r = rng.random()
    if isinstance(msg, dict) and msg and r < 0.5:
        key = rng.choice(list(msg))
        msg[key] = rng.choice(BAD)
        what = f"value-{key}"
    elif isinstance(msg, dict) and r < 0.7:
        for v in msg.values():
            if isinstance(v, list) and v and isinstance(v[0], dict) and v[0]:
                k = rng.choice(list(v[0]))
                v[0][k] = rng.choice(BAD)
        what = "item-value"
    elif r < 0.8:
        msg = {"op": rng.choice(["subscribe", "advertise", "nope", "", None, 1]), "x": msg}
        what = "op"
    else:
        lines += [lines[i]] * rng.randint(2, 200)   # a burst of the same op
        what = "burst"
    lines[i] = json.dumps(msg)
    return what, "\n".join(lines).encode()


def _address_call(case: Path) -> Any:
    from handsyn.link.auth import is_loopback_host
    from handsyn.live import parse_address

    text = case.read_bytes().decode("utf-8", "replace")
    host, port = parse_address(text)         # an InputError is the clean answer
    if not (isinstance(port, int) and 0 <= port <= 65535 and is_loopback_host(host)):
        raise RuntimeError(f"parse_address({text!r}) accepted {host!r}:{port!r}")
    return host, port


async def _peer(url: str, raw: bytes) -> None:
    import websockets

    try:
        async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None, open_timeout=5) as ws:
            for line in raw.split(b"\n"):
                if line.startswith(b"hex:"):
                    try:
                        await ws.send(bytes.fromhex(line[4:].decode("ascii", "replace")))
                    except ValueError:
                        await ws.send(line)
                    continue
                try:
                    await ws.send(line.decode("utf-8"))
                except UnicodeDecodeError:
                    await ws.send(line)
            try:
                while True:
                    await asyncio.wait_for(ws.recv(), 0.2)
            except (asyncio.TimeoutError, websockets.ConnectionClosed):
                pass
    except (websockets.ConnectionClosed, websockets.InvalidHandshake, OSError):
        pass      # the server may close a misbehaving client; what matters is the next one


async def _probe(url: str, sink: Any, event: Any, n_channels: int) -> None:
    import websockets

    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None, open_timeout=5) as ws:
        ops, channels = [], {}
        while "advertise" not in ops or len(channels) < n_channels:
            msg = json.loads(await asyncio.wait_for(ws.recv(), 5))
            ops.append(msg["op"])
            for c in msg.get("channels", []):
                channels[c["id"]] = c["topic"]
        tf = next(i for i, t in channels.items() if t == "/tf")
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": tf}]}))
        await asyncio.sleep(0.2)
        sink.publish(event)
        while True:
            raw = await asyncio.wait_for(ws.recv(), 5)
            if isinstance(raw, bytes) and raw[0] == 1 and struct.unpack_from("<I", raw, 1)[0] == 1:
                return


def _client_call(case: Path) -> Any:
    import numpy as np

    from handsyn.link.channels import CHANNELS
    from handsyn.live import FoxgloveSink
    from handsyn.robots import load_robot
    from handsyn.runtime.pipeline import FrameResult
    from handsyn.runtime.sinks import FrameEvent

    spec = load_robot("mitra")
    sink = FoxgloveSink(port=0)
    sink.open(spec)
    try:
        asyncio.run(_peer(sink.url, case.read_bytes()))
        event = FrameEvent(0, None, [], FrameResult(np.zeros(spec.n_joints), None, None, False), 10**18)  # type: ignore[arg-type]
        asyncio.run(_probe(sink.url, sink, event, len(CHANNELS)))
    finally:
        rep = sink.close()
    if rep["errors"]:
        raise RuntimeError(f"the sink failed after the mutated client: {rep.get('first_error')}")
    return rep


def targets(harness: Any, work: Path) -> list:
    seeds = work / "foxglove"
    seeds.mkdir(parents=True, exist_ok=True)
    addr = []
    for i, text in enumerate(SEEDS_ADDRESS):
        p = seeds / f"address{i}.txt"
        if not p.exists():
            p.write_text(text)
        addr.append(str(p))
    client = seeds / "client_ops.txt"
    if not client.exists():
        client.write_bytes(_client_seed())
    none = lambda p, s: []  # noqa: E731  (call targets have no argv)
    return [
        harness.Target("foxglove-address", addr, none, lambda rng, data, path: harness.text_mutate(rng, data),
                       ".txt", call=_address_call),
        harness.Target("foxglove-client", [str(client)], none,
                       lambda rng, data, path: _json_mutate(rng, data, harness), ".txt", call=_client_call),
    ]
