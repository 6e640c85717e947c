"""Cold start of the compiled per-frame kernels (python benchmarks/bench_cold_start.py).

Each case runs in a fresh interpreter and times (wall and CPU of the process) ``import handsyn.runtime`` and
``FramePipeline("mitra", "synergy")`` plus one ``allegro``-free joint pipeline, which compile or load every kernel:

- NumPy path (``HANDSYN_NO_JIT=1``): the baseline, numba never imported;
- first start: an empty numba cache (``NUMBA_CACHE_DIR`` a new temporary folder), everything compiles;
- cached start: the same cache folder again.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

CHILD = r'''
import json, os, resource, time
def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF); return r.ru_utime + r.ru_stime
t0, c0 = time.perf_counter(), cpu()
import handsyn.runtime
t1, c1 = time.perf_counter(), cpu()
from handsyn.runtime import FramePipeline
FramePipeline("mitra", "synergy"); FramePipeline("mitra", "joint")
t2, c2 = time.perf_counter(), cpu()
print(json.dumps({"import_s": t1 - t0, "import_cpu_s": c1 - c0, "pipelines_s": t2 - t1, "pipelines_cpu_s": c2 - c1}))
'''


def run(env: dict[str, str]) -> dict[str, float]:
    r = subprocess.run([sys.executable, "-c", CHILD], env={**os.environ, **env}, capture_output=True, text=True,
                       timeout=900)
    if r.returncode:
        raise SystemExit(r.stderr[-2000:])
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> int:
    print(f"cpus: {os.cpu_count()}  load average {os.getloadavg()[0]:.1f}")
    print(f"{'case':<34} {'import s':>9} {'(CPU)':>7} {'2 pipelines s':>14} {'(CPU)':>7}")
    with tempfile.TemporaryDirectory() as cache:
        cases = [("NumPy path (HANDSYN_NO_JIT=1)", {"HANDSYN_NO_JIT": "1"}),
                 ("first start (empty numba cache)", {"NUMBA_CACHE_DIR": cache}),
                 ("cached start", {"NUMBA_CACHE_DIR": cache}),
                 ("cached start, again", {"NUMBA_CACHE_DIR": cache})]
        for name, env in cases:
            r = run(env)
            print(f"{name:<34} {r['import_s']:9.2f} {r['import_cpu_s']:7.2f} {r['pipelines_s']:14.2f} "
                  f"{r['pipelines_cpu_s']:7.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
