"""Reproduce the dynamic gesture results of docs/dynamic.md (writes docs/results/dynamic/).

    python scripts/evaluate_dynamic.py [--data ../shared/data] [--out docs/results/dynamic] [--only NAME ...]

Experiments (each writes CSV tables, PNG figures and NAME.json; a run first removes the files the experiment wrote
before, so docs/results/dynamic holds exactly what the last run of each experiment produced, and NAME.json
records the git commit, whether the tree had local changes, and the date):
  shrec      SHREC'17 training split (20 subjects), subject-disjoint 5-fold, 14 and 28 classes, methods hmm
             (thesis), hmm-global, temporal and temporal-ensemble (and temporal-logreg or the CANDIDATES
             temporal-8kf, temporal-ensemble-8kf -- the recipes before 4 key frames + log duration -- with
             --methods); margin trade-off curves; predict time per sequence.
  features   feature families of the temporal descriptor on SHREC'17 (DD-Net's joint collection distances and
             two-scale global motion, key frames, log duration), one shrinkage LDA each, same folds, 14 and 28.
  backends   hmm-global with our Baum-Welch versus hmmlearn's CategoricalHMM (same folds, 14 classes).
  history    point_history.csv (Stop, Clockwise, Counter Clockwise, Move), stratified 5-fold.
  thesis     the thesis protocol: 70 % train / 30 % test, 10 subject-disjoint rotations, six SHREC'17 gestures as
             the six assembly commands and the other eight as the garbage row, 10 % margin.
  startstop  the start/stop RBF SVM on keypoint.csv (Close = start), 70/30.
  net        SHREC'17, the same subject-disjoint 5 folds, 14 and 28 classes: the net-ensemble method (NumPy
             trainer) and, from the same fitted models, each of its members alone (the
             compact temporal network, method net; the temporal-ensemble LDA + MLP) and the geometric mean at other
             network weights (a sensitivity read on the test folds, not a choice). --net-epochs shortens training
             for a quick check.
Takes about 40 minutes on 2 CPU cores; run parts with --only and --methods (with --methods, the experiment's
files then hold only those methods).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from provenance import provenance, script_command  # scripts/provenance.py

from handsyn.atomic import atomic_write_text
from handsyn.evaluation import confusion_table, fold_numbers, kfold_splits
from handsyn.gestures.dynamic import (DynamicGestureModel, cross_validate, load_sequences, margin_tradeoff,
                                      plot_confusion, plot_tradeoff)
from handsyn.gestures.dynamic.decision import GARBAGE
from handsyn.gestures.dynamic.features import hand_length, palm_centre
from handsyn.gestures.dynamic.lda import shrinkage_lda
from handsyn.gestures.dynamic.dynamic_model import featurize
from handsyn.gestures.dynamic.temporal import resample_sequence, temporal_descriptor

ROOT = Path(__file__).resolve().parents[1]
THESIS_COMMANDS = {"1": "home", "7": "hover", "5": "next", "3": "open", "6": "previous", "14": "stop"}
METHODS = ["hmm", "hmm-global", "temporal", "temporal-ensemble"]
# candidates measured beside the methods (name -> method, classifier parameters); --methods can name them
CANDIDATES = {
    # the temporal-ensemble recipe before 2026-12-20: 8 key frames, no duration
    "temporal-ensemble-8kf": ("temporal-ensemble", {"n_keyframes": 8, "duration": False}),
    "temporal-8kf": ("temporal", {"n_keyframes": 8, "duration": False}),
}


def make_model(name: str, **kw) -> DynamicGestureModel:
    """A fresh model of a method or of a named candidate (:data:`CANDIDATES`)."""
    method, params = CANDIDATES.get(name, (name, {}))
    return DynamicGestureModel(method, classifier_params=dict(params) or None, **kw)
# the files each experiment writes start with one of these (backends writes only its JSON)
OUTPUT_PREFIXES = {"shrec": ("shrec17_",), "features": (), "backends": (), "history": ("point_history_",),
                   "thesis": ("thesis_protocol_",), "startstop": ("startstop_",),
                   "net": ("net_shrec17_",)}


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def _order(labels) -> list[str]:
    return sorted({str(v) for v in labels}, key=lambda s: (not s.isdigit(), int(s) if s.isdigit() else 0, s))


SHREC_CLASSES = [14, 28]


def shrec(data: Path, out: Path, results: dict) -> None:
    for classes in SHREC_CLASSES:
        s = load_sequences(data / "shrec17", "shrec17", classes=classes)
        fold = fold_numbers(kfold_splits(s.labels, 5, groups=s.groups), len(s.labels))
        curves = {}
        for method in METHODS:
            log(f"SHREC'17 {classes} classes, {method}")
            cv = cross_validate(lambda: make_model(method), s.sequences, s.labels, fold, progress=log)
            key = f"shrec17_{classes}_{method}"
            results[key] = {"accuracy": cv.accuracy(), "fold_accuracies": cv.fold_accuracies(),
                            "accuracy_margin_0.10": cv.accuracy(0.10),
                            "rejected_margin_0.10": float(np.mean(cv.predictions(0.10) == GARBAGE)),
                            "fit_seconds_per_fold": float(np.mean(cv.fit_seconds)),
                            "predict_ms_per_sequence": cv.predict_ms_per_sequence()}
            log(f"  -> {cv.accuracy():.4f}, predict {cv.predict_ms_per_sequence():.2f} ms/sequence")
            table = confusion_table(cv.y_true, cv.predictions(0.0), labels=_order(s.labels), normalize=True)
            atomic_write_text(out / f"{key}_confusion.csv", table.round(1).to_csv())
            if classes == 14:
                plot_confusion(table, out / f"{key}_confusion.png",
                               title=f"SHREC'17 14 classes, {method}, subject-disjoint 5-fold "
                                     f"({100 * cv.accuracy():.1f} %)")
                curves[method] = margin_tradeoff(cv.proba, cv.classes, cv.y_true)
                atomic_write_text(out / f"{key}_margin_tradeoff.csv", curves[method].round(4).to_csv(index=False))
        if curves:
            plot_tradeoff(curves, out / "shrec17_14_margin_tradeoff.png",
                          title="SHREC'17 14 classes: garbage margin 0..0.9")


def backends(data: Path, out: Path, results: dict) -> None:
    s = load_sequences(data / "shrec17", "shrec17", classes=14)
    fold = fold_numbers(kfold_splits(s.labels, 5, groups=s.groups), len(s.labels))
    for backend in ("own", "hmmlearn"):
        log(f"hmm-global backend {backend}")
        cv = cross_validate(lambda: DynamicGestureModel("hmm-global", classifier_params={"backend": backend}),
                            s.sequences, s.labels, fold, progress=log)
        results[f"shrec17_14_hmm-global_{backend}"] = {"accuracy": cv.accuracy(),
                                                        "fit_seconds_per_fold": float(np.mean(cv.fit_seconds))}
        log(f"  -> {cv.accuracy():.4f}, fit {np.mean(cv.fit_seconds):.1f} s/fold")


def history(data: Path, out: Path, results: dict) -> None:
    s = load_sequences(data / "mediapipe_keypoints" / "point_history.csv", "history")
    fold = fold_numbers(kfold_splits(s.labels, 5, seed=0), len(s.labels))
    order = ["Stop", "Clockwise", "Counter Clockwise", "Move"]
    # temporal-ensemble is temporal for trajectories (logistic regression): not run twice
    for method in [m for m in METHODS if m not in ("hmm-global", "temporal-ensemble")]:
        log(f"point_history {method}")
        cv = cross_validate(lambda: make_model(method, input_kind="trajectory"), s.sequences, s.labels,
                            fold, progress=log)
        key = f"point_history_{method}"
        results[key] = {"accuracy": cv.accuracy(), "fold_accuracies": cv.fold_accuracies(),
                        "accuracy_margin_0.10": cv.accuracy(0.10),
                        "rejected_margin_0.10": float(np.mean(cv.predictions(0.10) == GARBAGE))}
        log(f"  -> {cv.accuracy():.4f}")
        table = confusion_table(cv.y_true, cv.predictions(0.10), labels=order, garbage=GARBAGE, normalize=True)
        atomic_write_text(out / f"{key}_confusion.csv", table.round(1).to_csv())
        plot_confusion(table, out / f"{key}_confusion.png",
                       title=f"point_history, {method}, 5-fold, margin 0.10 ({100 * cv.accuracy(0.10):.1f} %)")


def thesis(data: Path, out: Path, results: dict) -> None:
    s = load_sequences(data / "shrec17", "shrec17", classes=14)
    subjects = np.unique(s.groups)
    chunks = np.array_split(subjects, 10)
    cmd = np.array([THESIS_COMMANDS.get(v, GARBAGE) for v in s.labels])
    order = ["home", "hover", "next", "open", "previous", "stop"]
    for method in [m for m in METHODS if m != "hmm-global"]:
        truth, pred = [], []
        log(f"thesis 70/30 protocol, {method}")
        for r in range(10):
            test_subj = np.concatenate([chunks[(r + j) % 10] for j in range(3)])
            te = np.isin(s.groups, test_subj)
            tr = ~te & (cmd != GARBAGE)
            m = make_model(method).fit([s.sequences[i] for i in np.flatnonzero(tr)], cmd[tr])
            idx = np.flatnonzero(te)
            p, _ = m.predict([s.sequences[i] for i in idx], margin=0.10)
            truth.extend(cmd[idx])
            pred.extend(p)
        truth, pred = np.array(truth), np.array(pred)
        table = confusion_table(truth, pred, labels=order, garbage=GARBAGE, normalize=True)
        key = f"thesis_protocol_{method}"
        atomic_write_text(out / f"{key}_confusion.csv", table.round(1).to_csv())
        plot_confusion(table, out / f"{key}_confusion.png",
                       title=f"thesis protocol (70/30, 10 % margin), SHREC'17 stand-ins, {method}")
        gest = truth != GARBAGE
        results[key] = {"command_accuracy": float(np.mean(pred[gest] == truth[gest])),
                        "command_rejected": float(np.mean(pred[gest] == GARBAGE)),
                        "garbage_rejected": float(np.mean(pred[~gest] == GARBAGE)),
                        "diagonal_mean": float(np.mean(np.diag(table.to_numpy())))}
        log(f"  -> {results[key]}")


def startstop(data: Path, out: Path, results: dict) -> None:
    from handsyn.gestures.dynamic.startstop import StartStopSVM

    d = np.loadtxt(data / "mediapipe_keypoints" / "keypoint.csv", delimiter=",")
    y = np.where(d[:, 0].astype(int) == 1, "start", "stop")  # 1 = Close (a fist, the thesis's start pose)
    X = StartStopSVM.features(d[:, 1:].reshape(-1, 21, 2))
    rng = np.random.default_rng(0)
    idx = rng.permutation(len(y))
    tr, te = idx[: int(0.7 * len(y))], idx[int(0.7 * len(y)):]
    m = StartStopSVM().fit(X[tr], y[tr])
    table = confusion_table(y[te], m.predict(X[te]), labels=["start", "stop"], normalize=True)
    atomic_write_text(out / "startstop_keypoint_confusion.csv", table.round(1).to_csv())
    results["startstop_keypoint"] = {"accuracy": float(np.mean(m.predict(X[te]) == y[te])),
                                     "start_recall": float(table.loc["start", "start"] / 100),
                                     "stop_recall": float(table.loc["stop", "stop"] / 100),
                                     "support_vectors": int(len(m.support_vectors_))}
    log(f"start/stop -> {results['startstop_keypoint']}")


NET_EPOCHS: list[int] = []   # --net-epochs


def net(data: Path, out: Path, results: dict) -> None:
    """net-ensemble on SHREC'17 (same folds as shrec) with its members' out-of-fold accuracies; the label sets run
    in parallel processes (one PyTorch thread each)."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=len(SHREC_CLASSES)) as pool:
        for part in pool.map(_net_classes, [data] * len(SHREC_CLASSES), [out] * len(SHREC_CLASSES),
                             SHREC_CLASSES, [list(NET_EPOCHS)] * len(SHREC_CLASSES)):
            results.update(part)


def _net_classes(data: Path, out: Path, classes: int, net_epochs: list[int]) -> dict:
    results: dict = {}
    s = load_sequences(data / "shrec17", "shrec17", classes=classes)
    fold = fold_numbers(kfold_splits(s.labels, 5, groups=s.groups), len(s.labels))
    y = np.asarray([str(v) for v in s.labels])
    fitted: list[DynamicGestureModel] = []

    def make() -> DynamicGestureModel:
        params = {"net_params": {"epochs": net_epochs[0]}} if net_epochs else None
        fitted.append(DynamicGestureModel("net-ensemble", classifier_params=params))
        return fitted[-1]

    log(f"SHREC'17 {classes} classes, net-ensemble")
    cv = cross_validate(make, s.sequences, y, fold, progress=log)
    log_net, log_temporal = np.zeros_like(cv.proba), np.zeros_like(cv.proba)
    for k, m in zip(np.unique(fold), fitted):
        te = np.flatnonzero(fold == k)
        X = m._features([s.sequences[i] for i in te], None)
        cols = np.searchsorted(cv.classes, m.classes_)
        log_net[np.ix_(te, cols)] = m.classifier_.net_.predict_log_proba(X)
        log_temporal[np.ix_(te, cols)] = np.log(np.clip(
            m.classifier_.temporal_.predict_proba(m.classifier_.temporal_features(X)), 1e-12, None))
    members = {"net-ensemble": cv.proba, "net": np.exp(log_net), "temporal-ensemble member": np.exp(log_temporal)}
    for name, proba in members.items():
        pred = cv.classes[proba.argmax(1)]
        key = f"shrec17_{classes}_{name.replace(' ', '_')}"
        results[key] = {"accuracy": float(np.mean(pred == y)),
                        "fold_accuracies": [float(np.mean(pred[fold == k] == y[fold == k]))
                                            for k in np.unique(fold)]}
        if name == "net-ensemble":
            results[key].update({"accuracy_margin_0.10": cv.accuracy(0.10),
                                 "rejected_margin_0.10": float(np.mean(cv.predictions(0.10) == GARBAGE)),
                                 "fit_seconds_per_fold": float(np.mean(cv.fit_seconds)),
                                 "predict_ms_per_sequence": cv.predict_ms_per_sequence()})
        log(f"  {name}: {results[key]['accuracy']:.4f}")
        if name != "temporal-ensemble member":
            table = confusion_table(y, pred, labels=_order(y), normalize=True)
            atomic_write_text(out / f"net_shrec17_{classes}_{name}_confusion.csv", table.round(1).to_csv())
    results[f"shrec17_{classes}_net_weight_sensitivity"] = {
        f"{w:.1f}": float(np.mean(cv.classes[(w * log_net + (1 - w) * log_temporal).argmax(1)] == y))
        for w in np.linspace(0, 1, 11)}
    log(f"  weights: {results[f'shrec17_{classes}_net_weight_sensitivity']}")
    return results


def _jcd(lm: np.ndarray) -> np.ndarray:
    """DD-Net's joint collection distances: all 210 landmark pairs per frame, in hand lengths, (T, 210)."""
    i, j = np.triu_indices(21, 1)
    scale = float(np.median(hand_length(lm))) or 1.0
    return np.linalg.norm(lm[:, i] - lm[:, j], axis=-1) / scale


def _motion(lm: np.ndarray, n: int = 32) -> np.ndarray:
    """DD-Net's global motion at two scales: the skeleton relative to the first palm centre, resampled to ``n``
    frames, differenced at stride 1 and 2, flattened ((n - 1) + n // 2 - 1) x 63 values."""
    scale = float(np.median(hand_length(lm))) or 1.0
    r = resample_sequence(((lm - palm_centre(lm)[:1, None]) / scale).reshape(len(lm), -1), n)
    return np.concatenate([(r[1:] - r[:-1]).ravel(), (r[2::2] - r[:-2:2]).ravel()])


def _lda_cv(D: np.ndarray, y: np.ndarray, fold: np.ndarray) -> float:
    """Subject-disjoint accuracy of StandardScaler + shrinkage LDA on fixed descriptors (n, D)."""
    right = 0
    for k in np.unique(fold):
        tr, te = fold != k, fold == k
        mean, sd = D[tr].mean(0), D[tr].std(0)
        sd = np.where(sd > 0, sd, 1.0)
        classes, coef, icpt = shrinkage_lda((D[tr] - mean) / sd, y[tr])
        right += int(np.sum(classes[(((D[te] - mean) / sd) @ coef.T + icpt).argmax(1)] == y[te]))
    return right / len(y)


def features(data: Path, out: Path, results: dict) -> None:
    """Feature families for the temporal descriptor, one shrinkage LDA each (same folds as shrec)."""
    s14 = load_sequences(data / "shrec17", "shrec17", classes=14)
    s28 = load_sequences(data / "shrec17", "shrec17", classes=28)
    fold = fold_numbers(kfold_splits(s14.labels, 5, groups=s14.groups), len(s14.labels))
    pd_feats = featurize(s14.sequences, "paths-distances")
    log("descriptors")
    blocks = {
        "paths-distances, 8 key frames": [temporal_descriptor(f, 32, 8) for f in pd_feats],
        "paths-distances, 4 key frames": [temporal_descriptor(f, 32, 4) for f in pd_feats],
        "paths-distances, 16 key frames": [temporal_descriptor(f, 32, 16) for f in pd_feats],
        "paths-distances, 4 key frames + log duration": [temporal_descriptor(f, 32, 4, True) for f in pd_feats],
        "paths, 8 key frames": [temporal_descriptor(f, 32, 8) for f in featurize(s14.sequences, "paths")],
        "JCD (210 distances), 8 key frames": [temporal_descriptor(_jcd(x), 32, 8) for x in s14.sequences],
        "global motion, strides 1 and 2": [_motion(x) for x in s14.sequences],
    }
    blocks = {k: np.stack(v) for k, v in blocks.items()}
    combos = {name: [name] for name in blocks}
    combos["paths-distances 8 + JCD"] = ["paths-distances, 8 key frames", "JCD (210 distances), 8 key frames"]
    combos["paths-distances 8 + global motion"] = ["paths-distances, 8 key frames", "global motion, strides 1 and 2"]
    for name, parts in combos.items():
        D = np.hstack([blocks[p] for p in parts])
        row = {"descriptor_length": int(D.shape[1])}
        for classes, s in ((14, s14), (28, s28)):
            row[f"accuracy_{classes}"] = _lda_cv(D, np.asarray(s.labels), fold)
        results[name] = row
        log(f"{name}: {row}")


EXPERIMENTS = {"shrec": shrec, "features": features, "backends": backends, "history": history, "thesis": thesis,
               "startstop": startstop, "net": net}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "dynamic")
    ap.add_argument("--only", nargs="*", choices=tuple(EXPERIMENTS), help="run only these experiments")
    ap.add_argument("--methods", nargs="*", help=f"methods to run (default {' '.join(METHODS)})")
    ap.add_argument("--classes", nargs="*", type=int, choices=(14, 28), help="shrec: label sets (default 14 28)")
    ap.add_argument("--net-epochs", type=int, help="net: training epochs of the network (default the method's)")
    args = ap.parse_args(argv)
    if args.net_epochs:
        NET_EPOCHS[:] = [args.net_epochs]
    if args.classes:
        SHREC_CLASSES[:] = args.classes
    if args.methods:
        METHODS[:] = args.methods
    args.out.mkdir(parents=True, exist_ok=True)
    command = script_command([__file__, *(argv if argv is not None else sys.argv[1:])])
    for name in args.only or EXPERIMENTS:
        clear_outputs(args.out, name)
        started = provenance(command)   # the code as it was when the experiment started
        results: dict = {}
        EXPERIMENTS[name](args.data, args.out, results)
        doc = {"experiment": name, "methods": ["net-ensemble"] if name == "net" else list(METHODS), "provenance": started, "results": results}
        atomic_write_text(args.out / f"{name}.json", json.dumps(doc, indent=2, sort_keys=True) + "\n")
    return 0


def clear_outputs(out: Path, name: str) -> list[Path]:
    """Remove what experiment ``name`` wrote in ``out`` before (its JSON and its CSV/PNG files)."""
    removed = []
    for f in sorted(out.iterdir()):
        if f.is_file() and (f.name == f"{name}.json" or f.name.startswith(OUTPUT_PREFIXES[name])):
            f.unlink()
            removed.append(f)
    return removed


if __name__ == "__main__":
    sys.exit(main())
