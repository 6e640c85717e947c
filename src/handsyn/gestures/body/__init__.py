"""Upper-body gestures: fused hand + body features, LMNN metric learning, the energy-based classifier, whole
skeleton-sequence recognition, live streams and the recognised-gesture record (docs/body.md)."""
from handsyn.gestures.body.energy import DISTANCES, EnergyClassifier, metric_knn
from handsyn.gestures.body.features import (DESCRIPTIVE_JOINTS, REFERENCE_JOINT, FusedFeatures, body_posture,
                                            fuse_inputs, hand_posture, hand_posture_by_frame, key_frames,
                                            valid_frames)
from handsyn.gestures.body.live import BodyStreamRecognizer, DecisionGate, RecognisedGesture, StreamCounters
from handsyn.gestures.body.lmnn import LMNN, lmnn_loss_grad, squared_distances, target_neighbours
from handsyn.gestures.body.moving_pose import MovingPoseClassifier
from handsyn.gestures.body.model_file import BODY_MODEL_KIND, load_body_model, save_body_model
from handsyn.gestures.body.sequences import (AUTO_CANDIDATES, AUTO_FALLBACK, BODY_METHOD_CHOICES, BODY_METHODS,
                                             BodySequenceRecognizer, normalised_body_frames)

__all__ = [
    "DISTANCES", "EnergyClassifier", "metric_knn",
    "DESCRIPTIVE_JOINTS", "REFERENCE_JOINT", "FusedFeatures", "body_posture", "fuse_inputs", "hand_posture", "hand_posture_by_frame",
    "key_frames", "valid_frames",
    "BodyStreamRecognizer", "DecisionGate", "RecognisedGesture", "StreamCounters",
    "LMNN", "lmnn_loss_grad", "squared_distances", "target_neighbours",
    "BODY_MODEL_KIND", "load_body_model", "save_body_model",
    "AUTO_CANDIDATES", "AUTO_FALLBACK", "BODY_METHOD_CHOICES", "BODY_METHODS", "BodySequenceRecognizer", "normalised_body_frames", "MovingPoseClassifier",
]
