"""A real SHREC'17 command session shared by the live-loop tests: trained start/stop and dynamic-gesture models,
streams of two-hand frames, and the landmark table ``handsyn command-loop --table`` replays."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from conftest import shared_path

from handsyn.datasets.landmark_table import landmarks_to_frame
from handsyn.datasets.shrec17 import read_shrec17
from handsyn.gestures.dynamic import DynamicGestureModel, StartStopSVM, StreamFrame


def shrec_session_parts():
    """Start/stop SVM, dynamic model, closed and open hands ``(n, 21, 3)``, and subject 26's test sequences."""
    root = shared_path("shrec17")
    grab = read_shrec17(root, gestures=[1], fingers=[2], subjects=[2, 3, 4, 7, 8, 9])
    expand = read_shrec17(root, gestures=[3], fingers=[2], subjects=[2, 3, 4, 7, 8, 9])
    fist = np.concatenate([s.landmarks[-3:] for s in grab])       # end of a grab: closed hand = start pose
    open_ = np.concatenate([s.landmarks[-3:] for s in expand])    # end of an expand: open hand = anything else
    ss = StartStopSVM().fit(StartStopSVM.features(np.concatenate([fist, open_])),
                            ["start"] * len(fist) + ["stop"] * len(open_))
    train = read_shrec17(root, gestures=[5, 6], subjects=[2, 3, 4, 7, 8, 9, 10, 11, 12])
    dyn = DynamicGestureModel("temporal").fit([s.landmarks for s in train],
                                              ["next" if s.gesture == 5 else "previous" for s in train])
    test = read_shrec17(root, gestures=[5, 6], subjects=[26], fingers=[2])
    return ss, dyn, fist, open_, test


def gesture_stream(fist, open_, gesture, t0=0.0, bad_every=0):
    """Frames 33 ms apart: open left hand, then the closed left hand while the right hand plays ``gesture``, then
    open again; with ``bad_every`` some right hands are NaN. Returns the frames and the next timestamp (ms)."""
    frames, t = [], t0
    for i in range(5):
        frames.append(StreamFrame(t, open_[i], None))
        t += 33
    for i, r in enumerate(gesture):
        left = fist[i % len(fist)]
        if bad_every and i % bad_every == 3:
            r = np.full((21, 3), np.nan)  # a bad frame: skipped and counted
        frames.append(StreamFrame(t, left, r))
        t += 33
    for i in range(5):
        frames.append(StreamFrame(t, open_[i], None))
        t += 33
    return frames, t


def write_session_table(frames, path: Path) -> Path:
    """Write ``frames`` as the landmark table (one row per hand and frame) ``command-loop --table`` reads."""
    rows = []
    for i, f in enumerate(frames):
        for hand, lm in (("Left", f.left), ("Right", f.right)):
            if lm is not None:
                df = landmarks_to_frame(lm[None], world=lm[None])
                df["handedness"], df["frame"], df["timestamp_ms"] = hand, i, f.timestamp_ms
                rows.append(df)
    pd.concat(rows, ignore_index=True).to_csv(path, index=False)
    return path
