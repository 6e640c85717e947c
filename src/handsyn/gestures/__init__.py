"""Gesture recognition: static (finger-state rules, learned classifier) and, in ``gestures.dynamic``, moving."""
from handsyn.gestures.static_rules import GestureRule, StaticRuleRecognizer, load_rules, recognize_rules

__all__ = ["GestureRule", "StaticRuleRecognizer", "load_rules", "recognize_rules"]
from handsyn.gestures.static_classifier import MODELS, StaticGestureClassifier, table_features_input  # noqa: E402

__all__ += ["MODELS", "StaticGestureClassifier", "table_features_input"]
from handsyn.gestures.recognize import recognize_table  # noqa: E402

__all__ += ["recognize_table"]
