"""scikit-learn's estimator checks on every estimator handsyn exports.

Estimators that take an ``(n_samples, n_features)`` matrix run scikit-learn's whole suite
(:func:`~sklearn.utils.estimator_checks.parametrize_with_checks`). The others take landmarks (n, 21, 2|3), profiles
(n, joints, T), galleries (subjects, samples, joints), EMG recordings or lists of sequences; their tags say so
(``input_tags.two_d_array = False``), which makes scikit-learn skip its data checks by design (they feed random
matrices of any width). For those, scikit-learn's data-independent API checks run here, and the core data checks
are repeated on input of the right shape (:data:`SHAPED`; real fixtures where the input is measured): NotFittedError
before fit, ``fit`` returns self and adds only ``_`` attributes without touching parameters, a clone refits to the
same result, fitting twice gives the same result.

:data:`SKIPPED_BY_DESIGN` is the one list of what does not run and why, :data:`CHECKED_ELSEWHERE` the estimators
whose data checks live in another test file (fitting them needs PyTorch);
:func:`test_every_exported_estimator_is_checked` finds every estimator in the public ``__all__`` of handsyn's
modules and fails on one that is in none of these lists (docs/gestures.md, "scikit-learn compatibility").
"""
from __future__ import annotations

import copy
import importlib
import inspect
import pkgutil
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

import handsyn
from handsyn.datasets import landmarks_array, read_landmark_table
from handsyn.body.skeletons import read_skeleton_npz
from handsyn.emg.envelope import RestThreshold
from handsyn.emg.readers import list_emg_files, read_3dc_file
from handsyn.emg.recognizer import EmgGestureClassifier
from handsyn.errors import InputError
from handsyn.gestures import CommonGestureClassifier, StaticGestureClassifier
from handsyn.body import (LMNN, BodySequenceRecognizer, EnergyClassifier, FusedFeatures, FusedPostureClassifier,
                          MovingPoseClassifier, fused_frame_rows, PosePrototypeClassifier, fuse_inputs, key_frames, load_body_model,
                          save_body_model, valid_frames)
from handsyn.gestures.dynamic.hmm import DiscreteHMM, HmmlearnHMM
from handsyn.gestures.dynamic.hmm_classifier import HMMGestureClassifier
from handsyn.gestures.dynamic.dynamic_model import DynamicGestureModel
from handsyn.gestures.dynamic.motion_net import MotionNetClassifier, NetEnsembleClassifier
from handsyn.gestures.dynamic.startstop import StartStopSVM
from handsyn.gestures.dynamic.temporal import TemporalFeatureClassifier
from handsyn.gestures.dynamic.trajectory_classifier import TrajectoryPathClassifier
from handsyn.synergies.extraction import PosturalSynergies, TimeVaryingSynergies
from handsyn.hand.angles import flexion_angles
from handsyn.synergies.gesture_table import synthetic_gesture_profiles
from handsyn.synergies.new_user import NewUserSynergies
from handsyn.pls.law import PLSControlLaw
from handsyn.synergies.reconstruct import SparseSynergyReconstructor

FIXTURES = Path(__file__).parent / "fixtures"
FIX = FIXTURES / "static"
SKELETONS = FIXTURES / "skeletons" / "msr3d_small.npz"

# -- the one list of what scikit-learn's suite does not run, and why ---------------------------------------------
SKIPPED_BY_DESIGN: dict[str, str] = {
    "StaticGestureClassifier": "input is landmarks (n, 21, 2|3) plus optional handedness / image size",
    "SparseSynergyReconstructor": "input is velocity profiles (n_gestures, n_joints, T)",
    "TimeVaryingSynergies": "input is velocity profiles (n_gestures, n_joints, T)",
    "TemporalFeatureClassifier": "input is a list of feature sequences (T_i, F) of different lengths",
    "HMMGestureClassifier": "input is a list of feature sequences (T_i, F) of different lengths, or hmmlearn's "
                            "(X, lengths)",
    "TrajectoryPathClassifier": "input is a list of raw trajectories (T_i, 2|3) of different lengths",
    "DynamicGestureModel": "input is a list of raw sequences; predict returns (labels, scores)",
    "DiscreteHMM": "input is a list of integer symbol sequences or hmmlearn's (X, lengths); score takes one "
                   "sequence",
    "HmmlearnHMM": "input is a list of integer symbol sequences or hmmlearn's (X, lengths); score takes one "
                   "sequence",
    "FusedFeatures": "a row is skeleton frames (3 x joints x frames, joint-major) then hand values: its width and "
                     "layout are fixed by joint_names, n_frames and n_hand",
    "CommonGestureClassifier": "input is landmarks (n, 21, 2|3) plus optional image size / aspect",
    "EmgGestureClassifier": "input is a list of EmgRecording (samples, channels) at one rate, labelled by y or "
                            "by the recordings themselves",
    "NewUserSynergies": "input is a gallery (subjects, samples, joints); its output is adapt(samples, index), "
                        "one user's synergies",
    "BodySequenceRecognizer": "input is a list of skeleton sequences (T_i, J, 3) plus the J joint names",
    "MovingPoseClassifier": "input is a list of skeleton sequences (T_i, J, 3) in the order of joint_names",
    "PosePrototypeClassifier": "input is a list of skeleton sequences (T_i, J, 3) in the order of joint_names",
    "FusedPostureClassifier": "input is a list of fused rows (n_i, body + 32 hand values) per recording, hand angles "
                              "NaN where a hand is unseen",
}
"""Estimators whose tags make scikit-learn skip its data checks (``input_tags.two_d_array = False``)."""

CHECKED_ELSEWHERE: dict[str, str] = {
    "MotionNetClassifier": "input is a list of pose sequences (T_i, 63): the API checks run here, fit / predict / a "
                           "seeded clone refit (exact) in tests/test_dynamic_motion_net.py",
    "NetEnsembleClassifier": "input is a list of pose sequences (T_i, 63): the API checks run here, fit / predict / "
                             "save-load in tests/test_dynamic_motion_net.py",
}
"""Exported estimators whose data checks are in another test file, and why (their API checks run here)."""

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
_SUITE = [StartStopSVM(C=1.0), PosturalSynergies(), EnergyClassifier(max_iter=5), LMNN(max_iter=5),
          PLSControlLaw(n_components=2), RestThreshold()]


@parametrize_with_checks(_SUITE, expected_failed_checks=lambda est: EXPECTED_FAILED_CHECKS[type(est).__name__])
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


def _fused_posture_rows() -> tuple[tuple[Any, ...], dict[str, Any]]:
    # real MediaPipe Pose + Hands clips of the shared gesture video (scripts/fusion_recordings.py)
    s = read_skeleton_npz(FIXTURES / "skeletons" / "gesture_hands.npz")
    keep = np.flatnonzero(s.subjects <= 2)
    return ([fused_frame_rows(s.sequences[i], s.hands[i], s.joints) for i in keep], s.labels[keep]), {}


def _emg_recordings() -> tuple[tuple[Any, ...], dict[str, Any]]:
    # real 3DC slices, classes 0 / 7 / 8, labelled by their file names
    return ([read_3dc_file(i.path) for i in list_emg_files(FIXTURES / "emg" / "3dc" / "train", "3dc")],), {}


def _angle_gallery() -> tuple[tuple[Any, ...], dict[str, Any]]:
    # three recordings of 40 postures (flexion angles, rad): two stretches of the bundled video, the held-out
    # person's video
    a = np.load(FIXTURES / "robots" / "human_hand_video_200-349.npz")["world"]
    b = np.load(FIXTURES / "robots" / "gesture_test_video_every4.npz")["world_landmarks"]
    return (np.radians(flexion_angles(np.stack([a[:40], a[100:140], b[:40]]).astype(float))),), {}


def _skeleton_sequences(drop_lost: bool = False, subjects: int = 6) -> tuple[tuple[Any, ...], dict[str, Any]]:
    # real MSRAction3D sequences of three actions
    s = read_skeleton_npz(SKELETONS)
    keep = [i for i, subj in enumerate(s.subjects) if int(subj) <= subjects]
    seqs = [s.sequences[i] for i in keep]
    if drop_lost:
        seqs = [q[valid_frames(q)] for q in seqs]
    labels = np.asarray(s.labels)[keep]
    if drop_lost:
        return (seqs, labels), {}
    return (seqs, labels), {"joint_names": s.joints, "subjects": np.asarray(s.subjects)[keep]}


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
    "CommonGestureClassifier": (CommonGestureClassifier(n_augment=1, hidden=16), _landmarks,
                                ("predict", "predict_proba")),
    "EmgGestureClassifier": (EmgGestureClassifier(), _emg_recordings, ("predict", "score")),
    "NewUserSynergies": (NewUserSynergies(step=8), _angle_gallery, ("adapt",)),
    "BodySequenceRecognizer": (BodySequenceRecognizer(), lambda: _skeleton_sequences(subjects=3),
                               ("predict", "predict_proba")),
    "PosePrototypeClassifier": (PosePrototypeClassifier(joint_names=read_skeleton_npz(SKELETONS).joints,
                                                        n_prototypes=4),
                                lambda: _skeleton_sequences(drop_lost=True), ("predict", "predict_proba")),
    "MovingPoseClassifier": (MovingPoseClassifier(joint_names=read_skeleton_npz(SKELETONS).joints, n_neighbors=3),
                             lambda: _skeleton_sequences(drop_lost=True), ("predict", "predict_proba")),
    "FusedPostureClassifier": (FusedPostureClassifier(max_iter=20), _fused_posture_rows, ("predict", "predict_proba")),
}

API_CHECKS = (check_estimator_cloneable, check_estimator_tags_renamed, check_valid_tag_types, check_estimator_repr,
              check_no_attributes_set_in_init, check_parameters_default_constructible, check_get_params_invariance,
              check_set_params, check_do_not_raise_errors_in_init_or_set_params, check_mixin_order)


def test_every_shaped_estimator_is_listed_with_its_reason() -> None:
    assert set(SHAPED) == set(SKIPPED_BY_DESIGN)
    for name, (est, _, _) in SHAPED.items():
        assert type(est).__name__ == name and not get_tags(est).input_tags.two_d_array


@pytest.mark.parametrize("check", API_CHECKS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("name", sorted([*SHAPED, *CHECKED_ELSEWHERE]))
def test_sklearn_api_checks(name: str, check: Callable[..., None]) -> None:
    est = SHAPED[name][0] if name in SHAPED else {"MotionNetClassifier": MotionNetClassifier(),
                                                  "NetEnsembleClassifier": NetEnsembleClassifier()}[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        check(name, clone(est))


def _call(est: BaseEstimator, method: str, data: tuple[Any, ...]) -> Any:
    if method == "score" and isinstance(est, (DiscreteHMM, HmmlearnHMM)):
        return np.array([est.score(s) for s in data[0]])
    if method == "adapt":  # NewUserSynergies: the first subject as a new user, from every step-th sample
        index = np.arange(0, data[0].shape[1], est.step)
        syn = est.adapt(data[0][0][index], index)
        return syn.offset, syn.basis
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
    data, fit_kw = make_data()
    est = clone(proto)
    for method in methods:  # check_estimators_unfitted
        with pytest.raises(NotFittedError):
            _call(est, method, data)
    params = copy.deepcopy(est.get_params())
    before = set(vars(est))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert est.fit(*data, **fit_kw) is est  # check_estimators_fit_returns_self
    # check_dont_overwrite_parameters: parameters untouched, only private or trailing-underscore attributes added
    assert repr(est.get_params()) == repr(params)
    added = set(vars(est)) - before
    assert added and all(a.startswith("_") or a.endswith("_") for a in added), sorted(added)
    first = {m: _call(est, m, data) for m in methods}
    # check_fit_idempotent, and a clone of a fitted estimator is unfitted and refits to the same model
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        est.fit(*data, **fit_kw)
        again = clone(est)
        with pytest.raises(NotFittedError):
            _call(again, methods[0], data)
        again.fit(*data, **fit_kw)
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


def test_body_recognizer_predicts_in_the_training_joint_order_unless_told(tmp_path: Path) -> None:
    (X, y), kw = _skeleton_sequences(subjects=3)
    model = BodySequenceRecognizer("temporal-lda").fit(X, y, kw["joint_names"])
    assert model.joint_names_ == tuple(kw["joint_names"])
    np.testing.assert_array_equal(model.predict(X), model.predict(X, kw["joint_names"]))
    # the same sequences with their joints in reverse order, and the names to match
    flipped = [q[:, ::-1] for q in X]
    np.testing.assert_allclose(model.predict_proba(flipped, kw["joint_names"][::-1]), model.predict_proba(X))
    assert np.mean(model.predict(X) == y) > 0.9
    # a model file records the joints it reads, not the training order: the names must be given
    loaded, _ = load_body_model(save_body_model(model, tmp_path / "body.hsm"))
    with pytest.raises(InputError, match="give the joint names of the sequences"):
        loaded.predict(X)
    np.testing.assert_array_equal(loaded.predict(X, kw["joint_names"]), model.predict(X))


# -- no estimator escapes the checks ----------------------------------------------------------------------------
def _exported_estimators() -> tuple[dict[str, set[str]], list[str]]:
    """``{class name: modules exporting it}`` over the ``__all__`` of every public handsyn module, and the modules
    that could not be imported because a third-party package (an optional extra) is missing."""
    found: dict[str, set[str]] = {}
    missing = []
    for info in pkgutil.walk_packages(handsyn.__path__, "handsyn."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        try:
            module = importlib.import_module(info.name)
        except ModuleNotFoundError as exc:
            if (exc.name or "").split(".")[0] == "handsyn":
                raise
            missing.append(f"{info.name} (needs {exc.name})")
            continue
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name, None)
            if inspect.isclass(obj) and issubclass(obj, BaseEstimator) and obj.__module__.startswith("handsyn."):
                found.setdefault(obj.__name__, set()).add(info.name)
    return found, missing


def test_every_exported_estimator_is_checked() -> None:
    found, missing = _exported_estimators()
    suite = {type(e).__name__ for e in _SUITE}
    assert not (suite & set(SHAPED)) and not (set(CHECKED_ELSEWHERE) & (suite | set(SHAPED)))
    unchecked = {n: sorted(m) for n, m in found.items() if n not in suite | set(SHAPED) | set(CHECKED_ELSEWHERE)}
    assert not unchecked, f"estimators under no scikit-learn check (add them to this file): {unchecked}"
    assert all(CHECKED_ELSEWHERE.values()) and all(SKIPPED_BY_DESIGN.values())
    if missing:  # a core install: the estimators of the missing extras cannot be looked for
        pytest.skip(f"modules not importable without their extras: {', '.join(missing)}")
    # every listed estimator is still exported (a renamed one must not leave a stale entry)
    assert suite | set(SHAPED) | set(CHECKED_ELSEWHERE) == set(found)
