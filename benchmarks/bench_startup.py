"""Start-up a user waits for: every ``handsyn ... --help``, and the first command of ``handsyn run``.

Two parts, each in fresh interpreters, this tree beside a baseline tree in the same run (interleaved, so a load
change hits both alike; the machine this ran on is shared, so only the side-by-side numbers compare):

``help``
    ``python -m handsyn WORDS --help`` for every command and sub-command the full parser knows (found by walking
    it), median wall seconds of ``--runs`` processes each. ``--baseline-src DIR`` adds a column for another
    checkout's ``src`` (``git archive COMMIT src | tar -x -C /tmp/base`` then ``--baseline-src /tmp/base/src``).
``first``
    Seconds from launching a process to its first robot command (a frame with a hand mapped and through the
    safety filter), as ``handsyn run --source VIDEO`` does it (the recogniser built first, then
    :func:`handsyn.runtime.run_loop`); a :class:`~handsyn.runtime.sinks.FrameSink` notes the moment on the
    system-wide monotonic clock, which the parent started before launching. Cases: an empty numba cache
    (``NUMBA_CACHE_DIR`` a new temporary folder), the same cache again (warm), and ``HANDSYN_NO_JIT=1``.

    python benchmarks/bench_startup.py help [--runs 5] [--baseline-src DIR] [--importtime "predict"]
    python benchmarks/bench_startup.py first [--baseline-src DIR] [--runs 1]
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
import json, sys, time
from handsyn.gestures.choice import gesture_recognizer
from handsyn.runtime import LoopConfig, run_loop
class First:
    name = "first"
    def __init__(self):
        self.t = self.frame = None
    def open(self, spec, mjcf=None):
        pass
    def publish(self, event):
        if self.t is None and event.result.ok:
            self.t, self.frame = time.monotonic(), event.index
    def close(self):
        return {}
sink = First()
gestures = gesture_recognizer("common")
report = run_loop(LoopConfig(source=sys.argv[1], robot="mitra", gestures=gestures, sinks=[sink],
                             max_frames=int(sys.argv[2])))
print(json.dumps({"first_command": sink.t, "frame": sink.frame, "frames": report["frames"],
                  "report_first_command_s": report.get("first_command_s"),
                  "switched": report.get("compiled_kernels", {}).get("switched_at_frame")}))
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
    print(f"{'tree':<10} {'case':<30} {'first command s':>16} {'process s':>10} {'switched at':>12}")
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
                sw = "-" if got.get("switched") is None else f"frame {got['switched']}"
                print(f"{name:<10} {case:<30} {first:16.2f} {t_end:10.2f} {sw:>12}", flush=True)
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
    args = ap.parse_args()
    return bench_help(args) if args.part == "help" else bench_first(args)


if __name__ == "__main__":
    sys.exit(main())
