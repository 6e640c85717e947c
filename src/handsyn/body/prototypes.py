"""Compact moving-pose model: class prototypes of the moving-pose frame descriptors and naive-Bayes nearest-neighbour
sequence scores (no stored training frames).

Every frame is described as in :mod:`handsyn.body.moving_pose` (bone-normalised pose, velocity, acceleration).
Training keeps, per class, ``n_prototypes`` k-means centres of that class's frame descriptors (instead of every
training frame). A sequence's distance to class c is the mean over its frames of the Euclidean distance to c's
nearest prototype (naive-Bayes nearest neighbour, Boiman et al. 2008); the class with the smallest wins. The ratio
of the best class's distance to the second best's is the sequence's *novelty* (near 1: no taught class fits it
clearly better than another), which the open-set rejection of
:class:`~handsyn.body.sequences.BodySequenceRecognizer` thresholds. That ratio was chosen over the best distance
itself, the distance over the class's typical training distance, the share of frames agreeing with the winner and
one minus the softmax score, by the rate at the balanced operating point on held-out subjects and left-out
classes of MSRAction3D's odd subjects and UTKinect's subjects 1-6 (69 / 69 % and 67 / 66 %; the best distance:
60 / 60 and 55 / 55 %).

Defaults chosen by leave-one-subject-out cross-validation over MSRAction3D's training (odd) subjects only
(docs/body.md): 128 prototypes per class (89.4 % inner, against 87.0 % with 64 and 87.7 % with 32, and 89.1 % for
the moving-pose frame votes over all 11 000 training frames), distances summed as Euclidean (not squared: 86.6 %
with 64 prototypes, 88.0 % with 128). Velocity and acceleration weights are moving-pose's.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.utils.validation import check_is_fitted

from handsyn.body.moving_pose import MovingPoseClassifier, reference_bone_lengths, sequence_labels
from handsyn.errors import InputError

__all__ = ["PosePrototypeClassifier", "N_PROTOTYPES"]

#: Prototypes per class (inner leave-one-odd-subject-out on MSRAction3D, see the module docstring).
N_PROTOTYPES = 128


def _kmeans_centres(X: np.ndarray, k: int, seed: int) -> np.ndarray:
    """``k`` k-means centres of the rows of ``X`` (all rows when there are at most ``k``)."""
    if len(X) <= k:
        return X.copy()
    from sklearn.cluster import KMeans   # loaded only to train

    return KMeans(n_clusters=k, n_init=1, random_state=seed).fit(X).cluster_centers_


class PosePrototypeClassifier(MovingPoseClassifier):
    """Moving-pose frame descriptors -> per-class k-means prototypes -> nearest-prototype sequence distances.

    Parameters
    ----------
    joint_names : sequence of str (J,)
        Joint names of the input sequences (vocabulary names, :mod:`handsyn.body.joint_names`; ``hip_center`` and
        ``shoulder_center`` among them).
    n_prototypes : int
        k-means centres kept per class (:data:`N_PROTOTYPES`); a class with fewer training frames keeps them all.
    velocity_weight, acceleration_weight : float
        As in :class:`~handsyn.body.moving_pose.MovingPoseClassifier`.
    random_state : int
        Seed of the k-means initialisation.

    Attributes
    ----------
    classes_ : ndarray of str (C,)
    bone_lengths_ : ndarray (J,)
        Reference bone lengths, torso units.
    prototypes_ : ndarray (P, 9 J), float32
        Prototypes, grouped by class in :attr:`classes_` order.
    prototype_labels_ : ndarray of int (P,)
        Class index of each prototype (non-decreasing).
    train_frames_, train_sq_norms_ : ndarray (P, 9 J), (P,)
        The search arrays: ``prototypes_`` (float32) and their squared norms.
    temperature_ : float
        Scale of :meth:`predict_proba`'s softmax over negative class distances: the median nearest-prototype
        distance of the training frames, divided by 10.
    train_ratio_ : float
        Median :meth:`novelty_from_distances` of the training sequences (best over second-best class distance,
        resubstitution): how sure the model is of what it was taught, the scale of its two-model novelty term
        (:mod:`handsyn.body.novelty`).
    """

    _input_kind = "sequences"
    min_frames = 2

    def __init__(self, joint_names: Sequence[str] = (), n_prototypes: int = N_PROTOTYPES,
                 velocity_weight: float = 7.5, acceleration_weight: float = 6.0, random_state: int = 0):
        self.joint_names = joint_names
        self.n_prototypes = n_prototypes
        self.velocity_weight = velocity_weight
        self.acceleration_weight = acceleration_weight
        self.random_state = random_state

    def fit(self, X: Sequence[np.ndarray], y: Sequence[Any]) -> "PosePrototypeClassifier":
        """Fit from finite sequences (list of (T_i, J, 3)) and labels (n,)."""
        X = self._check(X)
        k = self.n_prototypes
        if not isinstance(k, int | np.integer) or isinstance(k, bool) or k < 1:
            raise InputError(f"n_prototypes must be a positive integer, got {k!r}")
        labels = sequence_labels(X, y)
        self.classes_ = np.unique(labels)
        self.bone_lengths_ = reference_bone_lengths(X, self.joint_names)
        F = [self.frame_descriptors(s) for s in X]
        lab = np.searchsorted(self.classes_, labels)
        protos, plab = [], []
        for c in range(len(self.classes_)):
            Xc = np.vstack([f for f, l in zip(F, lab) if l == c])
            centres = _kmeans_centres(Xc, int(k), int(self.random_state))
            protos.append(centres)
            plab.append(np.full(len(centres), c))
        self.prototypes_ = np.vstack(protos).astype(np.float32)
        self.prototype_labels_ = np.concatenate(plab).astype(int)
        self._index()
        fd = [self.frame_distances(f) for f in F]
        nearest = np.concatenate([d.min(1) for d in fd])
        self.temperature_ = max(float(np.median(nearest)) / 10.0, 1e-6)
        # the model's own confidence on its training sequences: the scale of its novelty term (handsyn.body.novelty)
        self.train_ratio_ = float(np.median(self.novelty_from_distances(np.stack([d.mean(0) for d in fd]))))
        return self

    def _index(self) -> None:
        """Search arrays: the prototypes (float32), their squared norms and each class's first row."""
        # centred on the prototypes' mean: smaller norms, less float32 cancellation in |x|^2 - 2 x.p + |p|^2
        self._centre = self.prototypes_.astype(float).mean(0)
        self.train_frames_ = np.ascontiguousarray(self.prototypes_ - self._centre, dtype=np.float32)
        self.train_sq_norms_ = np.einsum("ij,ij->i", self.train_frames_, self.train_frames_)
        self._starts = np.searchsorted(self.prototype_labels_, np.arange(len(self.classes_)))

    def frame_distances(self, descriptors: np.ndarray) -> np.ndarray:
        """Euclidean distance (n, C) of each frame descriptor (n, 9 J) to each class's nearest prototype."""
        check_is_fitted(self, "train_frames_")
        q = (np.asarray(descriptors, dtype=float) - self._centre).astype(np.float32)   # float32: half the time
        d2 = self.train_sq_norms_[None, :] - 2.0 * (q @ self.train_frames_.T) + np.einsum("ij,ij->i", q, q)[:, None]
        return np.sqrt(np.maximum(np.minimum.reduceat(d2, self._starts, axis=1), 0.0)).astype(float)

    def sequence_distances(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Mean over frames of :meth:`frame_distances`, per sequence (n, C), descriptor units."""
        check_is_fitted(self, "train_frames_")
        X = self._check(X)
        return np.stack([self.frame_distances(self.frame_descriptors(s)).mean(0) for s in X])

    def scores_from_distances(self, distances: np.ndarray) -> np.ndarray:
        """Softmax (n, C) of negative class distances (n, C) over :attr:`temperature_`."""
        z = -(np.asarray(distances, dtype=float) - np.min(distances, axis=-1, keepdims=True)) / self.temperature_
        e = np.exp(z)
        return e / e.sum(-1, keepdims=True)

    @staticmethod
    def novelty_from_distances(distances: np.ndarray) -> np.ndarray:
        """Novelty (...,) of class distances (..., C): best over second-best distance, in [0, 1] (1: the two best
        classes fit equally well; with one class, the best distance itself)."""
        d = np.sort(np.asarray(distances, dtype=float), axis=-1)
        if d.shape[-1] < 2:
            return d[..., 0]
        return d[..., 0] / np.maximum(d[..., 1], 1e-12)

    def novelty(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """How unlike any one taught class each sequence is (n,): :meth:`novelty_from_distances`."""
        return self.novelty_from_distances(self.sequence_distances(X))

    def predict_proba(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Scores (n, C) in :attr:`classes_` order (:meth:`scores_from_distances`)."""
        return self.scores_from_distances(self.sequence_distances(X))

    def predict(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Class of the smallest mean nearest-prototype distance per sequence (n,)."""
        best = self.sequence_distances(X).argmin(1)   # first: NotFittedError before fit
        return self.classes_[best]
