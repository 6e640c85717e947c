"""Start-up of the ``handsyn`` command: fresh processes, wall clock, medians (python benchmarks/bench_cli_startup.py).

Each row runs ``python -m handsyn ARGS`` in a new interpreter; the baseline, in the same run, is what every
command paid before the command registry: building the full parser, which imports every command module
(``build_parser()`` then the same ARGS). Runs are interleaved so load changes hit both alike.

    python benchmarks/bench_cli_startup.py [--runs 7]
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

CASES = (("--help",), ("robots", "list"))
# the baseline: every command module imported before parsing, as handsyn.cli.main.main did before the registry
FULL = ("import sys; from handsyn.cli.main import build_parser; p = build_parser(); "
        "from handsyn.cli.main import main; sys.exit(main(sys.argv[1:]))")


def _run(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True)
    seconds = time.perf_counter() - t0
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{out.stderr.decode()[-2000:]}")
    return seconds


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    args = ap.parse_args()
    times: dict[tuple[str, tuple[str, ...]], list[float]] = {}
    for _ in range(args.runs):
        for case in CASES:
            times.setdefault(("registry", case), []).append(_run([sys.executable, "-m", "handsyn", *case]))
            times.setdefault(("full", case), []).append(_run([sys.executable, "-c", FULL, *case]))
    print(f"load average {os.getloadavg()[0]:.1f}; {args.runs} runs each, interleaved; wall clock per process")
    print(f"{'command':<22} {'all modules (baseline)':>23} {'registry':>10} {'speed-up':>9}")
    for case in CASES:
        full, reg = statistics.median(times[("full", case)]), statistics.median(times[("registry", case)])
        print(f"{'handsyn ' + ' '.join(case):<22} {full:21.2f} s {reg:8.2f} s {full / reg:8.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
