"""Moving-pose frame descriptors and nearest-neighbour frame votes for body-gesture sequences.

After Zanfir, Leordeanu & Sminchisescu, "The Moving Pose" (ICCV 2013): every frame of a skeleton sequence is
described by its normalised pose P, its velocity and its acceleration,

    d(t) = [P(t), a (P(t+1) - P(t-1)), b (P(t+2) + P(t-2) - 2 P(t))],

where P is the skeleton with the hip centre at the origin and every bone rescaled to a reference length (the
training data's median, in units of its median torso length, so people of any size and build share one pose
space), smoothed in time by a 5-tap binomial filter. A sequence is classified by letting each of its frames vote
for the classes of its ``n_neighbors`` nearest training frames; the score of a class is its share of the votes.
No temporal alignment is needed, so a sliding window of a live stream is classified exactly like a cut sequence.

The weights a = 7.5, b = 6 (per frame, at the training data's frame rate) and k = 5 were chosen by
leave-one-subject-out cross-validation over MSRAction3D's training subjects only (docs/body.md).
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

from handsyn.errors import InputError
from handsyn.estimators import ShapedInputMixin

__all__ = ["BONE_PARENTS", "ROOT", "skeleton_parents", "reference_bone_lengths", "sequence_labels", "bone_normalised",
           "moving_pose_descriptors", "MovingPoseClassifier"]

ROOT = "hip_center"
#: Parent of each joint in the Kinect v1 kinematic tree (the root, the hip centre, has none).
BONE_PARENTS: dict[str, str] = {
    "spine": "hip_center", "shoulder_center": "spine", "head": "shoulder_center",
    "left_shoulder": "shoulder_center", "left_elbow": "left_shoulder", "left_wrist": "left_elbow",
    "left_hand": "left_wrist",
    "right_shoulder": "shoulder_center", "right_elbow": "right_shoulder", "right_wrist": "right_elbow",
    "right_hand": "right_wrist",
    "left_hip": "hip_center", "left_knee": "left_hip", "left_ankle": "left_knee", "left_foot": "left_ankle",
    "right_hip": "hip_center", "right_knee": "right_hip", "right_ankle": "right_knee", "right_foot": "right_ankle",
}
_TORSO = ("shoulder_center", ROOT)
_SMOOTH = np.array([1.0, 4.0, 6.0, 4.0, 1.0]) / 16.0


def skeleton_parents(joint_names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Parent index of each joint and a root-first order.

    A joint's parent is its nearest ancestor in :data:`BONE_PARENTS` that ``joint_names`` holds; a joint outside
    the tree (e.g. a tracker's ``neck``) hangs from the hip centre.

    Returns
    -------
    parents : ndarray of int (J,)
        -1 for the root.
    order : ndarray of int (J,)
        Joint indices, every parent before its children.
    """
    names = list(joint_names)
    pos = {n: i for i, n in enumerate(names)}
    missing = [n for n in _TORSO if n not in pos]
    if missing:
        raise InputError(f"the moving-pose model needs joint(s) {', '.join(missing)}, which the skeleton lacks "
                         f"(it has: {', '.join(names)})")
    parents = np.full(len(names), -1, dtype=int)
    for i, n in enumerate(names):
        if n == ROOT:
            continue
        p = BONE_PARENTS.get(n, ROOT)
        while p not in pos:
            p = BONE_PARENTS.get(p, ROOT)
        parents[i] = pos[p]
    order, placed = [pos[ROOT]], {pos[ROOT]}
    while len(order) < len(names):
        for i in range(len(names)):
            if i not in placed and parents[i] in placed:
                order.append(i)
                placed.add(i)
    return parents, np.asarray(order, dtype=int)


def _bones(seq: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Bone vectors child - parent, (T, J, 3); zero for the root."""
    s = np.asarray(seq, dtype=float)
    b = s - s[:, np.maximum(parents, 0)]
    b[:, parents < 0] = 0.0
    return b


def sequence_labels(X: Sequence[np.ndarray], y: Sequence[Any]) -> np.ndarray:
    """Labels (n,) as str, one per sequence of ``X`` (an InputError when the counts differ)."""
    labels = np.asarray([str(v) for v in y])
    if len(labels) != len(X):
        raise InputError(f"{len(X)} sequences but {len(labels)} labels")
    return labels


def reference_bone_lengths(sequences: Sequence[np.ndarray], joint_names: Sequence[str]) -> np.ndarray:
    """Median length of every bone over all (finite) frames, in units of the median torso length; (J,), root 0."""
    parents, _ = skeleton_parents(joint_names)
    pos = {n: i for i, n in enumerate(joint_names)}
    frames = np.concatenate([np.asarray(s, dtype=float) for s in sequences])
    frames = frames[np.isfinite(frames).all(axis=(1, 2))]
    if len(frames) == 0:
        raise InputError("no valid frame to measure bone lengths from")
    lengths = np.median(np.linalg.norm(_bones(frames, parents), axis=2), axis=0)
    torso = float(np.median(np.linalg.norm(frames[:, pos["shoulder_center"]] - frames[:, pos[ROOT]], axis=1)))
    if not torso > 1e-6:
        raise InputError("the training skeletons have hip centre and shoulder centre at the same place")
    return lengths / torso


def bone_normalised(seq: np.ndarray, parents: np.ndarray, order: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Skeleton (T, J, 3) rebuilt root-first with the hip centre at the origin and bone j of length ``lengths[j]``.

    Each bone keeps its direction; a zero-length bone puts the child on its parent.
    """
    b = _bones(seq, parents)
    n = np.linalg.norm(b, axis=2, keepdims=True)
    unit = np.divide(b, n, out=np.zeros_like(b), where=n > 1e-9)
    # joint j = sum of the rescaled bones on its path from the root: one product with the path matrix
    return np.einsum("jk,tkc->tjc", _path_matrix(parents, order) * np.asarray(lengths, dtype=float)[None, :], unit)


def _path_matrix(parents: np.ndarray, order: np.ndarray) -> np.ndarray:
    """(J, J) matrix, [j, k] = 1 where bone k (joint k and its parent) lies on the root-to-j path."""
    J = len(parents)
    m = np.zeros((J, J))
    for j in order:
        if parents[j] >= 0:
            m[j] = m[parents[j]]
            m[j, j] = 1.0
    return m


def moving_pose_descriptors(pose: np.ndarray, velocity_weight: float, acceleration_weight: float) -> np.ndarray:
    """Frame descriptors (T, 3 F) of a pose sequence (T, F): smoothed pose, weighted velocity and acceleration.

    The sequence is padded by repeating its end frames, so every frame (also of a 1- or 2-frame sequence) gets a
    descriptor; velocities and accelerations are per frame.
    """
    x = np.asarray(pose, dtype=float)
    p = np.pad(x, ((2, 2), (0, 0)), mode="edge")
    x = sum(w * p[i:i + len(x)] for i, w in enumerate(_SMOOTH))
    p = np.pad(x, ((2, 2), (0, 0)), mode="edge")
    v = p[3:-1] - p[1:-3]
    a = p[4:] + p[:-4] - 2.0 * p[2:-2]
    return np.hstack([x, velocity_weight * v, acceleration_weight * a])


class MovingPoseClassifier(ShapedInputMixin, ClassifierMixin, BaseEstimator):
    """Skeleton sequences (lists of (T_i, J, 3), one joint order) -> labels, by moving-pose frame votes.

    Parameters
    ----------
    joint_names : sequence of str (J,)
        Names of the J joints of every input sequence (must include ``hip_center`` and ``shoulder_center``).
    n_neighbors : int
        Training frames each test frame votes for (5).
    velocity_weight, acceleration_weight : float
        a and b of the descriptor (7.5, 6).

    Attributes
    ----------
    classes_ : ndarray of str (C,)
    bone_lengths_ : ndarray (J,)
        Reference bone lengths, torso units.
    frames_ : ndarray (N, 9 J)
        Descriptors of every training frame (float32 values).
    frame_labels_ : ndarray of int (N,)
        Class index of each training frame.
    train_frames_, train_sq_norms_ : ndarray (N, 9 J), (N,)
        ``frames_`` as float64 and their squared norms (the search arrays).
    """

    _input_kind = "sequences"  # a list of (frames, joints, 3) sequences

    min_frames = 2

    def __init__(self, joint_names: Sequence[str] = (), n_neighbors: int = 5, velocity_weight: float = 7.5,
                 acceleration_weight: float = 6.0):
        self.joint_names = joint_names
        self.n_neighbors = n_neighbors
        self.velocity_weight = velocity_weight
        self.acceleration_weight = acceleration_weight

    def _check(self, X: Sequence[np.ndarray]) -> list[np.ndarray]:
        J = len(self.joint_names)
        out = []
        for i, s in enumerate(X):
            a = np.asarray(s, dtype=float)
            if a.ndim != 3 or a.shape[1:] != (J, 3):
                raise InputError(f"sequence {i}: shape {a.shape}, expected (frames, {J}, 3)")
            if len(a) < self.min_frames or not np.isfinite(a).all():
                raise InputError(f"sequence {i}: needs at least {self.min_frames} frames, all finite "
                                 f"(drop lost frames first), got {len(a)}")
            out.append(a)
        if not out:
            raise InputError("no sequence given")
        return out

    def frame_descriptors(self, seq: np.ndarray) -> np.ndarray:
        """Descriptors (T, 9 J) of one finite sequence (T, J, 3), with the fitted bone lengths."""
        key = (tuple(self.joint_names), tuple(np.asarray(self.bone_lengths_, dtype=float).tolist()))
        tree = getattr(self, "_tree", None)
        if tree is None or tree[0] != key:   # the skeleton tree and the rescaled path matrix, once per fit
            parents, order = skeleton_parents(self.joint_names)
            path = _path_matrix(parents, order) * np.asarray(self.bone_lengths_, dtype=float)[None, :]
            tree = self._tree = (key, parents, path)
        _, parents, path = tree
        b = _bones(seq, parents)
        n = np.linalg.norm(b, axis=2, keepdims=True)
        unit = np.divide(b, n, out=np.zeros_like(b), where=n > 1e-9)
        pose = np.einsum("jk,tkc->tjc", path, unit).reshape(len(seq), -1)   # = bone_normalised(...)
        return moving_pose_descriptors(pose, self.velocity_weight, self.acceleration_weight)

    def fit(self, X: Sequence[np.ndarray], y: Sequence[Any]) -> "MovingPoseClassifier":
        """Fit from finite sequences (list of (T_i, J, 3)) and labels (n,)."""
        X = self._check(X)
        if not isinstance(self.n_neighbors, int | np.integer) or self.n_neighbors < 1:
            raise InputError(f"n_neighbors must be a positive integer, got {self.n_neighbors!r}")
        labels = sequence_labels(X, y)
        self.classes_ = np.unique(labels)
        self.bone_lengths_ = reference_bone_lengths(X, self.joint_names)
        F = [self.frame_descriptors(s) for s in X]
        self.frames_ = np.vstack(F).astype(np.float32)
        self.frame_labels_ = np.concatenate([np.full(len(f), c) for f, c in
                                             zip(F, np.searchsorted(self.classes_, labels))])
        if self.n_neighbors > len(self.frames_):
            raise InputError(f"n_neighbors {self.n_neighbors} exceeds the {len(self.frames_)} training frames")
        self._index()
        return self

    def _index(self) -> None:
        """The search arrays: training frames as float64 and their squared norms."""
        self.train_frames_ = self.frames_.astype(float)
        self.train_sq_norms_ = np.einsum("ij,ij->i", self.train_frames_, self.train_frames_)

    def neighbours(self, descriptors: np.ndarray) -> np.ndarray:
        """Indices (n, k) of the k nearest training frames (Euclidean) of each descriptor (n, 9 J), in no order.

        Brute force by one matrix product, |x - y|^2 = |y|^2 - 2 x.y (+ |x|^2, the same for every y): at this
        size (11 000 x 180) it costs a few milliseconds for a 40-frame window, where scikit-learn's
        NearestNeighbors spends about as much on per-call overhead as on the search.
        """
        check_is_fitted(self, "train_frames_")
        q = np.asarray(descriptors, dtype=float)
        d2 = self.train_sq_norms_[None, :] - 2.0 * (q @ self.train_frames_.T)
        k = self.n_neighbors
        return np.argpartition(d2, k - 1, axis=1)[:, :k]

    #: Frames on each side whose descriptor depends on the sequence's ends (smoothing +-2, then differences +-2).
    context = 4

    def frame_votes(self, seq: np.ndarray) -> np.ndarray:
        """Votes (T, C) of each frame of one finite sequence (T, J, 3): neighbours per class, rows sum to k."""
        check_is_fitted(self, "train_frames_")
        return self.descriptor_votes(self.frame_descriptors(seq))

    def descriptor_votes(self, descriptors: np.ndarray) -> np.ndarray:
        """Votes (n, C) of frame descriptors (n, 9 J) from :meth:`frame_descriptors`."""
        lab = self.frame_labels_[self.neighbours(descriptors)]
        votes = np.zeros((len(lab), len(self.classes_)))
        np.add.at(votes, (np.repeat(np.arange(len(lab)), lab.shape[1]), lab.ravel()), 1.0)
        return votes

    def predict_proba(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Vote shares (n, C) in :attr:`classes_` order."""
        check_is_fitted(self, "train_frames_")
        X = self._check(X)
        v = np.stack([self.frame_votes(s).sum(0) for s in X])
        return v / v.sum(1, keepdims=True)

    def predict(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Class with most frame votes per sequence (n,); ties go to the first class in :attr:`classes_`."""
        best = self.predict_proba(X).argmax(1)
        return self.classes_[best]
