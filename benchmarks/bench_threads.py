"""Training time with the BLAS thread pools left alone vs one BLAS thread, in one run.

    python benchmarks/bench_threads.py [--repeat 1]

Runs the same CLI commands twice each in fresh processes: with ``HANDSYN_BLAS_THREADS=0`` (the pools as the
library's default chose: one thread per core) and with handsyn's default (one BLAS thread while fitting, see
``handsyn.blas_threads``). ``OPENBLAS_NUM_THREADS`` / ``OMP_NUM_THREADS`` / ``MKL_NUM_THREADS`` are removed from the
children's environment so the "left alone" case really is the library default. Wall-clock seconds.

Needs ../shared/data (or $HANDSYN_SHARED_DATA): shrec17 and asl_letters.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("HANDSYN_SHARED_DATA", ROOT.parent / "shared" / "data"))


def run(cmd: list[str], threads: str) -> float:
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    env["HANDSYN_BLAS_THREADS"] = threads
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "handsyn", *cmd], env=env, capture_output=True, text=True)
    if r.returncode:
        raise SystemExit(f"{' '.join(cmd)} failed: {r.stderr.strip()[-500:]}")
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    print(f"cpus: {os.cpu_count()}  load average {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory() as tmp:
        jobs = {
            "train dynamic (shrec17, temporal-ensemble)":
                ["train", "dynamic", "--data", str(SHARED / "shrec17"), "--format", "shrec17", "-o", f"{tmp}/d.zip"],
            "train static (asl_letters, mlp, --no-holdout)":
                ["train", "static", "--data", str(SHARED / "asl_letters" / "asl_letters.csv"), "--no-holdout",
                 "-o", f"{tmp}/s.zip"],
        }
        print(f"{'command':<48} {'pools as they are s':>20} {'1 BLAS thread s':>16} {'speed-up':>9}")
        for name, cmd in jobs.items():
            free, one = [], []
            for _ in range(args.repeat):  # interleaved so load changes hit both alike
                free.append(run(cmd, "0"))
                one.append(run(cmd, ""))
            a, b = sorted(free)[len(free) // 2], sorted(one)[len(one) // 2]
            print(f"{name:<48} {a:20.1f} {b:16.1f} {a / b:8.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
