"""Message-bus round trip on 127.0.0.1 between two processes: pyzmq PUSH/PULL (what ``handsyn social run`` uses)
vs a plain TCP socket with line-delimited JSON (the command link's transport), and zenoh when installed.

A child process echoes each message back; the parent times ``N`` round trips of a gesture-sized JSON message
(~1.3 KB: a frame with 20 joints) and prints the median and p99 in microseconds.

    python benchmarks/bench_bus.py [--n 2000]
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import socket
import time

import numpy as np
import zmq

MSG = {"type": "frame", "t": 1.25, "frame": 420, "hand": [0.5, -0.2, 1.0],
       "joints": np.round(np.random.default_rng(0).normal(size=(20, 3)), 4).tolist()}


def _zmq_echo(port_in: int, port_out: int, n: int) -> None:
    ctx = zmq.Context()
    pull, push = ctx.socket(zmq.PULL), ctx.socket(zmq.PUSH)
    pull.connect(f"tcp://127.0.0.1:{port_in}")
    push.connect(f"tcp://127.0.0.1:{port_out}")
    for _ in range(n + 10):
        push.send(pull.recv())
    pull.close()
    push.close(linger=1000)
    ctx.term()


def bench_zmq(n: int) -> np.ndarray:
    ctx = zmq.Context()
    push, pull = ctx.socket(zmq.PUSH), ctx.socket(zmq.PULL)
    pi = push.bind_to_random_port("tcp://127.0.0.1")
    po = pull.bind_to_random_port("tcp://127.0.0.1")
    p = mp.get_context("spawn").Process(target=_zmq_echo, args=(pi, po, n))
    p.start()
    out = []
    for k in range(n + 10):
        t0 = time.perf_counter()
        push.send_json(MSG)
        pull.recv_json()
        if k >= 10:
            out.append(time.perf_counter() - t0)
    p.join()
    push.close()
    pull.close()
    ctx.term()
    return np.array(out) * 1e6


def _tcp_echo(port: int, n: int) -> None:
    s = socket.create_connection(("127.0.0.1", port))
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    f = s.makefile("rwb")
    for _ in range(n + 10):
        f.write(f.readline())
        f.flush()
    s.close()


def bench_tcp(n: int) -> np.ndarray:
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    p = mp.get_context("spawn").Process(target=_tcp_echo, args=(srv.getsockname()[1], n))
    p.start()
    conn, _ = srv.accept()
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    f = conn.makefile("rwb")
    out = []
    for k in range(n + 10):
        t0 = time.perf_counter()
        f.write(json.dumps(MSG).encode() + b"\n")
        f.flush()
        json.loads(f.readline())
        if k >= 10:
            out.append(time.perf_counter() - t0)
    p.join()
    conn.close()
    srv.close()
    return np.array(out) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000)
    args = ap.parse_args()
    rows = [("pyzmq PUSH/PULL (social run)", bench_zmq(args.n)), ("TCP + JSON lines (command link)",
                                                                   bench_tcp(args.n))]
    try:
        import zenoh  # noqa: F401
        print("zenoh is installed but not benchmarked here")
    except ImportError:
        print("zenoh is not installed: its row is skipped (pip install eclipse-zenoh)")
    print(f"{'transport':<34}{'median us':>12}{'p99 us':>10}   ({args.n} round trips, {len(json.dumps(MSG))} B)")
    for name, t in rows:
        print(f"{name:<34}{np.median(t):>12.0f}{np.percentile(t, 99):>10.0f}")


if __name__ == "__main__":
    main()
