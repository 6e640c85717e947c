"""Choose the static-gesture classifier by measurement, and compare it with the paper's finger-state rules.

Run: ``python benchmarks/bench_static.py [--shared ../shared/data] [--out docs/results/static]``

Prints a table of accuracy per model on
- ``asl_letters``: trained on the first 60 % of each letter's frames, tested on the last 30 % (a 10 % gap
  between; never a random frame split, rows are consecutive video frames);
- ``mediapipe_keypoints/keypoint.csv``: stratified 5-fold cross-validation;
and the rules' accuracy on the letters they cover (exact, and up to their indistinguishable groups). With
``--out`` it writes the confusion matrix of the default model as a PNG and a ``results.json``.

A second table compares candidate classifiers on the same split and the same features (normalised landmarks,
:func:`handsyn.hand.normalize_landmarks`, flattened x, y, z): the MLP, LDA, k-NN (k = 1, 3, 5), logistic
regression and an RBF SVM; the default of ``handsyn train static`` is the best of those a model file can hold.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import StratifiedKFold
from sklearn.neighbors import KNeighborsClassifier
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
from threadpoolctl import threadpool_limits

from handsyn.datasets import landmarks_array, read_asl_letters, read_kazuhito_keypoints, temporal_block_split
from handsyn.gestures import MODELS, StaticGestureClassifier, StaticRuleRecognizer, load_rules
from handsyn.gestures.evaluation import confusion_table, plot_confusion, rule_accuracy
from handsyn.hand import normalize_landmarks

CANDIDATES = {
    "mlp (128, alpha 0.1)": lambda: MLPClassifier(hidden_layer_sizes=(128,), alpha=0.1, max_iter=600,
                                                  random_state=0),
    "lda": LinearDiscriminantAnalysis,
    # not storable yet: handsyn.persist saves the svd solver's LDA only (lsqr has no scalings_/xbar_)
    "lda, shrinkage (lsqr, auto)": lambda: LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto"),
    "1-nn": lambda: KNeighborsClassifier(n_neighbors=1),
    "3-nn": lambda: KNeighborsClassifier(n_neighbors=3),
    "5-nn": lambda: KNeighborsClassifier(n_neighbors=5),
    "logreg (C 10)": lambda: LogisticRegression(C=10.0, max_iter=2000),
    "svm rbf (C 10)": lambda: SVC(C=10.0),
}


def compare_candidates(asl, tr: np.ndarray, te: np.ndarray) -> dict[str, float]:
    """Accuracy of each candidate on the later block, on standardised normalised landmarks."""
    X = normalize_landmarks(landmarks_array(asl, 3)).reshape(len(asl), -1)
    y = asl.label.to_numpy()
    out = {}
    for name, make in CANDIDATES.items():
        pipe = make_pipeline(StandardScaler(), make()).fit(X[tr], y[tr])
        out[name] = float(np.mean(pipe.predict(X[te]) == y[te]))
    return out

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    asl = read_asl_letters(args.shared / "asl_letters" / "asl_letters.csv")
    kp = read_kazuhito_keypoints(args.shared / "mediapipe_keypoints" / "keypoint.csv")
    tr, te = temporal_block_split(asl)
    rows = []
    results: dict[str, dict] = {}
    for name in MODELS:
        t0 = time.perf_counter()
        clf = StaticGestureClassifier(model=name).fit_table(asl.iloc[tr])
        fit_s = time.perf_counter() - t0
        pred, _ = clf.predict_table(asl.iloc[te])
        acc_asl = float(np.mean(pred == asl.label.to_numpy()[te]))
        t0 = time.perf_counter()
        clf.predict_table(asl.iloc[te])
        pred_us = (time.perf_counter() - t0) / len(te) * 1e6
        accs = []
        for ftr, fte in StratifiedKFold(5, shuffle=True, random_state=0).split(kp, kp.label):
            c = StaticGestureClassifier(model=name).fit_table(kp.iloc[ftr])
            accs.append(float(np.mean(c.predict_table(kp.iloc[fte])[0] == kp.label.to_numpy()[fte])))
        results[name] = {"asl_letters_block_accuracy": acc_asl, "keypoint_5fold_accuracy": float(np.mean(accs)),
                         "keypoint_5fold_std": float(np.std(accs)), "fit_s": fit_s, "predict_us_per_row": pred_us}
        rows.append((name, acc_asl, np.mean(accs), np.std(accs), fit_s, pred_us))
    letters = [r.gesture for r in load_rules() if r.kind == "letter"]
    # the image size is not recorded; we assume a 4:3 webcam (640x480): the rules need isotropic coordinates
    rule_res = rule_accuracy(StaticRuleRecognizer(gestures=letters), asl.iloc[te], image_size=(640, 480))
    rule_all = rule_accuracy(StaticRuleRecognizer(), asl.iloc[te], image_size=(640, 480))
    print(f"asl_letters: {len(tr)} training rows (first 60 % of each letter), {len(te)} test rows (last 30 %)")
    print(f"keypoint.csv: {len(kp)} rows, 3 classes, stratified 5-fold\n")
    print(f"| model | ASL letters (later block) | keypoint.csv 5-fold | fit (s) | predict (us/row) |")
    print("|---|---|---|---|---|")
    for name, a, k, ks, f, p in rows:
        print(f"| {name} | {a:.3f} | {k:.4f} ± {ks:.4f} | {f:.2f} | {p:.1f} |")
    print(f"| rules (paper, {rule_res['n_letters']} letters) | {rule_res['exact']:.3f} exact, "
          f"{rule_res['group']:.3f} up to indistinguishable groups | – | – | – |")
    print(f"| rules, all 33 gestures allowed | {rule_all['exact']:.3f} exact, {rule_all['group']:.3f} by group"
          " | – | – | – |")
    with threadpool_limits(1):
        cand = compare_candidates(asl, tr, te)
    results["candidates_asl_later_block"] = cand
    print("\n| candidate (same features, same split) | ASL letters (later block) |")
    print("|---|---|")
    for name, a in sorted(cand.items(), key=lambda kv: -kv[1]):
        print(f"| {name} | {a:.4f} |")
    print("\nrules, most confused letters:", ", ".join(f"{a}→{b} ({n})" for a, b, n in rule_res["confusions"][:8]))
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        clf = StaticGestureClassifier().fit_table(asl.iloc[tr])
        pred, _ = clf.predict_table(asl.iloc[te])
        table = confusion_table(asl.label.to_numpy()[te], pred)
        plot_confusion(table, args.out / "asl_letters_confusion.png",
                       title="ASL letters, default model (lda), later block of frames")
        table.to_csv(args.out / "asl_letters_confusion.csv")
        (args.out / "results.json").write_text(json.dumps({"models": results, "rules_letters": rule_res, "rules_all33": rule_all}, indent=2))
        print(f"\nwrote {args.out}/asl_letters_confusion.png, results.json")


if __name__ == "__main__":
    main()
