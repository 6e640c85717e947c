"""Would more networks separate untaught dynamic gestures better? The default novelty beside a deep ensemble's.

    OMP_NUM_THREADS=1 python benchmarks/bench_openset_ensemble.py [--data ../shared/data] [--json OUT]

The open-set split of ``bench_openset.py`` (SHREC'17, 6 taught / 8 untaught gestures, test subjects not in
training, its 3 folds). In each fold the default ``net-ensemble`` model is fitted as ``train dynamic`` fits it
(its ``distance-energy`` novelty z-scored on inner subject folds), then ``--extra`` more networks of the same
recipe with other seeds on the same training sequences. On the test subjects' sequences, AUROC of untaught
(positive) against taught:

- ``stored``: the model's own novelty (what ``predict`` thresholds);
- ``energy``: its network's energy alone; ``energy_ens``: the energy of the networks' mean logits;
- ``distance``: the descriptor-LDA + palm-path-LDA distance alone;
- ``distance_energy_ens``: the default's sum with the ensemble's energy in place of the one network's, both parts
  z-scored with the model's stored (single-network) parameters -- AUROC needs no threshold, but a stored operating
  point would have to be calibrated again for it;
- ``mutual_info``: the networks' disagreement (entropy of the mean minus the mean entropy);
- ``embedding``: the smallest Mahalanobis distance of the network's first head layer (its penultimate embedding) to
  a taught class mean (Ledoit-Wolf covariance of the training embeddings about their class means);
  ``stored_embedding``: the default's novelty plus that distance z-scored by its training sequences' mean and SD.

A lead, not a default: the extra networks cost their training (``t_extra_s``) and as many forward passes a
sequence, and the inner calibration folds would need ensembles too. Measured 2026-12-25 (2 cores, idle): see
docs/results/dynamic/openset_deep_ensemble.json.

``--stored-point``: instead, the whole model trained with a bag of ``1 + --extra`` networks in place of its one
(logits averaged; the inner calibration folds train bags too, so the stored threshold is calibrated as the default's
is), beside the default in the same run: named right / untaught rejected at the stored point, AUROC, and the curve.
The bag is put in by replacing ``motion_net.MotionNetClassifier`` while the model fits (an experiment, not an
option of the package). Rows in docs/results/dynamic/openset_deep_ensemble_stored.json.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, clone

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_openset import GESTURE_SPLITS, auroc  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SEEDS = (101, 202, 303, 404, 505, 606, 707, 808)


def _softmax(z: np.ndarray) -> np.ndarray:
    e = np.exp(z - z.max(1, keepdims=True))
    return e / e.sum(1, keepdims=True)


def _entropy(p: np.ndarray) -> np.ndarray:
    return -(p * np.log(p + 1e-12)).sum(1)


def _embedding(net, X) -> np.ndarray:
    """The first head layer's activations (n, 128): the network's embedding of each sequence."""
    from handsyn.gestures.dynamic.motion_net import motion_net_forward

    pose, jcd, log_len = net._inputs(X, net.n_frames)
    return motion_net_forward(net.weights_, pose, jcd, log_len if net.duration else None, stop_at="head.0")


def _mahalanobis(F_train: np.ndarray, y_train: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Smallest squared Mahalanobis distance (n,) of ``F`` to the class means of ``F_train``."""
    from sklearn.covariance import LedoitWolf

    classes = np.unique(y_train)
    mu = np.stack([F_train[y_train == c].mean(0) for c in classes])
    P = LedoitWolf().fit(F_train - mu[np.searchsorted(classes, y_train)]).precision_
    return np.stack([np.einsum("ij,jk,ik->i", F - m, P, F - m) for m in mu], axis=1).min(1)


def run_fold(s, k: int, taught: tuple[str, ...], test_subjects: np.ndarray, extra: int) -> dict:
    from handsyn.gestures.dynamic import DynamicGestureModel
    from handsyn.gestures.dynamic.openset import energy, palm_path_descriptors

    y, g = np.asarray(s.labels, dtype=str), np.asarray(s.groups)
    tr = np.flatnonzero(np.isin(y, taught) & ~np.isin(g, test_subjects))
    te = np.flatnonzero(np.isin(g, test_subjects))
    known = np.isin(y[te], taught)
    t0 = time.perf_counter()
    m = DynamicGestureModel("net-ensemble").fit([s.sequences[i] for i in tr], y[tr], groups=g[tr])
    t_fit = time.perf_counter() - t0
    raw = [s.sequences[i] for i in te]
    Xtr, Xte = m._features([s.sequences[i] for i in tr], None), m._features(raw, None)
    net, sc = m.classifier_.net_, m.scorer_
    t0 = time.perf_counter()
    nets = [net] + [clone(net).set_params(random_state=seed).fit(Xtr, y[tr]) for seed in SEEDS[:extra]]
    t_extra = time.perf_counter() - t0
    logits = [n.decision_function(Xte) for n in nets]
    dist = sc.distance(m.classifier_, Xte, palm_path_descriptors(raw))
    e1 = energy(logits[0], net.classes_, sc.known)
    e_ens = energy(np.mean(logits, 0), net.classes_, sc.known)
    z = {part: (lambda v, p=part: (v - sc.zscore[p][0]) / sc.zscore[p][1]) for part in sc.zscore}
    probs = [_softmax(v) for v in logits]
    mi = _entropy(np.mean(probs, 0)) - np.mean([_entropy(p) for p in probs], 0)
    nov = m.novelty(raw)
    emb_tr = _embedding(net, Xtr)
    d_tr, d_te = _mahalanobis(emb_tr, y[tr], emb_tr), _mahalanobis(emb_tr, y[tr], _embedding(net, Xte))
    rec = z["distance"](dist) + z["energy"](e1)
    assert np.allclose(rec, nov), "the recomputed default novelty differs from the model's"
    scores = {"stored": nov, "energy": e1, "energy_ens": e_ens, "distance": dist,
              "distance_energy_ens": z["distance"](dist) + z["energy"](e_ens), "mutual_info": mi,
              "embedding": d_te, "stored_embedding": nov + (d_te - d_tr.mean()) / d_tr.std()}
    row = {"fold": k + 1, "taught": list(taught), "test_subjects": [int(v) for v in test_subjects],
           "n_known": int(known.sum()), "n_untaught": int((~known).sum()), "networks": len(nets),
           "fit_s": round(t_fit, 1), "t_extra_s": round(t_extra, 1)}
    row.update({f"auroc_{name}": round(auroc(v[known], v[~known]), 4) for name, v in scores.items()})
    return row


class _NetworkBag(BaseEstimator):
    """``k`` networks of one recipe, seeds ``random_state + 1000 j``, logits averaged (the first is the default's)."""

    def __init__(self, base: Any = None, k: int = 4) -> None:
        self.base = base
        self.k = k

    def fit(self, X, y) -> "_NetworkBag":
        rs = self.base.random_state or 0
        self.nets_ = [clone(self.base).set_params(random_state=rs + 1000 * j).fit(X, y) for j in range(self.k)]
        self.classes_ = self.nets_[0].classes_
        return self

    def decision_function(self, X) -> np.ndarray:
        return np.mean([n.decision_function(X) for n in self.nets_], axis=0)


def stored_point_fold(s, k: int, taught: tuple[str, ...], test_subjects: np.ndarray, extra: int) -> list[dict]:
    """The default and the bagged model, each fitted and calibrated whole, at their stored points (one fold)."""
    import handsyn.gestures.dynamic.motion_net as mn
    from handsyn.gestures.dynamic import DynamicGestureModel
    from bench_openset import rates

    y, g = np.asarray(s.labels, dtype=str), np.asarray(s.groups)
    tr = np.flatnonzero(np.isin(y, taught) & ~np.isin(g, test_subjects))
    te = np.flatnonzero(np.isin(g, test_subjects))
    truth, known = y[te], np.isin(y[te], taught)
    X_te = [s.sequences[i] for i in te]
    single = mn.MotionNetClassifier
    rows = []
    for n in (1, 1 + extra):
        mn.MotionNetClassifier = single if n == 1 else (lambda n=n, **p: _NetworkBag(base=single(**p), k=n))
        try:
            t0 = time.perf_counter()
            m = DynamicGestureModel("net-ensemble").fit([s.sequences[i] for i in tr], y[tr], groups=g[tr])
            fit_s = time.perf_counter() - t0
        finally:
            mn.MotionNetClassifier = single
        pred, _ = m.predict(X_te)
        base, _ = m.predict(X_te, threshold=np.inf)
        nov = m.novelty(X_te)
        named, rejected = rates(pred, truth, known)
        rows.append({"fold": k + 1, "networks": n, "fit_s": round(fit_s, 1), "named": named, "rejected": rejected,
                     "closed_set": float(np.mean(base[known] == truth[known])),
                     "auroc": round(auroc(nov[known], nov[~known]), 4), "threshold": m.threshold,
                     "curve": {q: rates(np.where(nov > t, "garbage", base), truth, known)
                               for q, t in m.rejection_["known_quantiles"].items()}})
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    from handsyn.gestures.dynamic import load_sequences

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--extra", type=int, default=3, choices=range(1, len(SEEDS) + 1),
                    help="networks trained beside the model's own (default %(default)s)")
    ap.add_argument("--json", type=Path, help="write the rows here")
    ap.add_argument("--stored-point", action="store_true",
                    help="fit and calibrate the whole model with the bag of networks (module docstring)")
    args = ap.parse_args(argv)
    s = load_sequences(args.data / "shrec17", "shrec17", classes=14)
    subjects = np.unique(s.groups)
    sfolds = np.array_split(subjects, 4)
    command = "python benchmarks/bench_openset_ensemble.py" + "".join(f" {a}" for a in (argv or sys.argv[1:]))
    if args.stored_point:
        rows = [r for k, taught in enumerate(GESTURE_SPLITS) for r in stored_point_fold(s, k, taught, sfolds[k],
                                                                                          args.extra)]
        df = pd.DataFrame(rows)
        print(df.drop(columns=["curve"]).to_string(index=False))
        for n, part in df.groupby("networks"):
            print(f"{n} network(s), mean of the folds: named right {100 * part['named'].mean():.1f} %, untaught "
                  f"rejected {100 * part['rejected'].mean():.1f} %, AUROC {part['auroc'].mean():.3f}")
        if args.json:
            args.json.write_text(json.dumps({"command": command, "rows": rows}, indent=1) + "\n")
        return 0
    rows = []
    for k, taught in enumerate(GESTURE_SPLITS):
        rows.append(run_fold(s, k, taught, sfolds[k], args.extra))
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    df = pd.DataFrame(rows)
    cols = [c for c in df.columns if c.startswith("auroc_")]
    mean = df[cols].mean().round(3)
    print(df[["fold", "networks", "fit_s", "t_extra_s"] + cols].to_string(index=False))
    print("mean AUROC: " + ", ".join(f"{c[6:]} {v:.3f}" for c, v in mean.items()))
    if args.json:
        args.json.write_text(json.dumps({"command": command, "rows": rows, "mean_auroc": mean.to_dict()},
                                        indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
