"""Body gestures: the compact default beside the old moving-pose and an RBF-SVM, closed set and open set, one run.

    python benchmarks/bench_body_openset.py [--data ../shared/data] [--only closed open live reject] [--out DIR]

Prints tables and writes ``bench_body_openset.json`` (+ CSVs) into ``--out`` (default docs/results/body).

closed  Accuracy on unseen subjects; fit time, predict ms per sequence, model file size:
        - MSRAction3D 20 actions, the standard cross-subject split (odd subjects 1,3,5,7,9 train, even test);
        - UTKinect-Action3D 10 actions as a 15-joint OpenNI-style skeleton (head, neck, torso, shoulders, elbows,
          hands, hips, knees, feet: the 20 Kinect joints cut and renamed, no hip or shoulder centre -- the models
          derive them), leave one subject out (10 folds).
        Methods: ``auto`` (the default: moving-pose-prototypes or temporal-lda by inner subject folds),
        ``moving-pose-prototypes`` (the compact model), ``moving-pose`` (the old default, stores every training
        frame), ``temporal-lda``, and ``rbf-svm``: the temporal descriptor of temporal-lda, standardised, an RBF
        SVC with C chosen from 1, 10, 100 by leave-one-subject-out over the training subjects only.
open    Open-set: untaught gestures *and* unseen people. The classes are split into 4 groups; for each group the
        model learns the other classes from the training subjects (its rejection threshold calibrated on those
        subjects only, :mod:`handsyn.body.rejection`) and is tested on the other subjects' sequences of every
        class: taught ones should be named right (accepted and correct), untaught ones rejected. Pooled over the 4
        groups, at the stored threshold, and the curve (threshold swept over the pooled novelties). MSRAction3D:
        odd subjects train, even test; UTKinect OpenNI-15: subjects 1-6 train, 7-10 test (subjects 1-6 were used
        to choose the novelty score, never 7-10). ``auto`` (the two-model novelty of :mod:`handsyn.body.novelty`)
        beside ``auto:ratio`` (the one-model best-over-second-best ratio it replaced, same calibration), one run.
        With ``--idle``: UTKinect's unannotated frames of the test subjects (idle pieces) as a further untaught set.
        Per-person check: the best balanced point of one threshold beside an oracle that shifts each test person's
        novelties by the median of all their own taught sequences (the most a per-person offset could gain).
reject  What ``--reject-data`` buys (:func:`reject_split`): half of each untaught group given as non-gesture
        examples from the training subjects, the other half unseen; ``auto`` with and without them, same split.
live    One decision per frame (window 40, hop 1) of BodyStreamRecognizer on MSRAction3D even-subject frames:
        median and p99 ms: the compact model with the two-model novelty (prototypes + temporal-lda) and without
        (its own ratio), temporal-lda with and without, and the old moving-pose, same run, each frame pushed to
        every stream in turn.
One BLAS thread throughout. Timings are noisy on a shared machine: compare only rows of the same run.
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from handsyn.atomic import atomic_path, atomic_write_text
from handsyn.body.live import BodyStreamRecognizer
from handsyn.body.model_file import save_body_model
from handsyn.body.rejection import REJECT_LABEL, open_set_rates
from handsyn.body.sequences import BodySequenceRecognizer, normalised_body_frames
from handsyn.body.skeletons import SkeletonSet, read_msr3d, read_utkinect, read_utkinect_idle
from handsyn.evaluation import group_splits
from handsyn.gestures.dynamic.temporal import temporal_descriptor

ROOT = Path(__file__).resolve().parents[1]
#: OpenNI / NiTE 15-joint names -> the Kinect v1 joint each is cut from.
OPENNI15 = {"head": "head", "neck": "shoulder_center", "torso": "spine", "left_shoulder": "left_shoulder",
            "left_elbow": "left_elbow", "left_hand": "left_hand", "right_shoulder": "right_shoulder",
            "right_elbow": "right_elbow", "right_hand": "right_hand", "left_hip": "left_hip", "left_knee": "left_knee",
            "left_foot": "left_foot", "right_hip": "right_hip", "right_knee": "right_knee", "right_foot": "right_foot"}
METHODS = ("auto", "moving-pose-prototypes", "moving-pose", "temporal-lda", "rbf-svm")


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def openni15(d: SkeletonSet) -> SkeletonSet:
    """The 15 OpenNI-style joints of a Kinect v1 set, renamed (no hip centre, no shoulder centre)."""
    idx = [d.joints.index(v) for v in OPENNI15.values()]
    return SkeletonSet([s[:, idx] for s in d.sequences], tuple(OPENNI15), d.labels, d.subjects, d.ids, d.source)


class RbfSvm:
    """The baseline: temporal descriptor (as temporal-lda) -> StandardScaler -> RBF SVC, C by inner LOSO."""

    def fit(self, seqs: list[np.ndarray], y: np.ndarray, joints: tuple[str, ...], subjects: np.ndarray) -> "RbfSvm":
        from sklearn.model_selection import GridSearchCV, LeaveOneGroupOut
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler
        from sklearn.svm import SVC

        self.joints = joints
        D = self._desc(seqs)
        grid = GridSearchCV(make_pipeline(StandardScaler(), SVC(kernel="rbf", gamma="scale")),
                            {"svc__C": [1.0, 10.0, 100.0]}, cv=LeaveOneGroupOut())
        self.model = grid.fit(D, y, groups=subjects)
        self.chosen = grid.best_params_["svc__C"]
        return self

    def _desc(self, seqs: list[np.ndarray]) -> np.ndarray:
        from handsyn.body.joint_names import canonical_layout

        use = [j for j in canonical_layout(self.joints).names if j != "hip_center"]
        return np.stack([temporal_descriptor(normalised_body_frames(s, self.joints, use)) for s in seqs])

    def predict(self, seqs: list[np.ndarray]) -> np.ndarray:
        return self.model.predict(self._desc(seqs))


def _split_fit(method: str, d: SkeletonSet, tr: np.ndarray) -> tuple[object, float]:
    t0 = time.perf_counter()
    seqs = [d.sequences[i] for i in tr]
    if method == "rbf-svm":
        m = RbfSvm().fit(seqs, d.labels[tr], d.joints, d.subjects[tr])
    else:
        m = BodySequenceRecognizer(method, reject=False).fit(seqs, d.labels[tr], d.joints, subjects=d.subjects[tr])
    return m, time.perf_counter() - t0


def closed_set(name: str, d: SkeletonSet, splits: list[tuple[np.ndarray, np.ndarray]]) -> list[dict]:
    rows = []
    for method in METHODS:
        right = total = 0
        fit_s, pred_ms, sizes, chosen = [], [], [], []
        for tr, te in splits:
            m, dt = _split_fit(method, d, tr)
            t0 = time.perf_counter()
            if method == "rbf-svm":
                pred = m.predict([d.sequences[i] for i in te])
                chosen.append(f"C={m.chosen:g}")
            else:
                pred = m.predict([d.sequences[i] for i in te], d.joints)
                chosen.append(m.chosen_method_)
                with tempfile.TemporaryDirectory() as tmp:
                    sizes.append(os.path.getsize(save_body_model(m, Path(tmp) / "m.hsm")))
            pred_ms.append(1e3 * (time.perf_counter() - t0) / len(te))
            fit_s.append(dt)
            right += int(np.sum(pred == d.labels[te]))
            total += len(te)
        row = {"data": name, "method": method, "accuracy": round(100.0 * right / total, 1), "right": right,
               "n_test": total, "folds": len(splits), "fit_s": round(float(np.mean(fit_s)), 2),
               "predict_ms_per_sequence": round(float(np.median(pred_ms)), 2),
               "model_mb": round(float(np.median(sizes)) / 2 ** 20, 3) if sizes else None,
               "chosen": ", ".join(f"{c} x{chosen.count(c)}" for c in dict.fromkeys(chosen))}
        rows.append(row)
        log(f"closed {name} {method}: {row['accuracy']} % ({right}/{total}), fit {row['fit_s']} s, "
            f"{row['predict_ms_per_sequence']} ms/seq, {row['model_mb']} MB, chose {row['chosen']}")
    return rows


def _best_balanced(nk: np.ndarray, ck: np.ndarray, nu: np.ndarray) -> float:
    """Best min(named right, rejected) in % over 201 thresholds swept across the pooled novelties."""
    qs = np.quantile(np.concatenate([nk, nu]), np.linspace(0, 1, 201))
    return round(100.0 * max(min(open_set_rates(nk, ck, nu, float(t))) for t in qs), 1)


def _person_shift(rel_k: np.ndarray, ck: np.ndarray, rel_u: np.ndarray, subj_k: np.ndarray,
                  subj_u: np.ndarray) -> dict[str, float]:
    """Would a per-person threshold help? Novelties relative to each fold's stored threshold (n,), pooled: the best
    balanced point of one threshold for everyone, and the same after shifting each test person's novelties by the
    median over **all** their own taught sequences -- an oracle, the most any per-person offset calibration (as
    ``calibrate-seq`` does for dynamic gestures) could gain."""
    k, u = rel_k.copy(), rel_u.copy()
    for s in np.unique(subj_k):
        mu = float(np.median(rel_k[subj_k == s]))
        k[subj_k == s] -= mu
        u[subj_u == s] -= mu
    return {"best_balanced_one_threshold": _best_balanced(rel_k, ck, rel_u),
            "best_balanced_per_person_oracle": _best_balanced(k, ck, u)}


def open_set(name: str, d: SkeletonSet, train_subjects: np.ndarray, methods: tuple[str, ...],
             extra_unknown: SkeletonSet | None = None) -> tuple[list[dict], dict]:
    rng = np.random.default_rng(1)   # another seed than the calibration's own class groups
    classes = np.unique(d.labels)
    groups = np.array_split(rng.permutation(classes), 4)
    in_train = np.isin(d.subjects, train_subjects)
    rows, curves = [], {}
    for method in methods:
        nk, ck, nu, ni, stored = [], [], [], [], []
        rel_k, rel_u, subj_k, subj_u = [], [], [], []
        named_at = rej_at = idle_at = 0
        n_known = n_unknown = 0
        t_fit, chosen = [], []
        for untaught in groups:
            tr = np.flatnonzero(in_train & ~np.isin(d.labels, untaught))
            te_k = np.flatnonzero(~in_train & ~np.isin(d.labels, untaught))
            te_u = np.flatnonzero(~in_train & np.isin(d.labels, untaught))
            t0 = time.perf_counter()
            base, _, novelty = method.partition(":")
            m = BodySequenceRecognizer(base, second_opinion=novelty != "ratio").fit(
                [d.sequences[i] for i in tr], d.labels[tr], d.joints, subjects=d.subjects[tr])
            t_fit.append(time.perf_counter() - t0)
            stored.append(m.reject_threshold_)
            log(f"open {name} {method} untaught {list(untaught)}: {m.chosen_method_}, {m.reject_novelty_} novelty, "
                f"threshold {m.reject_threshold_:.4g} ({m.reject_how_})")
            chosen.append(m.chosen_method_)
            pk = m.predict_open([d.sequences[i] for i in te_k], d.joints)
            pu = m.predict_open([d.sequences[i] for i in te_u], d.joints)
            named_at += int(np.sum(pk == d.labels[te_k]))
            rej_at += int(np.sum(pu == REJECT_LABEL))
            n_known += len(te_k)
            n_unknown += len(te_u)
            pred_k, nov_k = m._predict_with_novelty([d.sequences[i] for i in te_k], d.joints, None)
            nk.append(nov_k)
            ck.append(pred_k == d.labels[te_k])
            nu.append(m.novelty([d.sequences[i] for i in te_u], d.joints))
            rel_k.append(nov_k - m.reject_threshold_)
            rel_u.append(nu[-1] - m.reject_threshold_)
            subj_k.append(d.subjects[te_k])
            subj_u.append(d.subjects[te_u])
            if extra_unknown is not None:
                pi = m.predict_open(extra_unknown.sequences, extra_unknown.joints)
                idle_at += int(np.sum(pi == REJECT_LABEL))
                ni.append(m.novelty(extra_unknown.sequences, extra_unknown.joints))
        # the curve: thresholds swept over the pooled novelties (each group has its own scale only in principle)
        nk_a, ck_a, nu_a = np.concatenate(nk), np.concatenate(ck), np.concatenate(nu)
        qs = np.unique(np.quantile(np.concatenate([nk_a, nu_a]), np.linspace(0, 1, 21)))
        curve = [{"threshold": float(t), "named_right": round(100 * a, 1), "rejected": round(100 * b, 1)}
                 for t in qs for a, b in [open_set_rates(nk_a, ck_a, nu_a, float(t))]]
        curves[f"{name}/{method}"] = curve
        shift = _person_shift(np.concatenate(rel_k), ck_a, np.concatenate(rel_u), np.concatenate(subj_k),
                              np.concatenate(subj_u))
        row = {"data": name, "method": method, "n_taught_test": n_known, "n_untaught_test": n_unknown,
               "named_right_at_stored": round(100.0 * named_at / n_known, 1),
               "untaught_rejected_at_stored": round(100.0 * rej_at / n_unknown, 1),
               "closed_set_accuracy": round(100.0 * float(np.mean(ck_a)), 1),
               "best_balanced_on_test": max(min(c["named_right"], c["rejected"]) for c in curve), **shift,
               "stored_thresholds": [round(float(t), 6) for t in stored], "fit_s": round(float(np.mean(t_fit)), 1),
               "chosen": ", ".join(f"{c} x{chosen.count(c)}" for c in dict.fromkeys(chosen))}
        if extra_unknown is not None:
            row["idle_rejected_at_stored"] = round(100.0 * idle_at / (len(extra_unknown) * len(groups)), 1)
        rows.append(row)
        log(f"open {name} {method}: named right {row['named_right_at_stored']} %, untaught rejected "
            f"{row['untaught_rejected_at_stored']} % at the stored thresholds (closed-set "
            f"{row['closed_set_accuracy']} %; best balanced point on the test data {row['best_balanced_on_test']} %)")
    return rows, curves


def reject_split(name: str, d: SkeletonSet, train_subjects: np.ndarray, method: str = "auto") -> list[dict]:
    """What explicit non-gesture examples (``--reject-data``) buy: the class groups of :func:`open_set`; of each
    untaught group, every other class (as the training subjects performed it) is given to ``fit`` as
    ``reject_sequences``, the rest stay unseen. The same model without them is fitted beside it; both are scored
    on the test subjects (named right, the given kinds rejected, the unseen untaught rejected), pooled over groups."""
    rng = np.random.default_rng(1)   # the same class groups as open_set
    groups = np.array_split(rng.permutation(np.unique(d.labels)), 4)
    in_train = np.isin(d.subjects, train_subjects)
    tally = {tag: np.zeros(6) for tag in ("without", "with")}   # named, n_taught, given rej, n_given, unseen rej, n
    t_fit = {tag: [] for tag in tally}
    for untaught in groups:
        given, unseen = untaught[0::2], untaught[1::2]
        tr = np.flatnonzero(in_train & ~np.isin(d.labels, untaught))
        rj = np.flatnonzero(in_train & np.isin(d.labels, given))
        te = {k: np.flatnonzero(~in_train & v) for k, v in
              (("taught", ~np.isin(d.labels, untaught)), ("given", np.isin(d.labels, given)),
               ("unseen", np.isin(d.labels, unseen)))}
        for tag in tally:
            extra = {} if tag == "without" else {"reject_sequences": [d.sequences[i] for i in rj],
                                                 "reject_subjects": d.subjects[rj]}
            t0 = time.perf_counter()
            m = BodySequenceRecognizer(method).fit([d.sequences[i] for i in tr], d.labels[tr], d.joints,
                                                   subjects=d.subjects[tr], **extra)
            t_fit[tag].append(time.perf_counter() - t0)
            p = {k: m.predict_open([d.sequences[i] for i in v], d.joints) for k, v in te.items()}
            tally[tag] += [np.sum(p["taught"] == d.labels[te["taught"]]), len(te["taught"]),
                           np.sum(p["given"] == REJECT_LABEL), len(te["given"]),
                           np.sum(p["unseen"] == REJECT_LABEL), len(te["unseen"])]
            log(f"reject {name} untaught {list(untaught)} (given {list(given)}) {tag} --reject-data: "
                f"threshold {m.reject_threshold_:.4g}")
    rows = []
    for tag, v in tally.items():
        rows.append({"data": name, "method": method, "reject_data": tag,
                     "named_right": round(100 * v[0] / v[1], 1), "given_rejected": round(100 * v[2] / v[3], 1),
                     "unseen_rejected": round(100 * v[4] / v[5], 1), "n_taught_test": int(v[1]),
                     "n_given_test": int(v[3]), "n_unseen_test": int(v[5]),
                     "fit_s": round(float(np.mean(t_fit[tag])), 1)})
        log(f"reject {name} {tag} --reject-data: named right {rows[-1]['named_right']} %, given kinds rejected "
            f"{rows[-1]['given_rejected']} %, unseen rejected {rows[-1]['unseen_rejected']} %")
    return rows


def live(d: SkeletonSet) -> list[dict]:
    tr = np.flatnonzero(d.subjects % 2 == 1)
    te = np.flatnonzero(d.subjects % 2 == 0)
    frames = np.concatenate([d.sequences[i] for i in te[:40]])
    frames = frames[np.isfinite(frames).all(axis=(1, 2))]
    streams = {}
    for method in ("moving-pose-prototypes:two-model", "moving-pose-prototypes", "temporal-lda:two-model",
                   "temporal-lda", "moving-pose"):
        base, _, novelty = method.partition(":")
        # two-model: calibrated (its novelty needs the calibration folds' scaling); else no rejection
        m = BodySequenceRecognizer(base, reject=bool(novelty)).fit([d.sequences[i] for i in tr], d.labels[tr],
                                                                   d.joints, subjects=d.subjects[tr])
        streams[method] = BodyStreamRecognizer(m, d.joints, window=40, hop=1)
    ts: dict[str, list[float]] = {k: [] for k in streams}
    for k, f in enumerate(frames):   # every frame to each stream in turn: the machine's load hits all alike
        for method, stream in streams.items():
            t0 = time.perf_counter()
            g = stream.push(f, k / 15.0)
            if g is not None:
                ts[method].append(1e3 * (time.perf_counter() - t0))
    rows = []
    for method, t in ts.items():
        rows.append({"method": method, "decisions": len(t), "median_ms": round(float(np.median(t)), 3),
                     "p99_ms": round(float(np.percentile(t, 99)), 3)})
        log(f"live {method}: median {rows[-1]['median_ms']} ms, p99 {rows[-1]['p99_ms']} ms per decision")
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data"))
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "body"))
    ap.add_argument("--only", nargs="+", default=["closed", "open", "live"],
                    choices=["closed", "open", "live", "reject"])
    ap.add_argument("--datasets", nargs="+", default=["msr", "utk15"], choices=["msr", "utk15"])
    ap.add_argument("--idle", action="store_true", help="open: UTKinect idle pieces of the test subjects too")
    ap.add_argument("--open-methods", nargs="+", default=["auto", "auto:ratio"],
                    help="open: the methods compared, METHOD or METHOD:ratio (the one-model best-over-second "
                         "novelty, as before the two-model one; default: auto, auto:ratio)")
    args = ap.parse_args(argv)
    logging.getLogger("handsyn").setLevel(logging.ERROR)
    base = Path(args.data) / "kinect_skeletons"
    msr = read_msr3d(base / "MSRAction3D")
    utk = openni15(read_utkinect(base / "UTKinect"))
    out: dict[str, object] = {"command": "python benchmarks/bench_body_openset.py " + " ".join(argv or sys.argv[1:])}
    t_start = time.perf_counter()
    with threadpool_limits(1):
        if "closed" in args.only:
            rows = []
            if "msr" in args.datasets:
                rows += closed_set("MSRAction3D-20 odd/even", msr, [(np.flatnonzero(msr.subjects % 2 == 1),
                                                                      np.flatnonzero(msr.subjects % 2 == 0))])
            if "utk15" in args.datasets:
                rows += closed_set("UTKinect OpenNI-15 LOSO", utk, list(group_splits(utk.subjects)))
            out["closed"] = rows
            print(pd.DataFrame(rows).to_string(index=False))
        if "open" in args.only:
            rows, curves = [], {}
            if "msr" in args.datasets:
                r, c = open_set("MSRAction3D-20 odd/even", msr, np.array([1, 3, 5, 7, 9]),
                                tuple(args.open_methods))
                rows += r
                curves.update(c)
            if "utk15" in args.datasets:
                idle = None
                if args.idle:
                    idle = openni15(read_utkinect_idle(base / "UTKinect", subjects=[7, 8, 9, 10]))
                r, c = open_set("UTKinect OpenNI-15 s1-6/s7-10", utk, np.arange(1, 7), tuple(args.open_methods),
                                idle)
                rows += r
                curves.update(c)
            out["open"], out["curves"] = rows, curves
            print(pd.DataFrame(rows).drop(columns=["stored_thresholds"]).to_string(index=False))
            for k, c in curves.items():
                print(k, " ".join(f"{p['named_right']}/{p['rejected']}" for p in c))
        if "reject" in args.only:
            rows = []
            if "msr" in args.datasets:
                rows += reject_split("MSRAction3D-20 odd/even", msr, np.array([1, 3, 5, 7, 9]))
            if "utk15" in args.datasets:
                rows += reject_split("UTKinect OpenNI-15 s1-6/s7-10", utk, np.arange(1, 7))
            out["reject"] = rows
            print(pd.DataFrame(rows).to_string(index=False))
        if "live" in args.only:
            out["live"] = live(msr)
            print(pd.DataFrame(out["live"]).to_string(index=False))
    out["wall_s"] = round(time.perf_counter() - t_start, 1)
    dest = Path(args.out)
    dest.mkdir(parents=True, exist_ok=True)
    name = "bench_body_openset" + ("" if set(args.only) == {"closed", "open", "live"} else "_" + "_".join(args.only))
    if args.open_methods != ["auto", "auto:ratio"] or args.datasets != ["msr", "utk15"]:
        name += "_" + "_".join(args.datasets + args.open_methods).replace(":", "-")
    atomic_write_text(dest / f"{name}.json", json.dumps(out, indent=1, default=float) + "\n")
    for key in ("closed", "open", "live", "reject"):
        if key in out:
            with atomic_path(dest / f"{name}_{key}.csv") as tmp:
                pd.DataFrame(out[key]).to_csv(tmp, index=False)
    log(f"-> {dest / name}.json ({out['wall_s']} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
