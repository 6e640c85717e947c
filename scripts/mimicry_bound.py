"""How well could each robot follow the person at all? The mimicry measure's ceiling within the joint limits.

    python scripts/mimicry_bound.py [-o docs/results/mimicry_ceiling] [--robots NAME ...] [--step 6] [--cache DIR]

Per robot digit and video frame (every ``--step``-th frame with a hand), the joints that move that digit's
fingertip direction (found by forward kinematics: each joint nudged by 0.05 rad from the frame's command) are
optimised, within the joint limits, to maximise the mimicry cosine (:mod:`handsyn.robots.mimicry`) against the
person's direction, starting from the command, the middle of the range and near the lower limit (L-BFGS-B, best of
three). Per digit: the cosine at the joint mapping's command (as in ``scripts/mimicry.py``, synergy
reconstruction on) and the ceiling, median / 10th percentile; ``command at a limit``: the fraction of frames whose
command has a joint of that digit within 0.02 rad of a limit; ``person chord``: the person's median MCP->tip
distance over the finger's summed segment lengths (1: straight, small: curled into a fist); ``command, no
synergy``: the cosine's median with the synergy reconstruction off (the person's angles mapped as measured);
``person distal / proximal``: the median length ratio of the person's distal and proximal phalanx landmarks
(the thumb: tip segment over its CMC->MCP segment; a hand's fingers have about 0.6-0.8). A ceiling below 0.9 means
no command reaches the aim on that video, whatever the mapping; that is a property of the robot (joint limits,
phalanx lengths) against this person's hand, not of the mapping. Writes ``results.json`` and ``README.md`` (the
table).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from handsyn.atomic import atomic_write_text
from handsyn.robots import load_robot
from handsyn.robots.mimicry import RobotFingerDirections
from handsyn.runtime.pipeline import FramePipeline

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mimicry import CALIBRATION_VIDEO, ROBOTS, SHARED, load_video, mjcf_for, videos_in  # noqa: E402
from provenance import provenance  # noqa: E402

_CHAIN = {"thumb": [1, 2, 3, 4], "index": [5, 6, 7, 8], "middle": [9, 10, 11, 12], "ring": [13, 14, 15, 16],
          "pinky": [17, 18, 19, 20]}


def digit_joints(rd: RobotFingerDirections, command: np.ndarray, digit: int) -> np.ndarray:
    """Indices of the command joints that turn robot digit ``digit``'s direction (each nudged by 0.05 rad)."""
    spec = rd.spec
    r0 = rd.from_command(command)[digit]
    js = []
    for j in range(spec.n_joints):
        c = command.copy()
        c[j] = c[j] + 0.05 if c[j] + 0.05 <= spec.upper[j] else c[j] - 0.05
        if np.linalg.norm(rd.from_command(c)[digit] - r0) > 1e-4:
            js.append(j)
    return np.array(js, dtype=int)


def ceiling(rd: RobotFingerDirections, command: np.ndarray, person: np.ndarray, digit: int,
            joints: np.ndarray) -> float:
    """The best mimicry cosine of ``digit`` against the person's unit direction ``person`` (3,) over ``joints``
    within their limits, the other joints held at ``command`` (L-BFGS-B from three starts)."""
    lo, hi = rd.spec.lower[joints], rd.spec.upper[joints]

    def loss(q: np.ndarray) -> float:
        c = command.copy()
        c[joints] = q
        return -float(person @ rd.from_command(c)[digit])

    starts = (np.clip(command[joints], lo, hi), (lo + hi) / 2, lo + 0.1 * (hi - lo))
    return -min(minimize(loss, x0, bounds=list(zip(lo, hi)), method="L-BFGS-B").fun for x0 in starts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "results"
                    / "mimicry_ceiling")
    ap.add_argument("--robots", nargs="*", default=list(ROBOTS))
    ap.add_argument("--step", type=int, default=6)
    ap.add_argument("--cache", type=Path)
    ap.add_argument("--shared", type=Path, default=SHARED)
    args = ap.parse_args(argv)
    threadpool_limits(1)
    videos = [load_video(n, p, args.cache) for n, p in videos_in(args.shared).items() if p.is_file()]
    head = ["| robot | video | digit | command median / p10 | ceiling median / p10 | command at a limit | person chord "
            "| command, no synergy | person distal / proximal |", "|---|---|---|---|---|---|---|---|---|"]
    print("\n".join(head))
    lines, results = [], []
    for name in args.robots:
        spec = load_robot(name)
        mjcf = mjcf_for(spec)
        if mjcf is None:
            print(f"skip {name}: its MJCF is not available", file=sys.stderr)
            continue
        rd = RobotFingerDirections(spec, mjcf=mjcf)
        for v in videos:
            pipe = FramePipeline(spec, "joint", gestures=False, synergies=True, mjcf=mjcf)
            raw = FramePipeline(spec, "joint", gestures=False, synergies=False, mjcf=mjcf)
            rows = []
            for w, im, h, dt in zip(v.world, v.image, v.handedness, v.dt):
                res, res_raw = pipe.process(w, im, dt, handedness=h), raw.process(w, im, dt, handedness=h)
                if res.ok and res_raw.ok:
                    rows.append((w, h, res.command.copy(), res_raw.command.copy()))
            for d, digit in enumerate(rd.digits):
                js = digit_joints(rd, rows[len(rows) // 2][2], d)
                lo, hi = spec.lower[js], spec.upper[js]
                at_cmd, at_raw, best, at_limit, chord, distal = [], [], [], [], [], []
                for k, (w, h, cmd, cmd_raw) in enumerate(rows):
                    p = rd.person(w, h)[d]
                    at_cmd.append(float(p @ rd.from_command(cmd)[d]))
                    at_raw.append(float(p @ rd.from_command(cmd_raw)[d]))
                    at_limit.append(bool(np.any((cmd[js] - lo < 0.02) | (hi - cmd[js] < 0.02))))
                    chain = _CHAIN[rd.follows[d][0]]
                    seg = np.linalg.norm(np.diff(w[chain], axis=0), axis=1)
                    chord.append(np.linalg.norm(w[chain[-1]] - w[chain[0]]) / seg.sum())
                    distal.append(seg[-1] / seg[0])
                    if k % args.step == 0:
                        best.append(ceiling(rd, cmd, p, d, js))
                row = {"robot": name, "video": v.name, "digit": digit, "joints": [spec.joints[j] for j in js],
                       "command": {"median": float(np.median(at_cmd)), "p10": float(np.percentile(at_cmd, 10)),
                                   "n": len(at_cmd)},
                       "ceiling": {"median": float(np.median(best)), "p10": float(np.percentile(best, 10)),
                                   "n": len(best)},
                       "command_no_synergy": {"median": float(np.median(at_raw)),
                                              "p10": float(np.percentile(at_raw, 10))},
                       "command_at_limit": float(np.mean(at_limit)), "person_chord": float(np.median(chord)),
                       "person_distal_over_proximal": float(np.median(distal))}
                results.append(row)
                lines.append(f"| {name} | {v.name} | {digit} | {row['command']['median']:.2f} / "
                             f"{row['command']['p10']:.2f} | {row['ceiling']['median']:.2f} / "
                             f"{row['ceiling']['p10']:.2f} | {row['command_at_limit']:.2f} | "
                             f"{row['person_chord']:.2f} | {row['command_no_synergy']['median']:.2f} | "
                             f"{row['person_distal_over_proximal']:.2f} |")
                print(lines[-1], flush=True)
    prov = provenance()
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "results.json", json.dumps(
        {"calibration_video": CALIBRATION_VIDEO, "step": args.step, "rows": results, "provenance": prov}, indent=1))
    doc = ["# Mimicry ceiling: how well could each robot follow the person within its joint limits?", "",
           (__doc__ or "").split("\n\n", 2)[2].strip().replace("\n", " "), "",
           f"Command: `{prov['command']}` (commit {prov['commit']}). `{CALIBRATION_VIDEO}` was used to calibrate "
           "the mappings; `gesture_test_video` (another person, mostly a fist) is held out.", "", *head, *lines, ""]
    atomic_write_text(args.out / "README.md", "\n".join(doc))
    print(f"wrote {args.out}/results.json, README.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
