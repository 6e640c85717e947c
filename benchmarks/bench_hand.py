"""Speed of the hand pipeline: MediaPipe landmark detection, and landmarks -> joint angles + finger states.

Run: ``python benchmarks/bench_hand.py [--video PATH] [--frames N] [--batch 10000]``

Prints two tables.

1. MediaPipe on ``human_hand_video.mp4`` (1280x720, 621 frames; the copy bundled with handsyn unless
   ``--video``): frames per second of OpenCV decoding alone (the baseline every detector row includes), then of
   the hand landmarker in IMAGE mode (palm detection on every frame) and VIDEO mode (tracking), end to end and
   for ``detect`` alone, with median and 95th-percentile latency per frame.
2. Kinematics on the real landmarks of that video: ``flexion_angles`` + ``paper_joint_angles`` +
   ``abduction_angles`` + ``wrist_frame`` + ``finger_states`` of one frame per call (the baseline), and of
   ``--batch`` frames in one vectorised call (the video's frames repeated).
"""
from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np

from handsyn.capture import HandLandmarkDetector, iter_frames, observations_to_table
from handsyn.datasets import landmarks_array
from handsyn.demo import media_path
from handsyn.hand import abduction_angles, finger_states, flexion_angles, to_pixels, paper_joint_angles, wrist_frame


def _table(header: tuple[str, ...], rows: list[tuple[str, ...]]) -> str:
    widths = [max(len(str(r[i])) for r in (header, *rows)) for i in range(len(header))]
    fmt = lambda r: "  ".join(str(c).rjust(w) if i else str(c).ljust(w)  # noqa: E731
                              for i, (c, w) in enumerate(zip(r, widths)))
    return "\n".join([fmt(header), "  ".join("-" * w for w in widths), *map(fmt, rows)])


def bench_decode(video: Path, n: int) -> tuple[float, int]:
    t0 = time.perf_counter()
    k = 0
    for fr in iter_frames(video):
        k += 1
        if k >= n:
            break
    return time.perf_counter() - t0, k


def bench_mediapipe(video: Path, mode: str, n: int):
    lat, hands, with_hand = [], [], 0
    t0 = time.perf_counter()
    with HandLandmarkDetector(mode=mode, num_hands=1) as det:
        t_ready = time.perf_counter()
        for fr in iter_frames(video):
            t = time.perf_counter()
            found = det.detect(fr.rgb, timestamp_ms=fr.timestamp_ms, frame=fr.index)
            lat.append(time.perf_counter() - t)
            hands.extend(found)
            with_hand += bool(found)
            if len(lat) >= n:
                break
    total = time.perf_counter() - t_ready
    return {"load_s": t_ready - t0, "total_s": total, "frames": len(lat), "with_hand": with_hand,
            "lat": np.array(lat), "hands": hands}


def kinematics(iso: np.ndarray) -> tuple[np.ndarray, ...]:
    """Everything ``handsyn.hand`` derives from one or many frames of isotropic landmarks (..., 21, 3)."""
    return (flexion_angles(iso), paper_joint_angles(iso), abduction_angles(iso), wrist_frame(iso),
            finger_states(iso))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--video", type=Path, default=None, help="video (default: bundled human_hand_video.mp4)")
    ap.add_argument("--frames", type=int, default=621, help="frames per MediaPipe run (default: all 621)")
    ap.add_argument("--batch", type=int, default=10_000, help="frames in the batched kinematics call")
    ap.add_argument("--repeat", type=int, default=5, help="repeats of the kinematics timings (best is kept)")
    args = ap.parse_args()
    video = args.video or media_path("human_hand_video.mp4")
    print(f"handsyn hand pipeline benchmark -- {platform.processor() or platform.machine()},"
          f" {os.cpu_count()} CPU(s), python {platform.python_version()}")
    print(f"video: {video}\n")

    dec_s, dec_n = bench_decode(video, args.frames)
    rows = [("decode only (baseline)", f"{dec_n}", "-", f"{dec_n / dec_s:.1f}", "-", "-", "-", "-")]
    runs = {}
    for mode in ("image", "video"):
        r = bench_mediapipe(video, mode, args.frames)
        runs[mode] = r
        lat_ms = r["lat"] * 1000
        rows.append((f"MediaPipe {mode.upper()} mode", f"{r['frames']}", f"{r['with_hand']}",
                     f"{r['frames'] / r['total_s']:.1f}", f"{r['frames'] / r['lat'].sum():.1f}",
                     f"{np.median(lat_ms):.1f}", f"{np.percentile(lat_ms, 95):.1f}", f"{r['load_s']:.2f}"))
    print("MediaPipe hand landmarker (num_hands=1, CPU / XNNPACK)")
    print(_table(("run", "frames", "with hand", "fps end-to-end", "fps detect", "median ms", "p95 ms",
                  "load s"), rows))
    print("(load s: creating the landmarker; the first run also loads MediaPipe's native library)")
    speed = runs["video"]["lat"].sum() and runs["image"]["lat"].sum() / runs["video"]["lat"].sum()
    print(f"VIDEO mode detects {speed:.2f}x faster than IMAGE mode (tracking skips palm detection)\n")

    table = observations_to_table(runs["video"]["hands"])
    if len(table) == 0:
        raise SystemExit("no hand found in the video; cannot benchmark kinematics")
    w, h = int(table["image_width"].iloc[0]), int(table["image_height"].iloc[0])
    iso = to_pixels(landmarks_array(table), w, h)  # (n, 21, 3) pixels
    n = len(iso)
    single = []
    for _ in range(args.repeat):
        t = time.perf_counter()
        for i in range(n):
            kinematics(iso[i])
        single.append((time.perf_counter() - t) / n)
    big = iso[np.arange(args.batch) % n]
    batched = []
    for _ in range(args.repeat):
        t = time.perf_counter()
        out = kinematics(big)
        batched.append((time.perf_counter() - t) / args.batch)
    assert out[0].shape == (args.batch, 15) and out[4].shape == (args.batch, 5)
    s, b = min(single), min(batched)
    print(f"Kinematics on {n} real frames (flexion 15 + paper 11 + abduction 4 angles, wrist frame,"
          " finger states)")
    print(_table(("call", "frames/call", "us/frame", "frames/s", "speed-up"),
                 [("one frame per call (baseline)", "1", f"{s * 1e6:.1f}", f"{1 / s:,.0f}", "1.0x"),
                  (f"batched, {args.batch} frames", f"{args.batch}", f"{b * 1e6:.2f}", f"{1 / b:,.0f}",
                   f"{s / b:.0f}x")]))


if __name__ == "__main__":
    main()
