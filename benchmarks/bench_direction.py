"""Benchmark of the fingertip-direction mapping per frame (python benchmarks/bench_direction.py [--json]).

Per-frame cost after landmarks (angles -> synergy reconstruction -> mapping + safety filter, compiled kernels) of
``FramePipeline(robot, "direction")`` on every frame of human_hand_video.mp4 for each shipped robot, with the
baselines in the same run: the joint mapping on Mitra (budget p99 <= 100 us, the speed issue's) and the vector
mapping on Allegro (p99 <= 250 us). Reports CPU time (``time.thread_time``) median / p99 / max and the wall time of
the mapping stage, and the load average (timings on a loaded machine are upper bounds).

Needs ../shared/data (or $HANDSYN_SHARED_DATA) for the video and the menagerie MJCFs. ``--json`` prints, last, one
line ``{"ROBOT_MAPPING": {"median_us": ..., "p99_us": ...}, ..., "load": ...}``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_loop import SHARED, VIDEO, bench_pipeline, detect, stats  # noqa: E402

CASES = (("mitra", "joint", 100.0), ("mitra", "direction", 100.0), ("sr_fingers", "direction", 100.0),
         ("allegro", "vector", 250.0), ("allegro", "direction", 250.0), ("shadow", "direction", 250.0),
         ("leap_right", "direction", 250.0))


def main() -> int:
    ap = argparse.ArgumentParser(description="benchmark of the fingertip-direction mapping per frame")
    ap.add_argument("--json", action="store_true", help="print one JSON line of the figures, last")
    args = ap.parse_args()
    if not VIDEO.exists():
        print(f"needs {VIDEO} (../shared/data)")
        return 1
    os.environ.setdefault("HANDSYN_ROBOT_MODELS", str(SHARED / "robot_hands"))
    lm = detect(VIDEO)
    print(f"landmarks: {len(lm['world'])} frames with a hand; load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} cores")
    print("per-frame cost after landmarks, compiled (us)      median      p99      max   target p99 (CPU)")
    summary: dict = {}
    for robot, mapping, target in CASES:
        ms, cpu, stages = bench_pipeline(lm, robot, mapping, jit=True)
        cpu_us = 1e3 * cpu
        flag = "ok" if np.percentile(cpu_us, 99) <= target else "MISSED"
        print(f"   {robot + ' / ' + mapping + ', CPU time':<44} {stats(cpu_us)}   <= {target:.0f} {flag}")
        st = stages.get("mapping")
        if st:
            print(f"      {'mapping stage (wall)':<41} {1e3 * st['median_ms']:8.1f} {1e3 * st['p99_ms']:8.1f} "
                  f"{1e3 * st['max_ms']:8.1f}")
        summary[f"{robot}_{mapping}"] = {"median_us": round(float(np.median(cpu_us)), 1),
                                         "p99_us": round(float(np.percentile(cpu_us, 99)), 1)}
    summary["load"] = round(os.getloadavg()[0], 2)
    if args.json:
        print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
