"""The EMG linear envelope of Kim et al. (paper 003, §3.1) and the rest-based threshold that turns it into V(t).

Linear envelope: a 4th-order Butterworth high-pass at 30 Hz (removes motion artefact and the DC offset),
full-wave rectification, a 4th-order Butterworth low-pass at 1 Hz. Offline it is applied forward and backward
(zero phase, so the envelope is not delayed; the magnitude response is squared, -6 dB at each cut-off); live, causally
with the filter state carried between chunks (:class:`LiveEnvelope`).

Cut-offs must lie below the Nyquist frequency (rate / 2). The paper's 30 Hz / 1 Hz suit both armbands here: the
3DC at 1000 Hz (Nyquist 500 Hz) and the Myo at about 200 Hz (Nyquist 100 Hz, so the Myo's envelope covers
30-100 Hz of EMG). A rate at or below 60 Hz cannot take the 30 Hz high-pass and is refused with an error.

Threshold (the paper sets it "experimentally" so that movement noise is ignored): :class:`RestThreshold` learns
it from a rest recording of the same person as the rest envelope's mean + ``k`` standard deviations per channel
(k = 3 by default). The activation is ``V(t) = max(envelope - threshold, 0)``, optionally divided by the
envelope of a maximal contraction, and combined over channels (mean) into one number per sample.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from handsyn.emg.filters import CausalFilter, butter_sos, check_order, zero_phase
from handsyn.emg.readers import EMG_MAX_ABS, EmgRecording
from handsyn.errors import InputError
from handsyn.estimators import ShapedInputMixin

__all__ = ["EnvelopeSpec", "PAPER_ENVELOPE", "linear_envelope", "LiveEnvelope", "RestThreshold", "as_samples"]


@dataclass(frozen=True)
class EnvelopeSpec:
    """Linear-envelope parameters.

    Attributes
    ----------
    highpass_hz : float
        High-pass cut-off before rectification, Hz (30 in the paper).
    lowpass_hz : float
        Low-pass cut-off after rectification, Hz (1 in the paper).
    order : int
        Butterworth order of both filters (4 in the paper).
    """

    highpass_hz: float = 30.0
    lowpass_hz: float = 1.0
    order: int = 4

    def __post_init__(self) -> None:
        # checked here, before any file is read; the cut-offs against Nyquist once the rate is known (design)
        check_order(self.order)
        for what, hz in (("high-pass", self.highpass_hz), ("low-pass", self.lowpass_hz)):
            if isinstance(hz, bool) or not isinstance(hz, (int, float, np.integer, np.floating)) \
                    or not (np.isfinite(hz) and hz > 0):
                raise InputError(f"{what} cut-off must be a positive number of Hz, got {hz!r}")

    def design(self, rate_hz: float, source: str = "EMG") -> tuple[np.ndarray, np.ndarray]:
        """(high-pass SOS, low-pass SOS) for ``rate_hz``; raises :class:`InputError` if a cut-off breaks Nyquist."""
        return (butter_sos(self.order, self.highpass_hz, rate_hz, "highpass", source),
                butter_sos(self.order, self.lowpass_hz, rate_hz, "lowpass", source))


PAPER_ENVELOPE = EnvelopeSpec()


def as_samples(x: np.ndarray | EmgRecording, source: str = "EMG") -> tuple[np.ndarray, str]:
    """Samples (n_samples, n_channels) float of an array or recording, checked finite; and the source name."""
    if isinstance(x, EmgRecording):
        source = x.source
        x = x.data
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[1] == 0:
        raise InputError(f"{source}: EMG samples must have shape (n_samples, n_channels), got {a.shape}")
    bad = ~(np.abs(a) <= EMG_MAX_ABS)   # NaN too
    if bad.any():
        r, c = np.argwhere(bad)[0]
        what = "non-finite" if not np.isfinite(a[r, c]) else f"out-of-range (beyond ±{EMG_MAX_ABS:.0f} ADC counts)"
        raise InputError(f"{source}: {what} EMG value at sample {r}, channel {c} ({a[r, c]:g})")
    return a, source


def linear_envelope(x: np.ndarray | EmgRecording, rate_hz: float | None = None,
                    spec: EnvelopeSpec = PAPER_ENVELOPE, source: str = "EMG") -> np.ndarray:
    """Zero-phase linear envelope of every channel.

    Parameters
    ----------
    x : ndarray (n_samples, n_channels) or EmgRecording
        Raw EMG in any units.
    rate_hz : float, optional
        Sampling rate, Hz (taken from the recording when ``x`` is one).
    spec : EnvelopeSpec

    Returns
    -------
    ndarray (n_samples, n_channels)
        Envelope in the input's units, >= 0.

    Raises
    ------
    InputError
        A cut-off at or above Nyquist, too few samples, NaN/inf samples.
    """
    if isinstance(x, EmgRecording):
        rate_hz = x.rate_hz if rate_hz is None else rate_hz
    if rate_hz is None:
        raise InputError(f"{source}: the sampling rate is needed for the envelope")
    a, source = as_samples(x, source)
    hp, lp = spec.design(rate_hz, source)
    env = zero_phase(lp, np.abs(zero_phase(hp, a, source)), source)
    if not np.isfinite(env).all():   # cannot happen for bounded samples and orders; never write empty cells
        raise InputError(f"{source}: the envelope filters became unstable (non-finite output); lower --order")
    return np.maximum(env, 0.0)


class LiveEnvelope:
    """Causal linear envelope over a stream of chunks (same filters as :func:`linear_envelope`, one pass).

    Parameters
    ----------
    rate_hz : float
    n_channels : int
    spec : EnvelopeSpec
    """

    def __init__(self, rate_hz: float, n_channels: int, spec: EnvelopeSpec = PAPER_ENVELOPE,
                 source: str = "EMG stream") -> None:
        hp, lp = spec.design(rate_hz, source)
        self.rate_hz = float(rate_hz)
        self.n_channels = int(n_channels)
        self._hp = CausalFilter(hp, n_channels)
        self._lp = CausalFilter(lp, n_channels)
        self._started = False

    def reset(self) -> None:
        self._hp.reset()
        self._lp.reset()
        self._started = False

    def __call__(self, chunk: np.ndarray) -> np.ndarray:
        """Envelope (n_samples, n_channels) of one chunk of raw samples."""
        x = np.asarray(chunk, dtype=float)
        r = np.abs(self._hp(x))
        if not self._started and len(r):
            # start the low-pass from zero activity, not from the first rectified sample
            self._lp.zi = np.zeros((len(self._lp.sos), 2, self.n_channels))
            self._started = True
        return np.maximum(self._lp(r), 0.0)


class RestThreshold(ShapedInputMixin, BaseEstimator):
    """Per-channel envelope threshold from rest, and the activation V(t) above it.

    Parameters
    ----------
    k : float
        Threshold = rest mean + ``k`` * rest standard deviation of each channel's envelope.
    combine : {"mean", "max", "none"}
        How channels become V(t): their mean, their maximum, or kept per channel.

    Attributes
    ----------
    threshold_ : ndarray (n_channels,)
        Envelope units.
    scale_ : ndarray (n_channels,)
        Envelope above threshold that counts as V = 1 (from :meth:`set_maximum`; 1 until set, so V is in the
        envelope's units); inf for a channel left out.
    """

    _input_name = "rest envelope must have shape (n_samples >= 2, n_channels) and finite values"

    def __init__(self, k: float = 3.0, combine: str = "mean") -> None:
        self.k = k
        self.combine = combine

    def fit(self, rest_envelope: np.ndarray, y: None = None) -> RestThreshold:
        """Learn the threshold from the envelope (n_samples, n_channels) of a rest recording."""
        e = self._validate_shaped(rest_envelope, dtype=np.float64, ensure_min_samples=2)
        if self.combine not in ("mean", "max", "none"):
            raise InputError(f"combine must be 'mean', 'max' or 'none', got {self.combine!r}")
        if isinstance(self.k, bool) or not isinstance(self.k, (int, float, np.integer, np.floating)) \
                or not (np.isfinite(self.k) and self.k >= 0):
            raise InputError(f"threshold k (rest mean + k standard deviations) must be a finite number >= 0, "
                             f"got {self.k!r}")
        self.threshold_ = e.mean(axis=0) + float(self.k) * e.std(axis=0)
        self.scale_ = np.ones(e.shape[1])
        return self

    def set_maximum(self, max_envelope: np.ndarray) -> RestThreshold:
        """Scale V so that the envelope (n_samples, n_channels) of a strong contraction reaches 1 on each channel
        (at its 95th percentile). Channels that do not rise above their threshold in it are left out of V.

        Raises
        ------
        InputError
            Wrong channel count, or no channel rises above its rest threshold.
        """
        check_is_fitted(self, "threshold_")
        e = np.asarray(max_envelope, dtype=float)
        if e.ndim != 2 or e.shape[1] != self.n_features_in_:
            raise InputError(f"the contraction envelope must have shape (n_samples, {self.n_features_in_}), "
                             f"got {e.shape}")
        top = np.percentile(e, 95, axis=0) - self.threshold_
        if not np.any(top > 0):
            raise InputError("the contraction never rises above the rest threshold on any channel; is it a rest "
                             "recording?")
        self.scale_ = np.where(top > 0, top, np.inf)
        return self

    def activation(self, envelope: np.ndarray) -> np.ndarray:
        """V(t): (n_samples,) for ``combine`` mean/max, else (n_samples, n_channels); >= 0."""
        check_is_fitted(self, "threshold_")
        e = np.asarray(envelope, dtype=float)
        if e.ndim != 2 or e.shape[1] != self.n_features_in_:
            raise InputError(f"envelope must have shape (n_samples, {self.n_features_in_}), got {e.shape}")
        v = np.maximum(e - self.threshold_, 0.0) / self.scale_
        if self.combine == "mean":
            return v[:, np.isfinite(self.scale_)].mean(axis=1)
        if self.combine == "max":
            return v.max(axis=1)
        return v
