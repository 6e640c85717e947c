"""Benchmark of the PLS control laws, in one run (python benchmarks/bench_pls.py [--law-out LAW]).

1. Prediction cost per frame, one frame per call: scikit-learn's ``PLSRegression.predict`` (the baseline), our
   :meth:`PLSControlLaw.predict`, the bare ``x @ A + b`` and the robot mapping ``PLSMapping.map`` (HandState in,
   robot joint order out), for a glove law (20 -> 6, sr_fingers) and a landmark law (20 -> 16, Allegro).
2. PLS against the optimiser it learns from: the paired postures are real MediaPipe hands from
   human_hand_video.mp4 (training, 621 frames) with the Allegro posture our fingertip-vector retargeting gives for
   each; the law is scored on a *different recording and person*, samples_gesture_test_video.mp4: joint error
   against the optimiser (deg, share within ±10°), fingertip-vector error of both (mm), time per frame of both.

Needs ../shared/data (or $HANDSYN_SHARED_DATA): the videos, the CyberGlove grasps and the Allegro MJCF.
"""
from __future__ import annotations

import argparse
import gc
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from sklearn.cross_decomposition import PLSRegression
from threadpoolctl import threadpool_limits

from handsyn.datasets.cyberglove import load_cyberglove_grasps
from handsyn.hand import HUMAN_ANGLES, HandState
from handsyn.robots import VectorRetargeting, load_robot
from handsyn.pls.mapping import PLSMapping
from handsyn.pls.pairing import postures_from_glove
from handsyn.pls.law import PLSControlLaw, error_summary

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("HANDSYN_SHARED_DATA", ROOT.parent / "shared" / "data"))
TRAIN_VIDEO = SHARED / "hand_media" / "human_hand_video.mp4"
TEST_VIDEO = SHARED / "hand_media" / "samples_gesture_test_video.mp4"
HAND = tuple(f"{f}_{j}" for f in "TIMRL" for j in (("Rot", "MCP", "IP", "ABD") if f == "T" else
                                                     ("MCP", "PIP", "DIP", "ABD")))


def per_call_us(fn, xs: np.ndarray, repeat: int = 7) -> float:
    """Best over ``repeat`` passes of the mean time of ``fn(x)`` over the rows of ``xs``, microseconds (the best
    pass is the least disturbed by other processes on a shared machine)."""
    best = []
    for _ in range(repeat):
        gc.collect()
        t0 = time.perf_counter()
        for x in xs:
            fn(x)
        best.append((time.perf_counter() - t0) / len(xs) * 1e6)
    return float(np.min(best))


def speed_rows(name: str, X: np.ndarray, Y: np.ndarray, mapping_states: list | None, spec) -> list[str]:
    law = PLSControlLaw(3, input_names=HUMAN_ANGLES if X.shape[1] == len(HUMAN_ANGLES) else None,
                        output_names=spec.joints).fit(X, Y)
    sk = PLSRegression(3, scale=False).fit(X, Y)
    A, b = law.coef_, law.intercept_
    xs = X[:2000]
    rows = [f"{name}: {X.shape[1]} -> {Y.shape[1]} joints, {len(xs)} frames, one frame per call",
            f"  sklearn PLSRegression.predict  {per_call_us(lambda x: sk.predict(x[None]), xs[:300]):9.2f} us",
            f"  PLSControlLaw.predict          {per_call_us(law.predict, xs):9.2f} us",
            f"  x @ A + b                      {per_call_us(lambda x: x @ A + b, xs):9.2f} us"]
    if mapping_states is not None:
        m = PLSMapping(spec, law)
        rows.append(f"  PLSMapping.map (HandState)     {per_call_us(m.map, mapping_states):9.2f} us")
    gap = float(np.max(np.abs(sk.predict(xs) - law.predict(xs))))
    rows.append(f"  max |sklearn - ours| over the frames: {gap:.1e}")
    return rows


def choose_k(X: np.ndarray, Y: np.ndarray, folds: int = 5) -> int:
    """Components by blocked cross-validation on the training recording (contiguous blocks, not random frames)."""
    blocks = np.array_split(np.arange(len(X)), folds)
    best, best_err = 1, np.inf
    for k in range(1, 13):
        err = 0.0
        for te in blocks:
            tr = np.setdiff1d(np.arange(len(X)), te)
            err += float(np.abs(PLSControlLaw(k).fit(X[tr], Y[tr]).errors(X[te], Y[te])).sum())
        if err < best_err:
            best, best_err = k, err
    return best


def detect(video: Path) -> tuple[np.ndarray, list]:
    from handsyn.capture import HandLandmarkDetector, iter_frames
    world, hand = [], []
    with HandLandmarkDetector(num_hands=1, mode="video") as det:
        for f in iter_frames(video):
            obs = det.detect(f.rgb, timestamp_ms=f.timestamp_ms, frame=f.index)
            if obs:
                world.append(obs[0].world_landmarks)
                hand.append(obs[0].handedness)
    return np.array(world), hand


def retarget(m: VectorRetargeting, world: np.ndarray, hand: list) -> tuple[list, np.ndarray, np.ndarray, np.ndarray]:
    """States, optimiser postures (n, 16), per-frame optimiser time (ms) and fingertip error (mm), in sequence."""
    m.reset()
    states, qs, ms, err = [], [], [], []
    for w, h in zip(world, hand):
        st = HandState.from_landmarks(w, handedness=h)
        t0 = time.perf_counter()
        qs.append(m.map(st))
        ms.append((time.perf_counter() - t0) * 1e3)
        err.append(m.last_error * 1e3)
        states.append(st)
    return states, np.array(qs), np.array(ms), np.array(err)


def tip_error_mm(m: VectorRetargeting, world: np.ndarray, hand: list, qs: np.ndarray) -> np.ndarray:
    return np.array([np.mean(np.linalg.norm(m.robot_vectors(q) - m.human_vectors(w, h), axis=1)) * 1e3
                     for w, h, q in zip(world, hand, qs)])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--law-out", type=Path, help="also write the Allegro law learned from the video here")
    ap.add_argument("-k", type=int, default=None,
                    help="PLS components of the Allegro law (default: chosen by 5-fold blocked CV on the training "
                         "video)")
    args = ap.parse_args()
    os.environ.setdefault("HANDSYN_ROBOT_MODELS", str(SHARED / "robot_hands"))
    print("PLS control laws: prediction cost, and PLS vs the vector-retargeting optimiser")
    glove = load_cyberglove_grasps(SHARED / "cyberglove_grasps")
    sr = load_robot("sr_fingers")
    G = glove.angles.reshape(-1, glove.angles.shape[2])
    Xg = np.degrees(G[:, [glove.dof.index(n) for n in HAND]])
    Yg = postures_from_glove(G, glove.dof, sr)
    for line in speed_rows("glove -> sr_fingers", Xg, Yg, None, sr):
        print(line)

    allegro = load_robot("allegro")
    opt = VectorRetargeting(allegro)
    wtr, htr = detect(TRAIN_VIDEO)
    wte, hte = detect(TEST_VIDEO)
    st_tr, q_tr, ms_tr, _ = retarget(opt, wtr, htr)
    st_te, q_te, ms_te, err_opt = retarget(opt, wte, hte)
    Xtr = np.array([s.angles_deg for s in st_tr])
    Xte = np.array([s.angles_deg for s in st_te])
    for line in speed_rows("landmarks -> Allegro", Xtr, q_tr, st_tr, allegro):
        print(line)
    print(f"  vector retargeting (optimiser)  {np.median(ms_te) * 1e3:9.2f} us median per frame "
          f"(p99 {np.percentile(ms_te, 99) * 1e3:.0f} us)")

    k = args.k or choose_k(Xtr, q_tr)
    law = PLSControlLaw(k, input_names=HUMAN_ANGLES, output_names=allegro.joints).fit(Xtr, q_tr)
    mapping = PLSMapping(allegro, law)
    q_pls = np.clip(mapping.map_angles(Xte), allegro.lower, allegro.upper)   # the safety filter clamps the same way
    e_deg = np.degrees(q_pls - q_te)
    es = error_summary(e_deg)
    tip_pls = tip_error_mm(opt, wte, hte, q_pls)
    print(f"\nPLS ({k} components) learned from {len(Xtr)} frames of {TRAIN_VIDEO.name} (vector-retargeting "
          f"postures), tested on {len(Xte)} frames of {TEST_VIDEO.name} (another recording and person):")
    print(f"  joint error vs the optimiser: MAE {es['mae']:.2f} deg, {100 * es['within']:.1f} % within ±10 deg, "
          f"95th pct {es['p95']:.1f} deg")
    print(f"  fingertip-vector error: optimiser {np.mean(err_opt):.1f} mm, PLS {np.mean(tip_pls):.1f} mm")
    train_law = PLSControlLaw(k, input_names=HUMAN_ANGLES, output_names=allegro.joints).fit(Xte, q_te)
    tip_in = tip_error_mm(opt, wte, hte, np.clip(PLSMapping(allegro, train_law).map_angles(Xte),
                                                 allegro.lower, allegro.upper))
    print(f"  (a law fitted on the test recording itself: {np.mean(tip_in):.1f} mm; the gap is the cost of "
          "generalising to a new recording)")
    if args.law_out:
        law.save(args.law_out, extra={"trained_on": TRAIN_VIDEO.name, "robot": "allegro",
                                      "held_out": {"video": TEST_VIDEO.name, **es}})
        print(f"wrote {args.law_out}")
    else:
        with tempfile.TemporaryDirectory() as d:
            law.save(Path(d) / "allegro.hpls")
    return 0


if __name__ == "__main__":
    with threadpool_limits(1):
        raise SystemExit(main())
