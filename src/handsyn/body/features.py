"""Upper-body posture features and their fusion with hand posture (Xiao et al., paper 004 section 4.2).

Body posture (Eq. 5-6): the descriptive joints (head, right shoulder, right elbow, right hand by default) minus the
reference joint (the middle of the two shoulders, ``shoulder_center``), 3 values each, in metres. Hand posture
(Eq. 3): joint angles -- the 15 flexion angles of :func:`handsyn.hand.flexion_angles` from MediaPipe landmarks, or
the columns of a glove table. Fusion (Eq. 7-8): every dimension min-max scaled with the training minimum and
maximum, then concatenated, hand first.

:class:`FusedFeatures` is the scikit-learn transformer. Its input is one flat row per sample: the J x 3 skeleton
coordinates (joint-major, in the order of ``joint_names``) followed by H hand values; :func:`fuse_inputs` builds it.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy.ndimage import median_filter
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from handsyn.datasets.landmark_table import world_landmarks_array
from handsyn.body.skeletons import joint_indices
from handsyn.errors import InputError
from handsyn.estimators import ShapedInputMixin
from handsyn.hand import flexion_angles

__all__ = ["DESCRIPTIVE_JOINTS", "REFERENCE_JOINT", "body_posture", "hand_posture", "hand_posture_by_frame",
           "fuse_inputs",
           "FusedFeatures", "valid_frames", "key_frames"]

DESCRIPTIVE_JOINTS: tuple[str, ...] = ("head", "right_shoulder", "right_elbow", "right_hand")
REFERENCE_JOINT = "shoulder_center"


def body_posture(frames: np.ndarray, joint_names: Sequence[str],
                 descriptive: Sequence[str] = DESCRIPTIVE_JOINTS, reference: str = REFERENCE_JOINT) -> np.ndarray:
    """Descriptive joints relative to the reference joint (Eq. 5-6).

    Parameters
    ----------
    frames : ndarray (n, J, 3)
        Skeleton frames, metres.
    joint_names : sequence of str (J,)
    descriptive : sequence of str (K,)
    reference : str

    Returns
    -------
    ndarray (n, 3K)
        ``J_s - J_r`` for each descriptive joint s, joint-major, metres.
    """
    f = np.asarray(frames, dtype=float)
    if f.ndim != 3 or f.shape[1:] != (len(joint_names), 3):
        raise InputError(f"skeleton frames of shape {f.shape}, expected (n, {len(joint_names)}, 3)")
    idx = joint_indices(joint_names, [*descriptive, reference], "the body posture feature")
    rel = f[:, idx[:-1]] - f[:, idx[-1:]]
    return rel.reshape(len(f), -1)


def hand_posture(landmarks: np.ndarray) -> np.ndarray:
    """Hand posture from MediaPipe landmarks (n, 21, 3): the 15 flexion angles in degrees, shape (n, 15)."""
    return flexion_angles(np.asarray(landmarks, dtype=float))


def hand_posture_by_frame(table: pd.DataFrame, n_frames: int, handedness: str = "Right") -> np.ndarray:
    """Hand posture per video frame from a landmark table (:func:`handsyn.capture.detect_landmarks`).

    Parameters
    ----------
    table : DataFrame
        Landmark table with ``frame``, ``handedness`` and world landmark columns.
    n_frames : int
        Frames of the video (rows of the result).
    handedness : str
        Whose hand ("Right": the subject's own right hand, the paper's glove hand).

    Returns
    -------
    ndarray (n_frames, 15)
        Flexion angles in degrees; NaN rows where that hand was not seen (drop them with the skeleton frame).
    """
    missing = [c for c in ("frame", "handedness") if c not in table.columns]
    if missing:
        raise InputError(f"landmark table lacks column(s) {', '.join(missing)}")
    rows = table[table["handedness"].astype(str) == handedness]
    rows = rows[(rows["frame"] >= 0) & (rows["frame"] < n_frames)].drop_duplicates("frame")
    out = np.full((n_frames, 15), np.nan)
    if len(rows):
        out[rows["frame"].to_numpy(dtype=int)] = hand_posture(world_landmarks_array(rows))
    return out


def fuse_inputs(frames: np.ndarray, hand: np.ndarray | None = None) -> np.ndarray:
    """Flat transformer input: skeleton (n, J, 3) -> (n, 3J), followed by hand values (n, H) when given."""
    f = np.asarray(frames, dtype=float)
    if f.ndim != 3 or f.shape[2] != 3:
        raise InputError(f"skeleton frames of shape {f.shape}, expected (n, joints, 3)")
    flat = f.reshape(len(f), -1)
    if hand is None:
        return flat
    h = np.asarray(hand, dtype=float)
    if h.ndim != 2 or len(h) != len(f):
        raise InputError(f"hand features of shape {h.shape} do not match {len(f)} skeleton frames")
    return np.hstack([flat, h])


class FusedFeatures(ShapedInputMixin, TransformerMixin, BaseEstimator):
    """Fused hand + upper-body feature vector with min-max scaling learned on the training set (Eq. 7-8).

    Parameters
    ----------
    joint_names : sequence of str (J,)
        Names of the skeleton joints of the input rows, in order.
    descriptive_joints : sequence of str (K,)
    reference_joint : str
    n_hand : int
        Hand values at the end of each input row (0: body only; 15 for MediaPipe flexion angles; 20 for the
        paper's CyberGlove joints).
    n_frames : int
        Skeleton frames per row (key frames of one gesture, each 3J values, in time order); the body features
        of all of them are concatenated.

    Attributes
    ----------
    data_min_, data_range_ : ndarray (H + 3K n_frames,)
        Training minimum and range of each raw fused dimension (a constant dimension gets range 1).
    n_features_in_ : int
        3J n_frames + H.
    """

    # a row is skeleton frames (3 x len(joint_names) x n_frames, joint-major) then n_hand values: its width and
    # layout are fixed by the parameters, so scikit-learn's random matrices of any width do not apply
    _input_kind = "rows"
    _input_name = "fused features"

    def __init__(self, joint_names: Sequence[str] = (), descriptive_joints: Sequence[str] = DESCRIPTIVE_JOINTS,
                 reference_joint: str = REFERENCE_JOINT, n_hand: int = 0, n_frames: int = 1):
        self.joint_names = joint_names
        self.descriptive_joints = descriptive_joints
        self.reference_joint = reference_joint
        self.n_hand = n_hand
        self.n_frames = n_frames

    def _raw(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        J, F = len(self.joint_names), int(self.n_frames)
        width = 3 * J * F
        if X.ndim != 2 or X.shape[1] != width + self.n_hand:
            raise InputError(f"fused input of shape {X.shape}, expected (n, {F} frame(s) x 3 x {J} joints + "
                             f"{self.n_hand} hand values = {width + self.n_hand})")
        if not np.isfinite(X).all():
            bad = np.flatnonzero(~np.isfinite(X).all(1))
            raise InputError(f"{len(bad)} input row(s) hold NaN or inf (first: row {bad[0]}); drop lost frames")
        frames = X[:, :width].reshape(len(X) * F, J, 3)
        body = body_posture(frames, self.joint_names, self.descriptive_joints, self.reference_joint)
        return np.hstack([X[:, width:], body.reshape(len(X), -1)])

    def fit(self, X: np.ndarray, y: object = None) -> "FusedFeatures":
        """Learn per-dimension minimum and maximum from training rows (n, 3J + H)."""
        # scikit-learn's type checks (complex, sparse, empty); the shape and NaN checks follow in _raw
        X = self._validate_shaped(X, dtype=np.float64, ensure_all_finite=False, ensure_min_features=0)
        raw = self._raw(X)
        self.data_min_ = raw.min(0)
        rng = raw.max(0) - self.data_min_
        self.data_range_ = np.where(rng > 1e-12, rng, 1.0)
        return self

    def transform(self, X: np.ndarray) -> np.ndarray:
        """Fused, scaled features (n, H + 3K); test values may fall outside [0, 1]."""
        check_is_fitted(self, "data_min_")
        return (self._raw(X) - self.data_min_) / self.data_range_


def valid_frames(seq: np.ndarray, idx: np.ndarray | None = None) -> np.ndarray:
    """Boolean mask (T,) of frames whose joints (all, or ``idx``) are finite."""
    s = np.asarray(seq, dtype=float)
    sub = s if idx is None else s[:, idx]
    return np.isfinite(sub).all(axis=(1, 2))


def key_frames(seq: np.ndarray, joint_names: Sequence[str], n: int = 1,
               descriptive: Sequence[str] = DESCRIPTIVE_JOINTS, reference: str = REFERENCE_JOINT,
               smooth: int = 5) -> np.ndarray:
    """Key frames of a skeleton sequence (T, J, 3) -> (n, J, 3).

    ``n = 1``: the peak frame, where the descriptive joints are farthest (relative to the reference) from their
    posture in the first valid frame -- the "key snapshot" of a gesture. ``n > 1``: the peak frame's posture is
    joined by evenly spaced frames in time, all in time order. Lost (NaN) frames are never chosen. The joints
    are first median-filtered over ``smooth`` frames, so a one-frame tracking glitch (which is far from
    everything) is not taken for the peak.
    """
    idx = joint_indices(joint_names, [*descriptive, reference], "key-frame selection")
    ok = np.flatnonzero(valid_frames(seq, idx))
    if len(ok) == 0:
        raise InputError("a sequence has no frame where all of " + ", ".join([*descriptive, reference])
                         + " are tracked")
    s = np.asarray(seq, dtype=float)[ok]
    if smooth > 1 and len(s) > 1:
        s = median_filter(s, size=(min(smooth, len(s)), 1, 1), mode="nearest")
    post = body_posture(s, joint_names, descriptive, reference)
    peak = int(np.argmax(np.linalg.norm(post - post[0], axis=1)))
    if n == 1:
        return s[[peak]]
    even = np.linspace(0, len(s) - 1, n).round().astype(int)
    pick = np.sort(np.r_[even[np.argsort(np.abs(even - peak))[1:]], peak])
    return s[pick]
