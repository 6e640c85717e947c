"""One estimator layer for shaped input (:mod:`handsyn.estimators`): the input kind gives the scikit-learn tags,
scikit-learn's input checks come back as one :class:`InputError` naming the input, and no estimator writes its own
tags block or ``validate_data`` wrapper any more."""
from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
from sklearn.base import BaseEstimator
from sklearn.utils import get_tags

from handsyn.body.energy import EnergyClassifier
from handsyn.body.features import FusedFeatures
from handsyn.body.lmnn import LMNN
from handsyn.body.sequences import BodySequenceRecognizer
from handsyn.emg.envelope import RestThreshold
from handsyn.errors import InputError
from handsyn.estimators import INPUT_KINDS, ShapedInputMixin
from handsyn.gestures.dynamic.hmm import DiscreteHMM
from handsyn.gestures.dynamic.startstop import StartStopSVM
from handsyn.gestures.static_classifier import StaticGestureClassifier
from handsyn.synergies.extraction import PosturalSynergies, TimeVaryingSynergies
from handsyn.synergies.new_user import NewUserSynergies

PKG = Path(__file__).resolve().parents[1] / "src" / "handsyn"
# the one class that still writes its own tags and validate_data calls: PLSControlLaw (multi-output target), whose
# module the PLS move owns
OWN_BLOCKS = {"ShapedInputMixin", "PLSControlLaw"}


@pytest.mark.parametrize(("est", "two_d", "three_d"), [
    (LMNN(), True, False), (StartStopSVM(), True, False), (FusedFeatures(), False, False),
    (DiscreteHMM(), False, False), (BodySequenceRecognizer(), False, False),
    (StaticGestureClassifier(), False, True), (TimeVaryingSynergies(), False, True),
    (NewUserSynergies(), False, True), (PosturalSynergies(), True, False)])
def test_the_input_kind_gives_the_input_tags(est, two_d, three_d):
    tags = get_tags(est)
    assert (tags.input_tags.two_d_array, tags.input_tags.three_d_array) == (two_d, three_d)
    assert INPUT_KINDS[type(est)._input_kind] == (two_d, three_d)


def test_target_and_class_count_tags():
    assert get_tags(LMNN()).target_tags.required  # a transformer that needs the labels
    assert not get_tags(PosturalSynergies()).target_tags.required
    assert get_tags(StartStopSVM()).classifier_tags.multi_class is False
    assert get_tags(EnergyClassifier()).classifier_tags.multi_class is True


def test_an_unknown_input_kind_is_refused_when_the_class_is_made():
    with pytest.raises(TypeError, match="_input_kind: 'tensor' is not one of matrix, rows"):
        type("Bad", (ShapedInputMixin, BaseEstimator), {"_input_kind": "tensor"})


@pytest.mark.parametrize(("fit", "message"), [
    (lambda: LMNN().fit([[0.0, np.nan], [1.0, 2.0]], [0, 1]), r"^LMNN: Input X contains NaN"),
    (lambda: LMNN().fit([[0.0, 1.0], [1.0, 2.0]], [0.5, 1.5]), r"^LMNN: Unknown label type: continuous"),
    (lambda: EnergyClassifier().fit([[0.0, 1.0]], [0]), r"^energy classifier: Found array with 1 sample\(s\)"),
    (lambda: FusedFeatures().fit(np.ones((3, 2), complex)), r"^fused features: Complex data not supported"),
    (lambda: RestThreshold().fit(np.ones((1, 4))), r"^rest envelope must have shape \(n_samples >= 2, "
                                                   r"n_channels\) and finite values: Found array with 1 sample"),
    (lambda: StartStopSVM().fit(np.ones((4, 15)), [0.1, 0.2, 0.3, 0.4]),
     r"^start/stop training data: Unknown label type: continuous"),
    (lambda: PosturalSynergies().fit(np.ones((1, 5))), r"^X \(postures, shape \(n_samples, n_joints\)\): "
                                                       r"Found array with 1 sample"),
])
def test_a_failed_input_check_is_one_input_error_naming_the_input(fit, message):
    with pytest.raises(InputError, match=message):
        fit()


def test_start_stop_features_say_which_landmarks_trained_the_model():
    rng = np.random.default_rng(0)
    X = np.vstack([rng.normal(0, 1, (10, 15)), rng.normal(3, 1, (10, 15))])
    svm = StartStopSVM().fit(X, ["stop"] * 10 + ["start"] * 10)
    with pytest.raises(InputError, match=r"^start/stop features: X has 9 features, but StartStopSVM is expecting "
                                         r"15 features as input\. \(3-D landmarks were used to train it\)$"):
        svm.predict(np.ones((2, 9)))
    with pytest.raises(InputError, match=r"^start/stop features: Input X contains NaN") as err:
        svm.predict(np.full((2, 15), np.nan))
    assert "used to train it" not in str(err.value)  # no feature count at fault: no hint


def test_no_estimator_writes_its_own_tags_or_validate_data_wrapper():
    """Every ``__sklearn_tags__`` and ``validate_data`` call in handsyn is the mixin's (PLSControlLaw's aside)."""
    found = []
    for path in sorted(PKG.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for cls in (n for n in ast.walk(tree) if isinstance(n, ast.ClassDef)):
            if cls.name in OWN_BLOCKS:
                continue
            for node in ast.walk(cls):
                if isinstance(node, ast.FunctionDef) and node.name == "__sklearn_tags__":
                    found.append(f"{path.name}:{node.lineno} {cls.name}.__sklearn_tags__")
                if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "validate_data":
                    found.append(f"{path.name}:{node.lineno} {cls.name}: validate_data(...)")
    assert found == []
