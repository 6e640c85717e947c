"""The compact temporal network trained with NumPy alone (the core install) beside the old default
``temporal-ensemble``, on SHREC'17 with whole subjects held out (prints a table; no pass/fail).

    python benchmarks/bench_motion_net_train.py [--data ../shared/data] [--classes 14 28] [--epochs 60 100]
        [--subjects N] [--folds 5] [--out DIR]

Per label set, the same subject-disjoint folds as ``scripts/evaluate_dynamic.py`` (``kfold_splits`` by subject):
per fold one ``temporal-ensemble`` model (the old default) and one ``net`` model per epoch count (NumPy backend),
both trained on the other folds' subjects in the same process, one after the other, so their times compare. The
ensemble ``net-ensemble`` combines the two members' out-of-fold log-probabilities (the temporal member of
:class:`~handsyn.gestures.dynamic.motion_net.NetEnsembleClassifier` is the ``temporal-ensemble`` recipe on the same
path + distance features, so it is the same model): its fit time is the sum, its scoring time the sum.

Choices, made without the test fold: for each test fold the network weight of the ensemble (0, 0.1, ..., 1) and the
epoch count are those with the best out-of-fold accuracy on the *other* folds (nested in the sense that the test
fold's labels never enter its own choice; the other folds' predictions come from models that trained on it); the
``chosen`` row is the accuracy of these per-fold choices. The weight and epochs best over all folds are printed
as the recommended default (for new data such as the official test split, not in ../shared/data).

``--subjects N`` keeps the first N subjects (development runs); ``--out`` writes the numbers as JSON and the
out-of-fold log-probabilities as NPZ, per label set.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
WEIGHTS = np.round(np.linspace(0.0, 1.0, 11), 1)


def _log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def _predict_timed(model, seqs) -> tuple[np.ndarray, float, float]:
    """log-probabilities (n, M), batch scoring seconds, and the median of 20 one-sequence scorings (ms)."""
    t0 = time.perf_counter()
    p = model.predict_proba(seqs)
    batch = time.perf_counter() - t0
    one = []
    for s in seqs[:20]:
        t0 = time.perf_counter()
        model.predict_proba([s])
        one.append(time.perf_counter() - t0)
    return np.log(np.clip(p, 1e-12, None)), batch, 1000.0 * float(np.median(one))


def _acc(logp: np.ndarray, y: np.ndarray, mask: np.ndarray) -> float:
    return float(np.mean(logp[mask].argmax(1) == y[mask]))


def run_label_set(data: Path, classes: int, epochs: list[int], n_subjects: int | None, n_folds: int,
                  out: Path | None) -> dict:
    from handsyn.evaluation import fold_numbers, kfold_splits
    from handsyn.gestures.dynamic import DynamicGestureModel, load_sequences

    s = load_sequences(data / "shrec17", "shrec17", classes=classes)
    keep = np.arange(len(s.labels))
    if n_subjects:
        subjects = np.unique(s.groups)[:n_subjects]
        keep = np.flatnonzero(np.isin(s.groups, subjects))
    seqs = [s.sequences[i] for i in keep]
    labels = np.asarray([str(v) for v in s.labels[keep]])
    groups = s.groups[keep]
    fold = fold_numbers(kfold_splits(labels, n_folds, groups=groups), len(labels))
    cls = np.unique(labels)
    y = np.searchsorted(cls, labels)
    members = ["temporal-ensemble"] + [f"net@{e}" for e in epochs]
    logp = {m: np.zeros((len(y), len(cls))) for m in members}
    fit_s = {m: [] for m in members}
    pred_s = {m: [] for m in members}
    one_ms = {m: [] for m in members}
    for k in range(n_folds):
        tr, te = np.flatnonzero(fold != k), np.flatnonzero(fold == k)
        for m in members:
            if m == "temporal-ensemble":
                model = DynamicGestureModel("temporal-ensemble")
            else:
                model = DynamicGestureModel("net", classifier_params={"epochs": int(m.split("@")[1]),
                                                                      "random_state": k})
            t0 = time.perf_counter()
            model.fit([seqs[i] for i in tr], labels[tr])
            fit_s[m].append(time.perf_counter() - t0)
            lp, batch, one = _predict_timed(model, [seqs[i] for i in te])
            cols = np.searchsorted(cls, model.classes_)
            logp[m][np.ix_(te, cols)] = lp
            pred_s[m].append(batch)
            one_ms[m].append(one)
            _log(f"{classes} classes fold {k + 1}/{n_folds} {m}: {_acc(logp[m], y, fold == k):.3f} "
                 f"(fit {fit_s[m][-1]:.0f} s, load {os.getloadavg()[0]:.1f})")

    def combo(e: int, w: float) -> np.ndarray:
        return w * logp[f"net@{e}"] + (1 - w) * logp["temporal-ensemble"]

    grid = [(e, float(w)) for e in epochs for w in WEIGHTS]
    # per test fold, the (epochs, weight) best on the other folds' out-of-fold predictions
    chosen_pred = np.zeros(len(y), dtype=int)
    choices = []
    for k in range(n_folds):
        other, here = fold != k, fold == k
        e, w = max(grid, key=lambda ew: (_acc(combo(*ew), y, other), -ew[0], ew[1]))
        choices.append({"epochs": e, "net_weight": w})
        chosen_pred[here] = combo(e, w)[here].argmax(1)
    best_all = max(grid, key=lambda ew: (_acc(combo(*ew), y, np.ones(len(y), bool)), -ew[0], ew[1]))
    res = {"classes": classes, "n_sequences": int(len(y)), "n_subjects": int(len(np.unique(groups))),
           "folds": n_folds, "rows": {}, "choices_per_fold": choices,
           "recommended": {"epochs": best_all[0], "net_weight": best_all[1]},
           "weight_curve": {f"net@{e}": {f"{w:.1f}": _acc(combo(e, w), y, np.ones(len(y), bool)) for w in WEIGHTS}
                            for e in epochs}}
    n = len(y)
    for m in members:
        res["rows"][m] = {"accuracy": _acc(logp[m], y, np.ones(n, bool)),
                          "folds": [_acc(logp[m], y, fold == k) for k in range(n_folds)],
                          "fit_s_per_fold": float(np.mean(fit_s[m])),
                          "predict_ms_per_seq": 1000.0 * float(np.sum(pred_s[m])) / n,
                          "one_seq_ms": float(np.median(one_ms[m]))}
    for e in epochs:
        p = combo(e, 0.5).argmax(1)
        res["rows"][f"net-ensemble@{e} w=0.5"] = {
            "accuracy": float(np.mean(p == y)), "folds": [float(np.mean(p[fold == k] == y[fold == k]))
                                                          for k in range(n_folds)],
            "fit_s_per_fold": res["rows"][f"net@{e}"]["fit_s_per_fold"] + res["rows"]["temporal-ensemble"][
                "fit_s_per_fold"],
            "predict_ms_per_seq": res["rows"][f"net@{e}"]["predict_ms_per_seq"] + res["rows"][
                "temporal-ensemble"]["predict_ms_per_seq"],
            "one_seq_ms": res["rows"][f"net@{e}"]["one_seq_ms"] + res["rows"]["temporal-ensemble"]["one_seq_ms"]}
    res["rows"]["chosen on other folds"] = {
        "accuracy": float(np.mean(chosen_pred == y)),
        "folds": [float(np.mean(chosen_pred[fold == k] == y[fold == k])) for k in range(n_folds)]}
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        np.savez(out / f"motion_net_train_{classes}.npz", y=y, fold=fold, classes=cls,
                 **{m.replace("@", "_"): v for m, v in logp.items()})
    return res


def _print(res: dict) -> None:
    print(f"\nSHREC'17 {res['classes']} classes: {res['n_sequences']} sequences, {res['n_subjects']} subjects, "
          f"{res['folds']} subject-disjoint folds")
    print(f"{'method':32s} {'accuracy':>9s} {'folds':>34s} {'fit/fold s':>11s} {'ms/seq batch':>13s} "
          f"{'ms one seq':>11s}")
    for name, r in res["rows"].items():
        folds = " ".join(f"{100 * a:.1f}" for a in r["folds"])
        extra = (f"{r['fit_s_per_fold']:11.1f} {r['predict_ms_per_seq']:13.2f} {r['one_seq_ms']:11.2f}"
                 if "fit_s_per_fold" in r else "")
        print(f"{name:32s} {100 * r['accuracy']:8.1f}% {folds:>34s} {extra}")
    print(f"choices per test fold (made on the other folds): {res['choices_per_fold']}")
    print(f"best over all folds (the recommended default): {res['recommended']}")
    for m, curve in res["weight_curve"].items():
        print(f"  weight curve {m}: " + " ".join(f"{w}:{100 * a:.1f}" for w, a in curve.items()))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--classes", type=int, nargs="+", default=[14, 28], choices=(14, 28))
    ap.add_argument("--epochs", type=int, nargs="+", default=[60])
    ap.add_argument("--subjects", type=int, help="keep the first N subjects (development)")
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    if not (args.data / "shrec17" / "train_gestures.txt").exists():
        print(f"no SHREC'17 data in {args.data / 'shrec17'}", file=sys.stderr)
        return 2
    _log(f"start, load average {os.getloadavg()[0]:.1f}")
    for c in args.classes:
        res = run_label_set(args.data, c, args.epochs, args.subjects, args.folds, args.out)
        _print(res)
        if args.out is not None:
            (args.out / f"motion_net_train_{c}.json").write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
