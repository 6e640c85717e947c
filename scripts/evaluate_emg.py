"""Reproduce the EMG results of docs/emg.md (writes docs/results/emg/).

    python scripts/evaluate_emg.py [--data ../shared/data] [--out docs/results/emg] [--only NAME ...]

Protocol (per person, as a user trains their own recogniser): train on some cycles of a participant, test on
that participant's *unseen* cycles; accuracy per window (one decision every 50 ms). Every table gives each
participant, the minimum and the mean.

Experiments:
  select   the recogniser's feature set, classifier and window length, chosen by leave-one-cycle-out
           cross-validation on the 3DC *training* cycles of each participant (4 folds, a whole cycle of all 11
           classes held out each time; the test cycles are not looked at): the candidate with the highest
           *minimum* over participants wins, among windows within the latency budget (<= 250 ms window, one
           decision every 50 ms: a decision is at most 300 ms behind the EMG it covers; 300 ms shown for
           reference); also a majority vote (mean posterior) over the last 3 / 5 decisions. Accuracy pooled over
           the held-out cycle's windows.
  3dc      per-participant accuracy on the 3DC test cycles (train: the 4 train cycles, test: the 4 test cycles),
           the new default beside the old one (td4log+ar + LDA, 200 ms) and the LDA-on-TD4 floor; per test cycle
           too; training and inference time of both in one run.
  myo      the same on the Myo data (about 200 Hz): per participant, train on sessions 1-2, test on session 3
           (another donning of the armband); windows labelled by their last sample. Also session 3 rotated by
           1 and 2 electrodes (45 / 90 degrees), read as is and after align_channels on the first 10 s of each
           session-3 file (unlabelled), and recalibration: sessions 1-2 plus the first T s of each session-3
           file (labelled), tested on the rest of session 3; and the within-session reference (first half of
           each session-3 file -> its second half).
  calibration  a new user: train on the first S seconds of each gesture (S = 1, 2, 5 from cycle 0; 10 = cycles
           0-1; 20 = all 4 train cycles), test on the 4 test cycles; old and new default, and the LDA / shrinkage
           LDA inner-fold grid that chose model="auto"'s switch.
  figure   raw EMG, envelope, V(t) and the mitra grasp command of a real power grip (3DC participant 1, test
           cycle 0): the recogniser (trained on the train cycles) picks the posture, V(t) adds the force (Eqs. 9-10,
           K = 60); rest threshold and V = 1 calibrated on that person's train cycle 0.
Takes about 10 minutes on 2 CPU cores.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from provenance import provenance, script_command  # scripts/provenance.py

from handsyn.atomic import atomic_write_text
from handsyn.emg import RestThreshold, linear_envelope
from handsyn.emg.grasp import GRASP_POSTURES, EmgGraspController
from handsyn.emg.readers import MYO_CLASSES, THREEDC_CLASSES, list_emg_files, read_3dc_file, read_myo_file
from handsyn.emg.recognizer import EmgGestureClassifier, make_emg_model
from handsyn.evaluation import confusion_table, group_splits
from handsyn.robots import SynergyMapping, load_robot
from handsyn.viz import pyplot, save_figure

ROOT = Path(__file__).resolve().parents[1]
PARTICIPANTS_3DC = ("Participant1", "Participant2")
#: the labelling and session centring of the defaults before 2026-12-25 c (cue labels as they are, no re-centring)
_BEFORE = dict(label_delay_ms=0.0, skip_transitions=False, recenter=False)
#: name -> constructor arguments of the configurations compared everywhere (the new default's unlabelled session
#: adaptation is measured by benchmarks/bench_emg_sessions.py)
CONFIGS = {
    "floor (td4 + LDA, 200 ms)": dict(feature_set="td4", model="lda", window_ms=200.0, **_BEFORE),
    "old default (td4log+ar + LDA, 200 ms)": dict(feature_set="td4log+ar", model="lda", window_ms=200.0, **_BEFORE),
    "new default (tdpsd+cov + auto LDA, 250 ms)": dict(),
}
OLD, NEW = "old default (td4log+ar + LDA, 200 ms)", "new default (tdpsd+cov + auto LDA, 250 ms)"
SELECT_FEATURES = ("td4", "td4log+ar", "tdpsd+cov")
SELECT_MODELS = ("lda", "slda", "svm", "logreg", "mlp")
SELECT_WINDOWS_MS = (200.0, 250.0, 300.0)
LATENCY_BUDGET_WINDOW_MS = 250.0
VOTES = (1, 3, 5)
CALIBRATION_S = (1, 2, 5, 10, 20, None)   # None: everything (4 cycles, 20-23 s per gesture)


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def _3dc(data: Path, part: str, split: str) -> list:
    return [read_3dc_file(i.path) for i in list_emg_files(data / "emg_3dc" / part / split, "3dc")]


def _pct(v: float) -> str:
    return f"{100 * v:.1f} %"


def _min_mean_rows(table: dict[str, dict[str, float]], people: tuple[str, ...] | list[str], cols: list[str]
                   ) -> list[str]:
    """Markdown rows: one per person, then minimum and mean, one column per configuration."""
    md = ["| participant | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for person in people:
        md.append(f"| {person} | " + " | ".join(_pct(table[person][c]) for c in cols) + " |")
    md.append("| **minimum** | " + " | ".join(f"**{_pct(min(table[q][c] for q in people))}**" for c in cols) + " |")
    md.append("| mean | " + " | ".join(_pct(float(np.mean([table[q][c] for q in people]))) for c in cols) + " |")
    return md


def _summary(table: dict[str, dict[str, float]], people) -> dict[str, dict[str, float]]:
    cols = table[people[0]]
    return {c: {"min": float(min(table[q][c] for q in people)), "mean": float(np.mean([table[q][c] for q in people]))}
            for c in cols}


def _features(recs: list, feature_set: str, window_ms: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Window features and labels per recording (deadzone 0: the features do not depend on the training data)."""
    probe = EmgGestureClassifier(feature_set=feature_set, window_ms=window_ms).fit(recs)
    X, Y = [], []
    for r in recs:
        F, _ = probe.recording_features(r)
        X.append(F)
        Y.append(np.full(len(F), r.label))
    return X, Y


def _candidate(name: str):
    if name == "svm":  # a linear SVM, measured for the choice only (no probabilities, so not a product model)
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler
        from sklearn.svm import LinearSVC
        return make_pipeline(StandardScaler(), LinearSVC(C=0.1, dual=False))
    return make_emg_model(name)


def _vote(scores: np.ndarray, k: int) -> np.ndarray:
    """Mean of the last ``k`` rows of per-window scores (fewer at the start): a causal vote over decisions."""
    if k <= 1:
        return scores
    c = np.cumsum(np.vstack([np.zeros((1, scores.shape[1])), scores]), axis=0)
    i = np.arange(1, len(scores) + 1)
    lo = np.maximum(i - k, 0)
    return (c[i] - c[lo]) / (i - lo)[:, None]


def select(data: Path, out: Path, results: dict) -> None:
    rows: dict[str, dict[str, float]] = {}
    for part in PARTICIPANTS_3DC:
        recs = _3dc(data, part, "train")
        cycles = np.array([r.cycle for r in recs])
        for wms in SELECT_WINDOWS_MS:
            for fs in SELECT_FEATURES:
                X, Y = _features(recs, fs, wms)
                for model in SELECT_MODELS:
                    if model in ("mlp", "svm", "logreg") and (fs == "td4" or wms != LATENCY_BUDGET_WINDOW_MS):
                        continue    # the slower candidates at the budget's window only
                    hits = {k: [] for k in VOTES}
                    for tr, te in group_splits(cycles):  # leave one cycle out
                        est = _candidate(model).fit(np.concatenate([X[i] for i in tr]),
                                                    np.concatenate([Y[i] for i in tr]))
                        # pooled over the held-out cycle's windows, as EmgGestureClassifier.score counts
                        truth = np.concatenate([Y[i] for i in te])
                        if not hasattr(est, "predict_proba"):
                            pred = np.concatenate([est.predict(X[i]) for i in te])
                            hits[1].append(float(np.mean(pred == truth)))
                            continue
                        for k in VOTES:
                            pred = np.concatenate([est.classes_[_vote(est.predict_proba(X[i]), k).argmax(1)]
                                                   for i in te])
                            hits[k].append(float(np.mean(pred == truth)))
                    for k, v in hits.items():
                        if v:
                            key = f"{fs}/{model}/{wms:g}ms" + (f"/vote{k}" if k > 1 else "")
                            rows.setdefault(key, {})[part] = float(np.mean(v))
                    log(f"select {part} {fs}/{model}/{wms:g} ms: leave-one-cycle-out {np.mean(hits[1]):.4f}")
    for v in rows.values():
        v["min"] = float(min(v[p] for p in PARTICIPANTS_3DC))
        v["mean"] = float(np.mean([v[p] for p in PARTICIPANTS_3DC]))
    eligible = [k for k in rows if float(k.split("/")[2][:-2]) <= LATENCY_BUDGET_WINDOW_MS]
    best = max(eligible, key=lambda k: (round(rows[k]["min"], 3), rows[k]["mean"]))
    results["select_3dc_train_cycles_loco"] = {"accuracy": rows, "chosen": best,
                                               "rule": "highest minimum over participants (3 decimals), then mean; "
                                                       f"window <= {LATENCY_BUDGET_WINDOW_MS:g} ms"}
    md = ["Leave-one-cycle-out on the 3DC training cycles (inner folds; the test cycles unused). "
          f"Chosen: **{best}** (highest minimum, window <= {LATENCY_BUDGET_WINDOW_MS:g} ms).", "",
          "| candidate | " + " | ".join(PARTICIPANTS_3DC) + " | minimum | mean |",
          "|---|" + "---|" * (len(PARTICIPANTS_3DC) + 2)]
    for k in sorted(rows, key=lambda k: -rows[k]["min"]):
        md.append(f"| {k} | " + " | ".join(_pct(rows[k][p]) for p in PARTICIPANTS_3DC)
                  + f" | {_pct(rows[k]['min'])} | {_pct(rows[k]['mean'])} |")
    atomic_write_text(out / "3dc_select.md", "\n".join(md) + "\n")
    log(f"chosen by cross-validation on the training cycles: {best} ({rows[best]['min']:.4f} min)")


def _score_by_cycle(clf: EmgGestureClassifier, test: list) -> dict[int, float]:
    return {c: clf.score([r for r in test if r.cycle == c]) for c in sorted({r.cycle for r in test})}


def eval_3dc(data: Path, out: Path, results: dict) -> None:
    table, cycles, timing = {}, {}, {}
    for part in PARTICIPANTS_3DC:
        train, test = _3dc(data, part, "train"), _3dc(data, part, "test")
        table[part], cycles[part] = {}, {}
        for name, kw in CONFIGS.items():
            t0 = time.perf_counter()
            clf = EmgGestureClassifier(**kw).fit(train)
            t1 = time.perf_counter()
            table[part][name] = clf.score(test)
            t2 = time.perf_counter()
            cycles[part][name] = _score_by_cycle(clf, test)
            timing.setdefault(name, []).append({"fit_s": t1 - t0, "score_s": t2 - t1})
            if name == NEW:
                model_of_new = clf.model_
                names = [THREEDC_CLASSES[k] for k in range(11)]
                truth, pred = [], []
                for r in test:
                    p = clf.predict_recording(r)[1]
                    truth.append(np.full(len(p), r.label))
                    pred.append(p)
                conf = confusion_table(np.take(names, np.concatenate(truth)), np.take(names, np.concatenate(pred)),
                                       labels=names)
                atomic_write_text(out / f"3dc_{part.lower()}_confusion.csv",
                                  conf.rename_axis(index="true \\ predicted").to_csv(lineterminator="\n"))
        log(f"3dc {part} ({model_of_new}): " + ", ".join(f"{k} {v:.4f}" for k, v in table[part].items()))
    cols = list(CONFIGS)
    results["3dc_train_to_test_cycles"] = {
        "per_participant": table, "summary": _summary(table, PARTICIPANTS_3DC),
        "per_test_cycle": {p: {k: {str(c): v for c, v in d.items()} for k, d in cycles[p].items()} for p in cycles},
        "timing_s": timing,
        "split": "per participant: 4 train cycles -> 4 test cycles; per window (one decision every 50 ms)"}
    md = ["Per participant: train on the 4 train cycles, test on the 4 unseen test cycles (per window, one "
          "decision every 50 ms).", ""] + _min_mean_rows(table, PARTICIPANTS_3DC, cols)
    md += ["", "Per test cycle (participant / cycle):", "",
           "| test cycle | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    flat = {f"{p} / {c}": {k: cycles[p][k][c] for k in cols} for p in PARTICIPANTS_3DC for c in cycles[p][cols[0]]}
    md += _min_mean_rows(flat, list(flat), cols)[2:]
    md += ["", "Time (one run, both participants; fit = 4 train cycles, score = 4 test cycles):", "",
           "| configuration | fit (s) | score (s) |", "|---|---|---|"]
    for k in cols:
        md.append(f"| {k} | {np.mean([t['fit_s'] for t in timing[k]]):.2f} | "
                  f"{np.mean([t['score_s'] for t in timing[k]]):.2f} |")
    atomic_write_text(out / "3dc_accuracy.md", "\n".join(md) + "\n")


def _myo_recs(root: Path, person: str, sessions: tuple[str, ...]) -> list:
    return [read_myo_file(i.path) for s in sessions for i in list_emg_files(root / f"{person}-{s}", "myo")]


def _head(rec, n: int):
    return dataclasses.replace(rec, data=rec.data[:n], sample_labels=rec.sample_labels[:n])


def _tail(rec, n: int):
    return dataclasses.replace(rec, data=rec.data[n:], sample_labels=rec.sample_labels[n:])


def _rotated(rec, k: int):
    """The recording as an armband rotated by ``k`` electrodes would see it (channel c reads c - k)."""
    return dataclasses.replace(rec, data=np.roll(rec.data, k, axis=1))


def eval_myo(data: Path, out: Path, results: dict) -> None:
    root = data / "emg_myo" / "_readings_right_hand"
    people = sorted({p.name.split("-")[0] for p in root.iterdir() if p.is_dir()})
    table, rot, recal, shifts = {}, {}, {}, {}
    for person in people:
        train, test = _myo_recs(root, person, ("1", "2")), _myo_recs(root, person, ("3",))
        rate = train[0].rate_hz
        table[person] = {}
        for name, kw in CONFIGS.items():
            clf = EmgGestureClassifier(**kw).fit(train)
            table[person][name] = clf.score(test)
            if name == NEW:
                rot[person], shifts[person] = {}, {}
                calib = [_head(r, int(10 * rate)) for r in test]  # the first 10 s of each file, labels unused
                for k in (1, 2):
                    moved = [_rotated(r, k) for r in test]
                    clf.set_params(channel_shift=0)
                    rot[person][f"rotated {k}, as is"] = clf.score(moved)
                    shifts[person][k] = clf.align_channels([_rotated(r, k) for r in calib])
                    rot[person][f"rotated {k}, aligned"] = clf.score(moved)
                clf.set_params(channel_shift=0)
                shifts[person][0] = clf.estimate_channel_shift(calib)
        # the within-session reference: first half of each session-3 file -> its second half
        half = [r.n_samples // 2 for r in test]
        within = EmgGestureClassifier().fit([_head(r, h) for r, h in zip(test, half)])
        table[person]["new default, within session 3 (reference)"] = within.score(
            [_tail(r, h) for r, h in zip(test, half)])
        recal[person] = {}
        for t_s in (0, 10, 20, 30):
            n = int(t_s * rate)
            extra = [_head(r, n) for r in test] if n else []
            rest = [_tail(r, n) for r in test]
            for name in (OLD, NEW):
                clf = EmgGestureClassifier(**CONFIGS[name]).fit(train + extra)
                recal[person][f"{name}, +{t_s} s"] = clf.score(rest)
        log(f"myo {person}: {table[person]} {rot[person]} shifts {shifts[person]} {recal[person]}")
    results["myo_sessions_1_2_to_3"] = {
        "per_participant": table, "summary": _summary(table, people), "classes": MYO_CLASSES,
        "rotated_session_3": rot, "rotated_summary": _summary(rot, people),
        "estimated_shift_by_true_rotation": shifts,
        "recalibration_with_session_3_head": recal, "recalibration_summary": _summary(recal, people),
        "split": "per participant: sessions 1-2 -> session 3; per window (one decision every 50 ms), labelled by "
                 "its last sample; rotation: session-3 channels rolled by k electrodes, aligned from the first "
                 "10 s of each session-3 file (unlabelled); recalibration: + the first T s of each session-3 file "
                 "(about T/2 s of its gesture, T/2 of rest), tested on the rest of session 3"}
    md = ["Myo, per participant: train on sessions 1-2, test on session 3 (per window, one decision every 50 ms); "
          "the last column is the within-session reference (first half of each session-3 file -> second half).",
          ""] + _min_mean_rows(table, people, list(table[people[0]]))
    md += ["", "Session 3 with the armband rotated by k electrodes (new default; aligned = align_channels on the "
           "first 10 s of each session-3 file, unlabelled):", ""] + _min_mean_rows(rot, people, list(rot[people[0]]))
    md += ["", "Recalibration: sessions 1-2 + the first T s of each session-3 file (labelled), tested on the rest "
           "of session 3:", ""] + _min_mean_rows(recal, people, list(recal[people[0]]))
    atomic_write_text(out / "myo_cross_session.md", "\n".join(md) + "\n")


def _first_seconds(recs: list, cycles: list[int], seconds: float | None) -> list:
    """The first ``seconds`` of each gesture, taken from ``cycles`` in order (whole recordings, then a head);
    None: all of them."""
    if seconds is None:
        return [r for r in recs if r.cycle in cycles]
    out, have = [], {}
    for c in cycles:
        for r in recs:
            if r.cycle != c:
                continue
            left = int(round(seconds * r.rate_hz)) - have.get(r.label, 0)
            if left <= 0:
                continue
            piece = r if left >= r.n_samples else dataclasses.replace(r, data=r.data[:left])
            have[r.label] = have.get(r.label, 0) + piece.n_samples
            out.append(piece)
    return out


def _spread_seconds(recs: list, cycles: list[int], seconds: float | None) -> list:
    """``seconds`` of each gesture as equal heads of its recordings in ``cycles`` (several short repetitions)."""
    if seconds is None:
        return [r for r in recs if r.cycle in cycles]
    n = seconds / len(cycles)
    return [dataclasses.replace(r, data=r.data[:int(round(n * r.rate_hz))]) for r in recs if r.cycle in cycles]


def _s(sec: float | None) -> str:
    return "all" if sec is None else f"{sec:g} s"


def calibration(data: Path, out: Path, results: dict) -> None:
    curve: dict[str, dict[str, float]] = {}
    inner: dict[str, dict[str, float]] = {}
    for part in PARTICIPANTS_3DC:
        train, test = _3dc(data, part, "train"), _3dc(data, part, "test")
        curve[part], inner[part] = {}, {}
        for sec in CALIBRATION_S:
            for name in (OLD, NEW):
                clf = EmgGestureClassifier(**CONFIGS[name]).fit(_first_seconds(train, [0, 1, 2, 3], sec))
                curve[part][f"{name}, {_s(sec)}"] = clf.score(test)
                if sec is not None and sec >= 2:   # the same seconds as 4 short repetitions (>= 1 window each)
                    clf = EmgGestureClassifier(**CONFIGS[name]).fit(_spread_seconds(train, [0, 1, 2, 3], sec))
                    curve[part][f"{name}, {_s(sec)} in 4 repetitions"] = clf.score(test)
            # inner folds on the train cycles: <= 5 s from one cycle, tested on the other three; more from three
            # cycles, tested on the fourth
            for model in ("lda", "slda", "auto"):
                accs = []
                for held in range(4):
                    rest = [c for c in range(4) if c != held]
                    src, tst = ([held], rest) if sec is not None and sec <= 5 else (rest, [held])
                    clf = EmgGestureClassifier(model=model).fit(_first_seconds(train, src, sec))
                    accs.append(clf.score([r for r in train if r.cycle in tst]))
                inner[part][f"{model}, {_s(sec)}"] = float(np.mean(accs))
            log(f"calibration {part} {_s(sec)}: " + ", ".join(f"{k} {v:.3f}" for k, v in curve[part].items()
                                                              if f", {_s(sec)}" in k))
    results["calibration_3dc"] = {"test_cycles": curve, "summary": _summary(curve, PARTICIPANTS_3DC),
                                  "inner_train_cycles": inner, "inner_summary": _summary(inner, PARTICIPANTS_3DC),
                                  "seconds_per_gesture": list(CALIBRATION_S)}
    md = ["A new user: S seconds of each of the 11 gestures, tested on the 4 unseen test cycles; minimum / mean over "
          "participants. One hold: the first S s (S <= 5 from train cycle 0; 10 = cycles 0-1; 20 = cycles 0-3 up "
          "to 20 s; all = the 4 train cycles, 20-23 s). 4 repetitions: S/4 s from the start of each of the 4 train "
          "cycles.", "",
          "| seconds per gesture | old, one hold: min | mean | new, one hold: min | mean | "
          "new, 4 repetitions: min | mean |", "|---|---|---|---|---|---|---|"]
    sm = _summary(curve, PARTICIPANTS_3DC)

    def cell(key: str) -> str:
        return f"{_pct(sm[key]['min'])} | {_pct(sm[key]['mean'])}" if key in sm else "- | -"

    for sec in CALIBRATION_S:
        md.append(f"| {_s(sec)} | {cell(f'{OLD}, {_s(sec)}')} | {cell(f'{NEW}, {_s(sec)}')} | "
                  f"{cell(f'{NEW}, {_s(sec)} in 4 repetitions')} |")
    md += ["", "Inner folds on the train cycles (what chose model='auto'): minimum over participants (<= 5 s: one "
           "cycle trains, the other three test; more: three cycles train, the fourth tests)", "",
           "| seconds per gesture | lda | slda | auto |", "|---|---|---|---|"]
    si = _summary(inner, PARTICIPANTS_3DC)
    for sec in CALIBRATION_S:
        md.append(f"| {_s(sec)} | " + " | ".join(_pct(si[f"{m}, {_s(sec)}"]["min"]) for m in ("lda", "slda", "auto"))
                  + " |")
    atomic_write_text(out / "calibration.md", "\n".join(md) + "\n")


def figure(data: Path, out: Path, results: dict) -> None:
    base = data / "emg_3dc" / "Participant1"
    rec = read_3dc_file(base / "test" / "EMG" / "3dc_EMG_gesture_0_7.txt")
    rest = read_3dc_file(base / "train" / "EMG" / "3dc_EMG_gesture_0_0.txt")
    strong = read_3dc_file(base / "train" / "EMG" / "3dc_EMG_gesture_0_7.txt")
    thr = RestThreshold(k=3.0).fit(linear_envelope(rest)).set_maximum(linear_envelope(strong))
    env = linear_envelope(rec)
    v = thr.activation(env)
    spec = load_robot("mitra")
    mapping = SynergyMapping.from_gestures(spec)
    ctrl = EmgGraspController(mapping, gain=60.0)
    clf = EmgGestureClassifier().fit(_3dc(data, "Participant1", "train"))
    starts, pred, _ = clf.predict_recording(rec)
    # EMG alone drives the hand: the latest decision picks the posture (power grip, else the safe posture), and
    # V(t) adds the grasp force (Eqs. 9-10); every command passes the safety filter
    decision = np.full(rec.n_samples, -1)
    for s, p in zip(starts, pred):
        decision[s + clf.window_ - 1:] = p
    dt = 1.0 / rec.rate_hz
    q = np.stack([ctrl.command(GRASP_POSTURES["power_grip"], v[i], dt) if decision[i] == 7
                  else ctrl.filter(spec.safe, dt) for i in range(rec.n_samples)])
    t = rec.times()
    plt = pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    channels = (0, 3, 6)
    for ch in channels:
        axes[0].plot(t, rec.data[:, ch], lw=0.4, label=rec.channel_names[ch])
    axes[0].set_ylabel("raw EMG (ADC counts)")
    axes[0].legend(loc="upper right", fontsize=8, ncol=3)
    axes[0].set_title("3DC participant 1, power grip, test cycle 0 (calibrated on train cycle 0)")
    for ch in channels:
        line, = axes[1].plot(t, env[:, ch], label=f"envelope {rec.channel_names[ch]}")
        axes[1].axhline(thr.threshold_[ch], color=line.get_color(), ls=":", lw=0.8)
    axes[1].set_ylabel("linear envelope\n(30 Hz HP, |.|, 1 Hz LP)")
    axes[1].legend(loc="upper right", fontsize=8, ncol=3)
    axes[2].plot(t, v, color="k", label="V(t), mean over channels")
    axes[2].step(starts / rec.rate_hz + clf.window_ / rec.rate_hz, pred == 7, where="post", color="tab:green",
                 alpha=0.6, label="recogniser says power grip")
    axes[2].set_ylabel("activation V(t)")
    axes[2].legend(loc="upper right", fontsize=8)
    for j, name in enumerate(spec.joints):
        axes[3].plot(t, q[:, j], label=name)
    base_q = mapping.map_posture(GRASP_POSTURES["power_grip"])
    axes[3].axhline(spec.upper[1], color="grey", ls="--", lw=0.8, label="finger limit")
    axes[3].axhline(base_q[1], color="tab:orange", ls=":", lw=1.0, label="index, posture alone (V = 0)")
    axes[3].set_ylabel("mitra command (rad)\nEqs. 9-10, K = 60")
    axes[3].set_xlabel("time (s)")
    axes[3].legend(loc="lower right", fontsize=7, ncol=3)
    fig.tight_layout()
    save_figure(fig, out / "power_grip_envelope_command.png")
    held = decision == 7
    results["figure_power_grip"] = {"file": str(rec.source).split("shared/data/")[-1], "V_median": float(np.median(v)),
                                    "V_peak": float(v.max()), "gain_K": 60.0,
                                    "extra_closure_rad_median_while_gripping": float(
                                        np.median(q[held][:, 1:] - base_q[1:])),
                                    "recognised_power_grip_windows": float(np.mean(pred == 7))}
    log(f"figure: {results['figure_power_grip']}")


EXPERIMENTS = {"select": select, "3dc": eval_3dc, "myo": eval_myo, "calibration": calibration,
               "figure": figure}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "emg")
    ap.add_argument("--only", nargs="*", choices=tuple(EXPERIMENTS), default=None)
    args = ap.parse_args(argv)
    if not (args.data / "emg_3dc").is_dir():
        print(f"{args.data / 'emg_3dc'} not found; pass --data", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "results.json"
    # --only reruns a part: the other experiments' entries are kept, and their commits under "provenance_of"
    results = json.loads(path.read_text()) if path.exists() else {}
    results.pop("provenance", None)
    stamps = results.pop("provenance_of", {})
    started = provenance(script_command([__file__, *(argv if argv is not None else sys.argv[1:])]))
    with threadpool_limits(limits=1):
        for name in args.only or EXPERIMENTS:
            EXPERIMENTS[name](args.data, args.out, results)
            stamps[name] = started
            atomic_write_text(path, json.dumps({**results, "provenance": started, "provenance_of": stamps},
                                               indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
