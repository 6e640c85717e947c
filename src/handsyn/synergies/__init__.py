"""Kinematic synergies: profiles, PCA synergies, time-shifted banks, exact sparse reconstruction (Olikkal et al.).

See ``docs/synergies.md``. The Synergy API used by the robot loop:
:func:`posture_to_velocity_profile`, :func:`velocity_profile_to_posture`, :class:`SparseSynergyReconstructor`,
:func:`default_reconstructor`, :class:`PostureCoder` (the live loop's step, compiled or NumPy),
:func:`synthetic_gesture_postures`.
"""
from handsyn.synergies.bank import build_bank, paper_shifts, shift_profile
from handsyn.synergies.extraction import (
    THUMB_FINGER_GROUPS,
    PosturalSynergies,
    TimeVaryingSynergies,
    n_for_variance,
    principal_directions,
)
from handsyn.synergies.gesture_table import (
    GestureSpec,
    load_gesture_table,
    synthetic_gesture_postures,
    synthetic_gesture_profiles,
)
from handsyn.synergies.glove import (
    MATCHED_JOINTS,
    GloveSubjectCheck,
    check_cyberglove_subjects,
    compare_with_santello,
)
from handsyn.synergies.inputs import demonstration_profile, read_profile_file, write_profile_csv
from handsyn.synergies.library import MODEL_KIND, MODEL_KIND_VERSION, GestureLibrary, LibraryEntry
from handsyn.synergies.movements import movement_windows, shift_benefit
from handsyn.synergies.paper_reproduction import PAPER_RESULTS, reproduce_olikkal, write_reproduction
from handsyn.synergies.profiles import (
    DEFAULT_N_SAMPLES,
    N_JOINTS,
    angles_to_velocity_profile,
    end_posture_from_landmarks,
    gaussian_bell,
    landmarks_to_velocity_profile,
    posture_to_velocity_profile,
    smooth_angles,
    velocity_profile_to_posture,
)
from handsyn.synergies.reconstruct import (
    SparseSynergyReconstructor,
    default_reconstructor,
    reconstruction_accuracy,
    reconstruction_error,
)
from handsyn.synergies.posture_coder import PostureCoder
from handsyn.synergies.sparse import GramProblem, SparseCode, l1_objective, lambda_max, solve_l1, solve_l1_gram
from handsyn.synergies.new_user import NewUserSynergies, UserSynergies, evaluate_in_gallery, evaluate_left_out
from handsyn.synergies.tucker import hooi, hosvd
from handsyn.synergies.l1_fit import l1_fit
from handsyn.synergies.rpca import principal_component_pursuit
from handsyn.synergies.dtw import align_to_template, dtw
from handsyn.synergies.user_model import UserSynergyModel, align_user_recordings, glove_to_paper, robot_synergies
from handsyn.synergies.online import RECOGNISED_TO_TABLE, LeaveOneOutCoders
from handsyn.synergies.real_movements import compare_libraries, recording_profiles

__all__ = [
    "build_bank", "paper_shifts", "shift_profile",
    "THUMB_FINGER_GROUPS", "PosturalSynergies", "TimeVaryingSynergies", "n_for_variance", "principal_directions",
    "GestureSpec", "load_gesture_table", "synthetic_gesture_postures", "synthetic_gesture_profiles",
    "MODEL_KIND", "MODEL_KIND_VERSION", "GestureLibrary", "LibraryEntry",
    "DEFAULT_N_SAMPLES", "N_JOINTS", "angles_to_velocity_profile", "end_posture_from_landmarks", "gaussian_bell",
    "landmarks_to_velocity_profile", "posture_to_velocity_profile", "smooth_angles", "velocity_profile_to_posture",
    "movement_windows", "shift_benefit",
    "MATCHED_JOINTS", "GloveSubjectCheck", "check_cyberglove_subjects", "compare_with_santello",
    "demonstration_profile", "read_profile_file", "write_profile_csv",
    "PAPER_RESULTS", "reproduce_olikkal", "write_reproduction",
    "SparseSynergyReconstructor", "default_reconstructor", "PostureCoder", "reconstruction_accuracy", "reconstruction_error",
    "GramProblem", "SparseCode", "l1_objective", "lambda_max", "solve_l1", "solve_l1_gram",
    "NewUserSynergies", "UserSynergies", "evaluate_in_gallery", "evaluate_left_out",
    "hooi", "hosvd", "l1_fit", "principal_component_pursuit",
    "dtw", "align_to_template", "UserSynergyModel", "align_user_recordings", "glove_to_paper", "robot_synergies",
    "RECOGNISED_TO_TABLE", "LeaveOneOutCoders", "compare_libraries", "recording_profiles",
]
