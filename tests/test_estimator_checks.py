"""scikit-learn's estimator checks on every estimator handsyn exports.

Estimators that take an ``(n_samples, n_features)`` matrix run scikit-learn's whole suite
(:func:`~sklearn.utils.estimator_checks.parametrize_with_checks`). The others take landmarks (n, 21, 2|3), profiles
(n, joints, T) or lists of sequences; their tags say so (``input_tags.two_d_array = False``), which makes
scikit-learn skip its data checks by design (they feed random matrices of any width). For those, scikit-learn's
data-independent API checks run here, and the core data checks are repeated on input of the right shape:
NotFittedError before fit, ``fit`` returns self and adds only ``_`` attributes without touching parameters, a
clone refits to the same result, fitting twice gives the same result.

:data:`SKIPPED_BY_DESIGN` is the one list of what does not run and why (docs/gestures.md, "scikit-learn
compatibility").
"""
from __future__ import annotations

import copy
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sklearn.base import BaseEstimator, TransformerMixin, clone
from sklearn.exceptions import NotFittedError
from sklearn.utils import get_tags
from sklearn.utils.estimator_checks import (check_do_not_raise_errors_in_init_or_set_params,
                                            check_estimator_cloneable, check_estimator_repr,
                                            check_estimator_tags_renamed, check_get_params_invariance,
                                            check_mixin_order, check_no_attributes_set_in_init,
                                            check_parameters_default_constructible, check_set_params,
                                            check_valid_tag_types, parametrize_with_checks)

from handsyn.datasets import landmarks_array, read_landmark_table
from handsyn.datasets.skeletons import read_skeleton_npz
from handsyn.emg.envelope import RestThreshold
from handsyn.gestures import StaticGestureClassifier
from handsyn.gestures.body import LMNN, EnergyClassifier, FusedFeatures, fuse_inputs, key_frames
from handsyn.gestures.dynamic.hmm import DiscreteHMM, HmmlearnHMM
from handsyn.gestures.dynamic.hmm_classifier import HMMGestureClassifier
from handsyn.gestures.dynamic.model import DynamicGestureModel
from handsyn.gestures.dynamic.startstop import StartStopSVM
from handsyn.gestures.dynamic.temporal import TemporalFeatureClassifier
from handsyn.gestures.dynamic.trajectory_classifier import TrajectoryPathClassifier
from handsyn.synergies.extraction import PosturalSynergies, TimeVaryingSynergies
from handsyn.synergies.gesture_table import synthetic_gesture_profiles
from handsyn.synergies.pls import PLSControlLaw
from handsyn.synergies.reconstruct import SparseSynergyReconstructor

FIX = Path(__file__).parent / "fixtures" / "static"
SKELETONS = Path(__file__).parent / "fixtures" / "skeletons" / "msr3d_small.npz"

# -- the one list of what scikit-learn's suite does not run, and why ---------------------------------------------
SKIPPED_BY_DESIGN: dict[str, str] = {
    "StaticGestureClassifier": "input is landmarks (n, 21, 2|3) plus optional handedness / image size",
    "SparseSynergyReconstructor": "input is velocity profiles (n_gestures, n_joints, T)",
    "TimeVaryingSynergies": "input is velocity profiles (n_gestures, n_joints, T)",
    "TemporalFeatureClassifier": "input is a list of feature sequences (T_i, F) of different lengths",
    "HMMGestureClassifier": "input is a list of feature sequences (T_i, F) of different lengths",
    "TrajectoryPathClassifier": "input is a list of raw trajectories (T_i, 2|3) of different lengths",
    "DynamicGestureModel": "input is a list of raw sequences; predict returns (labels, scores)",
    "DiscreteHMM": "input is a list of integer symbol sequences; score takes one sequence",
    "HmmlearnHMM": "input is a list of integer symbol sequences; score takes one sequence",
    "FusedFeatures": "a row is skeleton frames (3 x joints x frames, joint-major) then hand values: its width and "
                     "layout are fixed by joint_names, n_frames and n_hand",
}
"""Estimators whose tags make scikit-learn skip its data checks (``input_tags.two_d_array = False``)."""

EXPECTED_FAILED_CHECKS: dict[str, dict[str, str]] = {
    "StartStopSVM": {},
    "PosturalSynergies": {},
    "EnergyClassifier": {},
    "LMNN": {},
    "PLSControlLaw": {"check_fit2d_predict1d": "predict maps one posture (n_inputs,) to one robot command "
                                               "(n_outputs,) for the live loop"},
    "RestThreshold": {},
}
"""Checks of scikit-learn's suite that the matrix estimators fail by design, with the reason."""


# -- matrix estimators: scikit-learn's whole suite --------------------------------------------------------------
@parametrize_with_checks([StartStopSVM(C=1.0), PosturalSynergies(), EnergyClassifier(max_iter=5), LMNN(max_iter=5),
                          PLSControlLaw(n_components=2), RestThreshold()],
                         expected_failed_checks=lambda est: EXPECTED_FAILED_CHECKS[type(est).__name__])
def test_sklearn_suite(estimator: BaseEstimator, check: Callable[[BaseEstimator], None]) -> None:
    check(estimator)


# -- the others: right-shaped input -----------------------------------------------------------------------------
def _landmarks() -> tuple[tuple[Any, ...], dict[str, Any]]:
    df = read_landmark_table(FIX / "asl_letters_sample.csv")
    return (landmarks_array(df), df["label"].astype(str).to_numpy()), {}


def _profiles() -> tuple[tuple[Any, ...], dict[str, Any]]:
    _, profiles = synthetic_gesture_profiles(24)
    return (profiles,), {}


def _feature_sequences(n_per_class: int = 6, seed: int = 0) -> tuple[list[np.ndarray], np.ndarray]:
    # two gestures: features rising vs falling over time, lengths 20-35 frames
    rng = np.random.default_rng(seed)
    X, y = [], []
    for label, sign in (("up", 1.0), ("down", -1.0)):
        for _ in range(n_per_class):
            t = np.linspace(0, 1, int(rng.integers(20, 36)))[:, None]
            X.append(sign * t * np.array([1.0, 0.5, -0.3]) + 0.05 * rng.standard_normal((len(t), 3)))
            y.append(label)
    return X, np.array(y)


def _sequences() -> tuple[tuple[Any, ...], dict[str, Any]]:
    return _feature_sequences(), {}


def _trajectories() -> tuple[tuple[Any, ...], dict[str, Any]]:
    X, y = _feature_sequences()
    return ([x[:, :2] - x[:1, :2] for x in X], y), {}


def _symbols() -> tuple[tuple[Any, ...], dict[str, Any]]:
    rng = np.random.default_rng(0)
    return ([np.sort(rng.integers(0, 5, int(n))) for n in rng.integers(8, 15, 6)],), {}


def _fused_rows() -> tuple[tuple[Any, ...], dict[str, Any]]:
    s = read_skeleton_npz(SKELETONS)
    return (fuse_inputs(np.concatenate([key_frames(q, s.joints) for q in s.sequences])),), {}


# name -> (small estimator, data factory, methods to call after fit)
SHAPED: dict[str, tuple[BaseEstimator, Callable[[], tuple[tuple[Any, ...], dict[str, Any]]], tuple[str, ...]]] = {
    "StaticGestureClassifier": (StaticGestureClassifier(model="lda"), _landmarks, ("predict", "predict_proba")),
    "SparseSynergyReconstructor": (SparseSynergyReconstructor(n_synergies=3), _profiles, ("transform", "score")),
    "TimeVaryingSynergies": (TimeVaryingSynergies(n_synergies=3), _profiles, ("transform",)),
    "TemporalFeatureClassifier": (TemporalFeatureClassifier(classifier="logreg", alpha=1.0), _sequences,
                                  ("predict", "predict_proba")),
    "HMMGestureClassifier": (HMMGestureClassifier(k_min=2, k_max=3, dictionary_size=6, n_states=3, n_iter=5),
                             _sequences, ("predict", "predict_proba")),
    "DynamicGestureModel": (DynamicGestureModel("temporal", input_kind="trajectory"), _trajectories,
                            ("predict", "predict_proba")),
    "TrajectoryPathClassifier": (TrajectoryPathClassifier(n_points=16, classifier="logreg", planar=False),
                                 _trajectories, ("predict", "predict_proba")),
    "DiscreteHMM": (DiscreteHMM(n_states=3, n_iter=5), _symbols, ("score",)),
    "HmmlearnHMM": (HmmlearnHMM(n_states=3, n_iter=5), _symbols, ("score",)),
    "FusedFeatures": (FusedFeatures(joint_names=read_skeleton_npz(SKELETONS).joints), _fused_rows, ("transform",)),
}

API_CHECKS = (check_estimator_cloneable, check_estimator_tags_renamed, check_valid_tag_types, check_estimator_repr,
              check_no_attributes_set_in_init, check_parameters_default_constructible, check_get_params_invariance,
              check_set_params, check_do_not_raise_errors_in_init_or_set_params, check_mixin_order)


def test_every_shaped_estimator_is_listed_with_its_reason() -> None:
    assert set(SHAPED) == set(SKIPPED_BY_DESIGN)
    for name, (est, _, _) in SHAPED.items():
        assert type(est).__name__ == name and not get_tags(est).input_tags.two_d_array


@pytest.mark.parametrize("check", API_CHECKS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("name", sorted(SHAPED))
def test_sklearn_api_checks(name: str, check: Callable[..., None]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        check(name, clone(SHAPED[name][0]))


def _call(est: BaseEstimator, method: str, data: tuple[Any, ...]) -> Any:
    if method == "score" and isinstance(est, (DiscreteHMM, HmmlearnHMM)):
        return np.array([est.score(s) for s in data[0]])
    if method == "score" and len(data) > 1:
        return est.score(*data)
    return getattr(est, method)(data[0])


def _same(a: Any, b: Any) -> None:
    for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
        if np.asarray(x).dtype.kind in "fc":
            np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12)
        else:
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("name", sorted(SHAPED))
def test_shaped_data_checks(name: str) -> None:
    proto, make_data, methods = SHAPED[name]
    data, _ = make_data()
    est = clone(proto)
    for method in methods:  # check_estimators_unfitted
        with pytest.raises(NotFittedError):
            _call(est, method, data)
    params = copy.deepcopy(est.get_params())
    before = set(vars(est))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert est.fit(*data) is est  # check_estimators_fit_returns_self
    # check_dont_overwrite_parameters: parameters untouched, only private or trailing-underscore attributes added
    assert repr(est.get_params()) == repr(params)
    added = set(vars(est)) - before
    assert added and all(a.startswith("_") or a.endswith("_") for a in added), sorted(added)
    first = {m: _call(est, m, data) for m in methods}
    # check_fit_idempotent, and a clone of a fitted estimator is unfitted and refits to the same model
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        est.fit(*data)
        again = clone(est)
        with pytest.raises(NotFittedError):
            _call(again, methods[0], data)
        again.fit(*data)
    for m in methods:
        _same(_call(est, m, data), first[m])
        _same(_call(again, m, data), first[m])


@pytest.mark.parametrize("name", ["SparseSynergyReconstructor", "TimeVaryingSynergies"])
def test_synergy_transformers_have_fit_transform(name: str) -> None:
    est, make_data, _ = SHAPED[name]
    (profiles,), _ = make_data()
    assert isinstance(est, TransformerMixin)
    codes = clone(est).fit_transform(profiles)
    _same(codes, clone(est).fit(profiles).transform(profiles))
    assert codes.shape[0] == len(profiles)


def test_dynamic_model_checks_its_parameters_in_fit_not_init() -> None:
    est = DynamicGestureModel("lstm", input_kind="video")
    assert est.get_params()["method"] == "lstm"
    (X, y), _ = _trajectories()
    with pytest.raises(ValueError, match="unknown dynamic gesture method 'lstm'"):
        est.fit(X, y)
    with pytest.raises(ValueError, match="unknown input kind 'video'"):
        est.set_params(method="temporal").fit(X, y)
