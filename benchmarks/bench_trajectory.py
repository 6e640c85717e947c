"""Which method for trajectory tables (``--format trajectory``)? Subject-disjoint accuracy on real trajectories.

    python benchmarks/bench_trajectory.py [--data ../shared/data] [--methods temporal,temporal-lda,...]

Benchmarks (all through the trajectory-table reader, :func:`handsyn.datasets.trajectory.trajectories_from_frame`,
so the numbers are those of ``handsyn train dynamic --format trajectory``):

- SHREC'17 (20 subjects, 2800 sequences): the palm centre and the index fingertip of each recording as a
  trajectory table (``sequence, label, subject, t, x, y, z``, metres); 5-fold by subject (GroupKFold), the 14
  gestures and the 10 gestures defined by the hand's path (5-14: rotations, swipes, shake -- grab, tap, expand and
  pinch move the fingers, not the hand), with z and without (x, y only: a camera's image plane).
- point_history.csv (Kazuhito, the index fingertip, 16 steps; no subjects): split by its order (first 75 % of each
  class train, last 20 % test after a 5 % gap).

Prints one table: method x benchmark accuracy (%), and the fit time.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from handsyn.datasets.point_history import read_point_history
from handsyn.datasets.shrec17 import SHREC_GESTURES, read_shrec17
from handsyn.datasets.trajectory import trajectories_from_frame
from handsyn.gestures.dynamic import DynamicGestureModel, fold_indices

ROOT = Path(__file__).resolve().parents[1]
# name -> (DynamicGestureModel method, classifier params)
CANDIDATES = {
    "temporal": ("temporal", {}),  # logistic regression on the temporal descriptor
    "temporal-lda": ("temporal", {"classifier": "lda"}),
    "temporal-mlp": ("temporal", {"classifier": "mlp", "alpha": 1e-2}),
    # = temporal-ensemble for trajectories, the default (chosen by this benchmark)
    "temporal-lda+mlp": ("temporal", {"classifier": "lda+mlp", "alpha": 1.0}),
    "hmm-global": ("hmm-global", {}),
}


def shrec_trajectory_frame(root: Path, point: str, dims: int) -> pd.DataFrame:
    """SHREC'17 as a long trajectory table of the palm centre or the index fingertip (metres)."""
    rows = []
    for s in read_shrec17(root):
        p = s.palm if point == "palm" else s.landmarks[:, 8]
        n = len(p)
        d = {"sequence": s.id, "label": SHREC_GESTURES[s.gesture], "subject": s.subject,
             "t": np.arange(n) / 30.0, "x": p[:, 0], "y": p[:, 1]}
        if dims == 3:
            d["z"] = p[:, 2]
        rows.append(pd.DataFrame(d))
    return pd.concat(rows, ignore_index=True)


def subject_cv(df: pd.DataFrame, method: str, params: dict, keep: set[str] | None = None) -> tuple[float, float]:
    ts = trajectories_from_frame(df, "shrec17 trajectories")
    idx = np.arange(len(ts.ids)) if keep is None else np.flatnonzero(np.isin(ts.labels, sorted(keep)))
    seqs = [ts.trajectories[i] for i in idx]
    y, g = ts.labels[idx], ts.subjects[idx]
    fold = fold_indices(y, 5, groups=g)
    right, secs = 0, 0.0
    for k in range(5):
        tr, te = np.flatnonzero(fold != k), np.flatnonzero(fold == k)
        t0 = time.perf_counter()
        m = DynamicGestureModel(method, input_kind="trajectory", classifier_params=params)
        m.fit([seqs[i] for i in tr], y[tr])
        secs += time.perf_counter() - t0
        pred, _ = m.predict([seqs[i] for i in te], margin=0.0)
        right += int((pred == y[te]).sum())
    return 100.0 * right / len(y), secs / 5


def history_by_order(path: Path, method: str, params: dict) -> float:
    ph = read_point_history(path)
    frame = pd.DataFrame({"sequence": np.repeat(ph.ids, ph.points.shape[1]),
                          "label": np.repeat(ph.labels, ph.points.shape[1]),
                          "x": ph.points[..., 0].ravel(), "y": ph.points[..., 1].ravel()})
    ts = trajectories_from_frame(frame, str(path))
    tr, te = [], []
    for c in np.unique(ts.labels):
        i = np.flatnonzero(ts.labels == c)
        tr += list(i[: int(0.75 * len(i))])
        te += list(i[int(0.8 * len(i)):])
    m = DynamicGestureModel(method, input_kind="trajectory", classifier_params=params)
    m.fit([ts.trajectories[i] for i in tr], ts.labels[tr])
    pred, _ = m.predict([ts.trajectories[i] for i in te], margin=0.0)
    return 100.0 * float(np.mean(pred == ts.labels[te]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=str(ROOT / ".." / "shared" / "data"))
    ap.add_argument("--methods", default=",".join(CANDIDATES))
    args = ap.parse_args()
    data = Path(args.data)
    motion = {SHREC_GESTURES[g] for g in range(5, 15)}
    frames = {(pt, d): shrec_trajectory_frame(data / "shrec17", pt, d) for pt in ("palm", "index") for d in (3, 2)}
    rows = []
    with threadpool_limits(1):
        for name in args.methods.split(","):
            method, params = CANDIDATES[name]
            row = {"method": name}
            for (pt, d), df in frames.items():
                acc, secs = subject_cv(df, method, params, motion)
                row[f"shrec10 {pt} {d}D"] = round(acc, 1)
                row[f"fit s ({pt} {d}D)"] = round(secs, 2)
            acc14, _ = subject_cv(frames[("palm", 3)], method, params)
            row["shrec14 palm 3D"] = round(acc14, 1)
            row["point_history by order"] = round(history_by_order(
                data / "mediapipe_keypoints" / "point_history.csv", method, params), 1)
            rows.append(row)
            print(pd.DataFrame([row]).to_string(index=False), flush=True)
    table = pd.DataFrame(rows)
    print("\nsubject-disjoint 5-fold on SHREC'17 (20 subjects) as trajectory tables; point_history split by order")
    print(table.drop(columns=[c for c in table.columns if c.startswith("fit s")][1:]).to_string(index=False))


if __name__ == "__main__":
    main()
