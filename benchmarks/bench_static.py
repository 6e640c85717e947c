"""Choose the static-gesture classifier by measurement, and compare it with the paper's finger-state rules.

Run: ``python benchmarks/bench_static.py [--shared ../shared/data] [--out docs/results/static] [--quick]``

Every number comes from a split that never tests on a frame next to a training frame:

- ``asl_letters`` (one recording per letter, consecutive webcam frames, probably one signer; no second signer or
  session exists in the data, so the splits are by time):
  * **later block** (the default's split): each letter's first 60 % of frames train, the last 30 % test (10 % gap);
  * **earlier block**: the reverse, the last 60 % train and the first 30 % test (10 % gap);
  * **halves**: the first 50 % train, the last 50 % test (no gap);
- ``mediapipe_keypoints/keypoint.csv`` (3 classes, both hands, unknown subjects): stratified 5-fold (random
  frames: neighbouring frames land on both sides, so it rewards memorising), and the same two blocks by time
  (row order within each class, the order Kazuhito's logger appends frames in): **later block** and **earlier
  block** (60 % train, 10 % gap, 30 % test), and **last 20 %** (the first 75 % train, 5 % gap: the split by time
  of ``handsyn train static``'s held-out score).

Table 1 compares :class:`handsyn.gestures.StaticGestureClassifier` configurations (model x feature set), all of
which a model file can hold; the default of ``handsyn train static`` is the one with the best mean over the six
splits by time (three ASL, three keypoint.csv) among those that reach the aim of 99.5 % on the ASL later block. Table 2 compares further scikit-learn candidates on the same
features and splits, storable or not. With ``--out`` it writes the default's confusion matrix (PNG, CSV) and a ``results.json``.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.linear_model import LogisticRegression
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
from threadpoolctl import threadpool_limits

from handsyn.datasets import landmarks_array, read_asl_letters, read_kazuhito_keypoints
from handsyn.evaluation import confusion_table, kfold_splits, time_block_splits
from handsyn.gestures import StaticGestureClassifier, StaticRuleRecognizer, load_rules
from handsyn.gestures.evaluation import plot_confusion, rule_accuracy
from handsyn.gestures.static_classifier import DEFAULT_FEATURES, DEFAULT_MODEL, static_features
from handsyn.hand import normalize_landmarks

ROOT = Path(__file__).resolve().parents[1]

CONFIGS: tuple[tuple[str, str], ...] = (
    ("lda-shrinkage", "landmarks+angles"), ("auto", "landmarks+angles"), ("lda-shrinkage", "landmarks"),
    ("mlp", "landmarks+angles"), ("mlp", "landmarks"), ("lda", "landmarks+angles"), ("lda", "landmarks"),
    ("logreg", "landmarks"), ("knn", "landmarks"),
)
QUICK = (("lda-shrinkage", "landmarks+angles"), ("lda-shrinkage", "landmarks"), ("lda", "landmarks"))

CANDIDATES = {  # scikit-learn models on the same standardised features; "storable": a model file can hold it
    "1-nn": (lambda: KNeighborsClassifier(n_neighbors=1), True),
    "3-nn": (lambda: KNeighborsClassifier(n_neighbors=3), True),
    "svm rbf (C 10)": (lambda: SVC(C=10.0), False),
    "svm linear (C 1)": (lambda: SVC(C=1.0, kernel="linear"), False),
    "lda, eigen, shrinkage 0.1": (lambda: LinearDiscriminantAnalysis(solver="eigen", shrinkage=0.1), True),
    "lda, lsqr, shrinkage 0.01": (lambda: LinearDiscriminantAnalysis(solver="lsqr", shrinkage=0.01), True),
}


def _block(labels: pd.Series, order: pd.Series, train: float, gap: float) -> tuple[np.ndarray, np.ndarray]:
    [(tr, te)] = time_block_splits(labels, order, train, gap)
    return tr, te


def asl_splits(asl: pd.DataFrame) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The three splits by time of the ASL letters (see the module docstring)."""
    return {"later block": _block(asl["label"], asl["frame"], 0.6, 0.1),
            "earlier block": _block(asl["label"], -asl["frame"], 0.6, 0.1),
            "halves": _block(asl["label"], asl["frame"], 0.5, 0.0)}


def kp_splits(kp: pd.DataFrame) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """keypoint.csv's two blocks by time (row order within each class)."""
    return {"later block": _block(kp["label"], kp["frame"], 0.6, 0.1),
            "earlier block": _block(kp["label"], -kp["frame"], 0.6, 0.1),
            "last 20 %": _block(kp["label"], kp["frame"], 0.75, 0.05)}


def kp_folds(kp: pd.DataFrame) -> list[tuple[np.ndarray, np.ndarray]]:
    return list(kfold_splits(kp["label"], 5, seed=0))


def measure_config(model: str, features: str, asl: pd.DataFrame, kp: pd.DataFrame) -> dict:
    """Accuracy of one classifier configuration on every split, fit time and predict cost on the later block."""
    y, yk = asl["label"].to_numpy(), kp["label"].to_numpy()
    out: dict = {"model": model, "feature_set": features}
    for split, (tr, te) in asl_splits(asl).items():
        t0 = time.perf_counter()
        clf = StaticGestureClassifier(model=model, feature_set=features).fit_table(asl.iloc[tr])
        fit_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        pred, _ = clf.predict_table(asl.iloc[te])
        pred_us = (time.perf_counter() - t0) / len(te) * 1e6
        out[f"asl {split}"] = float(np.mean(pred == y[te]))
        out[f"asl {split} chose"] = clf.model_
        if split == "later block":
            out["fit_s"], out["predict_us_per_row"] = fit_s, pred_us
    for split, (tr, te) in kp_splits(kp).items():
        clf = StaticGestureClassifier(model=model, feature_set=features).fit_table(kp.iloc[tr])
        out[f"keypoint {split}"] = float(np.mean(clf.predict_table(kp.iloc[te])[0] == yk[te]))
        out[f"keypoint {split} chose"] = clf.model_
    out["mean of splits by time"] = float(np.mean([out[f"asl {k}"] for k in asl_splits(asl)]
                                                  + [out[f"keypoint {k}"] for k in kp_splits(kp)]))
    accs, chose = [], []
    for a, b in kp_folds(kp):
        c = StaticGestureClassifier(model=model, feature_set=features).fit_table(kp.iloc[a])
        accs.append(float(np.mean(c.predict_table(kp.iloc[b])[0] == yk[b])))
        chose.append(c.model_)
    out["keypoint 5-fold"], out["keypoint 5-fold std"] = float(np.mean(accs)), float(np.std(accs))
    out["keypoint chose"] = sorted(set(chose))
    return out


def compare_candidates(asl: pd.DataFrame, kp: pd.DataFrame, features: str) -> dict[str, dict[str, float]]:
    """Accuracy of each scikit-learn candidate on the same features (standardised) and splits."""
    X = static_features(normalize_landmarks(landmarks_array(asl, 3)), features)
    Xk = static_features(normalize_landmarks(landmarks_array(kp, 2)), features)
    y, yk = asl["label"].to_numpy(), kp["label"].to_numpy()
    out = {}
    for name, (make, storable) in CANDIDATES.items():
        row: dict = {"storable": storable}
        for split, (tr, te) in asl_splits(asl).items():
            pipe = make_pipeline(StandardScaler(), make()).fit(X[tr], y[tr])
            row[f"asl {split}"] = float(np.mean(pipe.predict(X[te]) == y[te]))
        for split, (tr, te) in kp_splits(kp).items():
            pipe = make_pipeline(StandardScaler(), make()).fit(Xk[tr], yk[tr])
            row[f"keypoint {split}"] = float(np.mean(pipe.predict(Xk[te]) == yk[te]))
        row["keypoint 5-fold"] = float(np.mean([np.mean(make_pipeline(StandardScaler(), make()).fit(
            Xk[a], yk[a]).predict(Xk[b]) == yk[b]) for a, b in kp_folds(kp)]))
        out[name] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--quick", action="store_true", help="only the LDA configurations, no candidate table")
    args = ap.parse_args()
    asl = read_asl_letters(args.shared / "asl_letters" / "asl_letters.csv")
    kp = read_kazuhito_keypoints(args.shared / "mediapipe_keypoints" / "keypoint.csv")
    splits = asl_splits(asl)
    print(f"asl_letters: {len(asl)} rows, 26 letters, one recording each; splits by time: "
          + "; ".join(f"{k} {len(tr)} train / {len(te)} test" for k, (tr, te) in splits.items()))
    print(f"keypoint.csv: {len(kp)} rows, 3 classes, stratified 5-fold\n")
    with threadpool_limits(1):
        rows = [measure_config(m, f, asl, kp) for m, f in (QUICK if args.quick else CONFIGS)]
    print("| model | features | ASL later block | ASL earlier block | ASL halves | keypoint.csv later block "
          "| keypoint.csv earlier block | keypoint.csv last 20 % | mean by time | keypoint.csv 5-fold (random frames) "
          "| fit (s) | predict (us/row) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        chose = (" (chose: ASL " + "/".join(r[f"asl {k} chose"] for k in splits) + "; keypoint.csv blocks "
                 + "/".join(r[f"keypoint {k} chose"] for k in kp_splits(kp)) + "; folds "
                 + ", ".join(r["keypoint chose"]) + ")") if r["model"] == "auto" else ""
        print(f"| {r['model']}{chose} | {r['feature_set']} | {r['asl later block']:.4f} | "
              f"{r['asl earlier block']:.4f} | {r['asl halves']:.4f} | {r['keypoint later block']:.4f} | "
              f"{r['keypoint earlier block']:.4f} | {r['keypoint last 20 %']:.4f} | "
              f"{r['mean of splits by time']:.4f} | {r['keypoint 5-fold']:.4f} ± "
              f"{r['keypoint 5-fold std']:.4f} | {r['fit_s']:.2f} | {r['predict_us_per_row']:.1f} |")
    tr, te = splits["later block"]
    letters = [r.gesture for r in load_rules() if r.kind == "letter"]
    # the image size is not recorded; we assume a 4:3 webcam (640x480): the rules need isotropic coordinates
    rule_res = rule_accuracy(StaticRuleRecognizer(gestures=letters), asl.iloc[te], image_size=(640, 480))
    rule_all = rule_accuracy(StaticRuleRecognizer(), asl.iloc[te], image_size=(640, 480))
    print(f"| rules (paper, {rule_res['n_letters']} letters) | – | {rule_res['exact']:.3f} exact, "
          f"{rule_res['group']:.3f} up to indistinguishable groups" + " | –" * 9 + " |")
    print(f"| rules, all 33 gestures allowed | – | {rule_all['exact']:.3f} exact, {rule_all['group']:.3f} by group"
          + " | –" * 9 + " |")
    cand: dict = {}
    if not args.quick:
        with threadpool_limits(1):
            cand = compare_candidates(asl, kp, DEFAULT_FEATURES)
        print(f"\n| candidate (features {DEFAULT_FEATURES}, same splits) | storable | ASL later block "
              "| ASL earlier block | ASL halves | keypoint.csv later block | keypoint.csv earlier block "
              "| keypoint.csv last 20 % | keypoint.csv 5-fold |")
        print("|---|---|---|---|---|---|---|---|---|")
        for name, r in cand.items():
            print(f"| {name} | {'yes' if r['storable'] else 'no'} | {r['asl later block']:.4f} | "
                  f"{r['asl earlier block']:.4f} | {r['asl halves']:.4f} | {r['keypoint later block']:.4f} | "
                  f"{r['keypoint earlier block']:.4f} | {r['keypoint last 20 %']:.4f} | {r['keypoint 5-fold']:.4f} |")
    print("\nrules, most confused letters:", ", ".join(f"{a}→{b} ({n})" for a, b, n in rule_res["confusions"][:8]))
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        with threadpool_limits(1):
            clf = StaticGestureClassifier().fit_table(asl.iloc[tr])
        pred, _ = clf.predict_table(asl.iloc[te])
        table = confusion_table(asl["label"].to_numpy()[te], pred)
        plot_confusion(table, args.out / "asl_letters_confusion.png",
                       title=f"ASL letters, default model ({DEFAULT_MODEL}: {clf.model_}, {DEFAULT_FEATURES}), "
                             "later block of frames")
        table.to_csv(args.out / "asl_letters_confusion.csv")
        (args.out / "results.json").write_text(json.dumps(
            {"default": {"model": DEFAULT_MODEL, "feature_set": DEFAULT_FEATURES, "chose": clf.model_,
                         "selection": clf.selection_},
             "configs": rows, "candidates": cand, "rules_letters": rule_res, "rules_all33": rule_all}, indent=2))
        print(f"\nwrote {args.out}/asl_letters_confusion.png, asl_letters_confusion.csv, results.json")


if __name__ == "__main__":
    main()
