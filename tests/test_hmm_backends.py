"""Our vectorised Baum-Welch / forward against hmmlearn's CategoricalHMM on real symbol sequences."""
from __future__ import annotations

import numpy as np
import pytest

from handsyn.datasets.shrec17 import read_shrec17
from handsyn.errors import InputError
from handsyn.gestures.dynamic.features import joint_features
from handsyn.gestures.dynamic.hmm import DiscreteHMM, HMMBank, HmmlearnHMM
from handsyn.gestures.dynamic.quantize import GestureDictionary, kmeans


@pytest.fixture(scope="module")
def real_symbols(shrec17_root):
    seqs = read_shrec17(shrec17_root, gestures=[5, 7], subjects=[2, 3, 4, 25])
    feats = [joint_features(s.landmarks) for s in seqs]
    Z = np.concatenate(feats)
    mu, sd = Z.mean(0), Z.std(0) + 1e-9
    cent, _ = kmeans((Z - mu) / sd, 12, np.random.default_rng(0))
    d = GestureDictionary(np.inf, cent)
    return [d.lookup((f - mu) / sd, unknown=-1) for f in feats], [s.gesture for s in seqs]


@pytest.mark.parametrize("topology", ["left-right", "ergodic"])
def test_own_baum_welch_matches_hmmlearn(real_symbols, topology):
    syms, _ = real_symbols
    ours = DiscreteHMM(n_states=4, n_symbols=12, topology=topology, n_iter=15, tol=-np.inf).fit(syms)
    ref = HmmlearnHMM(n_states=4, n_symbols=12, topology=topology, n_iter=15, tol=-np.inf).fit(syms)
    np.testing.assert_allclose(ours.transmat_, ref.transmat_, atol=1e-8)
    np.testing.assert_allclose(ours.emissionprob_, ref.emissionprob_, atol=1e-8)
    for s in syms[:5]:
        assert ours.score(s) == pytest.approx(ref.score(s), rel=1e-9)
    if topology == "left-right":  # zero transitions stay zero: no jump back, no skip of two states
        assert ours.transmat_[2, 0] == 0 and ours.transmat_[0, 3] == 0 and ours.startprob_[1] == 0


def test_bank_scores_equal_single_models(real_symbols):
    syms, g = real_symbols
    g = np.asarray(g)
    models = [DiscreteHMM(n_states=n, n_symbols=12).fit([s for s, k in zip(syms, g) if k == c])
              for n, c in ((3, 5), (5, 7))]
    bank = HMMBank.from_models(models)
    for s in syms[:6]:
        np.testing.assert_allclose(bank.loglik(s), [m.score(s) for m in models], rtol=1e-9)
    # a long sequence (rescaling path) does not underflow
    long = np.tile(syms[0], 20)
    assert np.isfinite(bank.loglik(long)).all()
    # each gesture's model prefers its own training sequences on average
    ll = np.stack([bank.loglik(s) for s in syms])
    assert np.mean(ll[g == 5, 0] > ll[g == 5, 1]) > 0.6 and np.mean(ll[g == 7, 1] > ll[g == 7, 0]) > 0.6


def test_bad_symbols_are_named():
    with pytest.raises(InputError, match="symbol 7 outside 0..4"):
        DiscreteHMM(n_states=2, n_symbols=5).fit([np.array([0, 1, 7])])
    with pytest.raises(InputError, match="non-empty 1-D"):
        DiscreteHMM(n_states=2).fit([np.array([], dtype=int)])
    with pytest.raises(InputError, match="unknown HMM topology"):
        DiscreteHMM(n_states=2, topology="circular").fit([np.array([0, 1])])


# --- hmmlearn's sequence convention (X, lengths) beside the list of sequences -----------------------------------------

@pytest.mark.parametrize("cls", [DiscreteHMM, HmmlearnHMM])
def test_x_lengths_gives_the_same_model_and_scores_as_the_list(real_symbols, cls):
    syms, _ = real_symbols
    X, lengths = np.concatenate(syms)[:, None], [len(s) for s in syms]     # hmmlearn's (n_samples, 1) column
    listed = cls(n_states=4, n_symbols=12, n_iter=10).fit(syms)
    stacked = cls(n_states=4, n_symbols=12, n_iter=10).fit(X, lengths=lengths)
    flat = cls(n_states=4, n_symbols=12, n_iter=10).fit(X[:, 0], lengths=np.array(lengths))
    for m in (stacked, flat):
        np.testing.assert_array_equal(m.transmat_, listed.transmat_)
        np.testing.assert_array_equal(m.emissionprob_, listed.emissionprob_)
        assert m.n_iter_ == listed.n_iter_
    total = sum(listed.score(s) for s in syms)
    assert stacked.score(X, lengths=lengths) == pytest.approx(total, rel=1e-12)
    assert listed.score(syms[3]) == stacked.score(syms[3])              # one sequence, no lengths: as before
    if cls is HmmlearnHMM:                                             # hmmlearn's own total on the same data
        assert stacked.score(X, lengths=lengths) == pytest.approx(stacked.model_.score(X, lengths), rel=1e-9)


def test_bad_lengths_are_named(real_symbols):
    syms, _ = real_symbols
    X = np.concatenate(syms)
    with pytest.raises(InputError, match=rf"lengths: sum to {len(X) - 1} but X has {len(X)} samples"):
        DiscreteHMM(n_states=2).fit(X, lengths=[len(s) for s in syms[:-1]] + [len(syms[-1]) - 1])
    for bad in ([0, len(X)], [1.5, 2], []):
        with pytest.raises(InputError, match="lengths: expected positive integers, one per sequence"):
            DiscreteHMM(n_states=2).fit(X, lengths=bad)


def test_classifier_takes_x_lengths_with_the_same_results(shrec17_root):
    from handsyn.gestures.dynamic.hmm_classifier import HMMGestureClassifier

    train = read_shrec17(shrec17_root, gestures=[5, 7], subjects=[2, 3, 4])
    test = read_shrec17(shrec17_root, gestures=[5, 7], subjects=[25])       # another subject
    F = [joint_features(s.landmarks) for s in train]
    y = [str(s.gesture) for s in train]
    G = [joint_features(s.landmarks) for s in test]
    yt = [str(s.gesture) for s in test]
    X, lengths = np.concatenate(F), [len(f) for f in F]
    Xt, lt = np.concatenate(G), [len(g) for g in G]
    listed = HMMGestureClassifier(n_states=4, n_iter=10).fit(F, y)
    stacked = HMMGestureClassifier(n_states=4, n_iter=10).fit(X, y, lengths=lengths)
    np.testing.assert_array_equal(stacked.bank_.transmat_, listed.bank_.transmat_)
    np.testing.assert_array_equal(stacked.predict_proba(Xt, lengths=lt), listed.predict_proba(G))
    np.testing.assert_array_equal(stacked.predict(Xt, lengths=lt), listed.predict(G))
    assert stacked.score(Xt, yt, lengths=lt) == listed.score(G, yt)
    for a, b in zip(stacked.predict_with_garbage(Xt, lengths=lt), listed.predict_with_garbage(G)):
        np.testing.assert_array_equal(a, b)
    assert np.ptp(listed.predict_proba(G), axis=0).max() > 0.1   # the sequences score differently: not vacuous
