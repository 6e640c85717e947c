"""The values the command-line options show (choices, defaults, help), without importing the stages they come from.

``handsyn COMMAND --help`` builds COMMAND's parser only; the stages behind the options (scikit-learn, numba,
MediaPipe, MuJoCo, pandas) cost seconds to import, so each command module's ``register()`` reads its choices and
defaults here and imports its implementation inside the handler, when the command runs. Each value is a copy of
the stage's own constant (named in its comment); ``tests/test_cli_light.py`` checks every copy against its source,
so a stage that changes one fails that test, not a user's command line. Only the standard library is imported here.
"""
from __future__ import annotations

import os

__all__ = ["ADAPT_STEP", "AUTO_CANDIDATES", "BODY_METHOD_CHOICES", "BODY_METHODS", "DEFAULT_GESTURES",
           "DEFAULT_TARGET", "DYNAMIC_METHODS", "EMG_FEATURE_SETS", "EXPRESSIONS", "EMG_FORMATS", "EMG_MODELS", "GESTURES_HELP",
           "GRASP_POSTURES", "HAND_METHODS", "IDLE_LABEL", "IK_SOLVERS", "MAX_FPS", "MAX_MODEL_WINDOW_MS", "MAX_STATES", "MIN_FPS",
           "MSR3D_ACTION_SETS", "NEW_USER_METHODS", "PLS_UNITS", "PROTOCOLS", "REJECTIONS", "RULE_SETS",
           "SKELETON_FORMATS", "STATIC_DEFAULT_FEATURES", "STATIC_DEFAULT_MODEL", "STATIC_FEATURE_SETS",
           "STATIC_MODELS", "STATIC_REJECT_LABEL", "UNKNOWN_ASPECT_MODES", "SOURCES", "default_workers"]

# handsyn.gestures.choice
DEFAULT_GESTURES = "common"
GESTURES_HELP = ("static gesture recogniser: common (default, the shipped everyday-gesture model: closed_fist, "
                 "open_palm, pointing_up, thumb_up, thumb_down, victory, i_love_you, none), asl-rules (the paper's "
                 "finger-state rules, ASL letters), none, or a model file from 'handsyn train static'")
# handsyn.gestures.recognize
RULE_SETS = ("asl",)
# handsyn.gestures.common_gesture_model
UNKNOWN_ASPECT_MODES = ("combined", "average", "estimate")
# handsyn.gestures.static_classifier, handsyn.gestures.static_openset
STATIC_DEFAULT_FEATURES = "landmarks+angles"
STATIC_DEFAULT_MODEL = "lda-shrinkage"
STATIC_FEATURE_SETS = ("landmarks", "landmarks+angles")
STATIC_MODELS = ("auto", "mlp", "logreg", "knn", "lda", "lda-shrinkage")
STATIC_REJECT_LABEL = "none"
# handsyn.gestures.dynamic: dynamic_model (METHODS' keys, REJECTIONS), hmm_classifier, openset
DYNAMIC_METHODS = ("hmm", "hmm-global", "temporal", "temporal-logreg", "temporal-ensemble", "trajectory", "net",
                   "net-ensemble")
REJECTIONS = ("auto", "distance-energy", "distance", "certainty", "margin")
MAX_STATES = 50
DEFAULT_TARGET = 0.95
# handsyn.body.skeletons (MSR3D_ACTION_SETS' keys), handsyn.body.sequences, handsyn.body.evaluation
SKELETON_FORMATS = ("msr3d", "utkinect", "skeleton-npz")
IDLE_LABEL = "idle"
MSR3D_ACTION_SETS = ("AS1", "AS2", "AS3")
AUTO_CANDIDATES = ("moving-pose-prototypes", "temporal-lda")
BODY_METHODS = ("moving-pose-prototypes", "moving-pose", "temporal-lda", "temporal-logreg", "keyframe-energy",
                "keyframe-knn")
HAND_METHODS = ("fused-energy",)
BODY_METHOD_CHOICES = ("auto", *BODY_METHODS, *HAND_METHODS)
PROTOCOLS = ("odd-even", "loso", "odd-loso")
# handsyn.emg: readers, recognizer, features (FEATURE_SETS' keys), grasp (GRASP_POSTURES' keys)
EMG_FORMATS = ("3dc", "myo")
EMG_MODELS = ("auto", "lda", "slda", "logreg", "mlp", "knn")
MAX_MODEL_WINDOW_MS = 10000.0
EMG_FEATURE_SETS = ("td4", "td4log+ar", "tdpsd+cov")
GRASP_POSTURES = ("power_grip", "chuck_grip", "pinch_grip", "open_hand")
# handsyn.pls.law
PLS_UNITS = ("deg", "rad")
# handsyn.social.lipsync, handsyn.social.reactions
MIN_FPS, MAX_FPS = 1.0, 1000.0
EXPRESSIONS = ("neutral", "happy", "moderate", "sad", "head_nod", "head_shake")
# handsyn.robots.dual_arm
IK_SOLVERS = ("projection", "daqp", "quadprog", "network")
# handsyn.synergies.new_user
ADAPT_STEP = 16
NEW_USER_METHODS = ("tucker", "pca", "rpca", "user-pca", "auto")

SOURCES: dict[str, tuple[str, str, bool]] = {
    # copy -> (module, name, whether the copy is the source's keys / a tuple of it): what the test compares
    "DEFAULT_GESTURES": ("handsyn.gestures.choice", "DEFAULT_GESTURES", False),
    "GESTURES_HELP": ("handsyn.gestures.choice", "GESTURES_HELP", False),
    "RULE_SETS": ("handsyn.gestures.recognize", "RULE_SETS", True),
    "UNKNOWN_ASPECT_MODES": ("handsyn.gestures.common_gesture_model", "UNKNOWN_ASPECT_MODES", True),
    "STATIC_DEFAULT_FEATURES": ("handsyn.gestures.static_classifier", "DEFAULT_FEATURES", False),
    "STATIC_DEFAULT_MODEL": ("handsyn.gestures.static_classifier", "DEFAULT_MODEL", False),
    "STATIC_FEATURE_SETS": ("handsyn.gestures.static_classifier", "FEATURE_SETS", True),
    "STATIC_MODELS": ("handsyn.gestures.static_classifier", "MODELS", True),
    "STATIC_REJECT_LABEL": ("handsyn.gestures.static_openset", "REJECT_LABEL", False),
    "DYNAMIC_METHODS": ("handsyn.gestures.dynamic.dynamic_model", "METHODS", True),
    "REJECTIONS": ("handsyn.gestures.dynamic.dynamic_model", "REJECTIONS", True),
    "MAX_STATES": ("handsyn.gestures.dynamic.hmm_classifier", "MAX_STATES", False),
    "DEFAULT_TARGET": ("handsyn.gestures.dynamic.openset", "DEFAULT_TARGET", False),
    "SKELETON_FORMATS": ("handsyn.body.skeletons", "SKELETON_FORMATS", True),
    "IDLE_LABEL": ("handsyn.body.skeletons", "IDLE_LABEL", False),
    "MSR3D_ACTION_SETS": ("handsyn.body.skeletons", "MSR3D_ACTION_SETS", True),
    "AUTO_CANDIDATES": ("handsyn.body.sequences", "AUTO_CANDIDATES", True),
    "BODY_METHODS": ("handsyn.body.sequences", "BODY_METHODS", True),
    "BODY_METHOD_CHOICES": ("handsyn.body.sequences", "BODY_METHOD_CHOICES", True),
    "HAND_METHODS": ("handsyn.body.sequences", "HAND_METHODS", True),
    "PROTOCOLS": ("handsyn.body.evaluation", "PROTOCOLS", True),
    "EMG_FORMATS": ("handsyn.emg.readers", "EMG_FORMATS", True),
    "EMG_MODELS": ("handsyn.emg.recognizer", "EMG_MODELS", True),
    "MAX_MODEL_WINDOW_MS": ("handsyn.emg.recognizer", "MAX_MODEL_WINDOW_MS", False),
    "EMG_FEATURE_SETS": ("handsyn.emg.features", "FEATURE_SETS", True),
    "GRASP_POSTURES": ("handsyn.emg.grasp", "GRASP_POSTURES", True),
    "PLS_UNITS": ("handsyn.pls.law", "UNITS", True),
    "MIN_FPS": ("handsyn.social.lipsync", "MIN_FPS", False),
    "MAX_FPS": ("handsyn.social.lipsync", "MAX_FPS", False),
    "EXPRESSIONS": ("handsyn.social.reactions", "EXPRESSIONS", True),
    "IK_SOLVERS": ("handsyn.robots.dual_arm", "IK_SOLVERS", True),
    "ADAPT_STEP": ("handsyn.synergies.new_user", "ADAPT_STEP", False),
    "NEW_USER_METHODS": ("handsyn.synergies.new_user", "METHODS", True),
}
"""Where each copy comes from: ``name -> (module, attribute, as_tuple)``; ``as_tuple``: compare ``tuple(source)``
(a dict's keys in order, a list) with the copy."""


def default_workers() -> int:
    """The cores this process may run on (as :func:`handsyn.capture.batch.default_workers`)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not on Linux
        return max(os.cpu_count() or 1, 1)
