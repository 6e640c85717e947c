"""Body gesture benchmarks on real MSRAction3D skeletons (prints a table, writes docs/results/body/bench_body.csv).

    python benchmarks/bench_body.py [--data ../shared/data] [--metric-learn-python /path/to/venv/bin/python]

1. Metric learning fit time on the same 300 x 33 matrix (MSRAction3D arm actions, the peak key frame's 11 upper-
   body joints relative to the shoulder centre, min-max scaled): our LMNN vs scikit-learn's NCA (LDA init; the
   baseline), and metric-learn 0.7's LMNN when ``--metric-learn-python`` points at a venv where it runs (it breaks
   on scikit-learn >= 1.8: ``force_all_finite``). Beside each: kNN (k = 3) accuracy on unseen subjects (odd
   subjects train, even test).
2. Predict time per sample, Table 3 form: kNN-LDA, kNN-LMNN and the energy classifier with 4 ... 14 training
   samples per class (12 classes), one sample per call and the whole test half in one call.
3. Per live frame: :class:`~handsyn.body.live.BodyStreamRecognizer` ``push`` with a decision on every
   frame (window 40, hop 1) for moving-pose-prototypes (the default), moving-pose, temporal-lda and keyframe-energy;
   median and p99.
One BLAS thread throughout (small matrices).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from handsyn.atomic import atomic_path
from handsyn.body.skeletons import MSR3D_UPPER_BODY_ACTIONS, read_msr3d
from handsyn.body import (LMNN, BodySequenceRecognizer, BodyStreamRecognizer, EnergyClassifier,
                          FusedFeatures, metric_knn)
from handsyn.body.evaluation import keyframe_rows

ROOT = Path(__file__).resolve().parents[1]
UPPER = ("head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
         "left_hand", "right_hand", "spine", "hip_center")

_ML_SCRIPT = """
import json, sys, time, numpy as np
from metric_learn import LMNN
d = np.load(sys.argv[1]); X, y = d["X"], d["y"]
t = []
for _ in range(3):
    t0 = time.perf_counter(); m = LMNN(n_neighbors=3, random_state=0).fit(X, y); t.append(time.perf_counter() - t0)
print(json.dumps({"fit_s": min(t), "L": m.components_.tolist()}))
"""


def _best(fn, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _knn_acc(Ztr, ytr, Zte, yte) -> float:
    from sklearn.neighbors import KNeighborsClassifier

    return 100.0 * float(np.mean(KNeighborsClassifier(3).fit(Ztr, ytr).predict(Zte) == yte))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--metric-learn-python", help="python of a venv with metric-learn 0.7 (and scikit-learn < 1.8)")
    ap.add_argument("-o", "--output", type=Path, default=ROOT / "docs" / "results" / "body" / "bench_body.csv")
    ap.add_argument("--parts", default="fit,predict,live",
                    help="comma-separated benches to run: fit, predict, live (all three by default)")
    args = ap.parse_args(argv)
    parts = {p.strip() for p in args.parts.split(",") if p.strip()}
    if not parts or parts - {"fit", "predict", "live"}:
        ap.error(f"--parts {args.parts!r}: use a comma-separated subset of fit, predict, live")
    threadpool_limits(1)

    msr = args.data / "kinect_skeletons" / "MSRAction3D"
    data = read_msr3d(msr, actions=MSR3D_UPPER_BODY_ACTIONS)
    rows: list[dict[str, object]] = []

    # 1. metric learning fit time, 300 x 33
    if "fit" in parts:
        _bench_fit(args, data, rows)
    if "predict" in parts:
        _bench_predict(data, rows)
    if "live" in parts:
        _bench_live(msr, rows)
    df = pd.DataFrame(rows)
    with pd.option_context("display.width", 160, "display.max_columns", 20):
        print(df.round(4).to_string(index=False))
    args.output.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.output) as tmp:
        df.round(5).to_csv(tmp, index=False)
    print(f"-> {args.output}")
    return 0


def _bench_fit(args: argparse.Namespace, data, rows: list[dict[str, object]]) -> None:
    from sklearn.neighbors import NeighborhoodComponentsAnalysis

    X, names = keyframe_rows(data, 1, UPPER, "shoulder_center")
    y = data.labels
    rng = np.random.default_rng(0)
    idx = np.sort(rng.choice(len(X), size=300, replace=False))
    feat = FusedFeatures(joint_names=names, descriptive_joints=UPPER, reference_joint="shoulder_center")
    F = feat.fit(X[idx]).transform(X[idx])
    yi = y[idx]
    print(f"1. metric learning on {F.shape[0]} x {F.shape[1]} (MSRAction3D arm actions, peak key frame)")
    odd = data.subjects[idx] % 2 == 1
    t_ours = _best(lambda: LMNN(k=3).fit(F, yi))
    n_nca = min(F.shape[1], len(np.unique(yi)) - 1)  # LDA init allows at most classes - 1 components
    t_nca = _best(lambda: NeighborhoodComponentsAnalysis(n_components=n_nca, init="lda", random_state=0).fit(F, yi))
    ours = LMNN(k=3).fit(F[odd], yi[odd])
    nca = NeighborhoodComponentsAnalysis(n_components=n_nca, init="lda", random_state=0).fit(F[odd], yi[odd])
    acc_e = _knn_acc(F[odd], yi[odd], F[~odd], yi[~odd])
    acc_o = _knn_acc(ours.transform(F[odd]), yi[odd], ours.transform(F[~odd]), yi[~odd])
    acc_n = _knn_acc(nca.transform(F[odd]), yi[odd], nca.transform(F[~odd]), yi[~odd])
    rows += [{"bench": "fit", "what": "LMNN (ours, L-BFGS)", "ms": 1e3 * t_ours, "knn_acc_unseen": acc_o},
             {"bench": "fit", "what": f"sklearn NCA (init=lda, {n_nca} components)", "ms": 1e3 * t_nca, "knn_acc_unseen": acc_n},
             {"bench": "fit", "what": "none (Euclidean)", "ms": 0.0, "knn_acc_unseen": acc_e}]
    if args.metric_learn_python:
        with tempfile.TemporaryDirectory() as tmp:
            np.savez(Path(tmp) / "d.npz", X=F, y=yi)
            res = subprocess.run([args.metric_learn_python, "-c", _ML_SCRIPT, str(Path(tmp) / "d.npz")],
                                 capture_output=True, text=True, timeout=600)
        if res.returncode == 0:
            out = json.loads(res.stdout.strip().splitlines()[-1])
            rows.append({"bench": "fit", "what": "metric-learn 0.7 LMNN", "ms": 1e3 * out["fit_s"],
                         "knn_acc_unseen": np.nan})
        else:
            print(f"   metric-learn row skipped: {res.stderr.strip().splitlines()[-1] if res.stderr else res.returncode}")
    else:
        print("   metric-learn row skipped: pass --metric-learn-python (it breaks on scikit-learn >= 1.8)")



def _bench_predict(data, rows: list[dict[str, object]]) -> None:
    """2. predict per sample, Table 3 form (12 classes, n per class from odd subjects, test on even subjects)."""
    rng = np.random.default_rng(1)
    y = data.labels
    Xk, need = keyframe_rows(data)
    odd_all = data.subjects % 2 == 1
    te = np.flatnonzero(~odd_all)
    for n in (4, 6, 8, 10, 12, 14):
        tr = np.concatenate([rng.choice(np.flatnonzero(odd_all & (y == c)), size=min(n, int((odd_all & (y == c)).sum())),
                                        replace=False) for c in np.unique(y)])
        f = FusedFeatures(joint_names=need).fit(Xk[tr])
        Ftr, Fte = f.transform(Xk[tr]), f.transform(Xk[te])
        for name, clf in (("KNN (LDA)", metric_knn("lda")), ("KNN (LMNN)", metric_knn("lmnn")),
                          ("Energy (LMNN)", EnergyClassifier())):
            clf.fit(Ftr, y[tr])
            one = _best(lambda: [clf.predict(Fte[i:i + 1]) for i in range(len(Fte))], 3) / len(Fte)
            batch = _best(lambda: clf.predict(Fte), 5) / len(Fte)
            rows.append({"bench": "predict", "what": name, "samples_per_class": n, "ms": 1e3 * one,
                         "ms_batched": 1e3 * batch})



def _bench_live(msr: Path, rows: list[dict[str, object]]) -> None:
    """3. per live frame: a decision on every frame over the last 40 (20 even-subject sequences end to end)."""
    full = read_msr3d(msr)
    trm = full.subjects % 2 == 1
    seqs = [full.sequences[i] for i in np.flatnonzero(trm)]
    stream = np.concatenate([full.sequences[i] for i in np.flatnonzero(~trm)[:20]])
    stream = stream[np.isfinite(stream).all(axis=(1, 2))]
    for method in ("moving-pose-prototypes", "moving-pose", "temporal-lda", "keyframe-energy"):
        m = BodySequenceRecognizer(method, reject=False).fit(seqs, full.labels[trm], full.joints)
        variants = [(method, None)]
        if method == "moving-pose":   # the named baseline: predict_proba on every whole window, no vote reuse
            variants.append(("moving-pose, no vote reuse (predict_proba per window)", m))
        for name, direct in variants:
            live = BodyStreamRecognizer(m, full.joints, window=40, hop=1)
            lat = []
            for i, frame in enumerate(stream):
                t0 = time.perf_counter()
                if direct is None:
                    live.push(frame, i / 15)
                elif i >= 39:
                    direct.predict_proba([stream[i - 39:i + 1]], full.joints)
                if i >= 40:
                    lat.append(time.perf_counter() - t0)
            lat = np.array(lat) * 1e3
            rows.append({"bench": "live frame", "what": name, "ms": float(np.median(lat)),
                         "ms_p99": float(np.percentile(lat, 99)), "frames": len(lat)})


if __name__ == "__main__":
    sys.exit(main())
