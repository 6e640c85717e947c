"""Benchmark of the vector retargeting alone (python benchmarks/bench_vector.py [--robots allegro,shadow,leap_right]).

Per-frame CPU time of ``VectorRetargeting.map`` over the 621 frames of the bundled video's landmarks
(tests/fixtures/human_hand_video_landmarks.npz, no MediaPipe), each frame warm-started from the previous one as in
the loop: the compiled solve (one call per frame) against the NumPy + MuJoCo reference solve (the baseline,
``jit=False``) in the same run, interleaved frame by frame so both see the same machine load. Also prints the
iterations per frame and the largest command difference between the two. Needs ../shared/data/robot_hands (or
$HANDSYN_ROBOT_MODELS) for the MJCF models.
"""
from __future__ import annotations

import argparse
import gc
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("HANDSYN_SHARED_DATA", ROOT.parent / "shared" / "data"))
FIXTURE = ROOT / "tests" / "fixtures" / "human_hand_video_landmarks.npz"


def main() -> int:
    ap = argparse.ArgumentParser(description="vector retargeting: compiled vs reference solve, per frame")
    ap.add_argument("--robots", default="allegro,shadow,leap_right")
    args = ap.parse_args()
    os.environ.setdefault("HANDSYN_ROBOT_MODELS", str(SHARED / "robot_hands"))
    from handsyn.hand import HandState
    from handsyn.robots import VectorRetargeting, load_robot

    d = np.load(FIXTURE)
    states = [HandState.from_landmarks(w.astype(float), handedness=str(h))
              for w, h in zip(d["world"], d["handedness"])]
    print(f"cpus: {os.cpu_count()}  load average {os.getloadavg()[0]:.1f}  python {sys.version.split()[0]}")
    print(f"{len(states)} frames of human_hand_video.mp4; CPU time per frame of VectorRetargeting.map, us")
    print(f"   {'robot':<11} {'solve':<22} {'median':>8} {'p99':>8} {'max':>8}   iterations median / p99 / max")
    for name in args.robots.split(","):
        spec = load_robot(name)
        fast, ref = VectorRetargeting(spec), VectorRetargeting(spec, jit=False)
        if not fast.jit:
            print(f"   {name}: compiled solve unavailable ({fast.fallback_reason})")
            continue
        for st in states[:20]:        # warm-up
            fast.map(st)
            ref.map(st)
        fast.reset()
        ref.reset()
        cpu = {"compiled": [], "reference": []}
        its, gap = [], 0.0
        gc.collect()
        gc.freeze()
        for st in states:
            c0 = time.thread_time_ns()
            qf = fast.map(st)
            c1 = time.thread_time_ns()
            qr = ref.map(st)
            c2 = time.thread_time_ns()
            cpu["compiled"].append((c1 - c0) / 1e3)
            cpu["reference"].append((c2 - c1) / 1e3)
            its.append(ref.last_iterations)
            gap = max(gap, float(np.max(np.abs(qf - qr))))
        gc.unfreeze()
        it = np.array(its)
        for kind in ("reference", "compiled"):
            us = np.array(cpu[kind])
            label = kind + (" (baseline)" if kind == "reference" else "")
            print(f"   {name:<11} {label:<22} {np.median(us):8.1f} {np.percentile(us, 99):8.1f} {us.max():8.1f}   "
                  f"{np.median(it):.0f} / {np.percentile(it, 99):.0f} / {it.max()}")
        speed = np.median(cpu["reference"]) / np.median(cpu["compiled"])
        print(f"   {name:<11} speed-up (median) {speed:.1f}x; largest command difference {gap:.2e} rad")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
