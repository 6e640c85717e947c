"""EMG across sessions: Myo sessions 1-2 -> 3, the old default beside the label-delay, re-centring and session-
adaptation steps, in one run (the adaptation prior chosen on sessions 1 -> 2 and 2 -> 1 only); and the 3DC check
that the new default does not hurt there.

Run: ``python benchmarks/bench_emg_sessions.py [--shared ../shared/data] [--steady-ms 1000]``

Per participant of ``emg_myo`` (8 classes, ~200 Hz, a cue label per sample that switches between rest and the
file's gesture every 5 s): train on sessions 1-2, test on session 3 (the armband taken off and put on again).
Session 3 is adapted from the first 10 s of each of its files, **unlabelled** (``adapt_session``: channel
alignment, re-centring, EM on the LDA's class means); accuracy per window (250 ms windows, one decision every
50 ms), three ways, each on every window of session 3:

- ``raw``: against the file's cue label at the window's last sample (the figure of the earlier table);
- ``delay-corrected``: against the cue label D earlier, D the person's delay measured on the training sessions
  (``estimate_label_delay``; 1 and 2 for the test, the one training session in selection), the same D for every
  configuration (changes the metric: the person reacts late, and a window of rest right after a cue is rest);
- ``steady``: raw labels, only the windows that lie inside one cue segment and start at least ``--steady-ms``
  after its cue (transition windows excluded).

Also the raw-label ceiling (the delay-corrected labels scored against the raw ones: what a recogniser that follows
the muscles perfectly scores on the raw metric), the latency-budget check of posterior smoothing (window + step +
smoothing <= 300 ms: 200 ms windows with the mean posterior of the last 2 decisions, 150 ms with the last 3), the
within-session reference, adaptation on 10 s of rest only (a misuse: it breaks one participant, and
``adapt_session`` warns), and 3DC (participants 1-2, train cycles -> the 4 unseen test cycles): old default, new
default as trained, new default adapted from the first 2 s of every test file (unlabelled). About 2 minutes.
"""
from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from handsyn.emg.labelling import estimate_label_delay, window_labels
from handsyn.emg.readers import list_emg_files, read_3dc_file, read_myo_file
from handsyn.emg.recognizer import EmgGestureClassifier

ROOT = Path(__file__).resolve().parents[1]
CALIB_S = 10.0
OLD = dict(label_delay_ms=0.0, skip_transitions=False, recenter=False)   # the default before this change
STEPS = {
    "old default (cue label at the window's end)": (OLD, False),
    "+ label delay, transitions out of training": (dict(recenter=False), False),
    "+ per-session re-centring (adapted, no EM)": (dict(adapt_prior=None), True),
    "new default: + EM class-mean adaptation": ({}, True),
}
PRIORS = (None, 300.0, 100.0, 30.0, 10.0, 3.0)
TIE = 0.002   # selection: the highest steady minimum; within this of it, the largest prior (the least adaptation)


def _recs(root: Path, person: str, session: str) -> list:
    return [read_myo_file(i.path) for i in list_emg_files(root / f"{person}-{session}", "myo")]


def _head(rec, n: int):
    return dataclasses.replace(rec, data=rec.data[:n], sample_labels=rec.sample_labels[:n])


def _tail(rec, n: int):
    return dataclasses.replace(rec, data=rec.data[n:], sample_labels=rec.sample_labels[n:])


def _steady(lab: np.ndarray, starts: np.ndarray, window: int, gap: int) -> np.ndarray:
    """Windows inside one cue segment starting >= gap samples after the segment's cue (the file's start is no cue:
    its first segment counts from sample 0 too)."""
    change = np.flatnonzero(np.diff(lab) != 0) + 1
    seg0 = np.concatenate([[0], change])[np.searchsorted(change, starts, side="right")]
    end = starts + window - 1
    seg_end = np.concatenate([change, [len(lab)]])[np.searchsorted(change, starts, side="right")]
    return (starts - seg0 >= gap) & (end < seg_end)


def _scores(clf: EmgGestureClassifier, recs: list, steady_ms: float, delay_ms: float,
            smooth: int = 1) -> dict[str, float]:
    """Accuracy against the raw cue, the cue ``delay_ms`` earlier, and on steady windows."""
    hits = {"raw": [0, 0], "delay-corrected": [0, 0], "steady": [0, 0]}
    delay = int(round(delay_ms * clf.rate_hz_ / 1000.0))
    gap = int(round(steady_ms * clf.rate_hz_ / 1000.0))
    for rec in recs:
        F, starts = clf.recording_features(rec)
        p = clf.predict_proba_features(F)
        if smooth > 1:   # mean posterior of the last `smooth` decisions (causal)
            c = np.cumsum(p, axis=0)
            p = c - np.concatenate([np.zeros((smooth, p.shape[1])), c[:-smooth]])
        pred = clf.classes_[p.argmax(axis=1)]
        raw = window_labels(rec.sample_labels, starts, clf.window_, 0)[0]
        corr = window_labels(rec.sample_labels, starts, clf.window_, delay)[0]
        st = _steady(np.asarray(rec.sample_labels), starts, clf.window_, gap)
        for name, truth, m in (("raw", raw, slice(None)), ("delay-corrected", corr, slice(None)),
                               ("steady", raw, st)):
            hits[name][0] += int((pred[m] == truth[m]).sum())
            hits[name][1] += int(np.size(truth[m]))
    return {k: a / b for k, (a, b) in hits.items()}


TIMES: dict[str, list[float]] = {}


def _fit_adapt(train: list, test: list, kw: dict, adapt: bool, rate: float) -> EmgGestureClassifier:
    t0 = time.perf_counter()
    clf = EmgGestureClassifier(**kw).fit(train)
    t1 = time.perf_counter()
    calib = [_head(r, int(CALIB_S * rate)) for r in test]        # unlabelled: adapt_session never reads labels
    if adapt:
        clf.adapt_session(calib)
    else:
        clf.align_channels(calib)
    TIMES.setdefault(f"fit {'new' if kw.get('recenter', True) else 'old'}, {len(train)} files", []).append(t1 - t0)
    TIMES.setdefault("adapt_session" if adapt else "align_channels", []).append(time.perf_counter() - t1)
    return clf


def _window_us(clf: EmgGestureClassifier, rec, repeats: int = 500) -> float:
    """Median time of one live decision (predict_windows on one filtered window), us."""
    x = clf.make_highpass(rec.source)(rec.data)
    w = [x[s: s + clf.window_][None] for s in range(0, len(x) - clf.window_, 97)]
    out = []
    for i in range(repeats):
        t = time.perf_counter()
        clf.predict_windows(w[i % len(w)])
        out.append(time.perf_counter() - t)
    return float(np.median(out) * 1e6)


def _threedc(shared: Path) -> dict[str, dict[str, float]]:
    """3DC accuracy on the unseen test cycles: old default, new default, new default adapted (unlabelled)."""
    out: dict[str, dict[str, float]] = {}
    for part in ("Participant1", "Participant2"):
        base = shared / "emg_3dc" / part
        if not base.is_dir():
            continue
        train = [read_3dc_file(i.path) for i in list_emg_files(base / "train", "3dc")]
        test = [read_3dc_file(i.path) for i in list_emg_files(base / "test", "3dc")]
        old = EmgGestureClassifier(feature_set="td4log+ar", model="lda", window_ms=200.0, **OLD).fit(train)
        prev = EmgGestureClassifier(**OLD).fit(train)
        new = EmgGestureClassifier().fit(train)
        out.setdefault("td4log+ar + LDA, 200 ms (the default two changes ago)", {})[part] = old.score(test)
        out.setdefault("old default (tdpsd+cov + auto LDA, 250 ms)", {})[part] = prev.score(test)
        out.setdefault("new default as trained", {})[part] = new.score(test)
        new.adapt_session([dataclasses.replace(r, data=r.data[: int(2 * r.rate_hz)]) for r in test])
        out.setdefault("new default, adapted from the first 2 s of each test file (unlabelled)", {})[part] = \
            new.score(test)
        rest = [dataclasses.replace(r, data=r.data[int(2 * r.rate_hz):]) for r in test]
        out.setdefault("  the same, tested on each test file after its first 2 s", {})[part] = new.score(rest)
        base_rest = prev.score(rest)
        out.setdefault("  old default on those windows", {})[part] = base_rest
    return out


def _table(title: str, rows: dict[str, dict[str, dict[str, float]]], people: list[str]) -> None:
    print(f"\n{title}\n")
    print("| configuration | " + " | ".join(people) + " | **minimum** | mean |")
    print("|---|" + "---|" * (len(people) + 2))
    for name, per in rows.items():
        for metric in ("raw", "delay-corrected", "steady"):
            v = [per[p][metric] * 100 for p in people]
            print(f"| {name}, {metric} | " + " | ".join(f"{x:.1f} %" for x in v) +
                  f" | **{min(v):.1f} %** | {np.mean(v):.1f} % |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--steady-ms", type=float, default=1000.0,
                    help="steady-state windows start at least this long after a cue (default 1000 ms)")
    args = ap.parse_args()
    root = args.shared / "emg_myo" / "_readings_right_hand"
    if not root.is_dir():
        raise SystemExit(f"{root} is absent (the Myo data of ../shared/data)")
    people = sorted({p.name.split("-")[0] for p in root.iterdir() if p.is_dir()})
    data = {(p, s): _recs(root, p, s) for p in people for s in "123"}
    rate = data[people[0], "1"][0].rate_hz
    t0 = time.perf_counter()
    with threadpool_limits(limits=1):
        # 1. the adaptation prior, chosen on sessions 1 -> 2 and 2 -> 1 (steady windows: the metric that no
        #    label correction changes); session 3 is not looked at
        sel: dict[str, dict[str, dict[str, float]]] = {}
        for prior in PRIORS:
            name = f"adapt_prior={prior}"
            sel[name] = {}
            for p in people:
                a = _scores(_fit_adapt(data[p, "1"], data[p, "2"], dict(adapt_prior=prior), True, rate),
                            data[p, "2"], args.steady_ms, estimate_label_delay(data[p, "1"]))
                b = _scores(_fit_adapt(data[p, "2"], data[p, "1"], dict(adapt_prior=prior), True, rate),
                            data[p, "1"], args.steady_ms, estimate_label_delay(data[p, "2"]))
                sel[name][p] = {k: (a[k] + b[k]) / 2 for k in a}
        floor = {n: min(sel[n][p]["steady"] for p in people) for n in sel}
        best = [n for n in sel if floor[n] >= max(floor.values()) - TIE][0]   # PRIORS run from large to small
        _table("Selection, sessions 1 -> 2 and 2 -> 1 (mean of both), new default but the prior:", sel, people)
        print(f"\nchosen by the steady minimum: {best} (the default is adapt_prior="
              f"{EmgGestureClassifier().adapt_prior})")
        # 2. sessions 1-2 -> 3, each step beside the old default
        rows: dict[str, dict[str, dict[str, float]]] = {}
        delays = {p: estimate_label_delay(data[p, "1"] + data[p, "2"]) for p in people}
        for name, (kw, adapt) in STEPS.items():
            rows[name] = {}
            for p in people:
                clf = _fit_adapt(data[p, "1"] + data[p, "2"], data[p, "3"], kw, adapt, rate)
                rows[name][p] = _scores(clf, data[p, "3"], args.steady_ms, delays[p])
                TIMES.setdefault(f"one window, {'old' if kw is OLD else 'new'}", []).append(
                    _window_us(clf, data[p, "3"][3]))
                if name.startswith("new default"):
                    n = int(CALIB_S * rate)
                    rows.setdefault("new default, tested on session 3 after its first 10 s", {})[p] = _scores(
                        clf, [_tail(r, n) for r in data[p, "3"]], args.steady_ms, delays[p])
        # misuse: the adaptation data hold rest only (10 s of the rest file): the centre and means move wrongly
        name = "new default, adapted from 10 s of rest only (misuse: no gestures in the adaptation data)"
        rows[name] = {}
        for p in people:
            clf = EmgGestureClassifier().fit(data[p, "1"] + data[p, "2"])
            rest = [r for r in data[p, "3"] if not np.any(r.sample_labels)]
            clf.adapt_session([_head(r, int(CALIB_S * rate)) for r in rest])
            rows[name][p] = _scores(clf, data[p, "3"], args.steady_ms, delays[p])
        # 3. posterior smoothing within the latency budget (window + step + smoothing <= 300 ms)
        for window_ms, k in ((200.0, 2), (150.0, 3)):
            name = f"new default, {window_ms:g} ms windows + mean posterior of the last {k} decisions"
            rows[name] = {p: _scores(_fit_adapt(data[p, "1"] + data[p, "2"], data[p, "3"],
                                                dict(window_ms=window_ms), True, rate),
                                     data[p, "3"], args.steady_ms, delays[p], smooth=k) for p in people}
        # the within-session reference: first half of each session-3 file -> its second half
        ref = {}
        for p in people:
            half = [r.n_samples // 2 for r in data[p, "3"]]
            for label, kw in (("old", OLD), ("new", {})):
                clf = EmgGestureClassifier(**kw).fit([_head(r, h) for r, h in zip(data[p, "3"], half)])
                ref.setdefault(f"within session 3 (reference), {label} default", {})[p] = _scores(
                    clf, [_tail(r, h) for r, h in zip(data[p, "3"], half)], args.steady_ms, delays[p])
        rows.update(ref)
        ceiling = {}
        for p in people:
            hit = tot = 0
            for r in data[p, "3"]:
                starts = np.arange(0, r.n_samples - 50 + 1, 10)
                a = window_labels(r.sample_labels, starts, 50, 0)[0]
                b = window_labels(r.sample_labels, starts, 50, int(round(delays[p] * rate / 1000.0)))[0]
                hit, tot = hit + int((a == b).sum()), tot + len(a)
            ceiling[p] = hit / tot
        threedc = _threedc(args.shared)
    _table(f"Sessions 1-2 -> 3, session 3 adapted from the first {CALIB_S:g} s of each file (unlabelled); "
           f"steady = windows starting >= {args.steady_ms:g} ms after a cue; latency of the 250 ms default: "
           f"window + step = 300 ms:", rows, people)
    print("\nlabel delay measured on sessions 1-2 (ms): " + ", ".join(f"{p} {d:.0f}" for p, d in delays.items()))
    print("raw-label ceiling (delay-corrected labels scored against raw ones, session 3): " +
          ", ".join(f"{p} {c * 100:.1f} %" for p, c in ceiling.items()))
    if threedc:
        parts = list(next(iter(threedc.values())))
        print("\n3DC, train cycles -> the 4 unseen test cycles (per window):\n")
        print("| configuration | " + " | ".join(parts) + " | **minimum** | mean |")
        print("|---|" + "---|" * (len(parts) + 2))
        for name, per in threedc.items():
            v = [per[q] * 100 for q in parts]
            print(f"| {name} | " + " | ".join(f"{x:.1f} %" for x in v) +
                  f" | **{min(v):.1f} %** | {np.mean(v):.1f} % |")
    print("\ntime, one BLAS thread, all in this run (Myo; fit: one session in selection, two in the test):")
    for k, v in TIMES.items():
        unit = "us (median over participants)" if k.startswith("one window") else "s (mean)"
        print(f"- {k}: {np.median(v) if 'window' in k else np.mean(v):.{1 if 'window' in k else 2}f} {unit}")
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
