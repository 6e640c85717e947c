"""Choose the static-gesture classifier by measurement, and compare it with the paper's finger-state rules.

Run: ``python benchmarks/bench_static.py [--shared ../shared/data] [--out docs/results/static]``

Prints a table of accuracy per model on
- ``asl_letters``: trained on the first 60 % of each letter's frames, tested on the last 30 % (a 10 % gap
  between; never a random frame split, rows are consecutive video frames);
- ``mediapipe_keypoints/keypoint.csv``: stratified 5-fold cross-validation;
and the rules' accuracy on the letters they cover (exact, and up to their indistinguishable groups). With
``--out`` it writes the confusion matrix of the default model as a PNG and a ``results.json``.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from sklearn.model_selection import StratifiedKFold

from handsyn.datasets import read_asl_letters, read_kazuhito_keypoints, temporal_block_split
from handsyn.gestures import MODELS, StaticGestureClassifier, StaticRuleRecognizer, load_rules
from handsyn.gestures.evaluation import confusion_table, plot_confusion, rule_accuracy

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
    print("\nrules, most confused letters:", ", ".join(f"{a}→{b} ({n})" for a, b, n in rule_res["confusions"][:8]))
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        clf = StaticGestureClassifier().fit_table(asl.iloc[tr])
        pred, _ = clf.predict_table(asl.iloc[te])
        table = confusion_table(asl.label.to_numpy()[te], pred)
        plot_confusion(table, args.out / "asl_letters_confusion.png",
                       title="ASL letters, default model, later block of frames")
        table.to_csv(args.out / "asl_letters_confusion.csv")
        (args.out / "results.json").write_text(json.dumps({"models": results, "rules_letters": rule_res, "rules_all33": rule_all}, indent=2))
        print(f"\nwrote {args.out}/asl_letters_confusion.png, results.json")


if __name__ == "__main__":
    main()
