"""Open-set static gestures: named right vs untaught hand shapes refused, people AND shapes unseen together.

Data: what ``scripts/train_common.py`` trains the shipped ``common`` model on (the ASL signer with the derived
hands, Kazuhito's keypoint.csv, MediaPipe's gesture video, dex-retargeting's human-hand video; see that script).
Each fold holds one other person out **and** leaves one or more classes out of training, for every person and
every class that person has (besides ``none``):

- Kazuhito held out, each of open_palm, closed_fist, pointing_up left out in turn;
- the gesture video held out, thumb_up and thumb_down left out (its thumbs-ups, and the same turned 180 deg);
- the human-hand video held out, open_palm left out.

The model (the shipped recipe, its rejection thresholds -- the distance to the nearest taught class and the
classifier's confidence -- calibrated on inner person-disjoint folds of the training people only) is trained on the
rest. On the held-out person: **named right** = hands of the taught classes named their class; **refused** = hands
of the left-out classes named ``none`` (the common model's catch-all, or refused by either check). Also the ASL
letters the recipe never uses (A, K, L, R, U, X, Z: untaught shapes, but of the signer, a training person) as a
second refusal column. Then the curve: both rates as the threshold on the curve's score moves (1 - the largest
probability for ``common``, the novelty for ``train static``). The ``train static`` family
(:class:`StaticGestureClassifier`, the default LDA, no augmentation) is measured on the same folds.

Usage::

    python benchmarks/bench_static_openset.py            # the table and the curve (about 5 fits of the common model)
    python benchmarks/bench_static_openset.py --quick    # fewer folds (Kazuhito's three only)
    python benchmarks/bench_static_openset.py --timing   # live decision time with and without the check
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import train_common as tc  # noqa: E402

from handsyn.datasets import landmarks_array  # noqa: E402
from handsyn.gestures import StaticGestureClassifier  # noqa: E402
from handsyn.gestures.static_openset import REJECT_LABEL  # noqa: E402
from handsyn.hand.aspect import apply_aspect  # noqa: E402

FOLDS = (("kazuhito", ("open_palm",)), ("kazuhito", ("closed_fist",)), ("kazuhito", ("pointing_up",)),
         ("gesture_video", ("thumb_up", "thumb_down")), ("human_video", ("open_palm",)))
UNUSED_LETTERS = tuple("AKLRUXZ")
QUANTILES = np.linspace(0.0, 1.0, 41)


def _held_out(name: str, kaz: tuple[np.ndarray, np.ndarray], sources: dict) -> tuple[np.ndarray, np.ndarray]:
    if name == "kazuhito":
        lm, y = kaz[0][..., :2], kaz[1]
    else:
        raw, aspect, y = sources[name]
        lm = apply_aspect(raw, aspect)[..., :2]
    up = y == "thumb_up"
    return (np.concatenate([lm, tc.rotate_180(lm[up])]),
            np.concatenate([y, np.full(int(up.sum()), "thumb_down")]))


def _rates(pred_closed: np.ndarray, off: np.ndarray, y: np.ndarray, untaught: np.ndarray) -> tuple[float, float]:
    """(named right among taught hands, refused among untaught hands) with the hands ``off`` refused."""
    pred = np.where(off, REJECT_LABEL, pred_closed)
    known = ~untaught
    right = float(np.mean(pred[known] == y[known])) if known.any() else float("nan")
    refused = float(np.mean(pred[untaught] == REJECT_LABEL)) if untaught.any() else float("nan")
    return right, refused


def run(seed: int, folds: tuple) -> tuple[pd.DataFrame, pd.DataFrame]:
    asl = pd.read_csv(tc.DATA / "asl_letters" / "asl_letters.csv")
    kp = pd.read_csv(tc.DATA / "mediapipe_keypoints" / "keypoint.csv", header=None)
    sources = tc._source_sets(tc.video_hands(), tc.photo_hands())
    rng = np.random.default_rng(seed)
    Xa, ya = tc.asl_hands(asl, rng)
    kaz = tc.kazuhito_hands(kp)
    letters = asl[asl["label"].astype(str).isin(UNUSED_LETTERS)]
    L = apply_aspect(landmarks_array(letters, 3), tc.ASL_ASPECT)[..., :2]
    rows, curves = [], []
    for person, left_out in folds:
        X, y, g = tc._training_set(Xa, ya, kaz, sources, leave_out=person)
        keep = ~np.isin(y, left_out)
        T, t = _held_out(person, kaz, sources)
        untaught = np.isin(t, left_out)
        fams = {}
        t0 = time.perf_counter()
        clf = tc.make_classifier(seed).fit(X[keep], y[keep], groups=g[keep])
        fit_s = time.perf_counter() - t0
        # the curve's score: the common model's doubt (1 - its largest probability; its stored point refuses
        # below the confidence threshold or beyond the distance one), the static model's novelty
        fams["common"] = (clf.predict(T, unknown_aspect=1.0, reject_threshold=float("inf")),
                          1.0 - clf.predict_proba(T, unknown_aspect=1.0).max(axis=1),
                          clf.refused(T, unknown_aspect=1.0), clf.refused(L, unknown_aspect=1.0),
                          clf.predict(L, unknown_aspect=1.0, reject_threshold=float("inf")),
                          (clf.reject_threshold_, clf.confidence_threshold_), fit_s)
        t0 = time.perf_counter()
        st = StaticGestureClassifier().fit(X[keep][..., :2], y[keep], groups=g[keep])
        fit_s = time.perf_counter() - t0
        nov = st.novelty(T)
        fams["static"] = (st.predict(T, reject_threshold=float("inf")), nov, nov > st.reject_threshold_,
                          st.novelty(L) > st.reject_threshold_, st.predict(L, reject_threshold=float("inf")),
                          (st.reject_threshold_, 0.0), fit_s)
        for fam, (pc, nov, off, off_l, pl, (thr, conf), fit_s) in fams.items():
            right, refused = _rates(pc, off, t, untaught)
            right0, refused0 = _rates(pc, np.zeros(len(t), bool), t, untaught)
            letters_refused = float(np.mean(np.where(off_l, REJECT_LABEL, pl) == REJECT_LABEL))
            row = {"family": fam, "held_out": person, "left_out": "+".join(left_out),
                   "taught_rows": int((~untaught).sum()), "untaught_rows": int(untaught.sum()),
                   "threshold": round(thr, 3), "confidence": round(conf, 3), "named_right": right, "refused": refused,
                   "named_right_no_rejection": right0, "refused_no_rejection": refused0,
                   "asl_unused_letters_refused": letters_refused, "fit_s": round(fit_s, 1)}
            rows.append(row)
            print(json.dumps(row), flush=True)
            finite = nov[np.isfinite(nov)]
            for q in QUANTILES:
                thr_q = float(np.quantile(finite, q)) if len(finite) else np.inf
                r, f = _rates(pc, nov > thr_q, t, untaught)
                curves.append({"family": fam, "fold": f"{person}-{'+'.join(left_out)}", "q": q, "right": r,
                               "refused": f})
    return pd.DataFrame(rows), pd.DataFrame(curves)


def timing(repeats: int = 2000) -> pd.DataFrame:
    """Live decision time of the shipped model, one hand per frame (the compiled kernel path of ``handsyn run``),
    with the open-set check and without it (``reject_threshold=inf``: the model before issue 21), interleaved in
    one run; the photos fixture's hands with their image size."""
    from handsyn.gestures.choice import gesture_recognizer

    df = pd.read_csv(Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "hand_media_landmarks.csv")
    hands = landmarks_array(df)
    sizes = list(zip(df["image_width"], df["image_height"]))
    recs = {"with open-set check": gesture_recognizer("common"),
            "without (inf)": gesture_recognizer("common", reject_threshold=float("inf"))}
    times: dict[str, list[float]] = {k: [] for k in recs}
    for i in range(repeats):
        j = i % len(hands)
        for name, rec in recs.items():
            t0 = time.perf_counter()
            rec.predict_one(hands[j], sizes[j])
            times[name].append(time.perf_counter() - t0)
    return pd.DataFrame([{"recogniser": k, "median_us": 1e6 * float(np.median(v)),
                          "p99_us": 1e6 * float(np.quantile(v, 0.99))} for k, v in times.items()])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="Kazuhito's three folds only")
    ap.add_argument("--timing", action="store_true", help="only the live decision time with and without the check")
    args = ap.parse_args(argv)
    if args.timing:
        print(timing().to_string(index=False, float_format=lambda v: f"{v:.0f}"))
        return 0
    table, curve = run(args.seed, FOLDS[:3] if args.quick else FOLDS)
    pct = lambda v: f"{100 * v:.1f}"  # noqa: E731
    cols = ["family", "held_out", "left_out", "taught_rows", "untaught_rows", "threshold", "confidence",
            "named_right", "refused", "named_right_no_rejection", "refused_no_rejection", "asl_unused_letters_refused",
            "fit_s"]
    print(table[cols].to_string(index=False, formatters={c: pct for c in cols[7:12]}))
    mean = table.groupby("family")[["named_right", "refused", "named_right_no_rejection", "refused_no_rejection",
                                    "asl_unused_letters_refused"]].mean()
    print("\nmean over folds (each fold weighted equally), at the stored point:")
    print(mean.to_string(float_format=pct))
    print("\ncurve (mean over folds; threshold at each quantile of the held-out score -- common: 1 - its largest "
          "probability, static: the novelty; q=1: no rejection):")
    c = curve.groupby(["family", "q"])[["right", "refused"]].mean().reset_index()
    for fam, part in c.groupby("family"):
        print(fam + ": " + "  ".join(f"{100 * r:.0f}/{100 * f:.0f}" for r, f in
                                     zip(part["right"].to_numpy()[::4], part["refused"].to_numpy()[::4])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
