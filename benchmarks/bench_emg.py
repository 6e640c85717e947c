"""EMG latency: one window of raw EMG -> class (features + classifier), the default beside the old one and baselines.

Run: ``python benchmarks/bench_emg.py [--shared ../shared/data] [--repeats 2000]``

On real 3DC windows (participant 1, 10 channels; each model trained on the train cycles), one window per call,
one BLAS thread, as in a live loop deciding every 50 ms, all in one run:
- new default: :meth:`EmgGestureClassifier.predict_windows` (250 ms windows, tdpsd+cov features, LDA folded into
  one matrix product);
- old default: td4log+ar features on 200 ms windows, folded LDA;
- baseline: the new default's features (minus its ``feature_center_``) through the fitted scikit-learn pipeline
  (``pipeline_.predict_proba``);
- floor: the standard TD4 features + LDA (200 ms, folded);
plus the live front end: :class:`EmgWindowStream` fed 50-sample chunks (causal 20 Hz high-pass + windowing +
decision) for the new and the old default, and :class:`LiveEnvelope` on the same chunks; and the training time of
both defaults on the 4 train cycles.
Falls back to the bundled test slices when ../shared/data is absent.
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from handsyn.emg import LiveEnvelope
from handsyn.emg.readers import list_emg_files, read_3dc_file
from handsyn.emg.recognizer import EmgGestureClassifier, EmgWindowStream

ROOT = Path(__file__).resolve().parents[1]


def _times(fn, items, repeats: int) -> list[float]:
    out = []
    for i in range(repeats):
        x = items[i % len(items)]
        t0 = time.perf_counter()
        fn(x)
        out.append((time.perf_counter() - t0) * 1e6)
    return out


def _row(name: str, us: list[float]) -> str:
    q = np.percentile(us, [50, 99])
    return f"| {name} | {q[0]:.1f} | {q[1]:.1f} | {statistics.fmean(us):.1f} |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--repeats", type=int, default=2000)
    args = ap.parse_args()
    base = args.shared / "emg_3dc" / "Participant1"
    if not base.is_dir():
        base = ROOT / "tests" / "fixtures" / "emg" / "3dc"
        print(f"(../shared/data absent: using the bundled slices in {base})")
    train = [read_3dc_file(i.path) for i in list_emg_files(base / "train", "3dc")]
    test = [read_3dc_file(i.path) for i in list_emg_files(base / "test", "3dc")]
    with threadpool_limits(limits=1):
        t0 = time.perf_counter()
        ours = EmgGestureClassifier().fit(train)
        t1 = time.perf_counter()
        old = EmgGestureClassifier(window_ms=200.0, feature_set="td4log+ar", model="lda").fit(train)
        t2 = time.perf_counter()
        floor = EmgGestureClassifier(window_ms=200.0, feature_set="td4", model="lda").fit(train)

        def real_windows(model: EmgGestureClassifier) -> list[np.ndarray]:   # filtered windows of the test cycles
            out = []
            for rec in test[:: max(1, len(test) // 11)]:
                x = model.make_highpass(rec.source)(rec.data)
                out += [x[s: s + model.window_][None] for s in range(0, rec.n_samples - model.window_, 500)]
            return out

        windows, windows_old = real_windows(ours), real_windows(old)
        for w, wo in zip(windows[:50], windows_old[:50]):               # warm-up
            ours.predict_windows(w)
            old.predict_windows(wo)
            floor.predict_windows(wo)
            ours.pipeline_.predict_proba(ours.window_features(w) - ours.feature_center_)
        agree = all(int(ours.predict_windows(w)[0][0]) ==
                    int(ours.pipeline_.predict(ours.window_features(w) - ours.feature_center_)[0]) for w in windows)
        t_ours = _times(ours.predict_windows, windows, args.repeats)
        t_old = _times(old.predict_windows, windows_old, args.repeats)
        t_sk = _times(lambda w: ours.pipeline_.predict_proba(ours.window_features(w) - ours.feature_center_),
                      windows, args.repeats)
        t_feat = _times(ours.window_features, windows, args.repeats)
        t_floor = _times(floor.predict_windows, windows_old, args.repeats)
        # live front end: 50-sample chunks (50 ms at 1 kHz), one decision per chunk once the first window is full
        rec = test[len(test) // 2]
        chunks = [rec.data[i: i + 50] for i in range(0, rec.n_samples - 50, 50)]

        def stream_times(model: EmgGestureClassifier) -> list[float]:
            out = []
            for _ in range(max(1, args.repeats // len(chunks))):
                stream = EmgWindowStream(model)
                for c in chunks:
                    t = time.perf_counter()
                    stream.push(c)
                    out.append((time.perf_counter() - t) * 1e6)
            return out

        t_stream, t_stream_old = stream_times(ours), stream_times(old)
        env = LiveEnvelope(rec.rate_hz, rec.n_channels)
        t_env = _times(env, chunks, args.repeats)
    print(f"one window ({ours.window_} samples new / {old.window_} old, x {ours.n_channels_} channels) -> class, "
          f"{len(windows)} real windows, {args.repeats} calls each, one BLAS thread, all in one run\n")
    print("| path | median (us) | p99 (us) | mean (us) |")
    print("|---|---|---|---|")
    print(_row(f"new default: tdpsd+cov features + folded {ours.model_.upper()}, 250 ms (predict_windows)", t_ours))
    print(_row("old default: td4log+ar features + folded LDA, 200 ms", t_old))
    print(_row("baseline: new features + sklearn pipeline.predict_proba", t_sk))
    print(_row("  of which the tdpsd+cov features", t_feat))
    print(_row("floor: TD4 features + folded LDA, 200 ms", t_floor))
    print(_row("live, new default: EmgWindowStream.push(50 samples) incl. high-pass + decision", t_stream))
    print(_row("live, old default: EmgWindowStream.push(50 samples)", t_stream_old))
    print(_row("live: LiveEnvelope(50 samples)", t_env))
    print(f"\ntraining on {len(train)} recordings: new default {t1 - t0:.2f} s, old default {t2 - t1:.2f} s")
    print(f"new default and its sklearn pipeline agree on every window: {agree}; "
          f"speed-up over the sklearn pipeline: {np.median(t_sk) / np.median(t_ours):.2f}x (median)")

if __name__ == "__main__":
    main()
