"""EMG latency: one window of raw EMG -> class (features + classifier), ours beside the baselines.

Run: ``python benchmarks/bench_emg.py [--shared ../shared/data] [--repeats 2000]``

On real 3DC windows (participant 1, 200 ms = 200 samples x 10 channels; the model trained on the train cycles),
one window per call, one BLAS thread, as in a live loop deciding every 50 ms:
- ours: :meth:`EmgGestureClassifier.predict_windows` (td4log+ar features, LDA folded into one matrix product);
- baseline: the same features through the fitted scikit-learn pipeline (``pipeline_.predict_proba``);
- floor: the standard TD4 features + LDA (also folded);
plus the live front end: :class:`EmgWindowStream` fed 50-sample chunks (causal 20 Hz high-pass + windowing +
decision) and :class:`LiveEnvelope` on the same chunks.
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
        ours = EmgGestureClassifier().fit(train)
        floor = EmgGestureClassifier(feature_set="td4").fit(train)
        # real filtered windows of the test cycles
        windows = []
        for rec in test[:: max(1, len(test) // 11)]:
            x = ours.make_highpass(rec.source)(rec.data)
            windows += [x[s: s + ours.window_] for s in range(0, rec.n_samples - ours.window_, 500)]
        windows = [w[None] for w in windows]
        for w in windows[:50]:                                     # warm-up
            ours.predict_windows(w)
            floor.predict_windows(w)
            ours.pipeline_.predict_proba(ours.window_features(w))
        agree = all(int(ours.predict_windows(w)[0][0]) == int(ours.pipeline_.predict(ours.window_features(w))[0])
                    for w in windows)
        t_ours = _times(ours.predict_windows, windows, args.repeats)
        t_sk = _times(lambda w: ours.pipeline_.predict_proba(ours.window_features(w)), windows, args.repeats)
        t_feat = _times(ours.window_features, windows, args.repeats)
        t_floor = _times(floor.predict_windows, windows, args.repeats)
        # live front end: 50-sample chunks (50 ms at 1 kHz), one decision per chunk once the first window is full
        rec = test[len(test) // 2]
        chunks = [rec.data[i: i + 50] for i in range(0, rec.n_samples - 50, 50)]
        stream = EmgWindowStream(ours)
        t_stream = []
        for _ in range(max(1, args.repeats // len(chunks))):
            stream = EmgWindowStream(ours)
            for c in chunks:
                t0 = time.perf_counter()
                stream.push(c)
                t_stream.append((time.perf_counter() - t0) * 1e6)
        env = LiveEnvelope(rec.rate_hz, rec.n_channels)
        t_env = _times(env, chunks, args.repeats)
    print(f"one 200 ms window ({ours.window_} samples x {ours.n_channels_} channels) -> class, "
          f"{len(windows)} real windows, {args.repeats} calls each, one BLAS thread\n")
    print("| path | median (us) | p99 (us) | mean (us) |")
    print("|---|---|---|---|")
    print(_row("ours: td4log+ar features + folded LDA (predict_windows)", t_ours))
    print(_row("baseline: same features + sklearn pipeline.predict_proba", t_sk))
    print(_row("  of which the td4log+ar features", t_feat))
    print(_row("floor: TD4 features + folded LDA", t_floor))
    print(_row("live: EmgWindowStream.push(50 samples) incl. high-pass + decision", t_stream))
    print(_row("live: LiveEnvelope(50 samples)", t_env))
    print(f"\nours and the sklearn pipeline agree on every window: {agree}; "
          f"speed-up over the sklearn pipeline: {np.median(t_sk) / np.median(t_ours):.2f}x (median)")


if __name__ == "__main__":
    main()
