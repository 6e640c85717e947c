"""Surface EMG, all of it: file readers, the live LSL source, filters, the linear envelope and rest threshold of
Kim et al. (V(t)), channel checks, windowed features, the gesture recogniser and grasp control on a robot's
synergies. See ``docs/emg.md``.

One package, modules at the rank of what they need (``tests/test_import_flow.py``, ``LAYERS``):

=================== ===== =========================================================================================
module              rank  holds
=================== ===== =========================================================================================
``readers``         2     :class:`EmgRecording` and the 3DC / Myo file readers (a capture-rank reader)
``live``            2     :class:`LslEmgSource` (live inlet), :class:`LslEmgOutlet`, :func:`replay_recording`
``filters``         3     Butterworth SOS filters, zero-phase offline and causal with state live
``envelope``        3     :func:`linear_envelope`, :class:`LiveEnvelope`, :class:`RestThreshold` (V(t))
``quality``         3     flat / saturated channel checks
``features``        3     sliding windows and time-domain features
``labelling``       3     the reaction delay to cue labels (:func:`estimate_label_delay`) and delayed window labels
``recognizer``      4     :class:`EmgGestureClassifier`, :class:`EmgWindowStream`, :class:`SessionAdaptingStream`
                          (live, adapting to a new session first) (a gestures-rank recogniser)
``grasp``           5     :func:`grasp_coefficients` (Eq. 9), :class:`EmgGraspController` (Eq. 10 + safety filter),
                          :class:`EmgCalibration` (rest + MVC, stored), :class:`GripSupervisor` (stale streams)
=================== ===== =========================================================================================

The names below load on first use (:func:`handsyn.lazy.lazy_exports`): ``import handsyn.emg`` loads nothing else,
``from handsyn.emg import linear_envelope`` loads the signal modules only, and the grasp controller's robot code
(and MuJoCo behind it) loads when :class:`EmgGraspController` is first asked for.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from handsyn.lazy import lazy_exports

if TYPE_CHECKING:  # the same names as _EXPORTS (tests/test_import_flow.py checks that they agree)
    from handsyn.emg.envelope import PAPER_ENVELOPE, EnvelopeSpec, LiveEnvelope, RestThreshold, linear_envelope
    from handsyn.emg.features import FEATURE_SETS, feature_names, sliding_windows, td_features, window_starts
    from handsyn.emg.filters import CausalFilter, butter_sos, check_cutoff, zero_phase
    from handsyn.emg.labelling import estimate_label_delay, window_labels
    from handsyn.emg.grasp import (CALIBRATION_ENV, GRASP_POSTURES, EmgCalibration, EmgGraspController,
                                   GripSupervisor, StalePolicy, default_calibration_path, grasp_coefficients,
                                   self_normalised_threshold)
    from handsyn.emg.live import (EmgChunk, LslEmgOutlet, LslEmgSource, LslStreamNotFoundError, LslUnavailableError,
                                  replay_recording)
    from handsyn.emg.quality import ChannelQuality, EmgQualityWarning, channel_quality, check_channels
    from handsyn.emg.readers import (EMG_FORMATS, EmgFileInfo, EmgRecording, list_emg_files, read_3dc_file,
                                     read_emg_file, read_myo_file)
    from handsyn.emg.recognizer import (EMG_MODELS, EmgGestureClassifier, EmgWindowStream, SessionAdaptingStream,
                                        make_emg_model)

# public name -> the submodule that defines it, in __all__ order (readers -> live -> signal -> recogniser -> grasp)
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(("EMG_FORMATS", "EmgRecording", "EmgFileInfo", "read_emg_file", "read_3dc_file",
                     "read_myo_file", "list_emg_files"), "readers"),
    **dict.fromkeys(("EmgChunk", "LslEmgSource", "LslEmgOutlet", "replay_recording", "LslUnavailableError",
                     "LslStreamNotFoundError"), "live"),
    **dict.fromkeys(("CausalFilter", "butter_sos", "check_cutoff", "zero_phase"), "filters"),
    **dict.fromkeys(("EnvelopeSpec", "PAPER_ENVELOPE", "linear_envelope", "LiveEnvelope", "RestThreshold"),
                    "envelope"),
    **dict.fromkeys(("ChannelQuality", "EmgQualityWarning", "channel_quality", "check_channels"), "quality"),
    **dict.fromkeys(("FEATURE_SETS", "feature_names", "sliding_windows", "td_features", "window_starts"),
                    "features"),
    **dict.fromkeys(("estimate_label_delay", "window_labels"), "labelling"),
    **dict.fromkeys(("EmgGestureClassifier", "EmgWindowStream", "SessionAdaptingStream", "EMG_MODELS",
                     "make_emg_model"), "recognizer"),
    **dict.fromkeys(("EmgGraspController", "GRASP_POSTURES", "grasp_coefficients", "EmgCalibration",
                     "CALIBRATION_ENV", "default_calibration_path", "self_normalised_threshold", "StalePolicy",
                     "GripSupervisor"), "grasp"),
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
