"""EMG signal processing: Butterworth filters, the linear envelope and rest threshold of Kim et al. (V(t)),
channel checks and windowed time-domain features.

Stage: after :mod:`handsyn.capture` (which reads EMG files and live LSL streams), before
:mod:`handsyn.gestures` (the EMG gesture recogniser) and :mod:`handsyn.robots` (grasp force, Eq. 9-10).
See ``docs/emg.md``.
"""
from handsyn.emg.envelope import PAPER_ENVELOPE, EnvelopeSpec, LiveEnvelope, RestThreshold, linear_envelope
from handsyn.emg.features import FEATURE_SETS, feature_names, sliding_windows, td_features, window_starts
from handsyn.emg.filters import CausalFilter, butter_sos, check_cutoff, zero_phase
from handsyn.emg.quality import ChannelQuality, EmgQualityWarning, channel_quality, check_channels

__all__ = [
    "EnvelopeSpec", "PAPER_ENVELOPE", "linear_envelope", "LiveEnvelope", "RestThreshold",
    "FEATURE_SETS", "feature_names", "sliding_windows", "td_features", "window_starts",
    "CausalFilter", "butter_sos", "check_cutoff", "zero_phase",
    "ChannelQuality", "EmgQualityWarning", "channel_quality", "check_channels",
]
