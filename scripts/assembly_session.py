"""A recorded gesture session for the assembly cell, from real SHREC'17 hands (the thesis's command loop).

Trains the start/stop SVM (closed hand = start, open hand = stop: ends of SHREC'17 "Grab" / "Expand") and a
dynamic-gesture model (SHREC'17 gesture 5 "Rotation CW" = next, gesture 6 "Rotation CCW" = previous: the hand
turns clockwise / counter-clockwise) on subjects 2-12, and writes a replay table of subject 26 (unseen): left hand
closed while the right hand turns clockwise, clockwise, counter-clockwise. The SHREC'17 folder defaults to
``../shared/data/shrec17`` beside the checkout (``$HANDSYN_SHARED_DATA/shrec17`` when that is set). Then:

    python scripts/assembly_session.py -o session/
    handsyn arms assembly --serve --port 8766 --duration 80 --render session/assembly.mp4 &
    handsyn command-loop --startstop session/ss.zip --model session/dyn.zip --table session/session.csv \\
        --link tcp://127.0.0.1:8766
"""
from __future__ import annotations

import argparse
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from handsyn.datasets.landmark_table import landmarks_to_frame
from handsyn.datasets.shrec17 import read_shrec17
from handsyn.gestures.dynamic import DynamicGestureModel, StartStopSVM

SUBJECTS = [2, 3, 4, 7, 8, 9, 10, 11, 12]
ROOT = Path(__file__).resolve().parents[1]


def default_shrec(env: Mapping[str, str] = os.environ) -> Path:
    """The SHREC'17 folder: ``$HANDSYN_SHARED_DATA/shrec17``, else ``../shared/data/shrec17`` beside the checkout."""
    shared = env.get("HANDSYN_SHARED_DATA")
    return (Path(shared) if shared else ROOT.parent / "shared" / "data") / "shrec17"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shrec", type=Path, default=default_shrec(),
                    help="SHREC'17 folder (default: $HANDSYN_SHARED_DATA/shrec17 or ../shared/data/shrec17)")
    ap.add_argument("-o", "--out", default="assembly_session")
    args = ap.parse_args()
    if not (args.shrec / "train_gestures.txt").is_file():   # before anything is written
        ap.error(f"no SHREC'17 folder at {args.shrec} (it holds train_gestures.txt and gesture_G/...): pass "
                 f"--shrec DIR or set HANDSYN_SHARED_DATA to the folder holding shrec17/")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    grab = read_shrec17(args.shrec, gestures=[1], fingers=[2], subjects=SUBJECTS[:6])
    expand = read_shrec17(args.shrec, gestures=[3], fingers=[2], subjects=SUBJECTS[:6])
    fist = np.concatenate([s.landmarks[-3:] for s in grab])
    open_ = np.concatenate([s.landmarks[-3:] for s in expand])
    StartStopSVM().fit(StartStopSVM.features(np.concatenate([fist, open_])),
                       ["start"] * len(fist) + ["stop"] * len(open_)).save(out / "ss.zip")
    train = read_shrec17(args.shrec, gestures=[5, 6], subjects=SUBJECTS)
    DynamicGestureModel("temporal").fit([s.landmarks for s in train],
                                        ["next" if s.gesture == 5 else "previous" for s in train]).save(out / "dyn.zip")
    test = read_shrec17(args.shrec, gestures=[5, 6], subjects=[26], fingers=[2])
    seqs = [s for s in test if s.gesture == 5][:2] + [s for s in test if s.gesture == 6][:1]
    rows, t, i = [], 0.0, 0
    for seq in seqs:   # open hands, then the closed left hand (start) while the right hand turns, then open
        for left, right in ([(open_[k], None) for k in range(5)]
                            + [(fist[k % len(fist)], r) for k, r in enumerate(seq.landmarks)]
                            + [(open_[k % len(open_)], None) for k in range(30)]):
            for hand, lm in (("Left", left), ("Right", right)):
                if lm is not None:
                    df = landmarks_to_frame(lm[None], world=lm[None])
                    df["handedness"], df["frame"], df["timestamp_ms"] = hand, i, t
                    rows.append(df)
            i += 1
            t += 33.0
    pd.concat(rows, ignore_index=True).to_csv(out / "session.csv", index=False)
    print(f"wrote {out}/ss.zip, {out}/dyn.zip, {out}/session.csv ({i} frames, {t / 1000:.1f} s)")


if __name__ == "__main__":
    main()
