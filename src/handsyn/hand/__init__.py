"""Hand kinematics from 21 landmarks: joint angles, abduction, palm orientation, finger states, normalisation,
and the :class:`HandState` (landmarks + named angles) the robot mappings read."""
from handsyn.hand.angles import (
    ABDUCTION_PAIRS,
    HUMAN_ANGLES,
    all_joint_angles,
    FLEXION_JOINTS,
    PAPER_JOINTS,
    abduction_angles,
    check_landmarks,
    flexion_angles,
    hand_pitch,
    to_pixels,
    palm_normal,
    paper_joint_angles,
    wrist_frame,
)
from handsyn.hand.aspect import apply_aspect, estimate_aspect, palm_rigidity
from handsyn.hand.directions import DIGIT_BASES, finger_directions, palm_axes
from handsyn.hand.finger_states import (
    CLOSED,
    HALF_OPEN,
    OPEN,
    STATE_NAMES,
    FingerStateThresholds,
    extension_ratios,
    finger_states,
)
from handsyn.hand.normalize import mirror, normalize_landmarks
from handsyn.hand.state import (ABDUCTION_NAMES, PAPER_ANGLE_INDEX, HandAngles, HandState,
                                angles_from_paper_posture, human_angle_index)
from handsyn.hand_topology import FINGER_CHAINS, FINGERS, FINGERTIPS, HAND_CONNECTIONS, LANDMARK_NAMES, N_LANDMARKS

__all__ = [
    "ABDUCTION_PAIRS", "HUMAN_ANGLES", "all_joint_angles", "FLEXION_JOINTS", "PAPER_JOINTS", "abduction_angles", "check_landmarks", "flexion_angles",
    "hand_pitch", "to_pixels", "palm_normal", "paper_joint_angles", "wrist_frame",
    "CLOSED", "HALF_OPEN", "OPEN", "STATE_NAMES", "FingerStateThresholds", "extension_ratios", "finger_states",
    "apply_aspect", "estimate_aspect", "palm_rigidity",
    "mirror", "normalize_landmarks", "DIGIT_BASES", "finger_directions", "palm_axes",
    "HandState", "HandAngles", "PAPER_ANGLE_INDEX", "ABDUCTION_NAMES", "angles_from_paper_posture",
    "human_angle_index",
    "FINGER_CHAINS", "FINGERS", "FINGERTIPS", "HAND_CONNECTIONS", "LANDMARK_NAMES", "N_LANDMARKS",
]
