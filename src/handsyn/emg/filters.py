"""Butterworth filters for EMG in second-order sections, with the sampling rate and cut-offs checked first.

Offline signals are filtered forward and backward (zero phase, :func:`scipy.signal.sosfiltfilt`); live chunks
go through :class:`CausalFilter`, which carries the filter state from one chunk to the next
(:func:`scipy.signal.sosfilt` with ``zi``), so a stream filtered in chunks equals the same stream filtered at once.
"""
from __future__ import annotations

import numpy as np
from scipy import signal

from handsyn.errors import InputError, excerpt, finite_float

__all__ = ["butter_sos", "check_cutoff", "check_order", "CausalFilter", "zero_phase", "MAX_ORDER",
           "MIN_RELATIVE_CUTOFF"]

#: Highest Butterworth order accepted. EMG envelopes use 2-8 (Kim et al.: 4); the forward-backward pass already
#: doubles the order, a higher one only sharpens the cut-off a little while the filtering time grows with it.
MAX_ORDER = 12
#: Lowest cut-off as a fraction of the Nyquist frequency (the paper's 1 Hz at 1000 Hz is 2e-3): below about 1e-9
#: the design's poles round onto the unit circle and the filter's initial state cannot be solved.
MIN_RELATIVE_CUTOFF = 1e-6


def _real(value: object) -> float | None:
    """``value`` as a finite float when it is one real number (a NumPy scalar included), else None."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        return None
    return finite_float(value if isinstance(value, int) else float(value))


def check_cutoff(cutoff_hz: float, rate_hz: float, what: str, source: str = "EMG") -> None:
    """Raise :class:`InputError` unless ``0 < cutoff_hz < rate_hz / 2`` (both finite).

    ``what`` names the filter (``"high-pass"``), ``source`` the file or stream, for the message.
    """
    rate, cut = _real(rate_hz), _real(cutoff_hz)   # a model file may hold anything: a list, a string, []
    if rate is None or not rate > 0:
        raise InputError(f"{source}: sampling rate must be a positive number of Hz, got {excerpt(rate_hz)}")
    if cut is None:
        raise InputError(f"{source}: {what} cut-off must be a positive number of Hz, got {excerpt(cutoff_hz)}")
    rate_hz, cutoff_hz = rate, cut
    nyq = rate_hz / 2.0
    if not (np.isfinite(cutoff_hz) and 0 < cutoff_hz < nyq):
        raise InputError(f"{source}: {what} cut-off {cutoff_hz:g} Hz is not below the Nyquist frequency "
                         f"{nyq:g} Hz of a {rate_hz:g} Hz signal (must be 0 < cut-off < rate/2); lower the "
                         f"cut-off or check the sampling rate"
                         if np.isfinite(cutoff_hz) and cutoff_hz > 0 else
                         f"{source}: {what} cut-off must be a positive number of Hz, got {cutoff_hz}")
    if cutoff_hz < MIN_RELATIVE_CUTOFF * nyq:
        raise InputError(f"{source}: {what} cut-off {cutoff_hz:g} Hz is below {MIN_RELATIVE_CUTOFF:g} of the Nyquist "
                         f"frequency {nyq:g} Hz of a {rate_hz:g} Hz signal: no Butterworth filter can be designed "
                         f"reliably that narrow; raise the cut-off or check the sampling rate")


def check_order(order: object) -> int:
    """``order`` as an int; :class:`InputError` unless it is an integer from 1 to :data:`MAX_ORDER`."""
    if isinstance(order, bool) or not isinstance(order, (int, float, np.integer, np.floating)) \
            or not np.isfinite(order) or int(order) != order or not 1 <= order <= MAX_ORDER:
        raise InputError(f"filter order must be an integer from 1 to {MAX_ORDER}, got {order!r} (EMG envelopes use "
                         f"2-8; the paper's is 4)")
    return int(order)


def butter_sos(order: int, cutoff_hz: float, rate_hz: float, btype: str, source: str = "EMG") -> np.ndarray:
    """A Butterworth filter as second-order sections, shape (n_sections, 6), after :func:`check_cutoff`.

    Parameters
    ----------
    order : int
        Filter order (4 in Kim et al.).
    cutoff_hz : float
        -3 dB frequency, Hz.
    rate_hz : float
        Sampling rate, Hz.
    btype : {"highpass", "lowpass"}
    """
    order = check_order(order)
    check_cutoff(cutoff_hz, rate_hz, btype.replace("pass", "-pass"), source)
    return signal.butter(order, cutoff_hz, btype=btype, fs=rate_hz, output="sos")


def zero_phase(sos: np.ndarray, x: np.ndarray, source: str = "EMG") -> np.ndarray:
    """Filter ``x`` (n_samples, n_channels) forward and backward along axis 0 (no delay).

    Raises
    ------
    InputError
        The signal is too short for the filter's edge padding.
    """
    padlen = 3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum()))
    if x.shape[0] <= padlen:
        raise InputError(f"{source}: {x.shape[0]} samples are too few to filter (need more than {padlen})")
    return signal.sosfiltfilt(sos, x, axis=0)


class CausalFilter:
    """A causal SOS filter over a multi-channel stream, keeping its state between chunks.

    The state starts at the steady state of the first sample (no start-up transient from a DC offset).

    Parameters
    ----------
    sos : ndarray (n_sections, 6)
    n_channels : int
    """

    def __init__(self, sos: np.ndarray, n_channels: int) -> None:
        self.sos = np.asarray(sos, dtype=float)
        self.n_channels = int(n_channels)
        self._zi_unit = signal.sosfilt_zi(self.sos)            # (n_sections, 2)
        self.zi: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the state; the next chunk starts a new stream."""
        self.zi = None

    def __call__(self, chunk: np.ndarray) -> np.ndarray:
        """Filter one chunk (n_samples, n_channels); returns the same shape."""
        x = np.asarray(chunk, dtype=float)
        if x.ndim != 2 or x.shape[1] != self.n_channels:
            raise InputError(f"chunk must have shape (n_samples, {self.n_channels}), got {x.shape}")
        if x.shape[0] == 0:
            return x.copy()
        if self.zi is None:
            self.zi = self._zi_unit[:, :, None] * x[0][None, None, :]   # (n_sections, 2, n_channels)
        y, self.zi = signal.sosfilt(self.sos, x, axis=0, zi=self.zi)
        return y
