"""Dynamic gesture benchmarks on real SHREC'17 data (prints a table; no pass/fail).

    python benchmarks/bench_dynamic.py [--data ../shared/data]

1. Scoring one symbol sequence against all 14 gesture HMMs: our batched forward (:class:`HMMBank`, compiled; and
   its NumPy reference) versus hmmlearn's ``CategoricalHMM.score`` called per model (the baseline), same models,
   same sequences. Target <= 50 us.
2. Training the 14 gesture HMMs (Baum-Welch): ours versus hmmlearn, same symbols and start parameters.
3. Stream latency: from the frame that ends a gesture (left hand leaves the start pose) to the DETECTED event,
   through the producer/consumer loop paced at 30 fps, for the hmm, temporal and temporal-ensemble models
   (12 gestures each).
4. ``--only temporal``: fitting the shrinkage LDA of the temporal methods, scikit-learn's
   ``LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto")`` (the baseline) versus our sample-space solve
   (:func:`handsyn.gestures.dynamic.lda.shrinkage_lda`), same standardised descriptors, same arrays; and recognising
   one sequence end to end with the temporal descriptor of 8 key frames (the recipe before, the baseline) versus
   4 key frames + log duration (now).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _timeit(fn, repeat: int = 5, number: int = 1) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def main(argv=None) -> int:
    from hmmlearn.hmm import CategoricalHMM

    from handsyn.datasets.shrec17 import read_shrec17
    from handsyn.gestures.dynamic import DynamicGestureModel, GestureStateMachine, StartStopSVM, StreamFrame
    from handsyn.runtime import CommandLoop, ListSink
    from handsyn.gestures.dynamic.hmm import DiscreteHMM, HmmlearnHMM

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--only", choices=("all", "temporal"), default="all",
                    help="temporal: only benchmark 4 (LDA fit, temporal recognition)")
    args = ap.parse_args(argv)
    seqs = read_shrec17(args.data / "shrec17")
    train = [s for s in seqs if s.subject not in (25, 26, 27)]
    test = [s for s in seqs if s.subject in (25, 26, 27)]
    rows = []
    if args.only == "temporal":
        _print(_temporal_rows(train, test), "before")
        return 0

    # 1 + 2: HMMs of the hmm-global pipeline (8 states, 65 symbols), 14 gestures
    model = DynamicGestureModel("hmm-global").fit([s.landmarks for s in train], [s.label14 for s in train])
    clf = model.classifier_
    from handsyn.gestures.dynamic.dynamic_model import featurize

    tr_sym = clf.symbolize(featurize([s.landmarks for s in train], model.features_))
    te_sym = clf.symbolize(featurize([s.landmarks for s in test], model.features_))
    y = np.array([str(s.label14) for s in train])
    V = clf.n_symbols_
    t_own = _timeit(lambda: [DiscreteHMM(8, V, n_iter=30).fit([s for s, c in zip(tr_sym, y) if c == k])
                             for k in clf.classes_], repeat=1)
    t_ref = _timeit(lambda: [HmmlearnHMM(8, V, n_iter=30).fit([s for s, c in zip(tr_sym, y) if c == k])
                             for k in clf.classes_], repeat=1)
    bank = clf.bank_
    ref_models = []
    for m in range(len(clf.classes_)):
        h = CategoricalHMM(n_components=bank.startprob_.shape[1], n_features=V, init_params="")
        h.startprob_, h.transmat_, h.emissionprob_ = bank.startprob_[m], bank.transmat_[m], bank.emissionprob_[m]
        ref_models.append(h)
    lens = np.array([len(s) for s in te_sym])
    sample = te_sym[:200]
    for s in sample[:20]:  # same numbers from both
        ref = np.array([h.score(s[:, None]) for h in ref_models])
        assert np.allclose(bank.loglik(s), ref, rtol=1e-7), "forward log-likelihoods differ"
    per_own = _timeit(lambda: [bank.loglik(s) for s in sample], repeat=5) / len(sample)
    per_ref = _timeit(lambda: [[h.score(s[:, None]) for h in ref_models] for s in sample], repeat=2) / len(sample)
    rows.append(("score 1 sequence vs 14 HMMs (8 states, "
                 f"{V} symbols, median {int(np.median(lens))} symbols)", per_ref * 1e6, per_own * 1e6, "us"))
    per_np = _timeit(lambda: [bank.loglik(s, jit=False) for s in sample], repeat=5) / len(sample)
    rows.append(("  same, our NumPy forward (jit=False, the reference) vs our compiled forward",
                 per_np * 1e6, per_own * 1e6, "us"))
    # the thesis pipeline's compressed sequences are much shorter
    th = DynamicGestureModel("hmm").fit([s.landmarks for s in train], [s.label14 for s in train])
    th_sym = th.classifier_.symbolize(featurize([s.landmarks for s in test], th.features_))[:200]
    tb = th.classifier_.bank_
    th_ref = []
    for m in range(len(th.classifier_.classes_)):
        h = CategoricalHMM(n_components=tb.startprob_.shape[1], n_features=tb.n_symbols, init_params="")
        h.startprob_, h.transmat_, h.emissionprob_ = tb.startprob_[m], tb.transmat_[m], tb.emissionprob_[m]
        th_ref.append(h)
    t_own_th = _timeit(lambda: [tb.loglik(s) for s in th_sym], repeat=5) / len(th_sym)
    t_ref_th = _timeit(lambda: [[h.score(s[:, None]) for h in th_ref] for s in th_sym], repeat=2) / len(th_sym)
    rows.append(("score 1 sequence vs 14 HMMs, thesis pipeline (4 states, "
                 f"{tb.n_symbols} symbols, median {int(np.median([len(s) for s in th_sym]))} symbols)",
                 t_ref_th * 1e6, t_own_th * 1e6, "us"))
    rows.append(("Baum-Welch, 14 gesture HMMs "
                 f"({len(tr_sym)} sequences, 30 iterations max)", t_ref, t_own, "s"))

    # full recognition of one sequence (features + symbols + scoring / descriptor + classifier)
    temporal = DynamicGestureModel("temporal").fit([s.landmarks for s in train], [s.label14 for s in train])
    ensemble = DynamicGestureModel("temporal-ensemble").fit([s.landmarks for s in train],
                                                            [s.label14 for s in train])
    thesis = th
    one = test[0].landmarks
    for name, m in (("hmm", thesis), ("hmm-global", model), ("temporal", temporal),
                    ("temporal-ensemble", ensemble)):
        rows.append((f"recognise 1 sequence end to end, {name} ({len(one)} frames)", None,
                     _timeit(lambda m=m: m.predict([one]), repeat=5, number=5) * 1e3, "ms"))

    # 3: stream latency through the producer/consumer loop
    grab = [s for s in train if s.gesture == 1 and s.finger == 2]
    expand = [s for s in train if s.gesture == 3 and s.finger == 2]
    fist = np.concatenate([s.landmarks[-3:] for s in grab])
    open_ = np.concatenate([s.landmarks[-3:] for s in expand])
    ss = StartStopSVM().fit(StartStopSVM.features(np.concatenate([fist, open_])),
                            ["start"] * len(fist) + ["stop"] * len(open_))
    for name, m in (("hmm", thesis), ("temporal", temporal), ("temporal-ensemble", ensemble)):
        frames, t = [], 0.0
        for s in test[:12]:
            for i in range(4):
                frames.append(StreamFrame(t, open_[i]))
                t += 33
            for i, r in enumerate(s.landmarks):
                frames.append(StreamFrame(t, fist[i % len(fist)], r))
                t += 33
        for i in range(4):
            frames.append(StreamFrame(t, open_[i]))
            t += 33
        sink = ListSink()
        # paced like a 30 fps camera, so the latency is the live one (no queueing of a replay run flat out)
        CommandLoop(GestureStateMachine(ss, m, stop_frames=1), sink, realtime=True).run(frames)
        lat = [e.latency_s for e in sink.events if e.kind in ("DETECTED", "GARBAGE")]
        rows.append((f"stream latency last frame -> event, {name} (median / p95 of {len(lat)})", None,
                     1e3 * float(np.median(lat)), f"ms (p95 {1e3 * float(np.percentile(lat, 95)):.1f} ms)"))

    _print(rows + _temporal_rows(train, test), "hmmlearn")
    return 0


def _print(rows: list, baseline: str) -> None:
    print(f"{'benchmark':78s} {baseline:>10s} {'handsyn':>10s}  unit  speed-up")
    for name, ref, own, unit in rows:
        sp = f"{ref / own:.1f}x" if ref else ""
        print(f"{name:78s} {ref if ref is not None else float('nan'):10.2f} {own:10.2f}  {unit}  {sp}")


def _temporal_rows(train: list, test: list) -> list:
    """Benchmark 4: LDA fit (scikit-learn vs sample space) and temporal recognition (8 key frames vs 4 + duration)."""
    from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
    from sklearn.preprocessing import StandardScaler

    from handsyn.gestures.dynamic import DynamicGestureModel
    from handsyn.gestures.dynamic.lda import shrinkage_lda
    from handsyn.gestures.dynamic.dynamic_model import featurize
    from handsyn.gestures.dynamic.temporal import temporal_descriptor
    from handsyn.blas_threads import small_matrix_threads

    rows = []
    X, y = [s.landmarks for s in train], np.array([str(s.label14) for s in train])
    feats = featurize(X, "paths-distances")
    for kf, dur in ((8, False), (4, True)):
        D = StandardScaler().fit_transform(np.stack([temporal_descriptor(f, 32, kf, dur) for f in feats]))
        with small_matrix_threads():
            t_sk = _timeit(lambda: LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto").fit(D, y), repeat=1)
            t_own = _timeit(lambda: shrinkage_lda(D, y), repeat=3)
        ref = LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto").fit(D, y)
        assert np.allclose(shrinkage_lda(D, y)[1], ref.coef_, rtol=1e-6, atol=1e-9 * np.abs(ref.coef_).max()), \
            "LDA arrays differ"
        rows.append((f"fit shrinkage LDA, {len(D)} sequences x {D.shape[1]} values (scikit-learn vs ours)",
                     t_sk, t_own, "s"))
    one = test[0].landmarks
    before = DynamicGestureModel("temporal", classifier_params={"n_keyframes": 8, "duration": False}).fit(X, y)
    now = DynamicGestureModel("temporal").fit(X, y)
    t_b, t_n = np.inf, np.inf
    for _ in range(10):   # interleaved, best of 10 x 5 each: the shared cores' load hits both alike
        t_b = min(t_b, _timeit(lambda: before.predict([one]), repeat=1, number=5))
        t_n = min(t_n, _timeit(lambda: now.predict([one]), repeat=1, number=5))
    rows.append((f"recognise 1 sequence end to end, temporal ({len(one)} frames; 8 key frames vs 4 + duration)",
                 t_b * 1e3, t_n * 1e3, "ms"))
    return rows


if __name__ == "__main__":
    raise SystemExit(main())
