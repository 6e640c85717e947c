"""Discrete (categorical) hidden Markov models: a vectorised Baum-Welch and forward algorithm of our own.

:class:`DiscreteHMM` is trained by Baum-Welch (scaled forward-backward, vectorised over all training sequences
at once) and scores sequences with the scaled forward algorithm (Rabiner 1989). :func:`forward_loglik_bank`
scores one symbol sequence against a whole bank of models in one pass (the models padded to a common number of
states), which is what the recogniser needs: every gesture model scores every candidate sequence.

:class:`HmmlearnHMM` wraps ``hmmlearn.hmm.CategoricalHMM`` with the same interface, so the two can be compared on
the same data (see ``benchmarks/bench_dynamic.py``).
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from handsyn.errors import InputError, excerpt
from handsyn.estimators import ShapedInputMixin
from handsyn.gestures.dynamic._kernels import forward_bank_kernel
from handsyn.jit import jit_enabled

__all__ = ["DiscreteHMM", "HmmlearnHMM", "HMMBank", "forward_loglik", "forward_loglik_bank", "initial_hmm",
           "split_by_lengths"]

_TINY = 1e-300


def initial_hmm(n_states: int, n_symbols: int, topology: str, rng: np.random.Generator
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Starting parameters: (startprob (N,), transmat (N, N), emissionprob (N, V)).

    ``topology="left-right"`` (Bakis: stay, next or skip one state, start in state 0) suits gestures, which are an
    ordered series of hand poses; ``"ergodic"`` allows every transition. Zero entries stay zero under Baum-Welch.
    """
    if topology == "left-right":
        start = np.zeros(n_states)
        start[0] = 1.0
        trans = np.zeros((n_states, n_states))
        for i in range(n_states):
            trans[i, i] = 0.6
            if i + 1 < n_states:
                trans[i, i + 1] = 0.3
            if i + 2 < n_states:
                trans[i, i + 2] = 0.1
        trans /= trans.sum(axis=1, keepdims=True)
    elif topology == "ergodic":
        start = np.full(n_states, 1.0 / n_states)
        trans = rng.uniform(0.5, 1.5, (n_states, n_states)) + np.eye(n_states) * n_states
        trans /= trans.sum(axis=1, keepdims=True)
    else:
        raise InputError(f"unknown HMM topology {topology!r}; use 'left-right' or 'ergodic'")
    emit = rng.uniform(0.5, 1.5, (n_states, n_symbols))
    emit /= emit.sum(axis=1, keepdims=True)
    return start, trans, emit


def _pad(seqs: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lengths = np.array([len(s) for s in seqs])
    obs = np.zeros((len(seqs), int(lengths.max())), dtype=np.intp)
    for i, s in enumerate(seqs):
        obs[i, :len(s)] = s
    mask = np.arange(obs.shape[1])[None, :] < lengths[:, None]
    return obs, mask, lengths


def _check_symbols(seqs: Sequence[np.ndarray], n_symbols: int | None) -> list[np.ndarray]:
    out = []
    for i, s in enumerate(seqs):
        a = np.asarray(s)
        if a.ndim != 1 or len(a) == 0:
            raise InputError(f"symbol sequence {i}: expected a non-empty 1-D integer array, got shape {a.shape}")
        if not np.issubdtype(a.dtype, np.integer):
            raise InputError(f"symbol sequence {i}: symbols must be integers, got dtype {a.dtype}")
        if a.min() < 0 or (n_symbols is not None and a.max() >= n_symbols):
            raise InputError(f"symbol sequence {i}: symbol {int(a.max() if a.min() >= 0 else a.min())} outside "
                             f"0..{(n_symbols or 0) - 1}")
        out.append(a.astype(np.intp))
    return out


def split_by_lengths(X: Any, lengths: Any = None, name: str = "X") -> Any:
    """hmmlearn's sequence convention ``(X, lengths)`` as the list of sequences the estimators here take.

    Parameters
    ----------
    X : array-like (n_samples, ...) or list of arrays
        All sequences one after the other (hmmlearn), or, with ``lengths`` None, the list of sequences itself
        (returned as given).
    lengths : array-like of int (n_sequences,), optional
        Samples of each sequence; they must sum to ``len(X)``.

    Returns
    -------
    list of ndarray, or ``X`` itself when ``lengths`` is None
    """
    if lengths is None:
        return X
    L = np.asarray(lengths)
    if L.ndim != 1 or L.size == 0 or not np.issubdtype(L.dtype, np.integer) or (L < 1).any():
        raise InputError(f"lengths: expected positive integers, one per sequence, got {excerpt(lengths)}")
    a = np.asarray(X)
    if a.ndim == 0 or int(L.sum()) != len(a):
        raise InputError(f"lengths: sum to {int(L.sum())} but {name} has {len(a) if a.ndim else 0} samples")
    return np.split(a, np.cumsum(L)[:-1])


def _symbol_column(pieces: Any) -> Any:
    # hmmlearn holds categorical symbols as one column (n_samples, 1)
    return [p[:, 0] if isinstance(p, np.ndarray) and p.ndim == 2 and p.shape[1] == 1 else p for p in pieces]


def _forward_backward(start, trans, emit, obs, mask):
    """Scaled forward-backward over S padded sequences at once; returns (alpha, beta, scale) with scale (S, T)."""
    S, T = obs.shape
    N = len(start)
    b = emit[:, obs].transpose(1, 2, 0)  # (S, T, N) emission probability of each observation
    alpha = np.empty((S, T, N))
    c = np.ones((S, T))
    a = start[None, :] * b[:, 0]
    c[:, 0] = a.sum(1) + _TINY
    alpha[:, 0] = a / c[:, :1]
    for t in range(1, T):
        a = (alpha[:, t - 1] @ trans) * b[:, t]
        s = a.sum(1) + _TINY
        m = mask[:, t]
        c[:, t] = np.where(m, s, 1.0)
        alpha[:, t] = np.where(m[:, None], a / s[:, None], alpha[:, t - 1])
    beta = np.empty((S, T, N))
    beta[:, T - 1] = 1.0
    for t in range(T - 2, -1, -1):
        nb = ((b[:, t + 1] * beta[:, t + 1]) @ trans.T) / c[:, t + 1:t + 2]
        beta[:, t] = np.where(mask[:, t + 1:t + 2], nb, 1.0)
    return alpha, beta, c, b


def forward_loglik(start: np.ndarray, trans: np.ndarray, emit: np.ndarray, obs: np.ndarray) -> float:
    """Log-likelihood of one symbol sequence under one model (scaled forward algorithm)."""
    return float(forward_loglik_bank(start[None], trans[None], emit[None], obs)[0])


def forward_loglik_bank(start: np.ndarray, trans: np.ndarray, emit: np.ndarray, obs: np.ndarray,
                        rescale_every: int = 8) -> np.ndarray:
    """Log-likelihood of one symbol sequence under M models at once.

    Parameters
    ----------
    start : ndarray (M, N)
    trans : ndarray (M, N, N)
    emit : ndarray (M, N, V)
    obs : ndarray of int (T,)
    rescale_every : int
        Normalise the forward variable every this many steps (the product of <= 8 probabilities cannot underflow).

    Returns
    -------
    ndarray (M,)
        ``log P(obs | model m)``; ``-inf`` where a model cannot emit the sequence.
    """
    return _forward_by_symbol(start, trans, np.ascontiguousarray(emit.transpose(2, 0, 1)), obs, rescale_every)


def _forward_by_symbol(start, trans, emit_vmn, obs, rescale_every: int = 8) -> np.ndarray:
    # one gather for the whole sequence, then two in-place NumPy calls per step (batched over the M models)
    e = emit_vmn[obs][:, :, None, :]  # (T, M, 1, N)
    a = (start * e[0, :, 0])[:, None, :]
    buf = np.empty_like(a)
    logc = np.zeros(start.shape[0])
    mm, mul = np.matmul, np.multiply
    for t in range(1, len(obs)):
        mm(a, trans, out=buf)
        mul(buf, e[t], out=a)
        if t % rescale_every == 0:
            s = a.sum(2) + _TINY
            logc += np.log(s[:, 0])
            a /= s[:, :, None]
    with np.errstate(divide="ignore"):
        return logc + np.log(a.sum(2)[:, 0])


class _CategoricalHMM(ShapedInputMixin, BaseEstimator):
    """What :class:`DiscreteHMM` and :class:`HmmlearnHMM` share: the parameters, the symbol checks, the start
    parameters, and sequences given as a list or as hmmlearn's ``(X, lengths)``; a subclass trains
    (:meth:`_train`) and scores one checked sequence (:meth:`_loglik`)."""

    _input_kind = "sequences"  # a list of integer symbol sequences, or (X, lengths)

    def __init__(self, n_states: int = 5, n_symbols: int | None = None, topology: str = "left-right",
                 n_iter: int = 50, tol: float = 1e-3, emission_floor: float = 1e-3, random_state: int = 0):
        self.n_states = n_states
        self.n_symbols = n_symbols
        self.topology = topology
        self.n_iter = n_iter
        self.tol = tol
        self.emission_floor = emission_floor
        self.random_state = random_state

    def fit(self, X: Sequence[np.ndarray] | np.ndarray, y: Any = None, *, lengths: Any = None) -> Any:
        """Fit to integer symbol sequences: a list of (T_i,) arrays, or hmmlearn's ``X`` (n_samples,) or
        (n_samples, 1) with ``lengths`` (n_sequences,) (the same model either way)."""
        sequences = _symbol_column(split_by_lengths(X, lengths))
        if len(sequences) == 0:
            raise InputError(f"{type(self).__name__}.fit: no training sequence")
        seqs = _check_symbols(sequences, self.n_symbols)
        V = self.n_symbols or int(max(s.max() for s in seqs)) + 1
        start, trans, emit = initial_hmm(int(self.n_states), V, self.topology,
                                         np.random.default_rng(self.random_state))
        self._train(seqs, V, start, trans, emit)
        return self

    def score(self, X: np.ndarray, lengths: Any = None) -> float:
        """Log-likelihood of one symbol sequence (T,); with ``lengths`` (hmmlearn's convention), the summed
        log-likelihood of the sequences ``X`` holds one after the other."""
        check_is_fitted(self, "emissionprob_")
        pieces = [X] if lengths is None else _symbol_column(split_by_lengths(X, lengths))
        seqs = _check_symbols(pieces, self.emissionprob_.shape[1])
        return float(sum(self._loglik(s) for s in seqs)) if lengths is not None else self._loglik(seqs[0])

    def _train(self, seqs: list[np.ndarray], V: int, start: np.ndarray, trans: np.ndarray,
               emit: np.ndarray) -> None:
        raise NotImplementedError

    def _loglik(self, s: np.ndarray) -> float:
        raise NotImplementedError


class DiscreteHMM(_CategoricalHMM):
    """A categorical-emission HMM trained by vectorised Baum-Welch.

    Parameters
    ----------
    n_states : int
        Hidden states.
    n_symbols : int, optional
        Vocabulary size; default one more than the largest training symbol.
    topology : {"left-right", "ergodic"}
    n_iter : int
        Maximum Baum-Welch iterations.
    tol : float
        Stop when the total log-likelihood gains less than this.
    emission_floor : float
        Added to every emission count before normalising (Laplace-like smoothing), so unseen symbols keep a
        small probability instead of zeroing a whole sequence.
    random_state : int
        Seed of the initial emissions.

    Sequences come as a list of (T_i,) integer arrays or as hmmlearn's ``fit(X, lengths=...)`` /
    ``score(X, lengths=...)`` (one column of all symbols, and each sequence's length).

    Attributes
    ----------
    startprob_ : ndarray (N,)
    transmat_ : ndarray (N, N)
    emissionprob_ : ndarray (N, V)
    n_iter_ : int
    loglik_ : float
        Total training log-likelihood after the last iteration.
    """

    def _train(self, seqs: list[np.ndarray], V: int, start: np.ndarray, trans: np.ndarray,
               emit: np.ndarray) -> None:
        N = int(self.n_states)
        obs, mask, _ = _pad(seqs)
        prev = -np.inf
        onehot = np.zeros((obs.shape[0], obs.shape[1], V))
        np.put_along_axis(onehot, obs[..., None], 1.0, axis=2)
        onehot *= mask[..., None]
        self.n_iter_ = 0
        for it in range(self.n_iter):
            alpha, beta, c, b = _forward_backward(start, trans, emit, obs, mask)
            ll = float(np.log(c).sum())
            gamma = alpha * beta * mask[..., None]
            # xi summed over sequences and time: alpha_t(i) A_ij b_{t+1}(j) beta_{t+1}(j) / c_{t+1}
            w = (b[:, 1:] * beta[:, 1:] / c[:, 1:, None]) * mask[:, 1:, None]
            xi = np.einsum("sti,stj->ij", alpha[:, :-1], w) * trans
            start = gamma[:, 0].sum(0)
            start /= start.sum()
            trans = xi / np.maximum(xi.sum(1, keepdims=True), _TINY)
            trans[xi.sum(1) <= _TINY] = np.eye(N)[xi.sum(1) <= _TINY]  # unvisited state: stay
            counts = np.einsum("sti,stv->iv", gamma, onehot) + self.emission_floor
            emit = counts / counts.sum(1, keepdims=True)
            self.n_iter_ = it + 1
            if ll - prev < self.tol:
                break
            prev = ll
        self.startprob_, self.transmat_, self.emissionprob_ = start, trans, emit
        self.loglik_ = ll

    def _loglik(self, s: np.ndarray) -> float:
        """Log-likelihood of one checked symbol sequence (forward algorithm)."""
        return forward_loglik(self.startprob_, self.transmat_, self.emissionprob_, s)


class HmmlearnHMM(_CategoricalHMM):
    """``hmmlearn.hmm.CategoricalHMM`` behind the :class:`DiscreteHMM` interface (same parameters, same start
    parameters, the same two sequence conventions)."""

    def _train(self, seqs: list[np.ndarray], V: int, start: np.ndarray, trans: np.ndarray,
               emit: np.ndarray) -> None:
        from hmmlearn.hmm import CategoricalHMM  # optional backend, imported on use

        m = CategoricalHMM(n_components=self.n_states, n_features=V, n_iter=self.n_iter, tol=self.tol,
                           init_params="", params="ste", random_state=self.random_state,
                           emissionprob_prior=1.0 + self.emission_floor)
        m.startprob_, m.transmat_, m.emissionprob_ = start, trans, emit
        X = np.concatenate(seqs)[:, None]
        m.fit(X, lengths=[len(s) for s in seqs])
        self.model_ = m
        self.startprob_, self.transmat_, self.emissionprob_ = m.startprob_, m.transmat_, m.emissionprob_
        self.n_iter_ = int(m.monitor_.iter)

    def _loglik(self, s: np.ndarray) -> float:
        """Log-likelihood of one checked symbol sequence (hmmlearn's forward algorithm)."""
        return float(self.model_.score(s[:, None]))


class HMMBank:
    """Several fitted HMMs stacked for joint scoring (padded to the largest number of states).

    Parameters
    ----------
    startprob : ndarray (M, N)
    transmat : ndarray (M, N, N)
    emissionprob : ndarray (M, N, V)
    """

    def __init__(self, startprob: np.ndarray, transmat: np.ndarray, emissionprob: np.ndarray):
        self.startprob_ = np.ascontiguousarray(startprob, dtype=float)
        self.transmat_ = np.ascontiguousarray(transmat, dtype=float)
        self.emissionprob_ = np.ascontiguousarray(emissionprob, dtype=float)
        self.emit_by_symbol_ = np.ascontiguousarray(self.emissionprob_.transpose(2, 0, 1))

    @classmethod
    def from_models(cls, models: Sequence[DiscreteHMM | HmmlearnHMM]) -> "HMMBank":
        N = max(m.transmat_.shape[0] for m in models)
        V = max(m.emissionprob_.shape[1] for m in models)
        M = len(models)
        start = np.zeros((M, N))
        trans = np.tile(np.eye(N), (M, 1, 1))
        emit = np.full((M, N, V), 1.0 / V)
        for k, m in enumerate(models):
            n, v = m.emissionprob_.shape
            start[k, :n] = m.startprob_
            trans[k, :n, :n] = m.transmat_
            emit[k, :n, :] = 0.0
            emit[k, :n, :v] = m.emissionprob_
        return cls(start, trans, emit)

    @property
    def n_symbols(self) -> int:
        return self.emissionprob_.shape[2]

    def loglik(self, sequence: np.ndarray, jit: bool | None = None) -> np.ndarray:
        """Log-likelihood of one symbol sequence under every model, shape (M,).

        ``jit``: the compiled forward pass (default unless ``HANDSYN_NO_JIT`` is set) or, False, the NumPy one.
        """
        obs = np.asarray(sequence, dtype=np.intp)
        if not jit_enabled(jit) or obs.ndim != 1 or obs.size == 0:
            return _forward_by_symbol(self.startprob_, self.transmat_, self.emit_by_symbol_, obs)
        if obs.min() < 0 or obs.max() >= self.emit_by_symbol_.shape[0]:
            raise IndexError(f"symbols must be in 0..{self.emit_by_symbol_.shape[0] - 1}, got {obs.min()}..{obs.max()}")
        out = np.empty(self.startprob_.shape[0])
        forward_bank_kernel(self.startprob_, self.transmat_, self.emit_by_symbol_,
                            np.ascontiguousarray(obs, dtype=np.int64), 8, out)
        return out
