"""Which method for trajectory tables (``--format trajectory``)? Subject-disjoint accuracy, clean and stressed.

    python benchmarks/bench_trajectory.py [--data ../shared/data] [--methods temporal-ensemble,trajectory,...]
                                          [--benches shrec10-palm,...] [--conditions clean,scale0.5,...]

Benchmarks (all through the trajectory-table reader, :func:`handsyn.datasets.trajectory.trajectories_from_frame`,
so the numbers are those of ``handsyn train dynamic --format trajectory``):

- SHREC'17 (the 20 subjects of the official training folder, 1 960 sequences here): the palm centre or the index
  fingertip of each recording as a trajectory table (``sequence, label, subject, t, x, y, z``, metres, 30 Hz);
  5-fold by subject (GroupKFold): ``shrec10-palm`` / ``shrec10-index`` the 10 gestures defined by the hand's path
  (5-14: rotations, swipes, shake -- grab, tap, expand and pinch move the fingers, not the hand),
  ``shrec10-palm-xy`` the same without z, ``shrec14-palm`` all 14.
- ``history``: point_history.csv (Kazuhito, the index fingertip, 16 steps; *no subjects*): split by its order
  (first 75 % of each class train, last 20 % test after a 5 % gap).

Models are trained on the clean training folds; every held-out sequence is then scored clean and under each stress
(the changes an unseen person or another sensor brings):

``scale0.5`` / ``scale2``  positions x 0.5 / x 2 (a smaller / larger gesture, another unit);
``time0.5`` / ``time2``    resampled in time to half / twice the samples (faster or slower, another frame rate);
``zdrop``                 z removed (a camera's image plane; 3-D benchmarks only);
``jitter``                Gaussian noise, sd 2 % of the path's extent (tremor, tracker noise);
``idle``                  30 % of the length added as a still hand (sd 0.3 % of the extent) before and after;
``z10``                   z x 10 (depth in another unit; 3-D only; reported, not in the mean).

The printed ``mean`` is over clean + the stresses except ``z10``. The default was chosen by the mean over the
subject-disjoint SHREC'17 benchmarks (docs/dynamic.md).
"""
from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from handsyn.datasets.point_history import read_point_history
from handsyn.datasets.shrec17 import SHREC_GESTURES, read_shrec17
from handsyn.datasets.trajectory import trajectories_from_frame
from handsyn.evaluation import fold_numbers, kfold_splits
from handsyn.gestures.dynamic import DynamicGestureModel
from handsyn.gestures.dynamic.trajectory_path import normalize_path

try:
    import numba
except ImportError:  # DTW then runs as plain Python (slow)
    numba = None

ROOT = Path(__file__).resolve().parents[1]
CONDITIONS = ("clean", "scale0.5", "scale2", "time0.5", "time2", "zdrop", "jitter", "idle", "z10")
BENCHES = ("shrec10-palm", "shrec10-index", "shrec10-palm-xy", "shrec14-palm", "history")
MOTION = {SHREC_GESTURES[g] for g in range(5, 15)}

# name -> (DynamicGestureModel method, classifier params); "dollar1" and "dtw1" are template matchers below
CANDIDATES: dict[str, tuple[str, dict]] = {
    "temporal-ensemble": ("temporal-ensemble", {}),   # the trajectory default before this benchmark
    "trajectory": ("trajectory", {}),                 # the default now
    "trajectory-no-extent": ("trajectory", {"extent": False}),
    "trajectory-exact-extent": ("trajectory", {"extent_jitter": 0.0}),   # log extent not jittered in training
    "trajectory-no-trim": ("trajectory", {"idle_fraction": 0.0}),
    "trajectory-lda": ("trajectory", {"classifier": "lda"}),
    "dollar1": ("", {}),   # $1-recogniser style: 64 normalised points, Euclidean 1-NN (no rotation invariance)
    "dtw1": ("", {}),      # DTW (Sakoe-Chiba band 20 %) 1-NN on 32 normalised points
}


def _dtw_many(q: np.ndarray, templates: np.ndarray, band: int) -> np.ndarray:
    """DTW distance of one path (n, d) to each template (m, n, d), Euclidean local cost, band ``band``."""
    n = q.shape[0]
    out = np.empty(templates.shape[0])
    C = np.empty((n + 1, n + 1))
    for k in range(templates.shape[0]):
        C[:] = np.inf
        C[0, 0] = 0.0
        for i in range(1, n + 1):
            for j in range(max(1, i - band), min(n, i + band) + 1):
                d = 0.0
                for c in range(q.shape[1]):
                    e = q[i - 1, c] - templates[k, j - 1, c]
                    d += e * e
                C[i, j] = np.sqrt(d) + min(C[i - 1, j], C[i, j - 1], C[i - 1, j - 1])
        out[k] = C[n, n]
    return out


if numba is not None:
    _dtw_many = numba.njit(cache=True)(_dtw_many)


class TemplateMatcher:
    """1-NN on normalised paths: Euclidean (``dollar1``, 64 points) or DTW (``dtw1``, 32 points); planar too."""

    def __init__(self, kind: str):
        self.kind = kind
        self.n = 64 if kind == "dollar1" else 32

    def _paths(self, seqs: list[np.ndarray]) -> np.ndarray:
        return np.stack([normalize_path(s, self.n, time_share=False) for s in seqs])

    def fit(self, seqs: list[np.ndarray], y: np.ndarray) -> "TemplateMatcher":
        self.y = np.asarray(y)
        d = seqs[0].shape[1]
        self.templates = {k: self._paths([s[:, :k] for s in seqs]) for k in ({d, 2} if d == 3 else {d})}
        return self

    def predict(self, seqs: list[np.ndarray], margin: float = 0.0) -> tuple[np.ndarray, None]:
        Q = self._paths(seqs)
        T = self.templates[Q.shape[2]]
        if self.kind == "dollar1":
            q, t = Q.reshape(len(Q), -1), T.reshape(len(T), -1)
            dist = (q ** 2).sum(1)[:, None] - 2 * q @ t.T + (t ** 2).sum(1)[None]
            return self.y[dist.argmin(1)], None
        band = max(1, int(0.2 * self.n))
        return self.y[[int(_dtw_many(np.ascontiguousarray(x), T, band).argmin()) for x in Q]], None


def make_model(name: str):
    if name in ("dollar1", "dtw1"):
        return TemplateMatcher(name)
    method, params = CANDIDATES[name]
    return DynamicGestureModel(method, input_kind="trajectory", classifier_params=params)


def shrec_trajectory_frame(root: Path, point: str, dims: int) -> pd.DataFrame:
    """SHREC'17 as a long trajectory table of the palm centre or the index fingertip (metres)."""
    rows = []
    for s in read_shrec17(root):
        p = s.palm if point == "palm" else s.landmarks[:, 8]
        d = {"sequence": s.id, "label": SHREC_GESTURES[s.gesture], "subject": s.subject,
             "t": np.arange(len(p)) / 30.0, "x": p[:, 0], "y": p[:, 1]}
        if dims == 3:
            d["z"] = p[:, 2]
        rows.append(pd.DataFrame(d))
    return pd.concat(rows, ignore_index=True)


def load_bench(data: Path, bench: str) -> tuple[list[np.ndarray], np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    """Trajectories, labels and (train, test) index pairs of one benchmark."""
    if bench == "history":
        ph = read_point_history(data / "mediapipe_keypoints" / "point_history.csv")
        steps = ph.points.shape[1]
        frame = pd.DataFrame({"sequence": np.repeat(ph.ids, steps), "label": np.repeat(ph.labels, steps),
                              "x": ph.points[..., 0].ravel(), "y": ph.points[..., 1].ravel()})
        ts = trajectories_from_frame(frame, "point_history")
        tr, te = [], []
        for c in np.unique(ts.labels):
            i = np.flatnonzero(ts.labels == c)
            tr += list(i[: int(0.75 * len(i))])
            te += list(i[int(0.8 * len(i)):])
        return ts.trajectories, ts.labels, [(np.asarray(tr), np.asarray(te))]
    kind, point = bench.split("-")[:2]
    frame = shrec_trajectory_frame(data / "shrec17", point, 2 if bench.endswith("-xy") else 3)
    ts = trajectories_from_frame(frame, "shrec17 trajectories")
    keep = np.flatnonzero(np.isin(ts.labels, sorted(MOTION))) if kind == "shrec10" else np.arange(len(ts.ids))
    seqs = [ts.trajectories[i] for i in keep]
    y, g = ts.labels[keep], ts.subjects[keep]
    fold = fold_numbers(kfold_splits(y, 5, groups=g), len(y))
    return seqs, y, [(np.flatnonzero(fold != k), np.flatnonzero(fold == k)) for k in range(5)]


def _stretch(p: np.ndarray, factor: float) -> np.ndarray:
    n = max(2, int(round(len(p) * factor)))
    src, dst = np.linspace(0, 1, len(p)), np.linspace(0, 1, n)
    return np.column_stack([np.interp(dst, src, p[:, j]) for j in range(p.shape[1])])


def stress(p: np.ndarray, condition: str, seed: int) -> np.ndarray:
    """One held-out trajectory (T, d) under a stress condition (see the module docstring)."""
    rng = np.random.default_rng(seed)
    extent = float(np.ptp(p, axis=0).max()) or 1.0
    if condition == "clean":
        return p
    if condition.startswith("scale"):
        return p * float(condition[5:])
    if condition.startswith("time"):
        return _stretch(p, float(condition[4:]))
    if condition == "zdrop":
        return p[:, :2]
    if condition == "z10":
        return p * np.array([1.0, 1.0, 10.0])
    if condition == "jitter":
        return p + rng.normal(0, 0.02 * extent, p.shape)
    if condition == "idle":
        m = max(2, int(round(0.3 * len(p))))
        return np.vstack([p[:1] + rng.normal(0, 0.003 * extent, (m, p.shape[1])), p,
                          p[-1:] + rng.normal(0, 0.003 * extent, (m, p.shape[1]))])
    raise ValueError(f"unknown condition {condition!r}")


def evaluate(seqs: list[np.ndarray], y: np.ndarray, folds, name: str, conditions: list[str]
             ) -> tuple[dict[str, float], float]:
    """Accuracy (%) per condition over all held-out sequences, and the mean fit time (s)."""
    stressed = {c: [stress(s, c, i) for i, s in enumerate(seqs)] for c in conditions}
    right = dict.fromkeys(conditions, 0)
    n, secs = 0, 0.0
    for tr, te in folds:
        t0 = time.perf_counter()
        m = make_model(name).fit([seqs[i] for i in tr], y[tr])
        secs += time.perf_counter() - t0
        n += len(te)
        for c in conditions:
            seq_c = [stressed[c][i] for i in te]
            if c == "zdrop" and name == "temporal-ensemble":   # no planar model: a user zero-fills z
                seq_c = [np.column_stack([s, np.zeros(len(s))]) for s in seq_c]
            right[c] += int((m.predict(seq_c, margin=0.0)[0] == y[te]).sum())
    return {c: 100.0 * right[c] / n for c in conditions}, secs / len(folds)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=str(ROOT / ".." / "shared" / "data"))
    ap.add_argument("--methods", default="temporal-ensemble,trajectory,dollar1,dtw1")
    ap.add_argument("--benches", default=",".join(BENCHES))
    ap.add_argument("--conditions", default=",".join(CONDITIONS))
    args = ap.parse_args()
    data = Path(args.data)
    warnings.filterwarnings("ignore", category=RuntimeWarning)
    rows = []
    with threadpool_limits(1):
        for bench in args.benches.split(","):
            seqs, y, folds = load_bench(data, bench)
            conds = [c for c in args.conditions.split(",") if seqs[0].shape[1] == 3 or c not in ("zdrop", "z10")]
            for name in args.methods.split(","):
                acc, secs = evaluate(seqs, y, folds, name, conds)
                row = {"bench": bench, "method": name, **{c: round(v, 1) for c, v in acc.items()},
                       "mean": round(float(np.mean([v for c, v in acc.items() if c != "z10"])), 1),
                       "fit s": round(secs, 2)}
                rows.append(row)
                print(pd.DataFrame([row]).to_string(index=False, header=len(rows) == 1), flush=True)
    table = pd.DataFrame(rows)
    print("\nSHREC'17: 5-fold by subject (20 subjects); history: split by order (no subjects). Accuracy %, "
          "models trained clean, held-out sequences scored clean and stressed; mean = clean + stresses but z10")
    print(table.to_string(index=False))
    shrec = table[table["bench"].str.startswith("shrec")]
    if len(shrec):
        print("\nmean over the SHREC'17 benchmarks (the choice of the default):")
        print(shrec.groupby("method", sort=False)["mean"].mean().round(1).to_string())


if __name__ == "__main__":
    main()
