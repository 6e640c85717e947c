"""Recognise whole body-gesture sequences (a wave, a bow) from skeleton recordings or a live stream.

Three descriptor families, chosen by ``method``:

- ``moving-pose`` (default): every frame's bone-length-normalised pose, velocity and acceleration, and votes of
  each frame's nearest training frames (:class:`~handsyn.gestures.body.moving_pose.MovingPoseClassifier`).
  Chosen by leave-one-subject-out cross-validation over MSRAction3D's training (odd) subjects (docs/body.md).
- ``temporal-lda``, ``temporal-logreg``: every frame's joints relative to the hip centre, divided by the
  person's torso length (median shoulder-centre to hip-centre distance, so people of any size match), are
  summarised by :func:`handsyn.gestures.dynamic.temporal.temporal_descriptor` (key frames, statistics and a
  velocity pyramid) and classified by :class:`~handsyn.gestures.dynamic.temporal.TemporalFeatureClassifier`
  (the default before moving-pose).
- ``keyframe-energy``, ``keyframe-knn``: the paper's static recogniser -- the sequence's peak key frame
  (:func:`~handsyn.gestures.body.features.key_frames`), the fused descriptive-joint features
  (:class:`~handsyn.gestures.body.features.FusedFeatures`) and the energy-based LMNN classifier or kNN-LMNN.

Lost frames (any NaN in the joints a model uses) are dropped before the descriptor; a sequence left with fewer
frames than the method needs raises :class:`~handsyn.errors.InputError` naming it.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import Pipeline
from sklearn.utils.validation import check_is_fitted

from handsyn.datasets.skeletons import joint_indices
from handsyn.errors import InputError
from handsyn.gestures.body.energy import EnergyClassifier
from handsyn.gestures.body.features import DESCRIPTIVE_JOINTS, REFERENCE_JOINT, FusedFeatures, key_frames, valid_frames
from handsyn.gestures.body.lmnn import LMNN
from handsyn.gestures.body.moving_pose import MovingPoseClassifier
from handsyn.gestures.dynamic.temporal import TemporalFeatureClassifier

__all__ = ["BODY_METHODS", "BodySequenceRecognizer", "normalised_body_frames"]

BODY_METHODS: tuple[str, ...] = ("moving-pose", "temporal-lda", "temporal-logreg", "keyframe-energy",
                                  "keyframe-knn")
ROOT_JOINT, NECK_JOINT = "hip_center", "shoulder_center"


def normalised_body_frames(seq: np.ndarray, joint_names: Sequence[str], use: Sequence[str]) -> np.ndarray:
    """Per-frame body features of one sequence (T, J, 3) -> (T', 3 len(use)).

    Joints ``use`` relative to the hip centre, divided by the median torso length; frames with a NaN in these
    joints are dropped (T' <= T).
    """
    idx = joint_indices(joint_names, [*use, ROOT_JOINT, NECK_JOINT], "the body sequence recogniser")
    s = np.asarray(seq, dtype=float)[:, idx]
    s = s[valid_frames(s)]
    if len(s) == 0:
        return np.zeros((0, 3 * len(use)))
    root, neck = s[:, -2:-1], s[:, -1]
    torso = float(np.median(np.linalg.norm(neck - root[:, 0], axis=1)))
    if not torso > 1e-6:
        raise InputError("a sequence has hip centre and shoulder centre at the same place (torso length 0)")
    return ((s[:, :-2] - root) / torso).reshape(len(s), -1)


class BodySequenceRecognizer(ClassifierMixin, BaseEstimator):
    """Skeleton sequence -> gesture label.

    Parameters
    ----------
    method : one of :data:`BODY_METHODS`
    joints : sequence of str, optional
        Joints the moving-pose and temporal methods use (default: every joint of the training data).
    descriptive_joints, reference_joint :
        The key-frame methods' body features (paper: head, right shoulder, right elbow, right hand vs the
        shoulder centre).
    k : int
        Neighbours of the key-frame methods (3).
    n_neighbors : int
        Neighbours each frame votes for in the moving-pose method (5).

    Attributes
    ----------
    classes_ : ndarray of str (C,)
    joints_ : tuple of str
        Joint names the model reads, looked up by name in each input.
    estimator_ : MovingPoseClassifier, TemporalFeatureClassifier or sklearn Pipeline
    """

    def __init__(self, method: str = "moving-pose", joints: Sequence[str] | None = None,
                 descriptive_joints: Sequence[str] = DESCRIPTIVE_JOINTS, reference_joint: str = REFERENCE_JOINT,
                 k: int = 3, n_neighbors: int = 5):
        self.method = method
        self.joints = joints
        self.descriptive_joints = descriptive_joints
        self.reference_joint = reference_joint
        self.k = k
        self.n_neighbors = n_neighbors

    @property
    def min_frames(self) -> int:
        """Valid frames a sequence needs: 2 for the moving-pose and temporal methods (velocities), 1 for the
        key-frame ones."""
        return 1 if self.method.startswith("keyframe") else 2

    def _check_method(self) -> None:
        if self.method not in BODY_METHODS:
            raise InputError(f"unknown body method {self.method!r}; use {', '.join(BODY_METHODS)}")

    def _descriptor_input(self, sequences: Sequence[np.ndarray], joint_names: Sequence[str],
                          ids: Sequence[str] | None) -> Any:
        ids = list(ids) if ids is not None else [f"sequence {i}" for i in range(len(sequences))]
        if len(sequences) == 0:
            raise InputError("no sequence given")
        if self.method == "moving-pose":
            idx = joint_indices(joint_names, self.joints_, "the moving-pose model")
            out = []
            for i, s in zip(ids, sequences):
                f = np.asarray(s, dtype=float)[:, idx]
                f = f[valid_frames(f)]
                if len(f) < self.min_frames:
                    raise InputError(f"{i}: {len(f)} valid frame(s) (of {len(s)}); the {self.method} method needs "
                                     f"at least {self.min_frames}")
                out.append(f)
            return out
        if self.method.startswith("temporal"):
            out = []
            for i, s in zip(ids, sequences):
                f = normalised_body_frames(s, joint_names, self.joints_)
                if len(f) < self.min_frames:
                    raise InputError(f"{i}: {len(f)} valid frame(s) (of {len(s)}); the {self.method} method needs "
                                     f"at least {self.min_frames}")
                out.append(f)
            return out
        need = [*self.descriptive_joints, self.reference_joint]
        idx = joint_indices(joint_names, need, f"the {self.method} model")
        rows = []
        for i, s in zip(ids, sequences):
            try:
                kf = key_frames(np.asarray(s, dtype=float)[:, idx], need, 1, self.descriptive_joints,
                                self.reference_joint)
            except InputError as exc:
                raise InputError(f"{i}: {exc}") from None
            rows.append(kf.reshape(-1))
        return np.stack(rows)

    def fit(self, sequences: Sequence[np.ndarray], labels: Sequence[Any], joint_names: Sequence[str],
            ids: Sequence[str] | None = None) -> "BodySequenceRecognizer":
        """Fit from skeleton sequences (list of (T_i, J, 3)), labels (n,) and the J joint names."""
        self._check_method()
        y = np.asarray([str(v) for v in labels])
        if len(y) != len(sequences):
            raise InputError(f"{len(sequences)} sequences but {len(y)} labels")
        if len(np.unique(y)) < 2:
            raise InputError(f"need at least 2 gesture classes to train, got {sorted(set(y))}")
        if not self.method.startswith("keyframe"):
            self.joints_ = tuple(self.joints) if self.joints is not None else tuple(joint_names)
        else:
            self.joints_ = (*self.descriptive_joints, self.reference_joint)
        D = self._descriptor_input(sequences, joint_names, ids)
        if self.method == "moving-pose":
            self.estimator_ = MovingPoseClassifier(self.joints_, n_neighbors=self.n_neighbors).fit(D, y)
        elif self.method.startswith("temporal"):
            clf = "lda" if self.method == "temporal-lda" else "logreg"
            self.estimator_ = TemporalFeatureClassifier(classifier=clf, **({"alpha": 10.0} if clf == "logreg"
                                                                           else {})).fit(D, y)
        else:
            self.estimator_ = self._keyframe_pipeline().fit(D, y)
        self.classes_ = np.asarray(self.estimator_.classes_, dtype=str)
        return self

    def _keyframe_pipeline(self) -> Any:
        feat = FusedFeatures(joint_names=self.joints_, descriptive_joints=self.descriptive_joints,
                             reference_joint=self.reference_joint)
        last = EnergyClassifier(k=self.k) if self.method == "keyframe-energy" else None
        if last is None:
            return Pipeline([("features", feat), ("map", LMNN(k=self.k)),
                             ("clf", KNeighborsClassifier(n_neighbors=self.k))])
        return Pipeline([("features", feat), ("clf", last)])

    def predict_proba(self, sequences: Sequence[np.ndarray], joint_names: Sequence[str],
                      ids: Sequence[str] | None = None) -> np.ndarray:
        """Per-class scores (n, C) in :attr:`classes_` order (probabilities, frame-vote shares for moving-pose, or
        softmax of negative energies)."""
        check_is_fitted(self, "estimator_")
        D = self._descriptor_input(sequences, joint_names, ids)
        return np.asarray(self.estimator_.predict_proba(D), dtype=float)

    def predict(self, sequences: Sequence[np.ndarray], joint_names: Sequence[str],
                ids: Sequence[str] | None = None) -> np.ndarray:
        """Best label per sequence (n,)."""
        return self.classes_[self.predict_proba(sequences, joint_names, ids).argmax(1)]
