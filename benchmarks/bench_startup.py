"""Start-up a user waits for: every ``handsyn ... --help``, and the first command of ``handsyn run``.

Two parts, each in fresh interpreters, this tree beside a baseline tree in the same run (interleaved, so a load
change hits both alike; the machine this ran on is shared, so only the side-by-side numbers compare):

``help``
    ``python -m handsyn WORDS --help`` for every command and sub-command the full parser knows (found by walking
    it), median wall seconds of ``--runs`` processes each. ``--baseline-src DIR`` adds a column for another
    checkout's ``src`` (``git archive COMMIT src | tar -x -C /tmp/base`` then ``--baseline-src /tmp/base/src``).
``first``
    Seconds from launching ``handsyn run --source VIDEO --max-frames N --json`` (in a child interpreter that calls
    :func:`handsyn.cli.main.main`) to its first robot command (a frame with a hand mapped, through the safety
    filter and sent): a wrapper around the loop's ``_send`` notes the moment on the system-wide monotonic clock,
    which the parent read before launching (the same probe works on an older tree, whose report has no
    ``startup``). Cases: an empty numba cache
    (``NUMBA_CACHE_DIR`` a new temporary folder), the same cache again (warm), and ``HANDSYN_NO_JIT=1``.

    python benchmarks/bench_startup.py help [--runs 5] [--baseline-src DIR] [--importtime "predict"]
``latency``
    Capture -> command per frame (median, p99, max; ``report["capture_to_command_ms"]``) of ``handsyn run --json``
    on the bundled video read as fast as it decodes, and played as a camera delivers it (``--realtime
    --drop-stale``: frames handed over at 30 fps, stale ones dropped), with frames/s and frames dropped; then the
    same two through :func:`~handsyn.runtime.run_loop` with ``compile_in_background=False`` (every kernel compiled
    or loaded before the first frame, as before the background build), whose per-frame numbers have no warm-up.

    python benchmarks/bench_startup.py first [--baseline-src DIR] [--runs 1]
    python benchmarks/bench_startup.py latency [--frames 621] [--mapping default]
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time

WALK = r'''
import argparse, json
from handsyn.cli.main import build_parser
def walk(p, words):
    out = [words]
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sp in a.choices.items():
                out += walk(sp, words + [name])
    return out
print(json.dumps(walk(build_parser(), [])))
'''

FIRST = r'''
import contextlib, io, json, sys, time
import handsyn.runtime.loop as loop
first = []
send = loop._send
def probe(res, *args, **kwargs):   # the moment the loop sends (and records) a frame's command
    out = send(res, *args, **kwargs)
    if res.ok and not first:
        first.append(time.monotonic())
    return out
loop._send = probe
from handsyn.cli.main import main
with contextlib.redirect_stdout(io.StringIO()) as text:
    rc = main(["run", "--source", sys.argv[1], "--max-frames", sys.argv[2], "--json", "-q"])
report = json.loads(text.getvalue())
print(json.dumps({"rc": rc, "first_command": first[0] if first else None, "frames": report["frames"],
                  "startup": report.get("startup"), "compiled": report.get("compiled_kernels")}))
'''


def _env(src: str | None, **extra: str) -> dict[str, str]:
    env = {**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1"), **extra}
    if src is not None:
        env["PYTHONPATH"] = src
    return env


def _wall(cmd: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, env=env)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise SystemExit(f"{shlex.join(cmd)} failed:\n{out.stderr.decode()[-2000:]}")
    return wall


def _trees(args: argparse.Namespace) -> dict[str, str | None]:
    trees: dict[str, str | None] = {}
    if args.baseline_src:
        src = os.path.abspath(args.baseline_src)
        if not os.path.isfile(os.path.join(src, "handsyn", "__init__.py")):
            raise SystemExit(f"--baseline-src {src}: no handsyn/__init__.py there (give a checkout's src folder)")
        trees["baseline"] = src
    trees["this tree"] = os.environ.get("PYTHONPATH") or None
    return trees


def bench_help(args: argparse.Namespace) -> int:
    trees = _trees(args)
    walked = subprocess.run([sys.executable, "-c", WALK], capture_output=True, text=True,
                            env=_env(trees["this tree"]), check=True)
    commands = [tuple(w) for w in json.loads(walked.stdout)]
    if args.only:
        commands = [c for c in commands if " ".join(c).startswith(args.only)]
    load0 = os.getloadavg()[0]
    times: dict[tuple[str, tuple[str, ...]], list[float]] = {}
    for _ in range(args.runs):
        for words in commands:
            for name, src in trees.items():
                times.setdefault((name, words), []).append(
                    _wall([sys.executable, "-m", "handsyn", *words, "--help"], _env(src)))
    print(f"load average {load0:.1f} before, {os.getloadavg()[0]:.1f} after ({os.cpu_count()} cores); "
          f"{args.runs} runs each, interleaved; median wall s per process")
    names = list(trees)
    print(f"{'command':<36}" + "".join(f"{n:>12}" for n in names))
    worst = 0.0
    for words in commands:
        med = {n: statistics.median(times[(n, words)]) for n in names}
        worst = max(worst, med["this tree"])
        print(f"{' '.join(['handsyn', *words, '--help']):<36}" + "".join(f"{med[n]:12.2f}" for n in names))
    print(f"slowest --help of this tree: {worst:.2f} s")
    for case in args.importtime or ():
        words = shlex.split(case)
        out = subprocess.run([sys.executable, "-X", "importtime", "-m", "handsyn", *words, "--help"],
                             capture_output=True, text=True, env=_env(trees["this tree"]))
        rows = [r.split("|") for r in out.stderr.splitlines() if r.startswith("import time:") and "|" in r]
        rows = [(int(c), name.rstrip()) for _, c, name in
                ((r[0], r[1].strip(), r[2]) for r in rows) if c.isdigit()]
        print(f"\npython -X importtime -m handsyn {case} --help: the 8 largest cumulative imports (us)")
        for cum, name in sorted(rows, reverse=True)[:8]:
            print(f"{cum:>10}  {name}")
    return 0


def bench_first(args: argparse.Namespace) -> int:
    trees = _trees(args)
    video = args.source
    if video is None:
        probe = subprocess.run([sys.executable, "-c", "import handsyn.demo as d; "
                                "print(d.media_path('human_hand_video.mp4'))"], capture_output=True, text=True,
                               env=_env(trees["this tree"]), check=True)
        video = probe.stdout.strip()
    print(f"cpus {os.cpu_count()}, load average {os.getloadavg()[0]:.1f}; source {video}, {args.frames} frames; "
          "seconds from launch to the first command (and to the end of the process)")
    print(f"{'tree':<10} {'case':<22} {'first command s':>16} {'(report)':>9} {'process s':>10} {'compiled at':>12}")
    for _ in range(args.runs):
        caches = {name: tempfile.mkdtemp(prefix="handsyn-numba-") for name in trees}
        for case in ("empty numba cache", "warm numba cache", "HANDSYN_NO_JIT=1"):
            for name, src in trees.items():
                extra = {"HANDSYN_NO_JIT": "1"} if case.startswith("HANDSYN") else {"NUMBA_CACHE_DIR": caches[name]}
                t0 = time.monotonic()
                out = subprocess.run([sys.executable, "-c", FIRST, video, str(args.frames)], capture_output=True,
                                     text=True, env=_env(src, **extra), timeout=900)
                t_end = time.monotonic() - t0
                if out.returncode:
                    raise SystemExit(out.stderr[-3000:])
                got = json.loads(out.stdout.strip().splitlines()[-1])
                first = got["first_command"] - t0 if got["first_command"] is not None else float("nan")
                comp = got.get("compiled") or {}
                sw = "-" if comp.get("switched_at_frame") is None else f"frame {comp['switched_at_frame']}"
                rep = (got.get("startup") or {}).get("first_command_s")
                rep_s = "-" if rep is None else f"{rep:.2f}"
                print(f"{name:<10} {case:<22} {first:16.2f} {rep_s:>9} {t_end:10.2f} {sw:>12}", flush=True)
    return 0


COMPILED_FIRST = r'''
import json, sys
from handsyn.runtime import LoopConfig, run_loop
paced = sys.argv[4] == "1"
report = run_loop(LoopConfig(source=sys.argv[1], max_frames=int(sys.argv[2]), mapping=sys.argv[3], realtime=paced,
                             drop_frames=True if paced else None, compile_in_background=False))
print(json.dumps({k: v for k, v in report.items() if not k.endswith("_table")}))
'''


def bench_latency(args: argparse.Namespace) -> int:
    src = os.environ.get("PYTHONPATH") or None
    video = args.source or subprocess.run(
        [sys.executable, "-c", "import handsyn.demo as d; print(d.media_path('human_hand_video.mp4'))"],
        capture_output=True, text=True, env=_env(src), check=True).stdout.strip()
    print(f"cpus {os.cpu_count()}, load average {os.getloadavg()[0]:.1f}; handsyn run --source {video} "
          f"--max-frames {args.frames} --mapping {args.mapping} --json")
    print(f"{'source':<40} {'frames':>6} {'dropped':>7} {'fps':>6} {'median ms':>10} {'p99 ms':>8} {'max ms':>8} "
          f"{'landmarks median':>17} {'compiled at':>12}")
    cases = [("file (read as fast as it decodes)", []),
             ("camera-like (--realtime --drop-stale)", ["--realtime", "--drop-stale"]),
             ("file, compiled before the first frame", None),
             ("camera-like, compiled before the first", ["--realtime", "--drop-stale"])]
    for k, (name, extra) in enumerate(cases):
        if k < 2:
            cmd = [sys.executable, "-m", "handsyn", "run", "--source", video, "--max-frames", str(args.frames),
                   "--mapping", args.mapping, "--json", "-q", *extra]
        else:   # the loop as it ran before the background build: every kernel compiled / loaded first
            cmd = [sys.executable, "-c", COMPILED_FIRST, video, str(args.frames), args.mapping,
                   "1" if extra else "0"]
        out = subprocess.run(cmd, capture_output=True, text=True, env=_env(src), timeout=1800)
        if out.returncode:
            raise SystemExit(out.stderr[-3000:])
        r = json.loads(out.stdout)
        e = r["capture_to_command_ms"]
        sw = r["compiled_kernels"]["switched_at_frame"]
        print(f"{name:<40} {r['frames']:>6} {r['dropped']:>7} {r['fps']:6.1f} {e['median_ms']:10.1f} "
              f"{e['p99_ms']:8.1f} {e['max_ms']:8.1f} {r['latency']['landmarks']['median_ms']:14.1f} ms "
              f"{'-' if sw is None else 'frame ' + str(sw):>12}", flush=True)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="part", required=True)
    h = sub.add_parser("help", help="every --help")
    h.add_argument("--runs", type=int, default=5)
    h.add_argument("--only", metavar="PREFIX", help="only the commands starting with these words")
    h.add_argument("--importtime", action="append", metavar="WORDS",
                   help="also print python -X importtime's largest imports of `handsyn WORDS --help`")
    f = sub.add_parser("first", help="time to the first command of a run")
    f.add_argument("--runs", type=int, default=1)
    f.add_argument("--frames", type=int, default=60, help="frames per run (default 60)")
    f.add_argument("--source", help="video (default: the bundled human_hand_video.mp4)")
    for p in (h, f):
        p.add_argument("--baseline-src", metavar="DIR", help="also time another checkout's src folder")
    lat = sub.add_parser("latency", help="capture -> command on a file and a camera-like source")
    lat.add_argument("--frames", type=int, default=621, help="frames per run (default 621: the whole video)")
    lat.add_argument("--mapping", default="default")
    lat.add_argument("--source", help="video (default: the bundled human_hand_video.mp4)")
    args = ap.parse_args()
    return {"help": bench_help, "first": bench_first, "latency": bench_latency}[args.part](args)


if __name__ == "__main__":
    sys.exit(main())
