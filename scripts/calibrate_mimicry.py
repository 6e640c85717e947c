"""Calibrate a robot digit's joint map for mimicry: the affine map human angles -> command joints that makes the
robot's fingertip direction (palm frame) follow the person's on a calibration video.

    python scripts/calibrate_mimicry.py ROBOT DIGIT --joints J1 J2 ... --angles A1 A2 ... [--video NAME] [--cache DIR]

Per joint j: ``target_j = reference_j + 0.017453 * (sum_k w_jk * human_k - human_reference_deg_j)`` (the YAML
``joint_map`` form with ``gain: 0.017453``); the weights and offsets maximise the mean cosine
(:mod:`handsyn.robots.mimicry`) over the calibration video's frames (Powell, weights within +-3). Prints the YAML
entries and the cosine (median / 10th percentile) on every video, so the held-out one is reported beside the one
calibrated on. The commands are clipped to the joint limits as the safety filter does; no synergy reconstruction
(the thumb CMC and spreads it leaves alone; the paper joints it moves little on these videos).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from handsyn.hand import HUMAN_ANGLES, HandState
from handsyn.robots import load_robot
from handsyn.robots.mimicry import RobotFingerDirections, mimicry_cosines

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mimicry import CALIBRATION_VIDEO, VIDEOS, load_video, mjcf_for  # noqa: E402

DEG = 0.017453


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robot")
    ap.add_argument("digit")
    ap.add_argument("--joints", nargs="+", required=True)
    ap.add_argument("--angles", nargs="+", required=True, help="human angle names (handsyn.hand.HUMAN_ANGLES)")
    ap.add_argument("--video", default=CALIBRATION_VIDEO)
    ap.add_argument("--cache", type=Path)
    ap.add_argument("--step", type=int, default=2, help="use every STEP-th frame of the calibration video")
    args = ap.parse_args(argv)
    threadpool_limits(1)
    spec = load_robot(args.robot)
    rd = RobotFingerDirections(spec, mjcf=mjcf_for(spec))
    d = rd.digits.index(args.digit)
    ji = [spec.index(j) for j in args.joints]
    ai = [HUMAN_ANGLES.index(a) for a in args.angles]
    data = {}
    for name, path in VIDEOS.items():
        if path.is_file():
            v = load_video(name, path, args.cache)
            A = np.array([HandState.from_landmarks(w).angles_deg for w in v.world])[:, ai]
            P = np.array([rd.person(w, h)[d] for w, h in zip(v.world, v.handedness)])
            data[name] = (A, P)
    base = spec.reference.copy()

    def cosines(theta: np.ndarray, A: np.ndarray, P: np.ndarray) -> np.ndarray:
        W = theta[: len(ji) * len(ai)].reshape(len(ji), len(ai))
        off = theta[len(ji) * len(ai):]
        Q = np.tile(base, (len(A), 1))
        Q[:, ji] = base[ji] + DEG * (A @ W.T - off)
        Q = np.clip(Q, spec.lower, spec.upper)
        R = np.array([rd.from_command(q)[d] for q in Q])
        return mimicry_cosines(P, R)

    A, P = data[args.video]
    A, P = A[:: args.step], P[:: args.step]
    n = len(ji) * len(ai)
    bounds = [(-3.0, 3.0)] * n + [(-200.0, 200.0)] * len(ji)
    best = None
    for seed in range(3):
        x0 = np.random.default_rng(seed).normal(scale=0.3, size=n + len(ji)) * np.r_[np.ones(n), 50 * np.ones(len(ji))]
        r = minimize(lambda t: -np.mean(cosines(t, A, P)), x0, method="Powell", bounds=bounds,
                     options={"maxfev": 4000, "xtol": 1e-3, "ftol": 1e-5})
        if best is None or r.fun < best.fun:
            best = r
    W = best.x[:n].reshape(len(ji), len(ai))
    off = best.x[n:]
    print(f"# {args.robot} {args.digit}: calibrated on {args.video} (every {args.step} frame(s))")
    for j, row, o in zip(args.joints, W, off):
        src = ", ".join(f"{a}: {w:.3f}" for a, w in zip(args.angles, row) if abs(w) > 1e-3)
        print(f"    {j}: {{sources: {{{src}}}, human_reference_deg: {o:.1f}, gain: {DEG}}}")
    for name, (A, P) in data.items():
        c = cosines(best.x, A, P)
        tag = "calibration" if name == args.video else "held out"
        print(f"#   {name} ({tag}): median {np.median(c):.3f}, p10 {np.percentile(c, 10):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
