"""Soak benchmark: memory of the per-frame pipeline over a long run (python benchmarks/bench_soak.py [FRAMES]).

The landmarks of the bundled video (``src/handsyn/data/media/human_hand_video.mp4``, detected once with MediaPipe)
are cycled through :class:`handsyn.runtime.FramePipeline` (angles -> gesture -> sparse synergy reconstruction ->
mapping + safety filter, mitra / synergy mapping, the stages ``handsyn run`` executes after landmarks) for
FRAMES frames (default 100,000). The resident set size (``VmRSS`` from ``/proc/self/status``) and the Python heap
(``tracemalloc``, when ``--tracemalloc`` is given; it slows the run ~3x) are printed at intervals. Growth is
measured from the end of a warm-up (first 2 % of the frames, at least 2,000) to the end.

Exits 1 when the RSS growth is 5 MB or more: a live loop must run for hours in flat memory.
"""
from __future__ import annotations

import argparse
import gc
import os
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

from handsyn.capture import HandLandmarkDetector, iter_frames
from handsyn.runtime import FramePipeline

ROOT = Path(__file__).resolve().parents[1]
VIDEO = ROOT / "src" / "handsyn" / "data" / "media" / "human_hand_video.mp4"
LIMIT_MB = 5.0


def rss_mb() -> float:
    """Current resident set size of this process, MB (Linux /proc)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def video_landmarks(video: Path) -> list[tuple[np.ndarray, np.ndarray, str, tuple[int, int]]]:
    frames = []
    with HandLandmarkDetector(num_hands=1, mode="video") as det:
        for f in iter_frames(video):
            obs = det.detect(f.rgb, timestamp_ms=f.timestamp_ms, frame=f.index)
            if obs:
                o = obs[0]
                frames.append((o.world_landmarks, o.landmarks, o.handedness, (o.image_width, o.image_height)))
    return frames


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("frames", type=int, nargs="?", default=100_000)
    ap.add_argument("--robot", default="mitra")
    ap.add_argument("--mapping", default="synergy")
    ap.add_argument("--tracemalloc", action="store_true", help="also trace the Python heap (slower)")
    args = ap.parse_args(argv)

    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cpus, load average {os.getloadavg()[0]:.1f}")
    lm = video_landmarks(VIDEO)
    print(f"landmarks: {len(lm)} frames with a hand in {VIDEO.name}, cycled to {args.frames} frames "
          f"({args.robot} / {args.mapping})\n")
    pipe = FramePipeline(args.robot, args.mapping)
    warmup = max(2000, args.frames // 50)
    step = max(1, args.frames // 10)
    if args.tracemalloc:
        tracemalloc.start()
    print(f"{'frames':>8} {'RSS MB':>8} {'growth MB':>10} {'heap MB':>8} {'frames/s':>9}")
    base_rss = base_heap = None
    t0 = time.perf_counter()
    bad = 0
    for i in range(args.frames):
        w, im, hand, size = lm[i % len(lm)]
        if not pipe.process(w, im, 1 / 30, hand, size).ok:
            bad += 1
        done = i + 1
        if done == warmup or done % step == 0 or done == args.frames:
            gc.collect()
            rss = rss_mb()
            heap = tracemalloc.get_traced_memory()[0] / 2**20 if args.tracemalloc else float("nan")
            if done == warmup:
                base_rss, base_heap = rss, heap
            growth = rss - base_rss if base_rss is not None else float("nan")
            print(f"{done:>8d} {rss:>8.1f} {growth:>10.2f} {heap:>8.2f} {done / (time.perf_counter() - t0):>9.0f}"
                  + ("   (end of warm-up: baseline)" if done == warmup else ""))
    gc.collect()
    growth = rss_mb() - base_rss
    heap_growth = (tracemalloc.get_traced_memory()[0] / 2**20 - base_heap) if args.tracemalloc else float("nan")
    verdict = "ok" if growth < LIMIT_MB else "MISSED"
    print(f"\nRSS growth after warm-up over {args.frames - warmup} frames: {growth:.2f} MB"
          f" (Python heap {heap_growth:.2f} MB); target < {LIMIT_MB:g} MB: {verdict}; frames without a command: {bad}")
    return 0 if growth < LIMIT_MB else 1


if __name__ == "__main__":
    sys.exit(main())
