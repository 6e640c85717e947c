"""Open-set benchmark of the dynamic gesture models on SHREC'17: untaught gestures AND unseen people.

    OMP_NUM_THREADS=1 python benchmarks/bench_openset.py [--data ../shared/data] [--all] [--quick] [--nested]
        [--reject-split]
        [--json OUT]

Each fold teaches ``k = 6`` of the 14 gestures and trains on 15 of the 20 subjects; it tests on the other 5
subjects, all 14 gestures: the 6 taught ones must be named right (a rejection counts as wrong), the 8 untaught ones
must come out ``garbage``. Default: 3 folds, gesture split i with subject fold i (``--all``: every gesture split x
every subject fold, 12 folds). Methods:

- ``net-ensemble`` (the default of ``handsyn train dynamic``) at its stored operating point (novelty
  ``distance-energy``: the LDA distance plus the network's energy, z-scored; threshold calibrated inside ``fit`` on
  held-out training subjects, 95 % of known gestures to pass) and, from the same fitted model, with the old
  novelty (``distance`` alone, its threshold calibrated as ``fit`` did before: 10 subject folds, each refitting
  the LDAs) and with the margin rule alone (``threshold=inf``: what main did before the open-set rejection);
- ``temporal-ensemble`` (``--methods``): its ``distance`` novelty, as stored;
- the thesis ``hmm`` with its margin rule (0.10), as shipped.

The curve: named right / rejected at the stored known-score quantiles 0.80 ... 0.99 (other operating points the
same calibration gives; ``--reject-target`` at training) and the AUROC of the novelty score (known vs untaught
sequences of the test subjects); for the HMM, the margin from 0 to 0.5.
Per-person calibration at use time (every model with a stored point): each test person calibrates the fitted
model with ``k`` = 1 and 2 of their own recordings of each taught gesture (:func:`calibrate_to_person`, 5 random
draws: the threshold and the novelty's class means moved to the person, the default; and the threshold alone,
``adapt_means=False``) and is scored on their other recordings, beside the uncalibrated stored point on the same
recordings.
``--nested``: the stored quantile chosen on the training subjects only (``nested_target=True``: a model of the
same method trained on 2/3 of them; the quantile at which 95 % of the other 1/3's known gestures pass; the first
split alone and the mean over ``nested_splits=3``), beside the plain 0.95 point of the same model (its fit time
includes the three inner fits).
``--reject-split``: what ``--reject-data`` buys (:func:`run_reject_fold`): of each fold's 8 untaught gestures, 4
(every other one) as the training subjects performed them are given to ``fit`` as non-gesture examples, the other 4
stay unseen; the first method with and without them: named right, the given kinds rejected (new people), the unseen
untaught rejected (net-ensemble, 3 folds: 11 min), and the model with them calibrated per test person
(:func:`reject_per_person`).
``--quick`` (CI-sized): one fold, 6 training and 2 test subjects, temporal-ensemble only.
Run time here (2 shared cores, OMP_NUM_THREADS=1, 2026-12-25): default 7 min (load 6), ``--methods
temporal-ensemble,hmm`` 6.5 min,
``--quick`` 1.5 min, ``--all --methods temporal-ensemble`` 6 min.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# taught gestures per split: the thesis's six commands (scripts/evaluate_dynamic.py THESIS_COMMANDS), then two
# splits that teach each other gesture at least once
GESTURE_SPLITS = [("1", "3", "5", "6", "7", "14"), ("2", "4", "8", "9", "10", "12"), ("1", "4", "7", "10", "11", "13")]
QUANTILES = ("0.80", "0.85", "0.90", "0.95", "0.98", "0.99")
MARGINS = (0.0, 0.05, 0.10, 0.20, 0.30, 0.50)


def auroc(known: np.ndarray, novel: np.ndarray) -> float:
    """Probability that an untaught sequence scores above a known one (ties count half)."""
    s = np.concatenate([known, novel])
    ranks = np.empty(len(s))
    order = np.argsort(s, kind="mergesort")
    ranks[order] = np.arange(1, len(s) + 1)
    for v in np.unique(s):   # average ranks of ties
        tie = s == v
        if tie.sum() > 1:
            ranks[tie] = ranks[tie].mean()
    r = ranks[len(known):].sum()
    return float((r - len(novel) * (len(novel) + 1) / 2) / (len(known) * len(novel)))


def rates(pred: np.ndarray, truth: np.ndarray, known: np.ndarray) -> tuple[float, float]:
    """(named right among known, rejected among untaught)."""
    return float(np.mean(pred[known] == truth[known])), float(np.mean(pred[~known] == "garbage"))


def run_fold(s, taught, test_subjects, train_subjects, methods, log, nested=False) -> list[dict]:
    from handsyn.gestures.dynamic import DynamicGestureModel

    y = np.asarray(s.labels, dtype=str)
    g = np.asarray(s.groups)
    tr = np.flatnonzero(np.isin(y, taught) & np.isin(g, train_subjects))
    te = np.flatnonzero(np.isin(g, test_subjects))
    truth, known = y[te], np.isin(y[te], taught)
    Xte = [s.sequences[i] for i in te]
    rows = []
    for method in methods:
        t0 = time.perf_counter()
        m = DynamicGestureModel(method, nested_target=nested, nested_splits=3 if nested else 1).fit(
            [s.sequences[i] for i in tr], y[tr], groups=g[tr])
        fit_s = time.perf_counter() - t0
        nested_point = None
        if nested and m.rejection_ and "nested" in m.rejection_:
            # the plain point (the 0.95 quantile of the same held-out scores: what fit stores without
            # nested_target) is the row's stored point; the nested one is reported beside it
            nested_point = m.threshold, m.rejection_["nested"]
            m.set_threshold(m.rejection_["known_quantiles"]["0.95"])
        t0 = time.perf_counter()
        pred, _ = m.predict(Xte)
        pred_ms = 1000 * (time.perf_counter() - t0) / len(te)
        named, rejected = rates(pred, truth, known)
        row = {"method": method, "taught": list(taught), "test_subjects": [int(v) for v in test_subjects],
               "n_train": int(len(tr)), "n_known": int(known.sum()), "n_untaught": int((~known).sum()),
               "fit_s": fit_s, "predict_ms": pred_ms, "named": named, "rejected": rejected}
        if m.rejection_:
            if m.rejection_["score"] == "distance-energy":
                row["old_novelty"] = old_novelty(m, [s.sequences[i] for i in tr], y[tr], g[tr], Xte, truth, known)
            base, _ = m.predict(Xte, threshold=np.inf)
            nov = m.novelty(Xte)
            assert np.array_equal(np.where(nov > m.threshold, "garbage", base), pred)   # same rule as predict
            row["threshold"] = m.threshold
            row["score"] = m.rejection_["score"]
            row["calibration"] = m.rejection_["calibration"]
            row["margin_only"] = rates(base, truth, known)
            row["auroc"] = auroc(nov[known], nov[~known])
            row["oracle95"] = oracle95(nov, known)
            row["curve"] = {q: rates(np.where(nov > t, "garbage", base), truth, known)
                            for q, t in m.rejection_["known_quantiles"].items()}
            row["person"] = per_person(m, Xte, truth, known, g[te], nov, base, pred)
            row["stored_known_passed"] = float(np.mean(nov[known] <= m.threshold))
            if nested_point is not None:
                t, info = nested_point
                t1 = float(np.quantile(m.calibration_scores_, info["quantiles"][0]))   # the first split alone
                row["nested"] = {**info, "threshold": t}
                row["nested1"] = {"quantile": info["quantiles"][0], "threshold": t1}
                for key, tt in (("nested", t), ("nested1", t1)):
                    named_n, rejected_n = rates(np.where(nov > tt, "garbage", base), truth, known)
                    row[key].update(named=named_n, rejected=rejected_n, known_passed=float(np.mean(nov[known] <= tt)))
                log(f"  nested target: quantiles {', '.join(f'{v:.3f}' for v in info['quantiles'])} -> named right "
                    f"{100 * row['nested']['named']:.1f} %, untaught rejected {100 * row['nested']['rejected']:.1f} %")
        else:   # the margin rule: sweep it (certainties of one scoring)
            from handsyn.gestures.dynamic.decision import apply_margin

            proba = m.predict_proba(Xte)
            row["curve"] = {f"{mg:.2f}": rates(apply_margin(proba, m.classes_, mg)[0], truth, known)
                            for mg in MARGINS}
            row["auroc"] = auroc(1 - proba[known].max(1), 1 - proba[~known].max(1))
        rows.append(row)
        log(f"  {method}: named right {100 * named:.1f} %, untaught rejected {100 * rejected:.1f} % "
            f"(fit {fit_s:.0f} s)")
    return rows


def run_reject_fold(s, taught, test_subjects, train_subjects, method, log) -> dict:
    """What explicit non-gesture examples buy (``--reject-data``): half of the fold's untaught gestures, as the
    training subjects performed them, are given to ``fit`` as ``reject_sequences`` (the ``garbage`` class, and the
    threshold placed with them); the other half stay unseen. The same method without them is fitted beside it.
    Both are scored on the test subjects: taught gestures named right, the given kinds of non-gesture performed by
    new people rejected, and the never-seen untaught gestures rejected."""
    from handsyn.gestures.dynamic import DynamicGestureModel

    y = np.asarray(s.labels, dtype=str)
    g = np.asarray(s.groups)
    untaught = sorted(set(np.unique(y)) - set(taught), key=int)
    given, unseen = untaught[0::2], untaught[1::2]   # alternate: neither half is all the low numbers
    tr = np.flatnonzero(np.isin(y, taught) & np.isin(g, train_subjects))
    rj = np.flatnonzero(np.isin(y, given) & np.isin(g, train_subjects))
    te = np.flatnonzero(np.isin(g, test_subjects))
    truth = y[te]
    Xte = [s.sequences[i] for i in te]
    kinds = {"taught": np.isin(truth, taught), "given": np.isin(truth, given), "unseen": np.isin(truth, unseen)}
    row = {"method": method, "taught": list(taught), "given": given, "unseen": unseen,
           "test_subjects": [int(v) for v in test_subjects], "n_train": int(len(tr)), "n_reject": int(len(rj)),
           **{f"n_{k}": int(v.sum()) for k, v in kinds.items()}}
    for tag, extra in (("without", {}), ("with", {"reject_sequences": [s.sequences[i] for i in rj],
                                                  "reject_groups": g[rj]})):
        t0 = time.perf_counter()
        m = DynamicGestureModel(method).fit([s.sequences[i] for i in tr], y[tr], groups=g[tr], **extra)
        fit_s = time.perf_counter() - t0
        pred, _ = m.predict(Xte)
        nov = m.novelty(Xte)
        row[tag] = {"fit_s": fit_s, "threshold": m.threshold,
                    "named": float(np.mean(pred[kinds["taught"]] == truth[kinds["taught"]])),
                    "given_rejected": float(np.mean(pred[kinds["given"]] == "garbage")),
                    "unseen_rejected": float(np.mean(pred[kinds["unseen"]] == "garbage")),
                    "known_passed": float(np.mean(pred[kinds["taught"]] != "garbage")),
                    "auroc_unseen": auroc(nov[kinds["taught"]], nov[kinds["unseen"]]),
                    "auroc_given": auroc(nov[kinds["taught"]], nov[kinds["given"]])}
        if tag == "with":   # how much of the rejecting the garbage class does, and how much the threshold
            base, _ = m.predict(Xte, threshold=np.inf)
            row[tag]["by_class"] = {k: float(np.mean(base[v] == "garbage")) for k, v in kinds.items()}
            row[tag]["calibration_reject_rejected"] = m.rejection_.get("reject_rejected") if m.rejection_ else None
            if m.rejection_:
                row[tag]["person"] = reject_per_person(m, Xte, truth, kinds, g[te])
        r = row[tag]
        log(f"  {method} {tag} --reject-data: named right {100 * r['named']:.1f} %, given kinds rejected "
            f"{100 * r['given_rejected']:.1f} %, unseen rejected {100 * r['unseen_rejected']:.1f} % (fit {fit_s:.0f} s)")
    return row


def calibration_draws(rng, people, known, truth, k):
    """For each test person, :data:`PERSON_DRAWS` random draws of ``k`` of their recordings of each taught gesture
    (all of a gesture they recorded fewer times): yields (calibration indices, the person's other indices)."""
    for p in np.unique(people):
        mine = people == p
        for _ in range(PERSON_DRAWS):
            pool = [np.flatnonzero(mine & known & (truth == c)) for c in np.unique(truth[mine & known])]
            cal = np.concatenate([rng.choice(v, min(k, len(v)), replace=False) for v in pool])
            yield cal, np.setdiff1d(np.flatnonzero(mine), cal)


def reject_per_person(m, Xte, truth, kinds, people, k=2) -> dict:
    """Per-person calibration of a model fitted with ``--reject-data``: each test person's ``k`` recordings of each
    taught gesture (:data:`PERSON_DRAWS` random draws) calibrate it, with the class means moved (``person``) and
    the threshold alone (``threshold``); scored on the person's other recordings beside the uncalibrated model
    (``stored``): named right, given kinds rejected, never-seen untaught rejected, known passing."""
    from handsyn.gestures.dynamic import calibrate_to_person

    rng = np.random.default_rng(0)
    known = kinds["taught"]
    tally = {rule: np.zeros(7) for rule in ("stored", "threshold", "person")}
    for cal, ev in calibration_draws(rng, people, known, truth, k):
        Xev = [Xte[i] for i in ev]
        models = {"stored": m, "threshold": calibrate_to_person(m, [Xte[i] for i in cal], truth[cal],
                                                                adapt_means=False),
                  "person": calibrate_to_person(m, [Xte[i] for i in cal], truth[cal])}
        for rule, model in models.items():
            lab, _ = model.predict(Xev)
            t, kn = truth[ev], known[ev]
            gv, us = kinds["given"][ev], kinds["unseen"][ev]
            tally[rule] += [np.sum(lab[kn] == t[kn]), kn.sum(), np.sum(lab[gv] == "garbage"), gv.sum(),
                            np.sum(lab[us] == "garbage"), us.sum(), np.sum(lab[kn] != "garbage")]
    return {rule: {"named": float(v[0] / v[1]), "given_rejected": float(v[2] / v[3]),
                   "unseen_rejected": float(v[4] / v[5]), "known_passed": float(v[6] / v[1])}
            for rule, v in tally.items()}


def print_reject_table(rows: list[dict]) -> None:
    pct = lambda v: f"{100 * v:5.1f}"   # noqa: E731
    print("\nSHREC'17 open set with explicit non-gesture examples: 6 taught, 4 untaught given as --reject-data "
          "(training subjects), 4 untaught never seen; test subjects not in training")
    print(f"{'fold':>4}  {'given':<12} {'unseen':<12} {'--reject-data':<14} {'named right %':>13} "
          f"{'given rejected %':>16} {'unseen rejected %':>17} {'AUROC unseen':>12} {'fit s':>6}")
    for r in rows:
        for tag in ("without", "with"):
            v = r[tag]
            print(f"{r['fold']:>4}  {','.join(r['given']):<12} {','.join(r['unseen']):<12} {tag:<14} "
                  f"{pct(v['named']):>13} {pct(v['given_rejected']):>16} {pct(v['unseen_rejected']):>17} "
                  f"{v['auroc_unseen']:12.3f} {v['fit_s']:6.0f}")
    print("mean")
    for tag in ("without", "with"):
        mean = lambda key: np.mean([r[tag][key] for r in rows])   # noqa: E731
        print(f"{'':>4}  {'':<12} {'':<12} {tag:<14} {pct(mean('named')):>13} {pct(mean('given_rejected')):>16} "
              f"{pct(mean('unseen_rejected')):>17} {mean('auroc_unseen'):12.3f} {mean('fit_s'):6.0f}")
    prs = [r["with"]["person"] for r in rows if "person" in r["with"]]
    if prs:
        print(f"with --reject-data, calibrated per test person (2 recordings of each taught gesture, {PERSON_DRAWS} "
              "draws; scored on their other recordings, mean over folds): named right % / given rejected % / "
              "unseen rejected % / known passing %")
        for rule, tag in (("stored", "uncalibrated"), ("threshold", "threshold only"),
                          ("person", "threshold + class means")):
            mean = lambda key: np.mean([v[rule][key] for v in prs])   # noqa: E731
            print(f"  {tag}: {pct(mean('named')).strip()} / {pct(mean('given_rejected')).strip()} / "
                  f"{pct(mean('unseen_rejected')).strip()} / {pct(mean('known_passed')).strip()}")
    by = [r["with"]["by_class"] for r in rows]
    print("with --reject-data, the garbage class alone (no threshold): " + ", ".join(
        f"{k} {pct(np.mean([b[k] for b in by])).strip()} % answered garbage" for k in ("taught", "given", "unseen")))


PERSON_K = (1, 2)     # calibration recordings per taught gesture
PERSON_DRAWS = 5      # random draws of them per test person


def per_person(m, Xte, truth, known, people, nov, base, pred) -> dict:
    """Per-person calibration at use time (:func:`~handsyn.gestures.dynamic.calibrate_to_person`): for each test
    person, ``k`` of their recordings of each taught gesture (all of a gesture they recorded fewer times; random,
    :data:`PERSON_DRAWS` draws) re-set the threshold and move the novelty's class means (``person``;
    ``threshold``: the threshold alone); scored on the person's other known recordings and all their untaught
    ones, beside the uncalibrated stored point on exactly those recordings. Counts pooled over people and draws. ``shift`` is the other rule
    (the stored point moved by the person's mean), from the same recordings."""
    from handsyn.gestures.dynamic import calibrate_to_person
    from handsyn.gestures.dynamic.person_calibration import person_threshold

    rng = np.random.default_rng(0)
    r0 = {**{k: v for k, v in m.rejection_.items() if k != "person_offset"}, "threshold": m.threshold}
    out = {}
    checked = False
    for k in PERSON_K:
        # named, n_known, rejected, n_novel; "person" the default (threshold and class means moved to the person),
        # "threshold" the threshold alone (adapt_means=False), "shift" the other threshold rule
        tally = {rule: np.zeros(4) for rule in ("stored", "threshold", "person", "shift")}
        passed = {rule: [0, 0] for rule in tally}
        for cal, ev in calibration_draws(rng, people, known, truth, k):
            cm = calibrate_to_person(m, [Xte[i] for i in cal], truth[cal])
            tm = calibrate_to_person(m, [Xte[i] for i in cal], truth[cal], adapt_means=False)
            nov_p = nov.copy()
            nov_p[ev] = cm.novelty([Xte[i] for i in ev])
            scored = {"stored": (nov, m.threshold), "threshold": (nov, tm.threshold),
                      "person": (nov_p, cm.threshold), "shift": (nov, person_threshold(r0, nov[cal])[0])}
            if not checked:   # the calibrated models predict what their scores and thresholds say
                for model, (s_, t_) in ((cm, scored["person"]), (tm, scored["threshold"])):
                    got, _ = model.predict([Xte[i] for i in ev])
                    assert np.array_equal(got, np.where(s_[ev] > t_, "garbage", base[ev]))
                checked = True
            kn, nv = ev[known[ev]], ev[~known[ev]]
            for rule, (sc, t) in scored.items():
                lab = np.where(sc > t, "garbage", base)
                tally[rule] += [np.sum(lab[kn] == truth[kn]), len(kn), np.sum(lab[nv] == "garbage"), len(nv)]
                passed[rule][0] += int(np.sum(sc[kn] <= t))
                passed[rule][1] += len(kn)
        out[str(k)] = {rule: {"named": float(v[0] / v[1]), "rejected": float(v[2] / v[3]),
                              "known_passed": passed[rule][0] / passed[rule][1]} for rule, v in tally.items()}
    return out


def oracle95(nov: np.ndarray, known: np.ndarray) -> float:
    """Untaught rejected when the threshold lets exactly 95 % of the test subjects' known gestures pass: the
    separability of a score (a threshold chosen on the test data, not an operating point)."""
    return float(np.mean(nov[~known] > np.quantile(nov[known], 0.95)))


def old_novelty(m, Xtr, ytr, gtr, Xte, truth, known) -> dict:
    """The ``distance`` novelty of the same fitted model (its arrays are the distance part of ``distance-energy``)
    at the threshold ``fit`` stored before: 10 subject folds, each refitting the LDA member and the palm-path LDA."""
    from handsyn.gestures.dynamic.openset import (NoveltyScorer, calibrate_threshold, distance_member, lda_member,
                                                  member_features, palm_path_descriptors)

    clf, sc = m.classifier_, m.scorer_
    old = NoveltyScorer("distance", sc.known, sc.means, sc.precisions, sc.path_lda)
    paths = palm_path_descriptors(Xtr)
    point = calibrate_threshold(lambda: lda_member(clf), member_features(clf, m._features(Xtr, None)), ytr, gtr,
                                sc.known, 0.95, 10, fallback=(distance_member(clf), old), paths=paths)
    nov = old(clf, m._features(Xte, None), paths=palm_path_descriptors(Xte))
    base, _ = m.predict(Xte, threshold=np.inf)
    named, rejected = rates(np.where(nov > point["threshold"], "garbage", base), truth, known)
    return {"threshold": point["threshold"], "named": named, "rejected": rejected,
            "auroc": auroc(nov[known], nov[~known]), "oracle95": oracle95(nov, known),
            "curve": {q: rates(np.where(nov > t, "garbage", base), truth, known)
                      for q, t in point["known_quantiles"].items()}}


def main(argv: list[str] | None = None) -> int:
    from handsyn.gestures.dynamic import load_sequences

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--all", action="store_true", help="every gesture split x every subject fold (12 folds)")
    ap.add_argument("--quick", action="store_true", help="one small fold, temporal-ensemble only (CI)")
    ap.add_argument("--methods", default="net-ensemble,hmm", help="comma-separated (default %(default)s)")
    ap.add_argument("--json", type=Path, help="write the rows here")
    ap.add_argument("--reject-split", action="store_true",
                    help="what --reject-data buys: half of each fold's untaught gestures given as non-gesture "
                         "examples, the other half unseen; the first method with and without them")
    ap.add_argument("--nested", action="store_true",
                    help="fit with nested_target=True: the stored quantile chosen on the training subjects, "
                         "reported beside the plain 0.95 point of the same model")
    args = ap.parse_args(argv)

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    t_start = time.perf_counter()
    s = load_sequences(args.data / "shrec17", "shrec17", classes=14)
    subjects = np.unique(s.groups)
    sfolds = np.array_split(subjects, 4)
    methods = args.methods.split(",")
    if args.quick:
        plan = [(GESTURE_SPLITS[0], sfolds[0][:2], np.setdiff1d(subjects, sfolds[0])[:6])]
        methods = ["temporal-ensemble"]
    elif args.all:
        plan = [(gs, sf, np.setdiff1d(subjects, sf)) for gs in GESTURE_SPLITS for sf in sfolds]
    else:
        plan = [(gs, sfolds[i], np.setdiff1d(subjects, sfolds[i])) for i, gs in enumerate(GESTURE_SPLITS)]
    rows = []
    if args.reject_split:
        for k, (taught, test_subj, train_subj) in enumerate(plan):
            log(f"fold {k + 1}/{len(plan)}: taught {','.join(taught)}; test subjects {list(map(int, test_subj))}")
            rows.append({**run_reject_fold(s, taught, test_subj, train_subj, methods[0], log), "fold": k + 1})
        print_reject_table(rows)
        print(f"\n{len(plan)} fold(s), {time.perf_counter() - t_start:.0f} s in all")
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1))
        return 0
    for k, (taught, test_subj, train_subj) in enumerate(plan):
        log(f"fold {k + 1}/{len(plan)}: taught {','.join(taught)}; test subjects {list(map(int, test_subj))}")
        for r in run_fold(s, taught, test_subj, train_subj, methods, log, nested=args.nested):
            r["fold"] = k + 1
            rows.append(r)
    print_tables(rows, methods)
    print(f"\n{len(plan)} fold(s), {time.perf_counter() - t_start:.0f} s in all "
          f"(OMP_NUM_THREADS={__import__('os').environ.get('OMP_NUM_THREADS', 'unset')})")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


def print_tables(rows: list[dict], methods: list[str]) -> None:
    pct = lambda v: f"{100 * v:5.1f}"
    print("\nSHREC'17 open set: 6 taught gestures, 8 untaught; test subjects not in training")
    print(f"{'fold':>4}  {'taught':<17} {'method':<28} {'named right %':>13} {'untaught rejected %':>19} "
          f"{'AUROC':>6} {'fit s':>6}")
    for r in rows:
        tag = r["method"] + (" (stored point)" if "threshold" in r else " (margin 0.10)")
        print(f"{r['fold']:>4}  {','.join(r['taught']):<17} {tag:<28} {pct(r['named']):>13} "
              f"{pct(r['rejected']):>19} {r['auroc']:6.3f} {r['fit_s']:6.0f}")
        if "old_novelty" in r:
            o = r["old_novelty"]
            print(f"{'':>4}  {'':<17} {'  same, old novelty distance':<28} {pct(o['named']):>13} "
                  f"{pct(o['rejected']):>19} {o['auroc']:6.3f}")
        if "margin_only" in r:
            n, j = r["margin_only"]
            print(f"{'':>4}  {'':<17} {'  same, margin rule alone':<28} {pct(n):>13} {pct(j):>19}")
    print("mean")
    for method in methods:
        rs = [r for r in rows if r["method"] == method]
        if not rs:
            continue
        tag = method + (" (stored point)" if "threshold" in rs[0] else " (margin 0.10)")
        print(f"{'':>4}  {'':<17} {tag:<28} {pct(np.mean([r['named'] for r in rs])):>13} "
              f"{pct(np.mean([r['rejected'] for r in rs])):>19} {np.mean([r['auroc'] for r in rs]):6.3f} "
              f"{np.mean([r['fit_s'] for r in rs]):6.0f}")
        if "old_novelty" in rs[0]:
            o = [r["old_novelty"] for r in rs]
            print(f"{'':>4}  {'':<17} {'  same, old novelty distance':<28} "
                  f"{pct(np.mean([v['named'] for v in o])):>13} {pct(np.mean([v['rejected'] for v in o])):>19} "
                  f"{np.mean([v['auroc'] for v in o]):6.3f}")
        if "margin_only" in rs[0]:
            print(f"{'':>4}  {'':<17} {'  same, margin rule alone':<28} "
                  f"{pct(np.mean([r['margin_only'][0] for r in rs])):>13} "
                  f"{pct(np.mean([r['margin_only'][1] for r in rs])):>19}")
    nrs = [r for r in rows if "nested" in r]
    if nrs:
        cell = lambda n: (f"{pct(n['named']).strip()} / {pct(n['rejected']).strip()} / "   # noqa: E731
                          f"{pct(n['known_passed']).strip()}")
        print("\nstored quantile chosen nested (inner model on 2/3 of the training subjects, 95 % of the other "
              "1/3's known to pass; 1 split and the mean of 3): named right % / untaught rejected % / test "
              "subjects' known passing %")
        for r in nrs:
            print(f"  fold {r['fold']} {r['method']}: 1 split q {r['nested1']['quantile']:.3f} -> "
                  f"{cell(r['nested1'])}   3 splits q {r['nested']['quantile']:.3f} -> {cell(r['nested'])}   "
                  f"(stored 0.95: {pct(r['named']).strip()} / {pct(r['rejected']).strip()} / "
                  f"{pct(r['stored_known_passed']).strip()})")
        for method in methods:
            rs = [r for r in nrs if r["method"] == method]
            if rs:
                mean = lambda key: {k: np.mean([r[key][k] for r in rs]) for k in ("named", "rejected",  # noqa: E731
                                                                                  "known_passed")}
                stored = {"named": np.mean([r["named"] for r in rs]), "rejected": np.mean([r["rejected"] for r in rs]),
                          "known_passed": np.mean([r["stored_known_passed"] for r in rs])}
                print(f"  mean {method}: 1 split {cell(mean('nested1'))}   3 splits {cell(mean('nested'))}   "
                      f"stored {cell(stored)}")
    prs = [r for r in rows if "person" in r]
    if prs:
        print("\nper-person calibration at use time: k recordings of each taught gesture of each test person "
              f"({PERSON_DRAWS} random draws) re-set the threshold; scored on that person's other recordings "
              "(mean over folds): named right % / untaught rejected % / known passing %")
        for method in methods:
            rs = [r for r in prs if r["method"] == method]
            for k in (rs[0]["person"] if rs else {}):
                cells = []
                for rule, tag in (("stored", "uncalibrated stored point"),
                                  ("threshold", "threshold only (within-person)"),
                                  ("person", "threshold + class means"), ("shift", "shift rule")):
                    v = [r["person"][k][rule] for r in rs if rule in r["person"][k]]
                    if not v:
                        continue
                    cells.append(f"{tag} {pct(np.mean([x['named'] for x in v])).strip()} / "
                                 f"{pct(np.mean([x['rejected'] for x in v])).strip()} / "
                                 f"{pct(np.mean([x['known_passed'] for x in v])).strip()}")
                print(f"  {method}, k = {k}: " + "   ".join(cells))
    print("\nseparability: untaught rejected % when the threshold passes 95 % of the test subjects' known gestures "
          "(chosen on the test data: not an operating point)")
    for method in methods:
        rs = [r for r in rows if r["method"] == method and "oracle95" in r]
        if rs:
            old = [r["old_novelty"]["oracle95"] for r in rs if "old_novelty" in r]
            print(f"  {method} ({rs[0].get('score')}): {pct(np.mean([r['oracle95'] for r in rs])).strip()}"
                  + (f"   old novelty distance: {pct(np.mean(old)).strip()}" if old else ""))
    print("\ncurve (mean over folds): named right % / untaught rejected %")
    for method in methods:
        rs = [r for r in rows if r["method"] == method]
        if not rs:
            continue
        keys = list(rs[0]["curve"])
        head = "known-score quantile" if "threshold" in rs[0] else "margin"
        score = f", {rs[0].get('score')}" if rs[0].get("score") else ""
        print(f"  {method} ({head}{score}): " + "   ".join(
            f"{k}: {pct(np.mean([r['curve'][k][0] for r in rs])).strip()} / "
            f"{pct(np.mean([r['curve'][k][1] for r in rs])).strip()}" for k in keys))
        if "old_novelty" in rs[0]:
            print(f"  {method} ({head}, old novelty distance): " + "   ".join(
                f"{k}: {pct(np.mean([r['old_novelty']['curve'][k][0] for r in rs])).strip()} / "
                f"{pct(np.mean([r['old_novelty']['curve'][k][1] for r in rs])).strip()}" for k in keys))


if __name__ == "__main__":
    sys.exit(main())
