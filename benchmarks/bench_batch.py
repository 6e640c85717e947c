"""Batch landmark extraction: frames per second against worker processes, same table (python benchmarks/bench_batch.py).

A folder of N frames of the bundled human_hand_video.mp4 written as JPEG (real images, 1280x720) goes through
``handsyn.capture.batch.detect_landmarks_parallel`` with 1 (the baseline: one process, as ``handsyn landmarks``
ran before ``--workers``), 2, ... workers; each table is compared with the one-process table. Wall-clock frames/s,
worker start-up (spawn + MediaPipe load) included.

    python benchmarks/bench_batch.py [--frames 240] [--workers 1 2]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import cv2

from handsyn.capture import iter_frames
from handsyn.capture.batch import default_workers, detect_landmarks_parallel
from handsyn.demo import media_path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=240)
    ap.add_argument("--workers", type=int, nargs="+", default=sorted({1, 2, default_workers()}))
    args = ap.parse_args()
    print(f"cpus: {os.cpu_count()} (this process may use {default_workers()})  load average "
          f"{os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for f in iter_frames(media_path("human_hand_video.mp4")):
            if f.index >= args.frames:
                break
            cv2.imwrite(str(folder / f"frame_{f.index:05d}.jpg"), cv2.cvtColor(f.rgb, cv2.COLOR_RGB2BGR))
        print(f"{args.frames} JPEG frames of human_hand_video.mp4 (1280x720)")
        print(f"{'workers':>7} {'seconds':>8} {'frames/s':>9} {'speed-up':>9}  same table as 1 process")
        ref, base = None, None
        for w in args.workers:
            table, s = detect_landmarks_parallel(folder, workers=w, num_hands=1, min_per_worker=1)
            if ref is None:
                ref, base = table, s.fps
            same = "yes" if table.equals(ref) else "NO"
            print(f"{w:7d} {s.seconds:8.1f} {s.fps:9.1f} {s.fps / base:8.2f}x  {same}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
