"""The person's reaction delay to a cue, measured from the EMG itself, and window labels that follow it.

In cue-paced recordings (the Myo files: a per-sample label that switches between rest and the gesture every 5 s)
the label is the *cue*: the muscles follow it a few hundred ms later (reaction time, then the contraction's rise).
A window labelled by its last sample is then wrong for the first few hundred ms of every hold and of every rest.
:func:`estimate_label_delay` measures that lag on labelled training recordings: the lag that maximises the
correlation between "the cue says active" (label != rest) and the smoothed log power of the high-pass filtered
EMG (summed over channels), over lags 0 .. ``max_ms``. :func:`window_labels` then labels each window by the cue
``delay`` before its last sample and marks the windows that straddle a (delayed) change. The delay is a property of
the person and the protocol, so it is chosen on training sessions only and stored in the model.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from handsyn.emg.filters import CausalFilter, butter_sos
from handsyn.emg.readers import EmgRecording
from handsyn.errors import InputError

__all__ = ["MAX_LABEL_DELAY_MS", "activity_trace", "estimate_label_delay", "window_labels"]

#: Longest reaction delay searched (and accepted in a model file), ms: reaction times to a visual cue are 0.2-0.8 s.
MAX_LABEL_DELAY_MS = 1500.0
_SMOOTH_MS = 100.0   # centred moving average of the log power (offline: the delay is measured on whole files)


def activity_trace(rec: EmgRecording, highpass_hz: float = 20.0) -> np.ndarray:
    """Smoothed log power of the causally high-pass filtered EMG, summed over channels, (n_samples,)."""
    x = CausalFilter(butter_sos(4, highpass_hz, rec.rate_hz, "highpass", rec.source), rec.n_channels)(rec.data)
    p = np.log((x ** 2).sum(axis=1) + 1.0)
    k = max(int(round(_SMOOTH_MS * rec.rate_hz / 1000.0)) | 1, 1)
    return np.convolve(p, np.ones(k) / k, mode="same")


def estimate_label_delay(recordings: Sequence[EmgRecording], highpass_hz: float = 20.0, rest_label: int = 0,
                         max_ms: float = 1000.0) -> float:
    """The lag (ms) by which the EMG follows its per-sample cue labels, pooled over ``recordings``.

    Parameters
    ----------
    recordings : sequence of EmgRecording
        Recordings with ``sample_labels`` (one rate); those whose labels never leave ``rest_label`` or never
        return to it carry no timing and are skipped.
    highpass_hz : float
        High-pass cut-off of the activity trace, Hz.
    rest_label : int
        The label of rest.
    max_ms : float
        Largest lag searched, ms (at most :data:`MAX_LABEL_DELAY_MS`).

    Returns
    -------
    float
        The lag in ``[0, max_ms]`` maximising the summed correlation between ``label != rest_label`` and
        :func:`activity_trace`, in ms (a whole number of samples); 0.0 when no recording has a cue change.
    """
    if not 0 <= max_ms <= MAX_LABEL_DELAY_MS:
        raise InputError(f"max_ms must be in [0, {MAX_LABEL_DELAY_MS:g}] ms, got {max_ms!r}")
    recs = [r for r in recordings if r.sample_labels is not None]
    if not recs:
        return 0.0
    rate = recs[0].rate_hz
    lags = np.arange(0, int(max_ms * rate / 1000.0) + 1)
    total = np.zeros(len(lags))
    used = 0
    for rec in recs:
        if rec.rate_hz != rate:
            raise InputError(f"{rec.source}: sampled at {rec.rate_hz:g} Hz, the others at {rate:g} Hz")
        cue = (np.asarray(rec.sample_labels) != rest_label).astype(float)
        if cue.min() == cue.max() or len(cue) <= 2 * lags[-1] + 2:
            continue
        p = activity_trace(rec, highpass_hz)
        for j, lag in enumerate(lags):
            a, b = cue[: len(cue) - lag], p[lag:]
            sa, sb = a.std(), b.std()
            if sa > 0 and sb > 0:
                total[j] += float(((a - a.mean()) * (b - b.mean())).mean() / (sa * sb))
        used += 1
    if not used:
        return 0.0
    return float(lags[int(np.argmax(total))] * 1000.0 / rate)


def window_labels(sample_labels: np.ndarray, starts: np.ndarray, window: int,
                  delay: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Labels of windows from per-sample cue labels, the cue followed ``delay`` samples late.

    Parameters
    ----------
    sample_labels : ndarray of int (n_samples,)
    starts : ndarray of int (n_windows,)
        First sample of each window.
    window : int
        Window length, samples.
    delay : int
        Reaction delay, samples (>= 0).

    Returns
    -------
    labels : ndarray of int (n_windows,)
        The cue at ``last sample - delay`` (the first sample's label before the recording starts).
    steady : ndarray of bool (n_windows,)
        True where the delayed cue is the same at the window's first and last sample (no change inside).
    """
    lab = np.asarray(sample_labels)
    end = np.asarray(starts) + window - 1 - int(delay)
    at_end = lab[np.clip(end, 0, len(lab) - 1)]
    at_start = lab[np.clip(end - window + 1, 0, len(lab) - 1)]
    return at_end.astype(int), at_start == at_end
