"""The thesis's dynamic gesture recogniser: clusters -> filtered, compressed symbol sequence -> one HMM per gesture.

Training (thesis Ch. 4.3): standardise the feature frames; cluster every recording with k-means (k by silhouette);
histogram-filter (window 9) and compress the local IDs; translate them to global IDs with the
:class:`~handsyn.gestures.dynamic.quantize.GestureDictionary`; train one discrete HMM per gesture by Baum-Welch.
Recognition (Ch. 4.4): the same steps for the unknown sequence (dictionary look-up only; unseen clusters become the
"unknown" symbol), the forward log-likelihood under every gesture HMM, certainty levels and the 10 % margin rule.

``quantizer="global"`` replaces the per-recording clustering by one k-means codebook over all training frames
(vector quantisation as in most HMM gesture work); it is measured beside the thesis's variant in docs/dynamic.md.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

from handsyn.errors import InputError, excerpt
from handsyn.estimators import ShapedInputMixin
from handsyn.gestures.dynamic.decision import DEFAULT_MARGIN, MarginRuleMixin, certainty_from_loglik
from handsyn.gestures.dynamic.hmm import DiscreteHMM, HMMBank, HmmlearnHMM, split_by_lengths
from handsyn.gestures.dynamic.quantize import (GestureDictionary, calibrate_threshold, compress, histogram_filter,
                                              kmeans, kmeans_silhouette, simplified_silhouette)

__all__ = ["HMMGestureClassifier", "check_feature_sequences", "MAX_STATES"]

MAX_STATES = 50  # HMM states per gesture: the thesis uses 4-8; beyond this only memory and time grow


def check_feature_sequences(X: Sequence[np.ndarray], n_features: int | None = None, min_frames: int = 1
                            ) -> list[np.ndarray]:
    """Validate a list of feature sequences (T_i, F); raise :class:`InputError` naming the bad one."""
    if len(X) == 0:
        raise InputError("no sequence given")
    out = []
    for i, x in enumerate(X):
        a = np.asarray(x, dtype=float)
        if a.ndim != 2:
            raise InputError(f"sequence {i}: expected features of shape (frames, features), got {a.shape}")
        if n_features is not None and a.shape[1] != n_features:
            raise InputError(f"sequence {i}: has {a.shape[1]} features per frame, the model was trained on "
                             f"{n_features}")
        if len(a) < min_frames:
            raise InputError(f"sequence {i}: has {len(a)} frame(s), the model needs at least {min_frames}")
        if not np.isfinite(a).all():
            raise InputError(f"sequence {i}: NaN or infinite feature in frame "
                             f"{int(np.flatnonzero(~np.isfinite(a).all(1))[0])}")
        out.append(a)
    return out


class HMMGestureClassifier(ShapedInputMixin, MarginRuleMixin, ClassifierMixin, BaseEstimator):
    """One discrete HMM per gesture on clustered, filtered and compressed feature sequences.

    Parameters
    ----------
    quantizer : {"per-sequence", "global"}
        Thesis per-recording k-means + global dictionary, or one global k-means codebook.
    k_min, k_max : int
        Range of k for the per-recording silhouette search.
    global_k : tuple of int
        Candidate codebook sizes for ``quantizer="global"`` (picked by silhouette on a sample of frames).
    filter_window : int
        Histogram filter window (9 in the thesis).
    compress_repeats : bool
        Remove consecutive repeated IDs (thesis: yes).
    dictionary_threshold : float or "auto"
        Distance (standardised feature units) under which two centroids share a global ID; ``"auto"`` finds the
        threshold that gives ``dictionary_size`` entries (:func:`calibrate_threshold`), so the threshold follows
        the scale and dimension of the features.
    dictionary_size : int
        Target number of dictionary entries for ``dictionary_threshold="auto"``.
    lookup : {"nearest", "threshold"}
        At recognition, map a centroid to its nearest entry (thesis: "the dictionary returns the ID of the nearest
        cluster centroid"), or to the "unknown" symbol when it is farther than the threshold.
    n_states : int
        HMM states per gesture.
    topology : {"left-right", "ergodic"}
    n_iter : int
        Baum-Welch iterations.
    backend : {"own", "hmmlearn"}
        Our vectorised Baum-Welch (:class:`DiscreteHMM`) or ``hmmlearn.hmm.CategoricalHMM``.
    length_normalised : bool
        Certainty from per-symbol log-likelihoods (see :func:`certainty_from_loglik`).
    margin : float
        Gap between the two best certainties below which :meth:`predict_with_garbage` says "garbage".
    random_state : int

    Sequences come as a list of (T_i, F) feature arrays, or in hmmlearn's convention: ``X`` (sum T_i, F), all
    sequences one after the other, with ``lengths=`` (n,) in ``fit``, ``predict``, ``predict_proba``, ``score``...

    Attributes
    ----------
    classes_ : ndarray of str (M,)
    scaler_mean_, scaler_scale_ : ndarray (F,)
    dictionary_ : GestureDictionary
    bank_ : HMMBank
    n_symbols_ : int
        Dictionary size + 1 (the last symbol is "unknown cluster").
    threshold_ : float
        The dictionary threshold used (``dictionary_threshold`` or the calibrated one).
    """

    _input_kind = "sequences"  # a list of (frames, features) sequences

    def __init__(self, quantizer: str = "per-sequence", k_min: int = 2, k_max: int = 8,
                 global_k: tuple[int, ...] = (16, 32, 64), filter_window: int = 9, compress_repeats: bool = True,
                 dictionary_threshold: float | str = "auto", dictionary_size: int = 128,
                 lookup: str = "nearest", n_states: int = 4, topology: str = "left-right",
                 n_iter: int = 30, backend: str = "own", length_normalised: bool = True,
                 margin: float = DEFAULT_MARGIN, random_state: int = 0):
        self.quantizer = quantizer
        self.k_min = k_min
        self.k_max = k_max
        self.global_k = global_k
        self.filter_window = filter_window
        self.compress_repeats = compress_repeats
        self.dictionary_threshold = dictionary_threshold
        self.dictionary_size = dictionary_size
        self.lookup = lookup
        self.n_states = n_states
        self.topology = topology
        self.n_iter = n_iter
        self.backend = backend
        self.length_normalised = length_normalised
        self.margin = margin
        self.random_state = random_state

    @property
    def min_frames(self) -> int:
        """Fewest frames a sequence must have."""
        return max(2, self.k_min + 1) if self.quantizer == "per-sequence" else 2

    # -- symbolisation ---------------------------------------------------------------------------------------
    def _local(self, x: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray]:
        cent, lab = kmeans_silhouette(x, self.k_min, self.k_max, seed=self.random_state)
        return cent, lab

    def _finish(self, ids: np.ndarray) -> np.ndarray:
        ids = histogram_filter(ids, self.filter_window)
        return compress(ids) if self.compress_repeats else ids

    def symbolize(self, X: Sequence[np.ndarray], lengths: Any = None) -> list[np.ndarray]:
        """Global symbol sequences of feature sequences (T_i, F) (or ``(X, lengths)``) with the fitted dictionary."""
        check_is_fitted(self, "dictionary_")
        X = check_feature_sequences(split_by_lengths(X, lengths), len(self.scaler_mean_), self.min_frames)
        out = []
        for i, x in enumerate(X):
            z = (x - self.scaler_mean_) / self.scaler_scale_
            if self.quantizer == "global":
                ids = self.dictionary_.lookup(z, unknown=self.n_symbols_ - 1)
                out.append(self._finish(ids))
            else:
                cent, lab = self._local(z, i)
                glob = self.dictionary_.lookup(cent, unknown=None if self.lookup == "nearest"
                                               else self.n_symbols_ - 1)
                out.append(compress(glob[self._finish(lab)]) if self.compress_repeats else glob[self._finish(lab)])
        return out

    def _fit_global_codebook(self, Z: np.ndarray) -> GestureDictionary:
        rng = np.random.default_rng(self.random_state)
        sample = Z[rng.choice(len(Z), size=min(len(Z), 4000), replace=False)]
        best = None
        for k in self.global_k:
            if k >= len(sample):
                continue
            cent, lab = kmeans(sample, int(k), np.random.default_rng(self.random_state + int(k)), n_iter=50)
            s = simplified_silhouette(sample, cent, lab)
            if best is None or s > best[0]:
                best = (s, cent)
        if best is None:
            raise InputError(f"too few training frames ({len(Z)}) for a codebook of {min(self.global_k)} clusters")
        cent = best[1]
        # a few full-data Lloyd iterations to refine the sampled codebook
        for _ in range(10):
            lab = GestureDictionary(np.inf, cent).lookup(Z, unknown=-1)
            for j in range(len(cent)):
                m = lab == j
                if m.any():
                    cent[j] = Z[m].mean(0)
        return GestureDictionary(np.inf, cent).freeze()

    # -- fit / score -----------------------------------------------------------------------------------------
    def fit(self, X: Sequence[np.ndarray] | np.ndarray, y: Sequence[Any], *,
            lengths: Any = None) -> "HMMGestureClassifier":
        """Fit from feature sequences ``X`` (list of (T_i, F)), or hmmlearn's ``X`` (sum T_i, F) with ``lengths``
        (n,), and gesture labels ``y`` (n,), one per sequence (the same model either way)."""
        X = check_feature_sequences(split_by_lengths(X, lengths), None, self.min_frames)
        y = np.asarray([str(v) for v in y])
        if len(y) != len(X):
            raise InputError(f"{len(X)} sequences but {len(y)} labels")
        F = X[0].shape[1]
        for i, x in enumerate(X):
            if x.shape[1] != F:
                raise InputError(f"sequence {i}: has {x.shape[1]} features per frame, sequence 0 has {F}")
        if self.backend not in ("own", "hmmlearn"):
            raise InputError(f"unknown HMM backend {self.backend!r}; use 'own' or 'hmmlearn'")
        for key, lo, hi in (("n_states", 1, MAX_STATES), ("n_iter", 1, 10_000)):
            v = getattr(self, key)
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
                raise InputError(f"{key} must be an integer in {lo}..{hi}, got {excerpt(v)}")
        frames = np.concatenate(X)
        self.scaler_mean_ = frames.mean(0)
        sd = frames.std(0)
        self.scaler_scale_ = np.where(sd > 1e-9, sd, 1.0)
        Z = [(x - self.scaler_mean_) / self.scaler_scale_ for x in X]
        if self.quantizer == "global":
            self.threshold_ = np.inf
            self.dictionary_ = self._fit_global_codebook(np.concatenate(Z))
            symbols = [self._finish(self.dictionary_.lookup(z, unknown=-1)) for z in Z]
        elif self.quantizer == "per-sequence":
            if self.lookup not in ("nearest", "threshold"):
                raise InputError(f"unknown dictionary lookup {self.lookup!r}; use 'nearest' or 'threshold'")
            local = [self._local(z, i) for i, z in enumerate(Z)]
            if isinstance(self.dictionary_threshold, str):
                if self.dictionary_threshold != "auto":
                    raise InputError(f"dictionary_threshold must be a number or 'auto', got "
                                     f"{self.dictionary_threshold!r}")
                self.threshold_ = calibrate_threshold(np.concatenate([c for c, _ in local]),
                                                      int(self.dictionary_size))
            else:
                self.threshold_ = float(self.dictionary_threshold)
            self.dictionary_ = GestureDictionary(self.threshold_)
            symbols = []
            for cent, lab in local:
                glob = self.dictionary_.add(cent)
                s = glob[self._finish(lab)]
                symbols.append(compress(s) if self.compress_repeats else s)
            self.dictionary_.freeze()
        else:
            raise InputError(f"unknown quantizer {self.quantizer!r}; use 'per-sequence' or 'global'")
        self.n_symbols_ = len(self.dictionary_) + 1
        self.classes_ = np.unique(y)
        cls = DiscreteHMM if self.backend == "own" else HmmlearnHMM
        self.models_ = []
        for c in self.classes_:
            seqs = [s for s, lab in zip(symbols, y) if lab == c]
            self.models_.append(cls(n_states=self.n_states, n_symbols=self.n_symbols_, topology=self.topology,
                                    n_iter=self.n_iter, random_state=self.random_state).fit(seqs))
        self.bank_ = HMMBank.from_models(self.models_)
        return self

    def loglik(self, X: Sequence[np.ndarray], lengths: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """Forward log-likelihood of each sequence under each gesture HMM: (n, M), and symbol lengths (n,)."""
        syms = self.symbolize(X, lengths)
        return np.stack([self.bank_.loglik(s) for s in syms]), np.array([len(s) for s in syms])

    def predict_proba(self, X: Sequence[np.ndarray], lengths: Any = None) -> np.ndarray:
        """Certainty levels (n, M), columns in :attr:`classes_` order."""
        ll, n_symbols = self.loglik(X, lengths)
        return certainty_from_loglik(ll, n_symbols if self.length_normalised else None)

    def predict(self, X: Sequence[np.ndarray], lengths: Any = None) -> np.ndarray:
        """Most probable gesture per sequence (no garbage), shape (n,); ``X`` a list or ``(X, lengths)``."""
        return super().predict(split_by_lengths(X, lengths))

    def predict_with_garbage(self, X: Sequence[np.ndarray], margin: float | None = None, lengths: Any = None
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`MarginRuleMixin.predict_with_garbage` with ``X`` a list or ``(X, lengths)``."""
        return super().predict_with_garbage(split_by_lengths(X, lengths), margin)

    def score(self, X: Sequence[np.ndarray], y: Sequence[Any], sample_weight: Any = None,
              lengths: Any = None) -> float:
        """Accuracy on sequences ``X`` (a list or ``(X, lengths)``) with labels ``y`` (n,)."""
        return super().score(split_by_lengths(X, lengths), y, sample_weight)

    # -- persistence -----------------------------------------------------------------------------------------
    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """JSON parameters and arrays describing the fitted classifier (no pickle)."""
        params = {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.get_params().items()}
        return ({"params": params, "classes": self.classes_.tolist(), "n_symbols": int(self.n_symbols_),
                 "threshold": None if np.isinf(self.threshold_) else float(self.threshold_)},
                {"scaler_mean": self.scaler_mean_, "scaler_scale": self.scaler_scale_,
                 "dictionary": self.dictionary_.centroids_, "startprob": self.bank_.startprob_,
                 "transmat": self.bank_.transmat_, "emissionprob": self.bank_.emissionprob_})

    @classmethod
    def from_state(cls, spec: dict[str, Any], arrays: dict[str, np.ndarray]) -> "HMMGestureClassifier":
        """Rebuild from :meth:`to_state` output (raises ``KeyError``/``ValueError`` on a broken state)."""
        p = dict(spec["params"])
        if "global_k" in p:
            p["global_k"] = tuple(p["global_k"])
        p.setdefault("lookup", "threshold")  # version-1 files written before the "nearest" look-up
        _check_state_params(p)
        self = cls(**p)
        self.classes_ = np.asarray(spec["classes"], dtype=str)
        self.n_symbols_ = int(spec["n_symbols"])
        self.scaler_mean_ = np.asarray(arrays["scaler_mean"], dtype=float)
        self.scaler_scale_ = np.asarray(arrays["scaler_scale"], dtype=float)
        thr = spec.get("threshold", self.dictionary_threshold)  # files before "threshold": params hold it
        self.threshold_ = np.inf if self.quantizer == "global" or thr is None else float(thr)
        cent = np.asarray(arrays["dictionary"], dtype=float)
        start, trans, emit = (np.asarray(arrays[k], dtype=float) for k in ("startprob", "transmat", "emissionprob"))
        M = len(self.classes_)
        F = self.scaler_mean_.shape
        if M < 2 or len(set(self.classes_)) != M or self.scaler_mean_.ndim != 1 or self.scaler_scale_.shape != F \
                or not (self.scaler_scale_ > 0).all() or cent.ndim != 2 or cent.shape[1:] != F or \
                self.n_symbols_ != len(cent) + 1 or start.ndim != 2 or start.shape[0] != M or \
                trans.shape != start.shape + start.shape[1:] or emit.shape != start.shape + (self.n_symbols_,):
            raise ValueError("inconsistent array shapes in HMM classifier state")
        for name, a in (("startprob", start), ("transmat", trans), ("emissionprob", emit)):
            if (a < 0).any() or (a > 1 + 1e-9).any():
                raise ValueError(f"{name} holds values outside [0, 1]")
        self.dictionary_ = GestureDictionary(self.threshold_, cent).freeze()
        self.bank_ = HMMBank(start, trans, emit)
        return self


def _check_state_params(p: dict[str, Any]) -> None:
    """Hyper-parameters read from a model file: types and ranges that prediction relies on."""
    def whole(key: str, lo: int, hi: int) -> None:
        v = p.get(key, lo)
        if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
            raise ValueError(f"{key} must be an integer in {lo}..{hi}, got {excerpt(v)}")
    whole("k_min", 1, 256)
    whole("k_max", 1, 256)
    whole("filter_window", 1, 1001)
    whole("n_states", 1, 1000)
    whole("dictionary_size", 1, 100_000)
    for v in p.get("global_k", ()):
        if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= 100_000:
            raise ValueError(f"global_k entries must be integers in 1..100000, got {excerpt(v)}")
    choices = {"quantizer": ("per-sequence", "global"), "lookup": ("nearest", "threshold"),
               "topology": ("left-right", "ergodic"), "backend": ("own", "hmmlearn")}
    for key, allowed in choices.items():
        if key in p and p[key] not in allowed:
            raise ValueError(f"{key} must be one of {', '.join(allowed)}, got {excerpt(p[key])}")
    for key in ("compress_repeats", "length_normalised"):
        if key in p and not isinstance(p[key], bool):
            raise ValueError(f"{key} must be true or false, got {excerpt(p[key])}")
