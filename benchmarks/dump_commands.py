"""The live loop's commands on recorded landmarks, for comparing two versions of handsyn frame by frame.

``python benchmarks/dump_commands.py OUT.npz [CACHE.npz ...]`` runs :class:`handsyn.runtime.FramePipeline` (every
shipped robot, its default mapping, compiled and NumPy) on recorded MediaPipe observations (arrays ``world``
(n, 21, 3), ``image`` (n, 21, 3), ``hand`` (n,) "Right"/"Left"/"" and ``t`` (n,) ms, ``size`` (n or k, 2) pixels; a frame
without a hand is ``no_hand``) and saves every command, gesture and posture. Run it once per source tree
(``PYTHONPATH=...``; ``--mappings default,joint,synergy,vector`` for more mappings), then ``python benchmarks/dump_commands.py --compare A.npz B.npz`` prints the largest
differences. The robots' MJCFs: ``HANDSYN_ROBOT_MODELS``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROBOTS = ("mitra", "sr_fingers", "allegro", "shadow", "leap_right")
CACHES = (Path("/work/wt/cache/human_hand_video.npz"), Path("/work/wt/cache/samples_gesture_test_video.npz"))


def dump(out: Path, caches: list[Path], mappings: list[str]) -> None:
    from handsyn.errors import InputError
    from handsyn.runtime import FramePipeline
    arrays: dict[str, np.ndarray] = {}
    for cache in caches:
        with np.load(cache) as z:
            world, image, hand, t, sizes = z["world"], z["image"], z["hand"], z["t"], z["size"]
        dts = np.r_[1 / 30, np.diff(t.astype(float)) / 1000.0]
        for robot, mapping, jit in ((r, m, j) for r in ROBOTS for m in mappings for j in (True, False)):
            try:
                pipe = FramePipeline(robot, mapping, jit=jit)
            except InputError as exc:      # e.g. the vector mapping on a robot without a retarget block
                print(f"{robot} {mapping}: {exc}")
                continue
            cmds, gestures, postures = [], [], []
            for k in range(len(t)):
                h = str(hand[k])
                row = sizes[k] if len(sizes) == len(t) else sizes[0]     # one row per frame, or per hand
                size = (int(row[0]), int(row[1]))
                res = (pipe.process(world[k].astype(float), image[k].astype(float), dts[k], h, size) if h
                       else pipe.no_hand(dts[k]))
                cmds.append(res.command)
                gestures.append(res.gesture or "")
                postures.append(res.posture_deg if res.posture_deg is not None else np.full(11, np.nan))
            key = f"{cache.stem}/{robot}/{mapping}:{pipe.mapping_kind}/{'jit' if jit else 'numpy'}"
            arrays[key + "/command"] = np.array(cmds)
            arrays[key + "/gesture"] = np.array(gestures)
            arrays[key + "/posture"] = np.array(postures)
            arrays[key + "/counts"] = np.array([pipe.bad_frames, pipe.commander.mapping_errors,
                                                pipe.commander.filter.clamped,
                                                pipe.commander.filter.rate_limited,
                                                pipe.commander.filter.rejected_values])
            print(key, len(cmds), "frames", flush=True)
    np.savez(out, **arrays)


def compare(a_path: Path, b_path: Path) -> int:
    a, b = np.load(a_path), np.load(b_path)
    if set(a.files) != set(b.files):
        print("different keys:", sorted(set(a.files) ^ set(b.files)))
        return 1
    worst = 0.0
    print(f"{'run':60s} {'max |dq| rad':>13s} {'gestures':>9s} {'counts':>7s}")
    for key in sorted(k[:-len("/command")] for k in a.files if k.endswith("/command")):
        d = float(np.max(np.abs(a[key + "/command"] - b[key + "/command"])))
        same_g = bool(np.array_equal(a[key + "/gesture"], b[key + "/gesture"]))
        same_c = bool(np.array_equal(a[key + "/counts"], b[key + "/counts"]))
        worst = max(worst, d)
        print(f"{key:60s} {d:13.3g} {'same' if same_g else 'DIFFER':>9s} {'same' if same_c else 'DIFFER':>7s}")
    print(f"largest command difference: {worst:.3g} rad")
    return 0 if worst <= 1e-12 else 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, nargs="?")
    ap.add_argument("caches", type=Path, nargs="*")
    ap.add_argument("--compare", nargs=2, type=Path, metavar=("A", "B"))
    ap.add_argument("--mappings", default="default", help="comma-separated mappings (default: default)")
    args = ap.parse_args()
    if args.compare:
        return compare(*args.compare)
    if args.out is None:
        ap.error("give OUT.npz or --compare A B")
    dump(args.out, args.caches or list(CACHES), args.mappings.split(","))
    return 0


if __name__ == "__main__":
    sys.exit(main())
