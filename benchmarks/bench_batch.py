"""Batch landmark extraction: frames per second against worker processes, same table (python benchmarks/bench_batch.py).

A folder of N frames of the bundled human_hand_video.mp4 written as JPEG (real images, 1280x720) goes through
``handsyn.capture.batch.detect_landmarks_parallel`` with 1 (the baseline: one process, as ``handsyn landmarks``
ran before ``--workers``), 2, ... workers; each table is compared with the one-process table. Wall-clock frames/s,
worker start-up (spawn + MediaPipe load) included.

    python benchmarks/bench_batch.py [--frames 240] [--workers 1 2 ...] [--ray-videos 4]

``--workers`` defaults to 1, 2, ... up to the cores this process may use. With ``--ray-videos K`` (needs Ray:
``pip install '.[ray]'``) it also cuts K videos of ``--frames / K`` frames from the bundled video and runs
``handsyn.capture.ray_batch.ray_detect_landmarks`` on one local Ray cluster (started once, on loopback, its
start-up reported apart) with 1, 2, ... actors, against ``detect_landmarks`` on each video in one process (the
baseline), comparing every row and column ("identical").
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from handsyn.capture import iter_frames
from handsyn.capture.batch import default_workers, detect_landmarks_parallel
from handsyn.demo import media_path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=240)
    ap.add_argument("--workers", type=int, nargs="+", default=list(range(1, default_workers() + 1)))
    ap.add_argument("--ray-videos", type=int, default=0, help="also time the Ray backend on this many videos")
    args = ap.parse_args()
    args.workers = sorted({1, *args.workers})      # 1: the baseline every row is compared with
    print(f"cpus: {os.cpu_count()} (this process may use {default_workers()})  load average "
          f"{os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for f in iter_frames(media_path("human_hand_video.mp4")):
            if f.index >= args.frames:
                break
            cv2.imwrite(str(folder / f"frame_{f.index:05d}.jpg"), cv2.cvtColor(f.rgb, cv2.COLOR_RGB2BGR))
        print(f"{args.frames} JPEG frames of human_hand_video.mp4 (1280x720)")
        print(f"{'workers':>7} {'seconds':>8} {'frames/s':>9} {'speed-up':>9}  identical to 1 process")
        ref, base = None, None
        for w in args.workers:
            table, s = detect_landmarks_parallel(folder, workers=w, num_hands=1, min_per_worker=1)
            if ref is None:
                ref, base = table, s.fps
            same = "yes" if table.equals(ref) else "NO"
            print(f"{w:7d} {s.seconds:8.1f} {s.fps:9.1f} {s.fps / base:8.2f}x  {same}")
        if args.ray_videos:
            bench_ray(folder, args)
    return 0


def bench_ray(folder: Path, args: argparse.Namespace) -> None:
    # a cluster of this machine: its services on loopback (read when Ray is imported), no usage report
    os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import pandas as pd
    import ray

    from handsyn.capture import detect_landmarks
    from handsyn.capture.ray_batch import expand_sources, ray_detect_landmarks, read_landmark_dataset
    videos = folder / "videos"
    videos.mkdir()
    per = args.frames // args.ray_videos
    frames = sorted(folder.glob("frame_*.jpg"))
    for k in range(args.ray_videos):
        out = cv2.VideoWriter(str(videos / f"clip_{k:02d}.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 30, (1280, 720))
        for f in frames[k * per:(k + 1) * per]:
            out.write(cv2.imread(str(f)))
        out.release()
    n = per * args.ray_videos
    t0 = time.perf_counter()
    ref = pd.concat([detect_landmarks(v, num_hands=1)[0] for v in expand_sources([videos])], ignore_index=True)
    base_s = time.perf_counter() - t0
    cpus = max(args.workers)
    t0 = time.perf_counter()
    ray.init(address="local", num_cpus=cpus, include_dashboard=False, log_to_driver=False)
    start_s = time.perf_counter() - t0
    print(f"\nRay backend: {args.ray_videos} videos of {per} frames; local cluster of {cpus} CPUs started once in "
          f"{start_s:.1f} s (not in the rows); each row: actor start-up (MediaPipe load) + detection + Parquet")
    print(f"{'actors':>7} {'seconds':>8} {'frames/s':>9} {'vs 1 process':>12}  identical to 1 process per video")
    print(f"{'none':>7} {base_s:8.1f} {n / base_s:9.1f} {1.0:11.2f}x  (baseline: detect_landmarks, one process)")
    try:
        for w in args.workers:
            out_dir = folder / f"ray_{w}"
            t0 = time.perf_counter()
            rows = ray_detect_landmarks([videos], out_dir, workers=w, num_hands=1)
            sec = time.perf_counter() - t0
            got = read_landmark_dataset(out_dir)
            same = rows == len(ref) and all(np.array_equal(got[c].to_numpy(), ref[c].to_numpy())
                                            for c in ref.columns if c != "source")
            same = same and list(got["source"].astype(str)) == list(ref["source"])
            print(f"{w:7d} {sec:8.1f} {n / sec:9.1f} {base_s / sec:11.2f}x  {'yes' if same else 'NO'}")
    finally:
        ray.shutdown()


if __name__ == "__main__":
    sys.exit(main())
