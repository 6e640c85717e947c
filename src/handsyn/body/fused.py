"""Hand + body fusion inside a trained model (paper 004, Xiao et al., §4.2): one camera's MediaPipe Pose and Hands.

The paper fuses a CyberGlove's finger angles with a Kinect's arm and head joints: each dimension min-max scaled
on the training set (Eq. 7), the two vectors concatenated (Eq. 8), LMNN and the energy-based classifier on top.
Here both parts come from one camera (:class:`handsyn.body.pose.PoseHandsTracker`), per frame:

- **body**: the descriptive joints (:data:`FUSED_BODY_JOINTS`: head and both arms) relative to the shoulder
  centre (:func:`handsyn.body.features.body_posture`), 3 K values in metres;
- **hands**: for each of the subject's own hands (left, right; :data:`~handsyn.body.pose.HAND_SIDES`) a presence
  flag (1 seen, 0 not) and its 15 flexion angles in degrees (:func:`handsyn.hand.angles.flexion_angles` of the
  world landmarks), :data:`HAND_VALUES` = 32 values.

A hand not seen in a frame is explicit: its flag is 0 and its angles are set to that hand's mean training
angles (stored in the model), so an absent hand is "no information about the fingers" and the flag alone tells
it apart -- never silent zeros (0 degrees would be a straight, open hand). A frame whose body joints are lost is
dropped. After the min-max scaling each part is divided by the square root of its width and the hand part
multiplied by ``hand_weight``, so at ``hand_weight = 1`` the two parts weigh the same in the distance whatever
their sizes (7 joints x 3 against 32 hand values); :class:`~handsyn.body.sequences.BodySequenceRecognizer`
chooses ``hand_weight`` by a subject-disjoint inner cross-validation (:data:`HAND_WEIGHTS`).
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

from handsyn.body.energy import EnergyClassifier
from handsyn.body.features import body_posture
from handsyn.errors import InputError
from handsyn.estimators import ShapedInputMixin
from handsyn.hand.angles import flexion_angles

__all__ = ["FUSED_BODY_JOINTS", "FUSED_REFERENCE_JOINT", "HAND_VALUES", "HAND_WEIGHTS", "FUSED_PARTS",
           "hand_frame_features", "fused_frame_rows", "FusedPostureClassifier"]

#: The body part of the fused feature: head and both arms, relative to :data:`FUSED_REFERENCE_JOINT`.
FUSED_BODY_JOINTS: tuple[str, ...] = ("head", "left_shoulder", "left_elbow", "left_hand", "right_shoulder",
                                      "right_elbow", "right_hand")
FUSED_REFERENCE_JOINT = "shoulder_center"
N_ANGLES = 15
#: Hand values per frame: for the left then the right hand, a presence flag and 15 flexion angles.
HAND_VALUES = 2 * (1 + N_ANGLES)
#: The hand part's weights the inner cross-validation chooses among (1: both parts weigh the same).
HAND_WEIGHTS: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0)
#: Which parts a model reads: both (fusion), or one of them alone (the ablations of docs/fusion.md).
FUSED_PARTS: tuple[str, ...] = ("both", "body", "hands")


def hand_frame_features(hands: np.ndarray) -> np.ndarray:
    """Per-frame hand values (T, 32) of hand world landmarks (T, 2, 21, 3) (left, right; NaN: not seen).

    For each hand: a presence flag (1.0 / 0.0) then its 15 flexion angles in degrees, NaN where not seen (the
    model fills them, see the module docstring).
    """
    h = np.asarray(hands, dtype=float)
    if h.ndim != 4 or h.shape[1:] != (2, 21, 3):
        raise InputError(f"hand landmarks of shape {h.shape}, expected (frames, 2 hands, 21, 3)")
    out = np.full((len(h), HAND_VALUES), np.nan)
    for side in range(2):
        seen = np.isfinite(h[:, side]).all(axis=(1, 2))
        base = side * (1 + N_ANGLES)
        out[:, base] = seen.astype(float)
        if seen.any():
            out[seen, base + 1:base + 1 + N_ANGLES] = flexion_angles(h[seen, side])
    return out


def fused_frame_rows(frames: np.ndarray, hands: np.ndarray, joint_names: Sequence[str],
                     body_joints: Sequence[str] = FUSED_BODY_JOINTS,
                     reference: str = FUSED_REFERENCE_JOINT) -> np.ndarray:
    """Raw fused rows (T, 3K + 32) of skeleton frames (T, J, 3) and their hands (T, 2, 21, 3): body posture
    (metres, relative to ``reference``) then :func:`hand_frame_features`. Frames must have their body joints."""
    f = np.asarray(frames, dtype=float)
    if len(f) != len(hands):
        raise InputError(f"{len(f)} skeleton frames but {len(hands)} hand frames")
    return np.hstack([body_posture(f, joint_names, body_joints, reference), hand_frame_features(hands)])


def _hand_columns(n_body: int) -> tuple[np.ndarray, np.ndarray]:
    """Column indices of the presence flags (2,) and of the angles (2, 15) in a row of ``n_body`` body values."""
    flags = n_body + np.arange(2) * (1 + N_ANGLES)
    return flags, flags[:, None] + 1 + np.arange(N_ANGLES)[None, :]


class FusedPostureClassifier(ShapedInputMixin, ClassifierMixin, BaseEstimator):
    """The paper's recogniser on fused per-frame rows: min-max scaling, part weights, LMNN + energy classifier.

    A sample is one recording (sequence) of a static gesture: a few of its frames, each a raw fused row
    (:func:`fused_frame_rows`). Training fits on every row; a recording's energy for each class is the mean of
    its rows' energies, its class the one of least energy, its scores the softmax of the negative energies over
    :attr:`temperature_`, and its novelty the least energy over the second least (:meth:`novelty_from_energies`).

    Parameters
    ----------
    n_body : int
        Body values at the start of each row (3 x the body joints; 21 for :data:`FUSED_BODY_JOINTS`).
    hand_weight : float
        Weight of the hand part after scaling (module docstring); > 0.
    parts : ``"both"``, ``"body"`` or ``"hands"``
        The parts read: the fusion, or one part alone.
    k, mu, max_iter : see :class:`~handsyn.body.energy.EnergyClassifier`.

    Attributes
    ----------
    hand_mean_ : ndarray (2, 15)
        Mean training angles of each hand where seen (0 for a hand never seen): what an unseen hand's angles are.
    data_min_, data_range_ : ndarray (n_body + 32,)
        Training minimum and range of each raw value (range 1 where constant).
    weights_ : ndarray (n_body + 32,)
        Per-column weight after scaling (0: a part not read).
    clf_ : EnergyClassifier
        Fitted on the weighted columns (weight > 0).
    temperature_ : float
        Median margin (second least minus least energy) of the training rows: the energy scale of the scores.
    classes_ : ndarray of str (C,)
    n_features_in_ : int
        n_body + 32.
    """

    # a sample is a list of raw fused rows (n_i, n_body + 32) of one recording
    _input_kind = "sequences"
    _input_name = "fused rows"

    def __init__(self, n_body: int = 3 * len(FUSED_BODY_JOINTS), hand_weight: float = 1.0, parts: str = "both",
                 k: int = 3, mu: float = 0.5, max_iter: int = 200):
        self.n_body = n_body
        self.hand_weight = hand_weight
        self.parts = parts
        self.k = k
        self.mu = mu
        self.max_iter = max_iter

    def _rows(self, X: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """All rows stacked (N, D) and the sequence index of each (N,)."""
        if isinstance(X, np.ndarray) and X.ndim == 2:
            raise InputError(f"{self._input_name}: expected a list of (rows, {self.n_body + HAND_VALUES}) arrays, one "
                             f"per recording, got one matrix of shape {X.shape}")
        width = int(self.n_body) + HAND_VALUES
        rows, owner = [], []
        for i, x in enumerate(X):
            a = np.asarray(x, dtype=float)
            if a.ndim != 2 or a.shape[1] != width or len(a) == 0:
                raise InputError(f"{self._input_name}: recording {i} has shape {a.shape}, expected (rows >= 1, "
                                 f"{self.n_body} body + {HAND_VALUES} hand values = {width})")
            rows.append(a)
            owner.append(np.full(len(a), i))
        if not rows:
            raise InputError(f"{self._input_name}: no recording given")
        R = np.vstack(rows)
        flags, _ = _hand_columns(int(self.n_body))
        fixed = np.ones(width, dtype=bool)
        fixed[flags[:, None] + 1 + np.arange(N_ANGLES)] = False   # angles may be NaN (hand not seen)
        if not np.isfinite(R[:, fixed]).all() or np.isinf(R).any():
            raise InputError(f"{self._input_name}: body values or presence flags hold NaN or inf (drop frames whose "
                             f"body joints are lost)")
        if not np.isin(R[:, flags], (0.0, 1.0)).all():
            raise InputError(f"{self._input_name}: hand presence flags must be 0 or 1")
        return R, np.concatenate(owner)

    def _filled(self, R: np.ndarray) -> np.ndarray:
        """Rows with each unseen hand's angles set to :attr:`hand_mean_` (the flag says it was not seen)."""
        out = R.copy()
        flags, angles = _hand_columns(int(self.n_body))
        for side in range(2):
            unseen = out[:, flags[side]] == 0.0
            out[np.ix_(unseen, angles[side])] = self.hand_mean_[side]
        if not np.isfinite(out).all():
            raise InputError(f"{self._input_name}: a hand marked seen has NaN angles")
        return out

    def fit(self, X: Sequence[np.ndarray], y: Sequence[Any]) -> "FusedPostureClassifier":
        """Fit from recordings' raw rows (list of (n_i, n_body + 32)) and one label per recording (n,)."""
        if self.parts not in FUSED_PARTS:
            raise InputError(f"parts must be one of {', '.join(FUSED_PARTS)}, got {self.parts!r}")
        if not (isinstance(self.hand_weight, (int, float)) and np.isfinite(self.hand_weight)
                and self.hand_weight > 0):
            raise InputError(f"hand_weight must be a number > 0, got {self.hand_weight!r}")
        R, owner = self._rows(X)
        labels = np.asarray([str(v) for v in y])
        if len(labels) != owner[-1] + 1:
            raise InputError(f"{owner[-1] + 1} recordings but {len(labels)} labels")
        flags, angles = _hand_columns(int(self.n_body))
        self.hand_mean_ = np.zeros((2, N_ANGLES))
        for side in range(2):
            seen = R[:, flags[side]] == 1.0
            if seen.any():
                self.hand_mean_[side] = R[np.ix_(seen, angles[side])].mean(0)
        F = self._filled(R)
        self.data_min_ = F.min(0)
        rng = F.max(0) - self.data_min_
        self.data_range_ = np.where(rng > 1e-12, rng, 1.0)
        w = np.zeros(F.shape[1])
        nb = int(self.n_body)
        if self.parts in ("both", "body"):
            w[:nb] = 1.0 / np.sqrt(nb)
        if self.parts in ("both", "hands"):
            w[nb:] = float(self.hand_weight) / np.sqrt(HAND_VALUES)
        self.weights_ = w
        self.clf_ = EnergyClassifier(k=self.k, mu=self.mu, max_iter=self.max_iter).fit(self._scaled(F),
                                                                                       labels[owner])
        self.classes_ = self.clf_.classes_
        self.n_features_in_ = F.shape[1]
        top = np.sort(self.clf_.energies(self._scaled(F)), axis=1)
        # the typical margin of a training row: a recording that wins by it scores e : 1 against the runner-up
        self.temperature_ = max(float(np.median(top[:, 1] - top[:, 0])) if top.shape[1] > 1 else 1.0, 1e-9)
        return self

    def _scaled(self, F: np.ndarray) -> np.ndarray:
        keep = self.weights_ > 0
        return ((F - self.data_min_) / self.data_range_ * self.weights_)[:, keep]

    def sequence_energies(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Each recording's energy for each class (n, C): the mean over its rows; lower is better."""
        check_is_fitted(self, "clf_")
        R, owner = self._rows(X)
        E = self.clf_.energies(self._scaled(self._filled(R)))
        n = owner[-1] + 1
        out = np.zeros((n, E.shape[1]))
        np.add.at(out, owner, E)
        return out / np.bincount(owner, minlength=n)[:, None]

    @staticmethod
    def novelty_from_energies(E: np.ndarray) -> np.ndarray:
        """Least energy over the second least (n,), in [0, 1]: near 1, no class fits clearly better than another."""
        top = np.sort(np.asarray(E, dtype=float), axis=1)
        if top.shape[1] < 2:
            return np.zeros(len(top))
        return top[:, 0] / np.maximum(top[:, 1], 1e-300)

    def log_scores(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Negative energies over :attr:`temperature_` (n, C); higher is better."""
        return -self.sequence_energies(X) / self.temperature_

    def predict_proba(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Class scores (n, C): the softmax of :meth:`log_scores` (a confidence, not a calibrated probability)."""
        z = self.log_scores(X)
        p = np.exp(z - z.max(1, keepdims=True))
        return p / p.sum(1, keepdims=True)

    def predict(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Class of least energy per recording (n,)."""
        E = self.sequence_energies(X)   # first: NotFittedError before fit
        return self.classes_[E.argmin(1)]
