"""Gesture recognition: static (finger-state rules, learned classifier) and, in ``gestures.dynamic``, moving."""
from handsyn.gestures.static_rules import GestureRule, StaticRuleRecognizer, load_rules, recognize_rules

__all__ = ["GestureRule", "StaticRuleRecognizer", "load_rules", "recognize_rules"]
from handsyn.gestures.static_classifier import (  # noqa: E402
    FEATURE_SETS, MODELS, StaticGestureClassifier, select_model, static_features, table_features_input)

__all__ += ["FEATURE_SETS", "MODELS", "StaticGestureClassifier", "select_model", "static_features",
            "table_features_input"]
from handsyn.gestures.static_openset import REJECT_LABEL, NoveltyModel  # noqa: E402
from handsyn.gestures.common_gesture_model import (COMMON_LABELS, CommonGestureClassifier,  # noqa: E402
                                                  load_static_model)
from handsyn.gestures.recognize import recognize_table  # noqa: E402
from handsyn.gestures.choice import GESTURE_CHOICES, gesture_recognizer  # noqa: E402

__all__ += ["REJECT_LABEL", "NoveltyModel", "COMMON_LABELS", "CommonGestureClassifier", "load_static_model", "recognize_table", "GESTURE_CHOICES",
            "gesture_recognizer"]

_DYNAMIC = ("DynamicGestureModel", "load_dynamic_model", "StartStopSVM", "GestureStateMachine")
__all__ += ["dynamic", *_DYNAMIC]


def __getattr__(name: str):  # dynamic gestures are imported on first use (they pull in hmmlearn)
    import importlib

    if name == "dynamic":
        return importlib.import_module("handsyn.gestures.dynamic")
    if name in _DYNAMIC:
        return getattr(importlib.import_module("handsyn.gestures.dynamic"), name)
    raise AttributeError(f"module 'handsyn.gestures' has no attribute {name!r}")
