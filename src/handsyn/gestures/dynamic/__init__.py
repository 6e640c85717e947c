"""Dynamic gestures and the collaborative-assembly command loop (thesis of Ch. 3.2, 4, 5 in docs/dynamic.md).

Features F1-F5 (:mod:`.features`), the thesis HMM pipeline (:mod:`.quantize`, :mod:`.hmm`, :mod:`.hmm_classifier`),
a temporal-descriptor alternative (:mod:`.temporal`, its shrinkage LDA :mod:`.lda`), normalised trajectory paths and their classifier (:mod:`.trajectory_path`, :mod:`.trajectory_classifier`), a compact temporal network
(:mod:`.motion_net`, NumPy inference and training in :mod:`.motion_net_numpy`; PyTorch optional in :mod:`.motion_net_train`),
the complete saved model (:mod:`.dynamic_model`) and its open-set rejection (:mod:`.openset`), the start/stop SVM
(:mod:`.startstop`), the start/stop state machine (:mod:`.state_machine`; the threads that run it live in
:mod:`handsyn.runtime.command_loop`) and evaluation tools
(:mod:`.evaluation`).
"""
from handsyn.gestures.dynamic.decision import DEFAULT_MARGIN, GARBAGE, apply_margin, certainty_from_loglik
from handsyn.gestures.dynamic.evaluation import CVResult, cross_validate, margin_tradeoff, plot_tradeoff
from handsyn.gestures.dynamic.features import (F_NAMES, joint_features, sequence_features, static_features,
                                               trajectory_features)
from handsyn.gestures.dynamic.hmm import DiscreteHMM, HMMBank, HmmlearnHMM, forward_loglik, forward_loglik_bank
from handsyn.gestures.dynamic.hmm_classifier import HMMGestureClassifier
from handsyn.gestures.dynamic.lda import shrinkage_lda
from handsyn.gestures.dynamic.motion_net import MotionNetClassifier, NetEnsembleClassifier, pose_features
from handsyn.gestures.dynamic.dynamic_model import METHODS, DynamicGestureModel, load_dynamic_model
from handsyn.gestures.dynamic.openset import NoveltyScorer, calibrate_distance_energy, calibrate_threshold
from handsyn.gestures.dynamic.person_calibration import calibrate_to_person
from handsyn.gestures.dynamic.quantize import GestureDictionary, compress, histogram_filter, kmeans_silhouette
from handsyn.gestures.dynamic.sequences import SequenceSet, load_sequences, sequences_from_table
from handsyn.gestures.dynamic.startstop import StartStopSVM
from handsyn.gestures.dynamic.state_machine import (DETECTED, GARBAGE_EVENT, START, STOP, TASKS, CircularBuffer,
                                                    Event, GestureStateMachine, LoopStats, StreamFrame)
from handsyn.gestures.dynamic.temporal import TemporalFeatureClassifier, descriptor_length, temporal_descriptor
from handsyn.gestures.dynamic.trajectory_classifier import TrajectoryPathClassifier
from handsyn.gestures.dynamic.trajectory_path import normalize_path, resample_arclength, trim_idle
from handsyn.gestures.evaluation import plot_confusion

__all__ = [
    "DEFAULT_MARGIN", "GARBAGE", "apply_margin", "certainty_from_loglik",
    "CVResult", "cross_validate", "margin_tradeoff", "plot_confusion",
    "plot_tradeoff",
    "F_NAMES", "joint_features", "sequence_features", "static_features", "trajectory_features",
    "DiscreteHMM", "HMMBank", "HmmlearnHMM", "forward_loglik", "forward_loglik_bank",
    "HMMGestureClassifier", "shrinkage_lda",
    "METHODS", "DynamicGestureModel", "load_dynamic_model", "NoveltyScorer", "calibrate_threshold",
    "calibrate_distance_energy", "calibrate_to_person",
    "MotionNetClassifier", "NetEnsembleClassifier", "pose_features",
    "GestureDictionary", "compress", "histogram_filter", "kmeans_silhouette",
    "SequenceSet", "load_sequences", "sequences_from_table",
    "StartStopSVM",
    "TASKS", "START", "STOP", "DETECTED", "GARBAGE_EVENT", "CircularBuffer", "Event", "GestureStateMachine",
    "LoopStats", "StreamFrame",
    "TemporalFeatureClassifier", "descriptor_length", "temporal_descriptor",
    "TrajectoryPathClassifier", "normalize_path", "resample_arclength", "trim_idle",
]
