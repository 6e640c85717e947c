"""Grasp and wrist-motion recognition from windows of surface EMG (scikit-learn estimator conventions).

Each recording is high-pass filtered causally (4th-order Butterworth, 20 Hz by default: removes the DC offset
and motion artefact the same way a live stream is filtered), cut into windows (250 ms every 50 ms by default),
and each window becomes features (:func:`handsyn.emg.td_features`) that a standardised classifier labels. The
defaults (feature set ``"tdpsd+cov"``: Khushaba's TD-PSD descriptors + the log-covariance of the channels; model
``"auto"``: LDA, with Ledoit-Wolf shrinkage when there are few training windows; 250 ms windows) were chosen by
leave-one-cycle-out cross-validation on the training cycles of the 3DC data only
(``scripts/evaluate_emg.py --only select``); the previous default was ``"td4log+ar"`` + LDA on 200 ms, the
standard baseline (the floor) is ``feature_set="td4"`` with LDA. Results: ``docs/emg.md``. Models are saved
with :mod:`handsyn.persist` (no pickle).

A model is trained per person from a few cycles of each gesture; it refuses recordings of another sampling
rate or channel count, naming the file. An armband put back on rotated by whole electrodes is undone by
:meth:`EmgGestureClassifier.align_channels` from a few seconds of unlabelled EMG of the new session.

Cue-paced recordings (per-sample labels, Myo) are labelled with the person's reaction delay
(:mod:`handsyn.emg.labelling`; ``label_delay_ms="auto"`` measures it on the training EMG) and the windows that
straddle a change are left out of training. Each session's features are re-centred on their own mean
(``recenter``: the log-Euclidean form of Riemannian re-centring for the covariance part), and
:meth:`EmgGestureClassifier.adapt_session` re-centres a new session from a few seconds of its *unlabelled* EMG and
moves the LDA's class means towards it (a few EM steps with ``adapt_prior`` windows of weight on the trained
means). Chosen on Myo sessions 1 -> 2 and 2 -> 1 only (``benchmarks/bench_emg_myo.py``).
"""
from __future__ import annotations

import copy
import os
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.linear_model import LogisticRegression
from sklearn.neighbors import KNeighborsClassifier
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from handsyn.emg.features import FEATURE_SETS, feature_names, sliding_windows, td_features
from handsyn.emg.filters import CausalFilter, butter_sos
from handsyn.emg.labelling import MAX_LABEL_DELAY_MS, estimate_label_delay, window_labels
from handsyn.emg.quality import check_channels
from handsyn.emg.readers import EmgRecording
from handsyn.errors import InputError, ModelFileError, excerpt
from handsyn.estimators import ShapedInputMixin
from handsyn.persist.declared import (KIND_VERSION, Array, Estimator, Param, Schema, Value, any_of, flag,
                                     json_object, load_declared, names, number, optional, save_declared, text)

__all__ = ["EMG_MODELS", "EMG_SCHEMA", "EmgGestureClassifier", "EmgWindowStream", "SessionAdaptingStream",
           "make_emg_model", "resolve_emg_model"]

MODEL_KIND = "emg-gesture-classifier"
MODEL_VERSION = 3          # 2: channel_profile array, resolved_model and channel_shift parameters; 3: label delay,
#                            per-session re-centring and session adaptation (feature_center, class_means arrays)
EMG_MODELS = ("auto", "lda", "slda", "logreg", "mlp", "knn")
#: ``model="auto"`` shrinks the LDA's covariance (Ledoit-Wolf) below this many training windows per class per
#: feature; chosen on the 3DC calibration grid's inner folds (1-20 s per gesture, ``evaluate_emg.py --only
#: calibration``): shrinkage wins up to 5 s per gesture, plain LDA from 10 s.
AUTO_SHRINK_BELOW = 1.5
#: Limits of a model file's sampling rate (armbands sample at 200-2,000 Hz) and window length (``emg train``'s
#: bound); beyond them the file is corrupt.
MAX_MODEL_RATE_HZ = 100_000.0
MAX_MODEL_WINDOW_MS = 10_000.0
#: EM steps of :meth:`EmgGestureClassifier.adapt_session` (the class means settle within a few)
ADAPT_ITERATIONS = 5
#: :meth:`EmgGestureClassifier.adapt_session` warns when a class is predicted in fewer than this fraction of its
#: training share of the adaptation windows (the data then lack that gesture, and re-centring is biased)
UNBALANCED_SHARE = 0.25


def resolve_emg_model(name: str, n_windows: int, n_classes: int, n_features: int) -> str:
    """The classifier ``name`` stands for on a training set of that size: ``"auto"`` -> ``"slda"`` with fewer
    than :data:`AUTO_SHRINK_BELOW` windows per class per feature, else ``"lda"``; other names are themselves."""
    if name != "auto":
        return name
    return "slda" if n_windows < AUTO_SHRINK_BELOW * n_classes * n_features else "lda"


def make_emg_model(name: str, random_state: int | None = 0) -> Pipeline:
    """The unfitted standardiser + classifier ``name`` (one of :data:`EMG_MODELS` but ``"auto"``, which
    :func:`resolve_emg_model` turns into one of them) used on window features."""
    if name == "lda":
        est: Any = LinearDiscriminantAnalysis()
    elif name == "slda":
        est = LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto")
    elif name == "logreg":
        est = LogisticRegression(C=1.0, max_iter=3000)
    elif name == "mlp":
        est = MLPClassifier(hidden_layer_sizes=(128,), alpha=0.1, max_iter=500, random_state=random_state)
    elif name == "knn":
        est = KNeighborsClassifier(n_neighbors=5)
    else:
        raise InputError(f"unknown EMG model {name!r}; choose one of {', '.join(EMG_MODELS)}")
    return make_pipeline(StandardScaler(), est)


def _lda_scores(est: LinearDiscriminantAnalysis, means: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(coef (n_classes, n_features), intercept (n_classes,))`` of a fitted LDA's discriminant scores with its
    class means replaced by ``means`` (n_classes, n_features): the shared covariance and priors kept, the same
    formulas as scikit-learn's ``svd`` / ``lsqr`` solvers (one row per class, also for two classes)."""
    if est.solver == "svd":
        c = (means - est.xbar_) @ est.scalings_
        coef = c @ est.scalings_.T
        icpt = -0.5 * (c ** 2).sum(axis=1) + np.log(est.priors_) - est.xbar_ @ coef.T
    else:
        coef = np.linalg.lstsq(est.covariance_, means.T, rcond=None)[0].T
        icpt = -0.5 * np.einsum("ij,ij->i", means, coef) + np.log(est.priors_)
    return coef, icpt


def _linear_form(pipeline: Pipeline, center: np.ndarray | None = None,
                 means: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """``(W, b)`` with ``scores = X @ W + b`` for a fitted StandardScaler + LDA/logistic-regression pipeline, whose
    probabilities are the softmax of those scores (binary: scores ``[0, d]``); None for other models. ``center``
    (n_features,) is subtracted from X first; ``means`` (n_classes, n_features, standardised) replace the LDA's
    class means (:meth:`EmgGestureClassifier.adapt_session`)."""
    scaler, est = pipeline.steps[0][1], pipeline.steps[-1][1]
    if len(pipeline.steps) != 2 or not isinstance(scaler, StandardScaler) or not isinstance(
            est, (LinearDiscriminantAnalysis, LogisticRegression)):
        return None
    if means is not None and isinstance(est, LinearDiscriminantAnalysis):
        coef, icpt = _lda_scores(est, means)
    else:
        coef = np.asarray(est.coef_, dtype=float)
        icpt = np.asarray(est.intercept_, dtype=float)
    mean = np.zeros(coef.shape[1]) if scaler.mean_ is None else scaler.mean_
    scale = np.ones(coef.shape[1]) if scaler.scale_ is None else scaler.scale_
    W = (coef / scale).T                                     # (n_features, n_scores)
    b = icpt - mean @ W
    if center is not None:
        b = b - center @ W
    if coef.shape[0] == 1:                                   # binary: decision d for class 1
        W = np.concatenate([np.zeros_like(W), W], axis=1)
        b = np.concatenate([[0.0], b])
    return np.ascontiguousarray(W), b


class EmgGestureClassifier(ShapedInputMixin, ClassifierMixin, BaseEstimator):
    """Recognise the gesture of each window of a multi-channel EMG recording.

    Parameters
    ----------
    window_ms : float
        Window length, ms.
    step_ms : float
        Step between window starts, ms (one decision per step).
    feature_set : {"tdpsd+cov", "td4log+ar", "td4"}
        See :data:`handsyn.emg.FEATURE_SETS`.
    model : {"auto", "lda", "slda", "logreg", "mlp", "knn"}
        Classifier after standardisation; ``"slda"`` is LDA with Ledoit-Wolf shrinkage, ``"auto"`` picks it or
        the plain LDA by the size of the training set (:func:`resolve_emg_model`).
    highpass_hz : float
        Causal high-pass cut-off applied to each recording before windowing, Hz.
    deadzone : float
        Zero-crossing / slope-change dead zone as a fraction of each channel's training standard deviation.
    random_state : int or None
        Seed of the MLP.
    channel_shift : int
        Circular electrode shift: the model reads input channel ``(c + channel_shift) % n_channels`` as its
        channel ``c`` (an armband put on rotated by whole electrodes); set by :meth:`align_channels`.
    label_delay_ms : float or "auto"
        Per-sample (cue) labels are followed this late: a window takes the label ``label_delay_ms`` before its
        last sample; ``"auto"`` measures the person's delay on the training EMG
        (:func:`handsyn.emg.labelling.estimate_label_delay`). No effect on recordings labelled as a whole (3DC).
    skip_transitions : bool
        Leave out of training the windows whose (delayed) cue label changes inside them.
    recenter : bool
        Subtract each training session's mean feature vector (sessions: ``fit``'s ``sessions``, else the folder of
        each recording); a new session is re-centred by :meth:`adapt_session`.
    adapt_prior : float or None
        Weight, in windows, of the trained class means in :meth:`adapt_session`'s EM update of the LDA's class
        means from unlabelled windows (smaller adapts more); None: re-centre only.

    Attributes
    ----------
    classes_ : ndarray of int (n_classes,)
    rate_hz_ : float
        Sampling rate of the training recordings, Hz.
    n_channels_ : int
    channel_names_ : tuple of str
    window_, step_ : int
        Window length and step, samples.
    deadzone_ : ndarray (n_channels,)
        Dead zone in file units.
    pipeline_ : sklearn.pipeline.Pipeline
    model_ : str
        The classifier ``model`` resolved to (``"auto"`` -> ``"lda"`` or ``"slda"``).
    channel_profile_ : ndarray (n_channels,)
        Log mean power of each (shifted) channel of the high-pass filtered training EMG, centred: the reference
        :meth:`estimate_channel_shift` matches a new session against.
    label_delay_ : float
        The label delay used, ms (0 when no recording had per-sample labels).
    feature_center_ : ndarray (n_features,)
        Subtracted from every window's features before the classifier: the mean over the training windows
        (zeros without ``recenter``), the new session's mean after :meth:`adapt_session`.
    class_means_ : ndarray (n_classes, n_features) or None
        The LDA's class means (standardised features) after :meth:`adapt_session`; None: the trained ones.
    """

    _input_kind = "sequences"  # a list of EmgRecording (samples, channels) at one rate

    def __init__(self, window_ms: float = 250.0, step_ms: float = 50.0, feature_set: str = "tdpsd+cov",
                 model: str = "auto", highpass_hz: float = 20.0, deadzone: float = 0.0,
                 random_state: int | None = 0, channel_shift: int = 0, label_delay_ms: float | str = "auto",
                 skip_transitions: bool = True, recenter: bool = True, adapt_prior: float | None = 10.0) -> None:
        self.window_ms = window_ms
        self.step_ms = step_ms
        self.feature_set = feature_set
        self.model = model
        self.highpass_hz = highpass_hz
        self.deadzone = deadzone
        self.random_state = random_state
        self.channel_shift = channel_shift
        self.label_delay_ms = label_delay_ms
        self.skip_transitions = skip_transitions
        self.recenter = recenter
        self.adapt_prior = adapt_prior

    # -- signal -> features -------------------------------------------------------------------------------------
    def make_highpass(self, source: str = "EMG stream") -> CausalFilter:
        """A fresh causal high-pass filter (4th-order Butterworth at ``highpass_hz``) for the model's rate and
        channels: what every recording passes through before windowing."""
        check_is_fitted(self, "rate_hz_")
        return CausalFilter(butter_sos(4, self.highpass_hz, self.rate_hz_, "highpass", source), self.n_channels_)

    def _check_recording(self, rec: EmgRecording) -> None:
        if not isinstance(rec, EmgRecording):
            raise InputError(f"expected an EmgRecording, got {type(rec).__name__}")
        if rec.rate_hz != self.rate_hz_:
            raise InputError(f"{rec.source}: sampled at {rec.rate_hz:g} Hz but the model was trained at "
                             f"{self.rate_hz_:g} Hz")
        if rec.n_channels != self.n_channels_:
            raise InputError(f"{rec.source}: {rec.n_channels} EMG channels but the model was trained on "
                             f"{self.n_channels_}")

    def _shift(self) -> int:
        k = self.channel_shift
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise InputError(f"channel_shift must be an integer number of channels, got {k!r}")
        return int(k) % self.n_channels_

    def window_features(self, windows: np.ndarray) -> np.ndarray:
        """Features (n_windows, n_features) of high-pass filtered windows (n_windows, window, n_channels), after
        the circular :attr:`channel_shift`."""
        check_is_fitted(self, "deadzone_")
        k = self._shift()
        w = np.roll(windows, -k, axis=2) if k else windows
        return td_features(w, self.feature_set, self.deadzone_)

    def _channel_power(self, recordings: Sequence[EmgRecording]) -> np.ndarray:
        """Centred log mean power of each input channel (n_channels,) of high-pass filtered recordings."""
        total, n = np.zeros(self.n_channels_), 0
        for rec in recordings:
            self._check_recording(rec)
            x = self.make_highpass(rec.source)(rec.data)
            total += (x ** 2).sum(axis=0)
            n += len(x)
        if n == 0:
            raise InputError("no EMG samples to measure the channels' power on")
        p = np.log(total / n + 1e-12)
        return p - p.mean()

    def estimate_channel_shift(self, recordings: Sequence[EmgRecording]) -> int:
        """The circular shift that best matches the channels' power in ``recordings`` to the training profile.

        Parameters
        ----------
        recordings : sequence of EmgRecording
            Unlabelled EMG of the new session (a few seconds of the usual gestures, rest included); the model's
            rate and channel count.

        Returns
        -------
        int
            The ``channel_shift`` in ``[0, n_channels)`` maximising the correlation between the training
            :attr:`channel_profile_` and the shifted power of ``recordings``.
        """
        check_is_fitted(self, "channel_profile_")
        if self.channel_profile_ is None:
            raise InputError("this model has no channel profile (saved before model version 2); retrain it to "
                             "align channels")
        p = self._channel_power(list(recordings))
        ref = self.channel_profile_
        score = [float(np.dot(ref, np.roll(p, -k))) for k in range(self.n_channels_)]
        return int(np.argmax(score))

    def align_channels(self, recordings: Sequence[EmgRecording]) -> int:
        """Set :attr:`channel_shift` to :meth:`estimate_channel_shift` of ``recordings``; returns it."""
        self.channel_shift = self.estimate_channel_shift(recordings)
        return self.channel_shift

    def recording_features(self, rec: EmgRecording) -> tuple[np.ndarray, np.ndarray]:
        """Features of every full window of a recording and the windows' first samples.

        Returns
        -------
        features : ndarray (n_windows, n_features)
        starts : ndarray of int (n_windows,)
        """
        self._check_recording(rec)
        x = self.make_highpass(rec.source)(rec.data)
        windows, starts = sliding_windows(x, self.window_, self.step_)
        if not len(starts):
            raise InputError(f"{rec.source}: {rec.n_samples} samples are shorter than one "
                             f"{self.window_ms:g} ms window ({self.window_} samples)")
        return self.window_features(windows), starts

    # -- learning -----------------------------------------------------------------------------------------------
    def _label_delay(self, recs: list[EmgRecording], labels: list[Any]) -> float:
        d = self.label_delay_ms
        if isinstance(d, str):
            if d != "auto":
                raise InputError(f"label_delay_ms must be a number of ms or 'auto', got {d!r}")
            cued = [r for r, lab in zip(recs, labels) if lab is None]
            return estimate_label_delay(cued, self.highpass_hz) if cued else 0.0
        if isinstance(d, bool) or not isinstance(d, (int, float, np.integer, np.floating)) or not (
                0 <= float(d) <= MAX_LABEL_DELAY_MS):
            raise InputError(f"label_delay_ms must be 'auto' or a number of ms in [0, {MAX_LABEL_DELAY_MS:g}], "
                             f"got {d!r}")
        return float(d)

    def fit(self, recordings: Sequence[EmgRecording], y: Sequence[int] | None = None,
            sessions: Sequence[Any] | None = None) -> EmgGestureClassifier:
        """Fit on recordings of one person.

        Parameters
        ----------
        recordings : sequence of EmgRecording
            Same rate and channel count. Each is labelled by ``y``, else a recording with per-sample labels
            (Myo) labels each window by its cue ``label_delay_ms`` before the window's last sample, else its own
            ``label`` (3DC) labels every window.
        y : sequence of int, optional
            One gesture label per recording.
        sessions : sequence, optional
            The session (donning of the armband) of each recording, any hashable values; default: the folder of
            each recording's ``source``. Used by ``recenter``.
        """
        recs = list(recordings)
        if not recs:
            raise InputError("no EMG recordings to train on")
        if y is not None and len(y) != len(recs):
            raise InputError(f"{len(recs)} recordings but {len(y)} labels")
        if sessions is not None and len(sessions) != len(recs):
            raise InputError(f"{len(recs)} recordings but {len(sessions)} session names")
        if self.feature_set not in FEATURE_SETS:
            raise InputError(f"unknown EMG feature set {self.feature_set!r}; expected one of "
                             f"{', '.join(FEATURE_SETS)}")
        if self.model not in EMG_MODELS:  # validates the name before any work
            raise InputError(f"unknown EMG model {self.model!r}; choose one of {', '.join(EMG_MODELS)}")
        first = recs[0]
        self.rate_hz_ = float(first.rate_hz)
        self.n_channels_ = first.n_channels
        self.channel_names_ = tuple(first.channel_names)
        self.window_ = int(round(self.window_ms * self.rate_hz_ / 1000.0))
        self.step_ = max(int(round(self.step_ms * self.rate_hz_ / 1000.0)), 1)
        if self.window_ < 5:
            raise InputError(f"a {self.window_ms:g} ms window is {self.window_} samples at {self.rate_hz_:g} Hz; "
                             f"need at least 5")
        shift = self._shift()
        filtered, labels = [], []
        for i, rec in enumerate(recs):
            self._check_recording(rec)
            check_channels(rec)
            label = y[i] if y is not None else (None if rec.sample_labels is not None else rec.label)
            if label is None and rec.sample_labels is None:
                raise InputError(f"{rec.source}: no gesture label (pass y, or name it 3dc_EMG_gesture_<c>_<k>.txt)")
            filtered.append(self.make_highpass(rec.source)(rec.data))
            labels.append(label)
        every = np.concatenate(filtered)
        self.deadzone_ = float(self.deadzone) * np.roll(every.std(axis=0), -shift)
        power = np.log((every ** 2).mean(axis=0) + 1e-12)
        self.channel_profile_ = np.roll(power - power.mean(), -shift)
        self.label_delay_ = self._label_delay(recs, labels)
        delay = int(round(self.label_delay_ * self.rate_hz_ / 1000.0))
        if sessions is None:
            sessions = [str(Path(r.source).parent) for r in recs]
        X, Y, keep, group = [], [], [], []
        for rec, x, label, sess in zip(recs, filtered, labels, sessions):
            windows, starts = sliding_windows(x, self.window_, self.step_)
            if not len(starts):
                warnings.warn(f"{rec.source}: shorter than one window; skipped", stacklevel=2)
                continue
            X.append(self.window_features(windows))
            group += [sess] * len(starts)
            if label is not None:
                Y.append(np.full(len(starts), int(label)))
                keep.append(np.ones(len(starts), dtype=bool))
            else:
                lab, steady = window_labels(rec.sample_labels, starts, self.window_, delay)
                Y.append(lab)
                keep.append(steady | (not self.skip_transitions))
        if not X:
            raise InputError("every EMG recording is shorter than one window")
        Xa, Ya, Ka = np.concatenate(X), np.concatenate(Y), np.concatenate(keep)
        self.feature_center_ = Xa.mean(axis=0) if self.recenter else np.zeros(Xa.shape[1])
        if self.recenter:   # each session on its own mean (all its windows: what adapt_session sees unlabelled)
            index: dict[Any, int] = {}
            codes = np.asarray([index.setdefault(g, len(index)) for g in group])
            for g in range(len(index)):
                Xa[codes == g] -= Xa[codes == g].mean(axis=0)
        Xa, Ya = Xa[Ka], Ya[Ka]
        if len(np.unique(Ya)) < 2:
            raise InputError(f"need at least two gesture classes to train, got {sorted(set(Ya.tolist()))}")
        self.model_ = resolve_emg_model(self.model, len(Ya), len(np.unique(Ya)), Xa.shape[1])
        # recentred features are centred already; without recenter, feature_center_ is zero
        self.pipeline_ = make_emg_model(self.model_, self.random_state).fit(Xa, Ya)
        self.class_means_ = None
        self.classes_ = np.asarray(self.pipeline_.classes_).astype(int)
        self.n_features_in_ = Xa.shape[1]
        self._set_linear()
        return self

    def _set_linear(self) -> None:
        self._linear = _linear_form(self.pipeline_, self.feature_center_, self.class_means_)

    # -- a new session ------------------------------------------------------------------------------------------
    def adapt_session(self, recordings: Sequence[EmgRecording], align: bool = True) -> EmgGestureClassifier:
        """Adapt the model to a new session from its *unlabelled* EMG (a few seconds of the usual gestures and
        rest, e.g. 10 s of each gesture's recording).

        ``align``: first :meth:`align_channels`. Then :attr:`feature_center_` becomes the mean features of the
        recordings' windows (with ``recenter``), and, for an LDA with ``adapt_prior`` set, :attr:`class_means_`
        the result of :data:`ADAPT_ITERATIONS` EM steps: each window's posterior weighs it into the class means,
        which keep the trained means with a weight of ``adapt_prior`` windows. Labels are never read.

        Parameters
        ----------
        recordings : sequence of EmgRecording
            The model's rate and channel count.
        align : bool
            Estimate the channel shift first.
        """
        check_is_fitted(self, "pipeline_")
        recs = list(recordings)
        if not recs:
            raise InputError("no EMG recordings to adapt the session on")
        if align:
            self.align_channels(recs)
        F = np.concatenate([self.recording_features(r)[0] for r in recs])
        if not self.recenter:
            return self
        prior = self.adapt_prior
        if prior is not None and (isinstance(prior, bool) or not isinstance(prior, (int, float)) or prior < 0
                                  or not np.isfinite(prior)):
            raise InputError(f"adapt_prior must be a number of windows >= 0 or None, got {prior!r}")
        self.feature_center_ = F.mean(axis=0)
        self.class_means_ = None
        scaler, est = self.pipeline_.steps[0][1], self.pipeline_.steps[-1][1]
        if prior is not None and isinstance(est, LinearDiscriminantAnalysis) and len(self.pipeline_.steps) == 2:
            Z = scaler.transform(F - self.feature_center_)
            means0 = np.asarray(est.means_, dtype=float)
            means = means0
            for _ in range(ADAPT_ITERATIONS):
                coef, icpt = _lda_scores(est, means)
                z = Z @ coef.T + icpt
                z -= z.max(axis=1, keepdims=True)
                r = np.exp(z)
                r /= r.sum(axis=1, keepdims=True)
                means = (float(prior) * means0 + r.T @ Z) / (float(prior) + r.sum(axis=0)[:, None] + 1e-12)
            self.class_means_ = means
        self._set_linear()
        if isinstance(est, LinearDiscriminantAnalysis):
            self._warn_unbalanced(F, np.asarray(est.priors_, dtype=float))
        return self

    def _warn_unbalanced(self, F: np.ndarray, priors: np.ndarray) -> None:
        """Warn when the adapted model sees some class in far fewer of the adaptation windows than in training:
        re-centring assumes the session's EMG holds every gesture in about the training proportions."""
        pred = self.predict_proba_features(F).argmax(axis=1)
        share = np.bincount(pred, minlength=len(self.classes_)) / max(len(pred), 1)
        rare = [int(c) for c, s, p in zip(self.classes_, share, priors) if s < UNBALANCED_SHARE * p]
        if rare:
            warnings.warn(f"adapt_session: class(es) {', '.join(map(str, rare))} are hardly seen in the "
                          f"{len(pred)} adaptation windows; adaptation assumes the new session's EMG holds every "
                          f"gesture in about the training proportions (e.g. a few seconds of each gesture's "
                          f"recording); with other data use align_channels only", stacklevel=3)

    # -- prediction ---------------------------------------------------------------------------------------------
    def predict_proba_features(self, features: np.ndarray) -> np.ndarray:
        """Class probabilities (n_windows, n_classes) of window features, columns in :attr:`classes_` order.

        LDA and logistic regression are evaluated as one matrix product and a softmax (the scaler folded into
        the weights): the same probabilities as ``pipeline_.predict_proba`` without scikit-learn's per-call
        validation, which dominates the cost of one live window (``benchmarks/bench_emg.py``).
        """
        check_is_fitted(self, "pipeline_")
        F = np.asarray(features, dtype=float)
        if F.ndim != 2 or F.shape[1] != self.n_features_in_:
            raise InputError(f"features must have shape (n_windows, {self.n_features_in_}), got {F.shape}")
        lin = getattr(self, "_linear", None)
        if lin is None:
            center = getattr(self, "feature_center_", None)
            return self.pipeline_.predict_proba(F if center is None else F - center)
        z = F @ lin[0] + lin[1]
        z -= z.max(axis=1, keepdims=True)
        np.exp(z, out=z)
        z /= z.sum(axis=1, keepdims=True)
        return z

    def predict_windows(self, windows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Class and probability of high-pass filtered windows (n_windows, window, n_channels)."""
        w = np.asarray(windows, dtype=float)
        if w.ndim == 2:
            w = w[None]
        check_is_fitted(self, "pipeline_")
        if w.ndim != 3 or w.shape[1:] != (self.window_, self.n_channels_):
            raise InputError(f"windows must have shape (n, {self.window_}, {self.n_channels_}), got {w.shape}")
        proba = self.predict_proba_features(self.window_features(w))
        best = proba.argmax(axis=1)
        return self.classes_[best], proba[np.arange(len(best)), best]

    def predict_recording(self, rec: EmgRecording) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(starts, predicted, score)`` for every full window of ``rec``; each (n_windows,)."""
        check_is_fitted(self, "pipeline_")
        F, starts = self.recording_features(rec)
        proba = self.predict_proba_features(F)
        best = proba.argmax(axis=1)
        return starts, self.classes_[best], proba[np.arange(len(best)), best]

    def predict(self, recordings: Sequence[EmgRecording]) -> np.ndarray:
        """Predicted class of every window of every recording, concatenated (n_windows_total,)."""
        return np.concatenate([self.predict_recording(r)[1] for r in recordings])

    def score(self, recordings: Sequence[EmgRecording], y: Sequence[int] | None = None,
              sample_weight: Any = None) -> float:
        """Per-window accuracy over ``recordings`` (labelled by ``y`` or their own labels)."""
        hits = total = 0
        for i, rec in enumerate(recordings):
            starts, pred, _ = self.predict_recording(rec)
            label = y[i] if y is not None else (None if rec.sample_labels is not None else rec.label)
            truth = (np.full(len(starts), int(label)) if label is not None
                     else np.asarray(rec.sample_labels)[starts + self.window_ - 1])
            hits += int((pred == truth).sum())
            total += len(starts)
        return hits / total if total else float("nan")

    def feature_names_out(self) -> list[str]:
        check_is_fitted(self, "pipeline_")
        return feature_names(self.feature_set, self.channel_names_)

    # -- persistence --------------------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str], metadata: dict[str, Any] | None = None) -> Path:
        """Write the fitted model to a pickle-free model file (atomic; layout :data:`EMG_SCHEMA`)."""
        check_is_fitted(self, "pipeline_")
        if self.channel_profile_ is None:
            raise InputError("this model has no channel profile (read from a version-1 file); retrain it to save "
                             "it as a version-2 model")
        return save_declared(self, path, EMG_SCHEMA, metadata=dict(metadata or {}),
                             classes=[int(c) for c in self.classes_])

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> EmgGestureClassifier:
        """Read a model written by :meth:`save`, checking that its parts agree with each other."""
        return load_declared(path, EMG_SCHEMA)


def _any(v: Any) -> Any:
    """A JSON value checked by :func:`_build_emg` (which keeps the messages of the hand-written loader)."""
    return v


def _build_emg(v: dict[str, Any]) -> EmgGestureClassifier:
    """The classifier from a model file's checked values: the cross-field checks and the derived state."""
    v1 = v[KIND_VERSION] == 1  # before channel alignment: no channel_shift / resolved_model / channel_profile
    obj = EmgGestureClassifier(**{k: v[k] for k in EmgGestureClassifier().get_params()})
    obj.model_ = obj.model if v1 else v["model_"]
    if obj.model_ is None:
        raise ModelFileError(f"malformed {MODEL_KIND} file ('resolved_model' is missing)")
    if obj.model_ not in EMG_MODELS or obj.model_ == "auto" or (
            obj.model != "auto" and obj.model_ != obj.model) or (
            obj.model == "auto" and obj.model_ not in ("lda", "slda")):
        raise ModelFileError(f"resolved_model {excerpt(obj.model_)} does not fit model {obj.model!r}")
    obj.rate_hz_ = v["rate_hz_"]
    window_ms, step_ms = float(obj.window_ms), float(obj.step_ms)
    if not 0 < obj.rate_hz_ <= MAX_MODEL_RATE_HZ:
        raise ValueError(f"rate_hz {obj.rate_hz_!r} is not a sampling rate in (0, {MAX_MODEL_RATE_HZ:g}] Hz")
    if not (0 < window_ms <= MAX_MODEL_WINDOW_MS and 0 < step_ms <= window_ms):
        raise ValueError(f"window {window_ms!r} ms / step {step_ms!r} ms are not 0 < step <= window <= "
                         f"{MAX_MODEL_WINDOW_MS:g} ms")
    obj.n_channels_ = v["n_channels_"]
    obj.channel_names_ = v["channel_names_"]
    obj.window_ = int(round(window_ms * obj.rate_hz_ / 1000.0))
    obj.step_ = max(int(round(step_ms * obj.rate_hz_ / 1000.0)), 1)
    obj.deadzone_ = v["deadzone_"]
    shift = obj.channel_shift
    if isinstance(shift, bool) or not isinstance(shift, int) or not 0 <= shift < max(obj.n_channels_, 1):
        raise ModelFileError(f"channel_shift {excerpt(shift)} is not an integer in [0, n_channels = "
                             f"{obj.n_channels_})")
    prof = None if v1 else v["channel_profile_"]
    if not v1:
        if prof is None:
            raise ModelFileError("channel_profile array is missing (no array 'channel_profile')")
        if prof.shape != (obj.n_channels_,):
            raise ModelFileError(f"channel_profile must be {obj.n_channels_} finite values, got shape {prof.shape}")
    obj.channel_profile_ = prof
    obj.pipeline_ = v["pipeline_"]
    est = obj.pipeline_.steps[-1][1]
    solver = {"lda": "svd", "slda": "lsqr"}.get(obj.model_)
    if solver is not None and getattr(est, "solver", None) != solver:
        raise ModelFileError(f"resolved_model {obj.model_!r} but the stored pipeline's classifier is "
                             f"{type(est).__name__} (solver {getattr(est, 'solver', None)!r})")
    obj.classes_ = np.asarray(obj.pipeline_.classes_).astype(int)
    try:
        obj.n_features_in_ = int(obj.pipeline_.steps[0][1].n_features_in_)
    except AttributeError as exc:
        raise ValueError(f"the stored pipeline's first step has no n_features_in_ ({exc})") from None
    obj.label_delay_ = v["label_delay_"]
    if not 0 <= obj.label_delay_ <= MAX_LABEL_DELAY_MS:
        raise ModelFileError(f"label_delay {obj.label_delay_!r} ms is not in [0, {MAX_LABEL_DELAY_MS:g}]")
    center, means = v["feature_center_"], v["class_means_"]
    if v[KIND_VERSION] >= 3:
        for key, arr in (("feature_center", center), ("class_means", means)):
            if arr is None:
                raise ModelFileError(f"{key} array is missing (no array {key!r})")
    obj.feature_center_ = np.zeros(obj.n_features_in_) if center is None else center
    if obj.feature_center_.shape != (obj.n_features_in_,) or not np.isfinite(obj.feature_center_).all():
        raise ModelFileError(f"feature_center must be {obj.n_features_in_} finite values, got shape "
                             f"{obj.feature_center_.shape}")
    if means is not None and means.size == 0:
        means = None
    if means is not None:
        if not isinstance(est, LinearDiscriminantAnalysis):
            raise ModelFileError(f"class_means are stored but the classifier is {type(est).__name__}, not an LDA")
        if means.shape != (len(obj.classes_), obj.n_features_in_) or not np.isfinite(means).all():
            raise ModelFileError(f"class_means must be ({len(obj.classes_)}, {obj.n_features_in_}) finite values, "
                                 f"got shape {means.shape}")
    obj.class_means_ = means
    obj._set_linear()
    obj.metadata = v["metadata"]
    stored = v["classes"]
    if not (isinstance(stored, list) and all(isinstance(c, int) and not isinstance(c, bool) for c in stored)):
        raise ValueError(f"classes must be a list of integers, got {excerpt(stored)}")
    expected = len(feature_names(obj.feature_set, obj.channel_names_))
    if (obj.window_ < 2 or obj.n_channels_ != len(obj.channel_names_) or obj.deadzone_.shape != (obj.n_channels_,)
            or obj.n_features_in_ != expected or obj.classes_.tolist() != stored):
        raise ModelFileError(f"EMG gesture model is inconsistent (rate {obj.rate_hz_:g} Hz, window {obj.window_} "
                             f"samples, {obj.n_channels_} channels, {obj.n_features_in_} features, expected "
                             f"{expected})")
    return obj


#: The EMG model file (kind ``emg-gesture-classifier``; version 1 lacks channel_shift, resolved_model and the
#: channel_profile array; versions 1-2 lack the label delay, re-centring and adaptation, and load as a model without
#: them): the constructor parameters, the training rate and channels, the resolved model, the label delay used, the
#: class list, the standardised classifier pipeline, the dead zone and channel profile, the feature centre and the
#: adapted class means (an empty array when not adapted).
EMG_SCHEMA = Schema(EmgGestureClassifier, MODEL_KIND, MODEL_VERSION, (
    Param("window_ms", number()),
    Param("step_ms", number()),
    Param("feature_set", text(*FEATURE_SETS)),
    Param("model", text(*EMG_MODELS)),
    Param("highpass_hz", number(positive=True)),
    Param("deadzone", number(low=0)),
    Param("random_state", optional(number(integer=True))),
    Param("channel_shift", _any, default=0),
    Param("label_delay_ms", any_of(text("auto"), number(low=0, high=MAX_LABEL_DELAY_MS)), default=0.0),
    Param("skip_transitions", flag(), default=False),
    Param("recenter", flag(), default=False),
    Param("adapt_prior", optional(number(low=0)), default=None),
    Value("rate_hz_", number()),
    Value("n_channels_", number(integer=True, low=1)),
    Value("channel_names_", names(as_tuple=True)),
    Value("model_", text(), key="resolved_model", default=None),
    Value("label_delay_", number(), key="label_delay_used_ms", default=0.0),
    Value(None, _any, key="classes"),
    Value(None, json_object(), key="metadata", default={}),
    Array("deadzone_", "f", 1),
    Array("channel_profile_", "f", 1, default=None),
    Array("feature_center_", "f", 1, default=None),
    Array("class_means_", "f", 2, default=None,
          get=lambda o: np.zeros((0, o.n_features_in_)) if o.class_means_ is None else o.class_means_),
    Estimator("pipeline_", key="pipeline"),
), versions=(1, 2, MODEL_VERSION), build=_build_emg)


def _emg_chunk(chunk: np.ndarray, n_channels: int) -> np.ndarray:
    """A live chunk as float (n, n_channels), checked: :class:`InputError` for a wrong shape or NaN / inf."""
    x = np.asarray(chunk, dtype=float)
    if x.ndim != 2 or x.shape[1] != n_channels:
        raise InputError(f"EMG chunk must have shape (n, {n_channels}), got {x.shape}")
    if not np.isfinite(x).all():
        raise InputError("EMG chunk contains NaN or inf")
    return x


class EmgWindowStream:
    """Live recognition: feed chunks of raw EMG, get one decision per step once a window is full.

    The high-pass filter keeps its state across chunks, so a recording fed in chunks of any size gives exactly
    the decisions :meth:`EmgGestureClassifier.predict_recording` gives on the whole recording.

    Parameters
    ----------
    model : EmgGestureClassifier
        Fitted.
    """

    def __init__(self, model: EmgGestureClassifier) -> None:
        check_is_fitted(model, "pipeline_")
        self.model = model
        self._filter = model.make_highpass()
        self._buf = np.zeros((0, model.n_channels_))
        self._next_start = 0      # absolute sample index of the next window start
        self._buf_start = 0       # absolute sample index of _buf[0]

    @property
    def samples_seen(self) -> int:
        """Samples accepted so far (a rejected chunk does not count)."""
        return self._buf_start + len(self._buf)

    def _advance(self, x: np.ndarray, decide: bool) -> list[tuple[int, int, float]]:
        self._buf = np.concatenate([self._buf, self._filter(x)])
        w, step = self.model.window_, self.model.step_
        starts = []
        while self._next_start + w <= self._buf_start + len(self._buf):
            starts.append(self._next_start)
            self._next_start += step
        out: list[tuple[int, int, float]] = []
        if starts and decide:
            rel = np.asarray(starts) - self._buf_start
            windows = np.stack([self._buf[r: r + w] for r in rel])
            pred, score = self.model.predict_windows(windows)
            out = [(int(s), int(p), float(c)) for s, p, c in zip(starts, pred, score)]
        drop = min(self._next_start - self._buf_start, len(self._buf))
        if drop > 0:
            self._buf = self._buf[drop:]
            self._buf_start += drop
        return out

    def push(self, chunk: np.ndarray) -> list[tuple[int, int, float]]:
        """Add samples (n, n_channels); returns ``(start, predicted, score)`` for each window completed.

        Raises
        ------
        InputError
            Wrong shape or NaN/inf samples; the chunk is rejected and the stream state is unchanged.
        """
        return self._advance(_emg_chunk(chunk, self.model.n_channels_), decide=True)

    def skip(self, chunk: np.ndarray) -> None:
        """Add samples (n, n_channels) as :meth:`push` does -- the filter state and the window positions advance
        -- but decide none of the windows they complete (a warm-up: the next windows are decided as they would
        have been had every sample been pushed)."""
        self._advance(_emg_chunk(chunk, self.model.n_channels_), decide=False)


class SessionAdaptingStream:
    """Live recognition of a new session that first adapts to it: the first ``adapt_samples`` samples of the
    stream (unlabelled) adapt a copy of the model (:meth:`EmgGestureClassifier.adapt_session`: channel alignment,
    re-centring, EM on the class means -- what ``emg predict --adapt`` does with a file), and no window is decided
    until they are in; then the adapted model decides every window that ends after them (its high-pass filter has
    run over the adaptation samples, so those windows are decided exactly as offline on the whole recording).

    Parameters
    ----------
    model : EmgGestureClassifier
        Fitted with ``recenter`` (model version 3); not changed (a copy is adapted).
    adapt_samples : int
        Samples to adapt on, at least one window (``model.window_``).
    align : bool
        Estimate the armband's rotation (:meth:`EmgGestureClassifier.align_channels`) first.
    source : str
        Names the stream in errors and warnings.

    Attributes
    ----------
    model : EmgGestureClassifier
        The copy: adapted once :attr:`adapted` is true.
    adapted : bool
    adapt_windows : int
        Windows the adaptation used (0 until :attr:`adapted`).
    """

    def __init__(self, model: EmgGestureClassifier, adapt_samples: int, align: bool = True,
                 source: str = "EMG stream") -> None:
        check_is_fitted(model, "pipeline_")
        if not model.recenter:
            raise InputError("adapting to a session needs a model trained with re-centring (model version 3); "
                             "retrain it")
        n = adapt_samples
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < model.window_:
            raise InputError(f"adapt_samples must be a whole number of samples >= one window ({model.window_}), "
                             f"got {n!r}")
        self.model = copy.deepcopy(model)
        self.adapt_samples = int(n)
        self.align = align
        self.source = source
        self.adapted = False
        self.adapt_windows = 0
        self._chunks: list[np.ndarray] = []
        self._held = 0
        self._stream: EmgWindowStream | None = None

    @property
    def samples_seen(self) -> int:
        """Samples accepted so far, the adaptation samples included."""
        return self._held if self._stream is None else self._stream.samples_seen

    @property
    def samples_to_adapt(self) -> int:
        """Samples still needed before decisions begin (0 once adapted)."""
        return self.adapt_samples - self._held if self._stream is None else 0

    def push(self, chunk: np.ndarray) -> list[tuple[int, int, float]]:
        """Add samples (n, n_channels); returns ``(start, predicted, score)`` for each window completed after the
        adaptation (none before; ``start`` counts from the stream's first sample).

        Raises
        ------
        InputError
            Wrong shape or NaN/inf samples (the chunk is rejected and the state unchanged).
        """
        if self._stream is not None:
            return self._stream.push(chunk)
        x = _emg_chunk(chunk, self.model.n_channels_)
        need = self.samples_to_adapt
        self._chunks.append(x[:need])
        self._held += min(len(x), need)
        if self._held < self.adapt_samples:
            return []
        self._adapt()
        return self._stream.push(x[need:]) if len(x) > need else []

    def _adapt(self) -> None:
        m = self.model
        data = np.concatenate(self._chunks)
        rec = EmgRecording(data, m.rate_hz_, tuple(m.channel_names_), self.source)
        m.adapt_session([rec], align=self.align)
        stream = EmgWindowStream(m)
        stream.skip(data)
        self._stream, self._chunks = stream, []
        self.adapt_windows = (len(data) - m.window_) // m.step_ + 1
        self.adapted = True
