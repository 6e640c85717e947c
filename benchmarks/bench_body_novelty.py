"""Choosing the body novelty on training subjects only: candidate scores on calibration folds and on the test split.

    python benchmarks/bench_body_novelty.py [--data ../shared/data] [--datasets msr utk15] [--out DIR]

For each data set and each of the open-set benchmark's 4 untaught class groups (as bench_body_openset.py:
MSRAction3D odd subjects train / even test, UTKinect OpenNI-15 subjects 1-6 / 7-10), and for each of ``auto``'s two
candidates (moving-pose-prototypes ``P``, temporal-lda ``L``), the raw per-class quantities a novelty can be made of
are recorded on

- ``cal``: the calibration folds of :func:`handsyn.body.rejection.calibrate_threshold` (training subjects only:
  subject folds x left-out class groups of the taught classes), and
- ``test``: the model fitted on every training subject's taught sequences, on the test subjects' taught and
  untaught sequences.

Each candidate novelty gets its threshold from the ``cal`` rows of its group (the balanced operating point, as a
model calibrates it) and is applied to the ``test`` rows. The table prints the calibration folds' balanced rate
(mean over the 4 groups: the selection criterion) beside the test rates pooled over the groups (named right /
untaught rejected: reported, never used to choose). Candidates: the one-model ratios (P: best over second-best
class distance, L: second-best over best probability), absolute distances (P: mean nearest-prototype distance of
the named class and its 90th percentile over frames; L: the full Mahalanobis distance to the named class's mean
under the LDA's shrunk covariance), and the two-model score of :mod:`handsyn.body.novelty` with the weight of its
temporal-lda term swept, without the division by each model's own training scale, and with per-class
thresholds. Writes ``bench_body_novelty.json`` into ``--out`` (default docs/results/body).
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from handsyn.atomic import atomic_write_text
from handsyn.body.joint_names import canonical_layout
from handsyn.body.novelty import combine_terms, lda_term, prototype_term, robust_scaling
from handsyn.body.rejection import CALIBRATION_CLASS_GROUPS, CALIBRATION_SUBJECT_FOLDS, operating_point
from handsyn.body.sequences import BodySequenceRecognizer
from handsyn.body.skeletons import read_msr3d, read_utkinect
from handsyn.evaluation import group_splits
from handsyn.gestures.dynamic.lda import ledoit_wolf_shrinkage

ROOT = Path(__file__).resolve().parents[1]
P, L = "moving-pose-prototypes", "temporal-lda"


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def _lda_covariance(Ds: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The shrunk covariance of handsyn.gestures.dynamic.lda.shrinkage_lda as diag + u'u, and the class means."""
    classes, yi = np.unique(y, return_inverse=True)
    priors = np.bincount(yi) / len(Ds)
    means = np.stack([Ds[yi == k].mean(0) for k in range(len(classes))])
    rows, diag = [], np.zeros(Ds.shape[1])
    for k in range(len(classes)):
        xc = Ds[yi == k] - means[k]
        scale = xc.std(0)
        scale = np.where(scale < 10 * np.finfo(float).eps, 1.0, scale)
        shrink, mu = ledoit_wolf_shrinkage(xc / scale)
        rows.append(np.sqrt(priors[k] * (1.0 - shrink) / len(xc)) * xc)
        diag += priors[k] * shrink * mu * scale ** 2
    return diag, np.vstack(rows), means


def _mahalanobis(Ds: np.ndarray, cov: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """Squared Mahalanobis distances (n, C) to the class means (Woodbury: Sigma = diag + u'u)."""
    diag, u, means = cov
    inv = 1.0 / diag
    core = np.linalg.inv(np.eye(len(u)) + (u * inv) @ u.T)
    out = []
    for mu in means:
        a = (Ds - mu) * inv
        w = a @ u.T
        out.append(np.einsum("ij,ij->i", a, Ds - mu) - np.einsum("ij,jk,ik->i", w, core, w))
    return np.stack(out, 1)


def fit(method: str, seqs: list[np.ndarray], y: np.ndarray, names: tuple[str, ...]) -> BodySequenceRecognizer:
    m = BodySequenceRecognizer(method, reject=False)._fit(seqs, y, names, None, None)
    if method == L:
        est = m.estimator_
        D = est.descriptors(m._descriptor_input(seqs, names, None), est.n_features_in_)
        m._cov = _lda_covariance((D - est.scale_mean_) / est.scale_scale_, y)
    return m


def raw_scores(m: BodySequenceRecognizer, seqs: list[np.ndarray], names: tuple[str, ...]) -> dict[str, np.ndarray]:
    D = m._descriptor_input(seqs, names, None)
    est = m.estimator_
    if m.chosen_method_ == P:
        fd = [est.frame_distances(est.frame_descriptors(s)) for s in D]
        return {"mean": np.stack([f.mean(0) for f in fd]), "q90": np.stack([np.quantile(f, 0.9, axis=0) for f in fd]),
                "scale": np.full(len(D), est.train_ratio_)}
    Ds = (est.descriptors(D, est.n_features_in_) - est.scale_mean_) / est.scale_scale_
    return {"z": m._log_scores(D), "maha": _mahalanobis(Ds, m._cov), "scale": np.full(len(D), m.lda_train_margin_)}


def collect(d, train_subjects: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
    """Raw scores of both candidates per (part, group): key f"{method}/{part}/{group}" -> arrays."""
    layout = canonical_layout(d.joints)
    names, seqs = layout.names, [layout.apply(s) for s in d.sequences]
    classes = np.unique(d.labels)
    bench_groups = np.array_split(np.random.default_rng(1).permutation(classes), 4)   # the benchmark's groups
    in_train = np.isin(d.subjects, train_subjects)
    y_all, g_all = d.labels.astype(str), np.asarray([str(v) for v in d.subjects])
    out: dict[str, list[dict[str, np.ndarray]]] = {}

    def record(key, m, idx, known):
        r = raw_scores(m, [seqs[i] for i in idx], names)
        cols = np.searchsorted(classes, m.classes_)    # columns in the data set's class order; NaN: not taught
        for k in ("mean", "q90", "z", "maha"):
            if k in r:
                full = np.full((len(idx), len(classes)), np.nan)
                full[:, cols] = r[k]
                r[k] = full
        r["true"], r["known"] = y_all[idx], np.full(len(idx), known)
        out.setdefault(key, []).append(r)

    for bg, untaught in enumerate(bench_groups):
        tr = np.flatnonzero(in_train & ~np.isin(y_all, untaught))
        te_k = np.flatnonzero(~in_train & ~np.isin(y_all, untaught))
        te_u = np.flatnonzero(~in_train & np.isin(y_all, untaught))
        y, g = y_all[tr], g_all[tr]
        taught = np.unique(y)
        n_groups = max(1, min(CALIBRATION_CLASS_GROUPS, len(taught) - 2))
        cgroups = np.array_split(np.random.default_rng(0).permutation(taught), n_groups)   # as calibrate_threshold
        n_subj = len(np.unique(g))
        folds = list(group_splits(g, None if n_subj <= CALIBRATION_SUBJECT_FOLDS else CALIBRATION_SUBJECT_FOLDS))
        for method in (P, L):
            t0 = time.perf_counter()
            for a, b in folds:
                for ug in cgroups:
                    teach = a[~np.isin(y[a], ug)]
                    m = fit(method, [seqs[tr[i]] for i in teach], y[teach], names)
                    for idx, known in ((b[~np.isin(y[b], ug)], True), (b[np.isin(y[b], ug)], False)):
                        if len(idx):
                            record(f"{method}/cal/{bg}", m, tr[idx], known)
            m = fit(method, [seqs[i] for i in tr], y, names)
            record(f"{method}/test/{bg}", m, te_k, True)
            record(f"{method}/test/{bg}", m, te_u, False)
            log(f"group {bg} {method}: {time.perf_counter() - t0:.1f} s")
    return {k: {f: np.concatenate([p[f] for p in parts]) for f in parts[0]} for k, parts in out.items()}


def _named(r: dict[str, np.ndarray], method: str) -> np.ndarray:
    return np.nanargmin(r["mean"], 1) if method == P else np.nanargmax(r["z"], 1)


def terms(R: dict, part: str, g: int, at: str, normalise: bool = True) -> dict[str, np.ndarray]:
    """Every candidate's raw score (n,) for the sequences of (part, group), the class named by method ``at``."""
    rp, rl = R[f"{P}/{part}/{g}"], R[f"{L}/{part}/{g}"]
    pred = _named(rp if at == P else rl, at)
    dist = np.where(np.isnan(rp["mean"]), np.inf, rp["mean"])
    z = np.where(np.isnan(rl["z"]), -np.inf, rl["z"])
    rows = np.arange(len(pred))
    ds, zs = np.sort(dist, 1), np.sort(z, 1)
    tp = prototype_term(dist, pred, rp["scale"][0] if normalise else 0.0)
    tl = lda_term(z, pred, rl["scale"][0] if normalise else 1.0)
    return {"P ratio": ds[:, 0] / ds[:, 1], "L ratio": np.exp(zs[:, -2] - zs[:, -1]),
            "P distance": dist[rows, pred], "P distance q90": rp["q90"][rows, pred],
            "L Mahalanobis": rl["maha"][rows, pred], "tP": tp, "tL": tl}


def evaluate(R: dict, at: str, score, per_class: bool = False) -> dict[str, float]:
    """Calibrate on each group's cal rows, apply to its test rows; returns cal balanced, test named / rejected %."""
    cal_b, named = [], [0, 0]
    rejected = [0, 0]
    for g in range(4):
        c, t = R[f"{at}/cal/{g}"], R[f"{at}/test/{g}"]
        classes_c, classes_t = _named(c, at), _named(t, at)
        nc, nt = score(R, g)
        kc, kt = c["known"].astype(bool), t["known"].astype(bool)
        cls = R["classes"]
        right_c, right_t = cls[classes_c] == c["true"], cls[classes_t] == t["true"]
        thr, a, b = operating_point(nc[kc], right_c[kc], nc[~kc])
        cal_b.append(min(a, b))
        thr_t = np.full(len(nt), thr)
        if per_class:
            for k in np.unique(classes_t):
                sel = classes_c == k
                if (sel & kc).any() and (sel & ~kc).any():
                    thr_t[classes_t == k] = operating_point(nc[sel & kc], right_c[sel & kc], nc[sel & ~kc])[0]
        named[0] += int(np.sum((nt <= thr_t) & right_t & kt))
        named[1] += int(kt.sum())
        rejected[0] += int(np.sum((nt > thr_t) & ~kt))
        rejected[1] += int((~kt).sum())
    return {"cal_balanced": round(100 * float(np.mean(cal_b)), 1),
            "test_named_right": round(100 * named[0] / named[1], 1),
            "test_rejected": round(100 * rejected[0] / rejected[1], 1)}


def single(at: str, key: str):
    return lambda R, g: (terms(R, "cal", g, at)[key], terms(R, "test", g, at)[key])


def two_model(at: str, w_lda: float, normalise: bool = True):
    def score(R, g):
        tc, tt = terms(R, "cal", g, at, normalise), terms(R, "test", g, at, normalise)
        Tc, Tt = np.column_stack([tc["tP"], tc["tL"]]), np.column_stack([tt["tP"], tt["tL"]])
        known = R[f"{at}/cal/{g}"]["known"].astype(bool)
        centre, scale = robust_scaling(Tc[known])
        w = np.array([1.0, w_lda])
        return combine_terms(Tc, centre, scale, w), combine_terms(Tt, centre, scale, w)
    return score


def table(R: dict, data: str) -> list[dict]:
    rows = []
    for at in (P, L):
        own = "P ratio" if at == P else "L ratio"
        cands = {f"{own} (one-model, before)": (single(at, own), False),
                 "P distance of the named class": (single(at, "P distance"), False),
                 "P distance q90 over frames": (single(at, "P distance q90"), False),
                 "L Mahalanobis to the named class": (single(at, "L Mahalanobis"), False)}
        for w in (0.25, 0.35, 0.5, 0.7, 1.0):
            cands[f"two-model, L weight {w:g}"] = (two_model(at, w), False)
        cands["two-model 0.35, not divided by training scales"] = (two_model(at, 0.35, normalise=False), False)
        cands["two-model 0.35, per-class thresholds"] = (two_model(at, 0.35), True)
        for name, (score, per_class) in cands.items():
            rows.append({"data": data, "named_by": at, "novelty": name, **evaluate(R, at, score, per_class)})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data"))
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "body"))
    ap.add_argument("--datasets", nargs="+", default=["msr", "utk15"], choices=["msr", "utk15"])
    args = ap.parse_args(argv)
    logging.getLogger("handsyn").setLevel(logging.ERROR)
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_body_openset import openni15

    base = Path(args.data) / "kinect_skeletons"
    t_start = time.perf_counter()
    rows: list[dict] = []
    with threadpool_limits(1):
        for key in args.datasets:
            if key == "msr":
                d, train, name = read_msr3d(base / "MSRAction3D"), np.array([1, 3, 5, 7, 9]), "MSRAction3D odd/even"
            else:
                d, train = openni15(read_utkinect(base / "UTKinect")), np.arange(1, 7)
                name = "UTKinect OpenNI-15 s1-6/s7-10"
            R = collect(d, train)
            R["classes"] = np.unique(d.labels)
            rows += table(R, name)
    df = pd.DataFrame(rows)
    print(df.to_string(index=False))
    out = {"command": "python benchmarks/bench_body_novelty.py " + " ".join(argv or sys.argv[1:]), "rows": rows,
           "wall_s": round(time.perf_counter() - t_start, 1)}
    dest = Path(args.out)
    dest.mkdir(parents=True, exist_ok=True)
    atomic_write_text(dest / "bench_body_novelty.json", json.dumps(out, indent=1) + "\n")
    log(f"-> {dest / 'bench_body_novelty.json'} ({out['wall_s']} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
