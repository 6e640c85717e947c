"""Checks of EMG channels before they are used: flat (disconnected electrode) and saturated (clipping) channels.

A flat or saturated channel still leaves the other channels usable, so :func:`check_channels` warns (naming
the file and the channels) and returns the report; a recording in which every channel is flat is an error.
"""
from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass

import numpy as np

from handsyn.emg.readers import EmgRecording
from handsyn.errors import InputError

__all__ = ["ChannelQuality", "channel_quality", "check_channels", "EmgQualityWarning"]

log = logging.getLogger(__name__)

#: a channel whose standard deviation is below this many file units is flat
FLAT_STD = 1e-6
#: a channel with more than this fraction of its samples stuck at its extreme values (or the ADC's) is saturated
SATURATED_FRACTION = 0.01
# without a known ADC range, only channels with at least this many distinct values are checked for plateaus
_MIN_LEVELS = 32


class EmgQualityWarning(UserWarning):
    """An EMG channel is flat or saturated; the other channels are still used."""


@dataclass(frozen=True)
class ChannelQuality:
    """What :func:`channel_quality` found.

    Attributes
    ----------
    flat : tuple of int
        Channel indices (0-based) whose signal does not vary.
    saturated : tuple of int
        Channel indices with more than :data:`SATURATED_FRACTION` of samples at the clipping level.
    saturated_fraction : ndarray (n_channels,)
        Fraction of samples at the clipping level, per channel.
    """

    flat: tuple[int, ...]
    saturated: tuple[int, ...]
    saturated_fraction: np.ndarray

    @property
    def ok(self) -> bool:
        return not self.flat and not self.saturated


def channel_quality(x: np.ndarray | EmgRecording, full_scale: tuple[float, float] | None = None) -> ChannelQuality:
    """Find flat and saturated channels of ``x`` (n_samples, n_channels).

    Saturation counts samples equal to the ADC limits ``full_scale`` when known (Myo: -128, 127); otherwise
    samples equal to the channel's own minimum or maximum, which is a plateau only when the signal clips (a
    healthy EMG channel reaches its extremes once or twice); channels with fewer than 32 distinct values (quiet
    integer signals) are not judged that way.
    """
    if isinstance(x, EmgRecording):
        full_scale = x.full_scale if full_scale is None else full_scale
        x = x.data
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or len(a) == 0:
        raise InputError(f"EMG samples must have shape (n_samples > 0, n_channels), got {a.shape}")
    flat = tuple(int(i) for i in np.flatnonzero(a.std(axis=0) < FLAT_STD))
    if full_scale is not None:
        lo, hi = full_scale
        at_limit = (a <= lo) | (a >= hi)
    else:
        at_limit = (a == a.min(axis=0)) | (a == a.max(axis=0))
        # a quiet integer channel takes few distinct values and meets its extremes often without clipping
        levels = np.array([np.unique(a[:, j]).size for j in range(a.shape[1])])
        at_limit[:, levels < _MIN_LEVELS] = False
    frac = at_limit.mean(axis=0)
    frac[list(flat)] = 0.0
    saturated = tuple(int(i) for i in np.flatnonzero(frac > SATURATED_FRACTION))
    return ChannelQuality(flat=flat, saturated=saturated, saturated_fraction=frac)


def check_channels(rec: EmgRecording, names: tuple[str, ...] | None = None) -> ChannelQuality:
    """:func:`channel_quality` of a recording, warning (:class:`EmgQualityWarning`) about bad channels.

    Raises
    ------
    InputError
        Every channel is flat: there is no EMG in the file.
    """
    q = channel_quality(rec)
    names = names or rec.channel_names
    if len(q.flat) == rec.n_channels:
        raise InputError(f"{rec.source}: every EMG channel is flat (constant); is the armband connected?")
    if q.flat:
        warnings.warn(f"{rec.source}: flat channel(s) {', '.join(names[i] for i in q.flat)} (constant signal; "
                      f"a disconnected electrode?); the other channels are still used", EmgQualityWarning,
                      stacklevel=2)
    if q.saturated:
        pct = ", ".join(f"{names[i]} {100 * q.saturated_fraction[i]:.1f} %" for i in q.saturated)
        warnings.warn(f"{rec.source}: saturated channel(s) {pct} of samples at the clipping level; amplitude "
                      f"features of those channels are underestimated", EmgQualityWarning, stacklevel=2)
    return q
