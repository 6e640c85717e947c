"""Start-up of the ``handsyn`` command: fresh processes, wall clock and CPU, medians.

Each row runs ``python -m handsyn ARGS`` in a new interpreter, with this tree's ``handsyn`` (whatever ``import
handsyn`` finds: set ``PYTHONPATH=src`` to time a checkout). Two baselines, in the same run and interleaved with it
so load changes hit all alike:

* ``all modules``: what every command paid before the command registry, building the full parser (every command
  module imported) before the same ARGS;
* ``--baseline-src DIR`` (optional): the same ``python -m handsyn ARGS`` with ``PYTHONPATH=DIR``, the ``src`` folder
  of another checkout, e.g. the commit before a change: ``git archive COMMIT src | tar -x -C /tmp/base`` then
  ``--baseline-src /tmp/base/src``.

CPU is the child's user + system time (``resource.getrusage``); on a loaded machine it varies less than the wall
clock. The load average is printed before and after.

    python benchmarks/bench_cli_startup.py [--runs 7] [--baseline-src DIR] [--case "robots list" --case=--help]
"""
from __future__ import annotations

import argparse
import os
import resource
import shlex
import statistics
import subprocess
import sys
import time

CASES = (("--help",), ("robots", "list"), ("robots", "show", "mitra"), ("robots", "serve", "--help"),
         ("predict", "--help"))
# the baseline: every command module imported before parsing, as handsyn.cli.main.main did before the registry
FULL = ("import sys; from handsyn.cli.main import build_parser; p = build_parser(); "
        "from handsyn.cli.main import main; sys.exit(main(sys.argv[1:]))")


def _run(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """(wall s, CPU s) of one child process; a failing command stops the benchmark with its stderr."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{out.stderr.decode()[-2000:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--baseline-src", metavar="DIR",
                    help="also time `python -m handsyn` with PYTHONPATH=DIR (another checkout's src folder)")
    ap.add_argument("--case", action="append", metavar="ARGS",
                    help="a command line to time, one quoted string, repeatable; write --case=--help for an "
                         "option (default: " + "; ".join(" ".join(c) for c in CASES) + ")")
    ap.add_argument("--no-full", action="store_true", help="skip the all-modules baseline (the slowest column)")
    args = ap.parse_args()
    cases = [tuple(shlex.split(c)) for c in args.case] if args.case else list(CASES)
    variants: dict[str, tuple[list[str], dict[str, str] | None]] = {
        "this tree": ([sys.executable, "-m", "handsyn"], None)}
    if args.baseline_src:
        src = os.path.abspath(args.baseline_src)
        if not os.path.isfile(os.path.join(src, "handsyn", "__init__.py")):
            raise SystemExit(f"--baseline-src {src}: no handsyn/__init__.py there (give a checkout's src folder)")
        variants["baseline tree"] = ([sys.executable, "-m", "handsyn"], {**os.environ, "PYTHONPATH": src})
    if not args.no_full:
        variants["all modules"] = ([sys.executable, "-c", FULL], None)
    load0 = os.getloadavg()
    times: dict[tuple[str, tuple[str, ...]], list[tuple[float, float]]] = {}
    for _ in range(args.runs):
        for case in cases:
            for name, (cmd, env) in variants.items():
                times.setdefault((name, case), []).append(_run([*cmd, *case], env))
    load1 = os.getloadavg()
    print(f"load average {load0[0]:.1f} before, {load1[0]:.1f} after ({os.cpu_count()} cores); {args.runs} runs "
          f"each, interleaved; medians, wall s (CPU s) per process")
    names = list(variants)[::-1]  # baselines first, this tree last
    header = f"{'command':<30}" + "".join(f"{n:>18}" for n in names)
    ref = "baseline tree" if "baseline tree" in variants else "all modules" if "all modules" in variants else None
    print(header + (f" {'speed-up vs ' + ref:>24}" if ref else ""))
    for case in cases:
        cells, walls = [], {}
        for n in names:
            rows = times[(n, case)]
            walls[n] = statistics.median(w for w, _ in rows)
            cells.append(f"{walls[n]:8.2f} ({statistics.median(c for _, c in rows):5.2f})")
        line = f"{'handsyn ' + ' '.join(case):<30}" + "".join(f"{c:>18}" for c in cells)
        if ref:
            line += f" {walls[ref] / walls['this tree']:23.1f}x"
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
