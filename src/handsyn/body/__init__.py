"""The body: skeleton sequences, their readers, the camera's pose, and upper-body gesture recognition (docs/body.md).

One home for everything about body skeletons, whatever stage each piece belongs to (``tests/test_import_flow.py``
gives each module its own rank, so imports still run one way):

======================= ===== ===================================================================================
module                  rank  what it holds
======================= ===== ===================================================================================
``body.skeletons``      1     :class:`SkeletonSet`, the Kinect v1 / MSRAction3D joint names, the MSRAction3D,
                              UTKinect-Action3D and skeleton-npz readers (and the writer)
``body.recording``      1     one whole recording replayed to the social robot: times, the person placed in the
                              robot's frame, the offered hand, a drawing
``body.pose``           2     the camera-only path: MediaPipe Pose Landmarker -> skeleton joints
``body.joint_names``    4     one joint vocabulary: aliases of the common layouts (Kinect v1/v2, OpenNI 15, MediaPipe
                              Pose, COCO-17) and the reference joints derived from what is there
``body.features``       4     fused hand + body features (:class:`FusedFeatures`), key frames
``body.fused``          4     hand + body fusion from one camera (:class:`FusedPostureClassifier`: body joints and
                              both hands' presence and finger angles, scaled, LMNN + energy; ``--with-hands``)
``body.lmnn``,          4     LMNN metric learning, the energy-based classifier, the moving-pose descriptor
``body.energy``,              classifier
``body.moving_pose``
``body.prototypes``     4     the compact default: class prototypes of moving-pose frames
``body.rejection``      4     open-set rejection: the novelty threshold calibrated on held-out subjects and classes
``body.novelty``        4     the two-model novelty (the model and the other ``auto`` candidate beside it)
``body.sequences``      4     :class:`BodySequenceRecognizer`, the whole-sequence recogniser (``--method``)
``body.live``           4     live streams: :class:`BodyStreamRecognizer`, :class:`DecisionGate`
``body.model_file``     4     saving and loading body models
``body.evaluation``     4     the paper's Table 2/3 protocols and sequence accuracy
======================= ===== ===================================================================================

The names load on first use (:func:`handsyn.lazy.lazy_exports`): reading a skeleton file loads no scikit-learn and
the camera path no gesture model.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from handsyn.lazy import lazy_exports

if TYPE_CHECKING:  # the same names as _EXPORTS (tests/test_import_flow.py checks that they agree)
    from handsyn.body.energy import DISTANCES, EnergyClassifier, metric_knn
    from handsyn.body.features import (DESCRIPTIVE_JOINTS, REFERENCE_JOINT, FusedFeatures, body_posture, fuse_inputs,
                                       hand_posture, hand_posture_by_frame, key_frames, valid_frames)
    from handsyn.body.fused import FusedPostureClassifier, fused_frame_rows, hand_frame_features
    from handsyn.body.live import BodyStreamRecognizer, DecisionGate, RecognisedGesture, StreamCounters
    from handsyn.body.joint_names import (DERIVED_JOINTS, JOINT_ALIASES, VOCABULARY, JointLayout, canonical_layout,
                                          to_canonical, to_layout)
    from handsyn.body.lmnn import LMNN, lmnn_loss_grad, squared_distances, target_neighbours
    from handsyn.body.model_file import BODY_MODEL_KIND, load_body_model, save_body_model
    from handsyn.body.moving_pose import MovingPoseClassifier
    from handsyn.body.novelty import NOVELTY_KINDS, TWO_MODEL_METHODS, TWO_MODEL_WEIGHTS
    from handsyn.body.pose import PoseHandsTracker, PoseTracker, pose_sequence
    from handsyn.body.prototypes import PosePrototypeClassifier
    from handsyn.body.rejection import REJECT_LABEL
    from handsyn.body.recording import SkeletonRecording, read_recording
    from handsyn.body.sequences import (AUTO_CANDIDATES, AUTO_FALLBACK, BODY_METHOD_CHOICES, BODY_METHODS,
                                        HAND_METHODS, BodySequenceRecognizer, normalised_body_frames)
    from handsyn.body.skeletons import (IDLE_LABEL, KINECT_V1_JOINTS, MSR3D_JOINTS, SkeletonSet, load_skeletons,
                                        read_msr3d, read_skeleton_npz, read_utkinect, write_skeleton_npz)

_EXPORTS: dict[str, str] = {
    # skeletons and their readers (rank 1)
    "SkeletonSet": "skeletons", "KINECT_V1_JOINTS": "skeletons", "MSR3D_JOINTS": "skeletons",
    "IDLE_LABEL": "skeletons", "load_skeletons": "skeletons", "read_msr3d": "skeletons", "read_utkinect": "skeletons",
    "read_skeleton_npz": "skeletons", "write_skeleton_npz": "skeletons",
    "SkeletonRecording": "recording", "read_recording": "recording",
    # the camera (rank 2)
    "PoseTracker": "pose", "PoseHandsTracker": "pose", "pose_sequence": "pose",
    # features and recognisers (rank 4)
    "DISTANCES": "energy", "EnergyClassifier": "energy", "metric_knn": "energy",
    "DESCRIPTIVE_JOINTS": "features", "REFERENCE_JOINT": "features", "FusedFeatures": "features",
    "body_posture": "features", "fuse_inputs": "features", "hand_posture": "features",
    "hand_posture_by_frame": "features", "key_frames": "features", "valid_frames": "features",
    "FusedPostureClassifier": "fused", "fused_frame_rows": "fused", "hand_frame_features": "fused",
    "BodyStreamRecognizer": "live", "DecisionGate": "live", "RecognisedGesture": "live", "StreamCounters": "live",
    "LMNN": "lmnn", "lmnn_loss_grad": "lmnn", "squared_distances": "lmnn", "target_neighbours": "lmnn",
    "BODY_MODEL_KIND": "model_file", "load_body_model": "model_file", "save_body_model": "model_file",
    "AUTO_CANDIDATES": "sequences", "AUTO_FALLBACK": "sequences", "BODY_METHOD_CHOICES": "sequences",
    "BODY_METHODS": "sequences", "HAND_METHODS": "sequences", "BodySequenceRecognizer": "sequences", "normalised_body_frames": "sequences",
    "MovingPoseClassifier": "moving_pose", "PosePrototypeClassifier": "prototypes", "REJECT_LABEL": "rejection",
    "NOVELTY_KINDS": "novelty", "TWO_MODEL_METHODS": "novelty", "TWO_MODEL_WEIGHTS": "novelty",
    "VOCABULARY": "joint_names", "JOINT_ALIASES": "joint_names", "DERIVED_JOINTS": "joint_names",
    "JointLayout": "joint_names", "canonical_layout": "joint_names", "to_canonical": "joint_names",
    "to_layout": "joint_names",
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
