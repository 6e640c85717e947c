"""Benchmark of the command-link decoder (``handsyn.link.decode``): what strictness costs per line.

In one run, on the same lines: the baseline ``json.loads`` (what the decoder did before: UTF-8 + JSON, NaN
refused, no depth, number-range, duplicate-key or surrogate checks) and the strict ``decode``. Lines: real
messages (a Mitra and an Allegro joint command as lists, a Mitra command as an object, a task command) and
hostile ones up to the 64 KiB limit (brackets inside a string, 30,000-deep nesting, 5,000 numbers, escapes).
A hostile line the baseline cannot parse (RecursionError) is shown as such.

Prints the best-of-N time per line in microseconds and the ratio strict / baseline.
Run: ``python benchmarks/bench_link_decode.py [--repeats N]``.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np


def _best_us(fn, line: bytes, repeats: int, number: int) -> float | str:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        try:
            for _ in range(number):
                fn(line)
        except RecursionError:
            return "RecursionError"
        except Exception:  # the strict decoder refuses hostile lines: that is the time measured
            pass
        best = min(best, (time.perf_counter() - t0) / number)
    return best * 1e6


def _strict(line: bytes) -> None:
    from handsyn.link import ProtocolError, decode
    try:
        decode(line)
    except ProtocolError:
        pass


def _baseline(line: bytes) -> None:
    def refuse(name: str) -> float:
        raise ValueError(name)
    try:
        json.loads(line.decode("utf-8"), parse_constant=refuse)
    except ValueError:
        pass


def main() -> None:
    from handsyn.link import encode, joint_command, task_command

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="timing repeats (best is kept)")
    args = ap.parse_args()
    names = ["thumb", "index", "middle", "ring", "pinky"]
    lines = {
        "mitra joint_command (list)": encode(joint_command(12, "mitra", np.linspace(0.1, 1.2, 5), t=1765600000.03)),
        "allegro joint_command (list)": encode(joint_command(12, "allegro", np.linspace(0, 1, 16), t=1765600000.03)),
        "mitra joint_command (object)": encode(joint_command(12, "mitra", np.linspace(0.1, 1.2, 5),
                                                             t=1765600000.03, names=names)),
        "task_command": encode(task_command(13, "next", 0.93, t=1765600000.1)),
        "60k '[' inside a string": b'{"v":1,"type":"hello","seq":0,"t":0,"client":"' + b"[" * 60000 + b'"}',
        "30k-deep nesting (64 KiB)": b'{"x":' + b"[" * 32000 + b"]" * 32000 + b"}",
        "5000 numbers in a list": b'{"positions":[' + b",".join([b"0.123456789"] * 5000) + b"]}",
        "escaped quotes + brackets": b'{"a":[' + b'"\\"[",' * 8000 + b'"x"]}',
    }
    print(f"{'line':<32} {'bytes':>7} {'json.loads us':>14} {'decode us':>10} {'ratio':>6}")
    for name, line in lines.items():
        number = 2000 if len(line) < 1000 else 20
        base = _best_us(_baseline, line, args.repeats, number)
        strict = _best_us(_strict, line, args.repeats, number)
        b = f"{base:14.1f}" if isinstance(base, float) else f"{base:>14}"
        ratio = f"{strict / base:6.2f}" if isinstance(base, float) else f"{'-':>6}"
        print(f"{name:<32} {len(line):>7} {b} {strict:10.1f} {ratio}")


if __name__ == "__main__":
    main()
