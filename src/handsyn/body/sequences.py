"""Recognise whole body-gesture sequences (a wave, a bow) from skeleton recordings or a live stream.

Three descriptor families, chosen by ``method``, or ``auto`` (the default) to let the training data choose:

- ``auto``: scores :data:`AUTO_CANDIDATES` (moving-pose-prototypes, temporal-lda: both compact) by a
  subject-disjoint inner cross-validation over the training subjects (leave one subject out with at most 10
  subjects, else grouped 5-fold), refits the best on all the training data and records the choice
  (``chosen_method_``, ``inner_scores_``). Neither family wins on every data set (docs/body.md): the prototypes on
  MSRAction3D, temporal-lda on UTKinect. Without subjects (or with one) it falls back to moving-pose-prototypes
  and logs why.
- ``moving-pose-prototypes``: the moving-pose frame descriptors below, summarised per class by k-means prototypes,
  and each sequence's mean distance to every class's nearest prototype
  (:class:`~handsyn.body.prototypes.PosePrototypeClassifier`; no training frames stored).
- ``moving-pose``: every frame's bone-length-normalised pose, velocity and acceleration, and votes of
  each frame's nearest training frames (:class:`~handsyn.body.moving_pose.MovingPoseClassifier`).
  Chosen by leave-one-subject-out cross-validation over MSRAction3D's training (odd) subjects (docs/body.md).
- ``temporal-lda``, ``temporal-logreg``: every frame's joints relative to the hip centre, divided by the
  person's torso length (median shoulder-centre to hip-centre distance, so people of any size match), are
  summarised by :func:`handsyn.gestures.dynamic.temporal.temporal_descriptor` (key frames, statistics and a
  velocity pyramid) and classified by :class:`~handsyn.gestures.dynamic.temporal.TemporalFeatureClassifier`
  (the default before moving-pose).
- ``keyframe-energy``, ``keyframe-knn``: the paper's static recogniser -- the sequence's peak key frame
  (:func:`~handsyn.body.features.key_frames`), the fused descriptive-joint features
  (:class:`~handsyn.body.features.FusedFeatures`) and the energy-based LMNN classifier or kNN-LMNN.
- ``fused-energy`` (:data:`HAND_METHODS`; ``train body --with-hands``): the paper's fusion from one camera --
  per frame the body joints and both hands' presence and finger angles (:mod:`handsyn.body.fused`), scaled so
  neither part swamps the other (the hand weight chosen by subject-disjoint inner cross-validation), LMNN and the
  energy classifier; needs the sequences' hand landmarks (``hands=``) at fit and at every prediction.

Joints are looked up by name in any layout of :mod:`handsyn.body.joint_names` (aliases resolved, ``hip_center`` /
``shoulder_center`` / ``spine`` derived when the tracker lacks them). Every fitted model also calibrates an
open-set rejection threshold (:mod:`handsyn.body.rejection`; :meth:`BodySequenceRecognizer.predict_open`); a
moving-pose-prototypes or temporal-lda model trains the other of the two beside it for its novelty
(:mod:`handsyn.body.novelty`).

Lost frames (any NaN in the joints a model uses) are dropped before the descriptor; a sequence left with fewer
frames than the method needs raises :class:`~handsyn.errors.InputError` naming it.
"""
from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import Pipeline
from sklearn.utils.validation import check_is_fitted

from handsyn.body.joint_names import canonical_layout, canonical_name, require_joints, to_layout
from handsyn.body.novelty import (TWO_MODEL_METHODS, TWO_MODEL_WEIGHTS, combine_terms, lda_term, lda_train_margin,
                                  prototype_term)
from handsyn.body.prototypes import N_PROTOTYPES, PosePrototypeClassifier
from handsyn.body.rejection import REJECT_LABEL, calibrate_threshold
from handsyn.errors import InputError
from handsyn.estimators import ShapedInputMixin
from handsyn.body.energy import EnergyClassifier
from handsyn.body.features import DESCRIPTIVE_JOINTS, REFERENCE_JOINT, FusedFeatures, key_frames, valid_frames
from handsyn.body.fused import (FUSED_BODY_JOINTS, FUSED_PARTS, FUSED_REFERENCE_JOINT, HAND_WEIGHTS,
                                FusedPostureClassifier, fused_frame_rows)
from handsyn.body.lmnn import LMNN
from handsyn.body.moving_pose import MovingPoseClassifier
from handsyn.evaluation import group_splits
from handsyn.gestures.dynamic.temporal import TemporalFeatureClassifier
from handsyn.blas_threads import small_matrix_threads

__all__ = ["AUTO_CANDIDATES", "AUTO_FALLBACK", "BODY_METHOD_CHOICES", "BODY_METHODS", "HAND_METHODS",
           "BodySequenceRecognizer", "normalised_body_frames", "hands_required_message"]

log = logging.getLogger(__name__)

BODY_METHODS: tuple[str, ...] = ("moving-pose-prototypes", "moving-pose", "temporal-lda", "temporal-logreg",
                                  "keyframe-energy", "keyframe-knn")
#: The methods ``auto`` chooses among, in the order that breaks ties (both compact: no stored training frames).
AUTO_CANDIDATES: tuple[str, ...] = ("moving-pose-prototypes", "temporal-lda")
#: What ``auto`` trains when the data cannot be split by subject (better on average over MSRAction3D + UTKinect).
AUTO_FALLBACK = "moving-pose-prototypes"
#: The methods that read a sequence's frames as moving-pose descriptors.
MOVING_POSE_METHODS: tuple[str, ...] = ("moving-pose-prototypes", "moving-pose")
#: Methods that read the hands too (``train body --with-hands``): they need hand landmarks at every prediction.
HAND_METHODS: tuple[str, ...] = ("fused-energy",)
#: ``method`` values: ``auto`` and the concrete :data:`BODY_METHODS` and :data:`HAND_METHODS`.
BODY_METHOD_CHOICES: tuple[str, ...] = ("auto", *BODY_METHODS, *HAND_METHODS)
#: Frames of a sequence the fused method reads (evenly spaced among those with a body): training rows per sequence.
FUSED_FRAMES_PER_SEQUENCE = 5


def hands_required_message(what: str, fix: str | None = None) -> str:
    """The one error for a model trained with hands given input without them; ``what`` names the input, ``fix``
    what to do (default: record it with hands)."""
    fix = fix or ("record it with `handsyn pose --with-hands` (MediaPipe Pose + Hands on the same frames), or use a "
                  "model trained without --with-hands")
    return (f"this body model was trained with hands (train body --with-hands) and reads hand landmarks, but "
            f"{what} has none: {fix}")
#: ``auto`` uses leave-one-subject-out up to this many subjects, grouped 5-fold above.
AUTO_LOSO_MAX_SUBJECTS = 10
ROOT_JOINT, NECK_JOINT = "hip_center", "shoulder_center"


def normalised_body_frames(seq: np.ndarray, joint_names: Sequence[str], use: Sequence[str]) -> np.ndarray:
    """Per-frame body features of one sequence (T, J, 3) -> (T', 3 len(use)).

    Joints ``use`` relative to the hip centre, divided by the median torso length; frames with a NaN in these
    joints are dropped (T' <= T).
    """
    layout = canonical_layout(joint_names)
    idx = require_joints(layout, [*use, ROOT_JOINT, NECK_JOINT], "the body sequence recogniser")
    s = layout.apply(seq)[:, idx]
    s = s[valid_frames(s)]
    if len(s) == 0:
        return np.zeros((0, 3 * len(use)))
    root, neck = s[:, -2:-1], s[:, -1]
    torso = float(np.median(np.linalg.norm(neck - root[:, 0], axis=1)))
    if not torso > 1e-6:
        raise InputError("a sequence has hip centre and shoulder centre at the same place (torso length 0)")
    return ((s[:, :-2] - root) / torso).reshape(len(s), -1)


class BodySequenceRecognizer(ShapedInputMixin, ClassifierMixin, BaseEstimator):
    """Skeleton sequence -> gesture label.

    Parameters
    ----------
    method : ``"auto"`` (default) or one of :data:`BODY_METHODS`
    joints : sequence of str, optional
        Joints the moving-pose and temporal methods use (default: every joint of the training data).
    descriptive_joints, reference_joint :
        The key-frame methods' body features (paper: head, right shoulder, right elbow, right hand vs the
        shoulder centre).
    k : int
        Neighbours of the key-frame methods (3).
    n_neighbors : int
        Neighbours each frame votes for in the moving-pose method (5).
    candidates : sequence of str
        The methods ``auto`` scores (:data:`AUTO_CANDIDATES`).
    n_prototypes : int
        Prototypes per class of ``moving-pose-prototypes`` (:data:`~handsyn.body.prototypes.N_PROTOTYPES`).
    reject : bool
        Calibrate an open-set rejection threshold in :meth:`fit` (:mod:`handsyn.body.rejection`; needs >= 2
        subjects and >= 3 classes, else the model rejects nothing and says why in ``reject_how_``).
    hand_weight : float, optional
        ``fused-energy``: the hand part's weight (:mod:`handsyn.body.fused`); None (default) chooses it among
        :data:`~handsyn.body.fused.HAND_WEIGHTS` by subject-disjoint inner cross-validation.
    fused_parts : ``"both"``, ``"body"`` or ``"hands"``
        ``fused-energy``: the parts read (the fusion, default, or one part alone: the ablations).
    second_opinion : bool
        With ``reject``, a moving-pose-prototypes or temporal-lda model also trains the other of the two
        (``partner_``) and scores novelty by both (:mod:`handsyn.body.novelty`); False: its own best-over-second
        ratio only.

    Attributes
    ----------
    classes_ : ndarray of str (C,)
    joint_names_ : tuple of str (J,)
        Joint order of the training sequences: what :meth:`predict` assumes when given no ``joint_names``.
    joints_ : tuple of str
        Joint names the model reads, looked up by name in each input.
    estimator_ : MovingPoseClassifier, TemporalFeatureClassifier or sklearn Pipeline
    chosen_method_ : str
        The method trained: ``method`` itself, or the one ``auto`` chose.
    inner_scores_ : dict of str to float
        ``auto`` only: each candidate's inner cross-validation accuracy (%, pooled over the held-out subjects'
        sequences); empty when ``auto`` fell back.
    selection_ : str
        ``auto`` only: how the choice was made (folds, subjects, or why it fell back).
    reject_threshold_ : float
        Novelty above which :meth:`predict_open` answers :data:`~handsyn.body.rejection.REJECT_LABEL`; NaN: no
        rejection (not calibrated).
    reject_how_ : str
        How the threshold was calibrated (folds, rates on held-out training subjects), or why not.
    reject_novelty_ : ``"ratio"`` or ``"two-model"``
        What :meth:`novelty` scores (:data:`~handsyn.body.novelty.NOVELTY_KINDS`).
    reject_centre_, reject_scale_, reject_weights_ : ndarray (2,)
        ``"two-model"`` only: how its (prototypes, temporal-lda) terms are scaled and weighted
        (:func:`~handsyn.body.novelty.combine_terms`; centre and scale from the calibration folds).
    partner_ : BodySequenceRecognizer or None
        ``"two-model"`` only: the other of :data:`~handsyn.body.novelty.TWO_MODEL_METHODS`, trained on the same
        sequences (no rejection of its own).
    lda_train_margin_ : float
        temporal-lda only: the median best-minus-second log score on its training sequences (the scale of its
        novelty term).
    needs_hands_ : bool
        The model reads hand landmarks (a :data:`HAND_METHODS` method): every prediction needs ``hands``.
    hand_weight_, hand_weight_selection_ : float, str
        ``fused-energy`` only: the hand weight used and how it was chosen.
    """

    _input_kind = "sequences"  # a list of (frames, joints, 3) sequences and the joint names

    def __init__(self, method: str = "auto", joints: Sequence[str] | None = None,
                 descriptive_joints: Sequence[str] = DESCRIPTIVE_JOINTS, reference_joint: str = REFERENCE_JOINT,
                 k: int = 3, n_neighbors: int = 5, candidates: Sequence[str] = AUTO_CANDIDATES,
                 n_prototypes: int = N_PROTOTYPES, reject: bool = True, hand_weight: float | None = None,
                 fused_parts: str = "both", second_opinion: bool = True):
        self.method = method
        self.joints = joints
        self.descriptive_joints = descriptive_joints
        self.reference_joint = reference_joint
        self.k = k
        self.n_neighbors = n_neighbors
        self.candidates = candidates
        self.n_prototypes = n_prototypes
        self.reject = reject
        self.hand_weight = hand_weight
        self.fused_parts = fused_parts
        self.second_opinion = second_opinion

    @property
    def needs_hands_(self) -> bool:
        """Whether the fitted (or configured) method reads hand landmarks."""
        return self._active in HAND_METHODS

    @property
    def _active(self) -> str:
        """The concrete method in use: ``method``, or once ``auto`` is fitted, its choice."""
        if self.method == "auto":
            return getattr(self, "chosen_method_", AUTO_FALLBACK)
        return self.method

    @property
    def min_frames(self) -> int:
        """Valid frames a sequence needs: 2 for the moving-pose and temporal methods (velocities), 1 for the
        key-frame ones."""
        return 1 if self._active.startswith("keyframe") or self._active in HAND_METHODS else 2

    def _check_method(self) -> None:
        if self.method not in BODY_METHOD_CHOICES:
            raise InputError(f"unknown body method {self.method!r}; use {', '.join(BODY_METHOD_CHOICES)}")
        if self.method == "auto":
            bad = [c for c in self.candidates if c not in BODY_METHODS]
            if bad or len(self.candidates) == 0:
                raise InputError(f"auto candidates {list(self.candidates)!r}: use one or more of "
                                 f"{', '.join(BODY_METHODS)}")

    def _descriptor_input(self, sequences: Sequence[np.ndarray], joint_names: Sequence[str],
                          ids: Sequence[str] | None, hands: Sequence[np.ndarray] | None = None) -> Any:
        ids = list(ids) if ids is not None else [f"sequence {i}" for i in range(len(sequences))]
        if len(sequences) == 0:
            raise InputError("no sequence given")
        layout = canonical_layout(joint_names)
        if self._active in HAND_METHODS:
            return self._fused_input(sequences, layout, ids, hands)
        if self._active in MOVING_POSE_METHODS:
            idx = require_joints(layout, self.joints_, f"the {self._active} model")
            out = []
            for i, s in zip(ids, sequences):
                f = layout.apply(s)[:, idx]
                f = f[valid_frames(f)]
                if len(f) < self.min_frames:
                    raise InputError(f"{i}: {len(f)} valid frame(s) (of {len(s)}); the {self._active} method needs "
                                     f"at least {self.min_frames}")
                out.append(f)
            return out
        if self._active.startswith("temporal"):
            out = []
            for i, s in zip(ids, sequences):
                f = normalised_body_frames(s, joint_names, self.joints_)
                if len(f) < self.min_frames:
                    raise InputError(f"{i}: {len(f)} valid frame(s) (of {len(s)}); the {self._active} method needs "
                                     f"at least {self.min_frames}")
                out.append(f)
            return out
        need = [*self.descriptive_joints, self.reference_joint]
        idx = require_joints(layout, need, f"the {self._active} model")
        rows = []
        for i, s in zip(ids, sequences):
            try:
                kf = key_frames(layout.apply(s)[:, idx], need, 1, self.descriptive_joints,
                                self.reference_joint)
            except InputError as exc:
                raise InputError(f"{i}: {exc}") from None
            rows.append(kf.reshape(-1))
        return np.stack(rows)

    def _fused_input(self, sequences: Sequence[np.ndarray], layout: Any, ids: list[str],
                     hands: Sequence[np.ndarray] | None) -> list[np.ndarray]:
        """Raw fused rows of each sequence (:func:`~handsyn.body.fused.fused_frame_rows`): up to
        :data:`FUSED_FRAMES_PER_SEQUENCE` frames evenly spaced among those whose body joints are tracked."""
        if hands is None:
            raise InputError(hands_required_message("the input"))
        if len(hands) != len(sequences):
            raise InputError(f"{len(sequences)} sequences but {len(hands)} hand arrays")
        need = [*FUSED_BODY_JOINTS, FUSED_REFERENCE_JOINT]
        idx = require_joints(layout, need, f"the {self._active} model")
        out = []
        for i, s, h in zip(ids, sequences, hands):
            f = layout.apply(s)[:, idx]
            h = np.asarray(h, dtype=float)
            if h.shape != (len(f), 2, 21, 3):
                raise InputError(f"{i}: hands of shape {h.shape}, expected ({len(f)} frames, 2, 21, 3)")
            ok = np.flatnonzero(valid_frames(f))
            if len(ok) == 0:
                raise InputError(f"{i}: no frame where all of {', '.join(need)} are tracked")
            pick = ok[np.unique(np.linspace(0, len(ok) - 1, min(FUSED_FRAMES_PER_SEQUENCE, len(ok))).round()
                                .astype(int))]
            out.append(fused_frame_rows(f[pick], h[pick], need, FUSED_BODY_JOINTS, FUSED_REFERENCE_JOINT))
        return out

    def fit(self, sequences: Sequence[np.ndarray], labels: Sequence[Any], joint_names: Sequence[str],
            ids: Sequence[str] | None = None, subjects: Sequence[Any] | None = None,
            reject_sequences: Sequence[np.ndarray] = (), reject_joint_names: Sequence[str] | None = None,
            reject_subjects: Sequence[Any] | None = None, hands: Sequence[np.ndarray] | None = None,
            reject_hands: Sequence[np.ndarray] | None = None) -> "BodySequenceRecognizer":
        """Fit from skeleton sequences (list of (T_i, J, 3)), labels (n,) and the J joint names (any layout of
        :mod:`handsyn.body.joint_names`).

        ``subjects`` (n,), the person of each sequence, is what ``auto`` splits its inner cross-validation and
        the rejection calibration by. ``reject_sequences`` (with their joint names, default ``joint_names``, and
        optional subjects): non-gestures the model must refuse (``--reject-data``): trained as a class of their
        own, :data:`~handsyn.body.rejection.REJECT_LABEL` (so a sequence like them is answered with it), and
        counted as untaught when the threshold is placed. Fits (and ``auto``'s inner cross-validation) run with one
        BLAS thread (:func:`handsyn.blas_threads.small_matrix_threads`). ``hands`` (and ``reject_hands``), one
        (T_i, 2, 21, 3) array per sequence: the hand landmarks the :data:`HAND_METHODS` read (left, right; NaN
        where unseen).
        """
        rej = self._reject_in_layout(reject_sequences, reject_joint_names, joint_names, labels)
        if rej and hands is not None and reject_hands is None:
            raise InputError(hands_required_message("the --reject-data"))
        seqs, y, ids_all, subj, hands_all = sequences, labels, ids, subjects, hands
        if rej:   # the non-gesture class, trained beside the taught ones
            seqs = list(sequences) + rej
            y = [str(v) for v in labels] + [REJECT_LABEL] * len(rej)
            ids_all = (list(ids) if ids is not None else [f"sequence {i}" for i in range(len(sequences))]) + \
                [f"--reject-data sequence {i}" for i in range(len(rej))]
            if subjects is not None:
                rs = reject_subjects if reject_subjects is not None else ["non-gesture"] * len(rej)
                subj = list(subjects) + [str(v) for v in rs]
            if hands is not None and reject_hands is not None:
                hands_all = list(hands) + list(reject_hands)
        with small_matrix_threads():
            self._fit(seqs, y, joint_names, ids_all, subj, hands_all)
            self.partner_ = None
            self._calibrate(sequences, labels, joint_names, subjects, rej, joint_names, reject_subjects,
                            hands, reject_hands)
            return self

    def _reject_in_layout(self, reject_sequences: Sequence[np.ndarray], reject_names: Sequence[str] | None,
                          joint_names: Sequence[str], labels: Sequence[Any]) -> list[np.ndarray]:
        """The non-gesture sequences in the training sequences' joint order (:func:`~handsyn.body.joint_names.
        to_layout`); :class:`InputError` when a joint the model reads is missing from them, or a taught label is
        :data:`~handsyn.body.rejection.REJECT_LABEL` itself."""
        rej = list(reject_sequences)
        if not rej:
            return []
        if REJECT_LABEL in {str(v) for v in labels}:
            raise InputError(f"{REJECT_LABEL!r} is the answer for rejected sequences and the class of --reject-data; "
                             f"rename that training label")
        out, missing = to_layout(rej, joint_names if reject_names is None else reject_names, joint_names)
        # the model reads every joint of the training layout unless told which (``joints``)
        read = None if self.joints is None else {canonical_name(j) for j in self.joints}
        lost = [j for j in missing if read is None or canonical_name(j) in read]
        if lost:
            raise InputError(f"the --reject-data skeletons lack joint(s) {', '.join(lost)} of the training "
                             f"skeletons, which the model reads")
        return out

    def _calibrate(self, sequences: Sequence[np.ndarray], labels: Sequence[Any], joint_names: Sequence[str],
                   subjects: Sequence[Any] | None,
                   reject_sequences: Sequence[np.ndarray], reject_names: Sequence[str],
                   reject_subjects: Sequence[Any] | None, hands: Sequence[np.ndarray] | None = None,
                   reject_hands: Sequence[np.ndarray] | None = None) -> None:
        """Set ``reject_threshold_`` and ``reject_how_`` (:func:`~handsyn.body.rejection.calibrate_threshold`)."""
        self.reject_threshold_, self.reject_how_ = float("nan"), "not calibrated (reject=False)"
        self.reject_novelty_ = "ratio"
        if not self.reject:
            return
        y = np.asarray([str(v) for v in labels])
        if subjects is None or len(set(str(v) for v in subjects)) < 2 or len(np.unique(y)) < 3:
            self.reject_how_ = ("not calibrated: it needs >= 2 subjects and >= 3 classes; the model rejects "
                                "nothing unless given a threshold")
            log.warning("body rejection: %s", self.reject_how_)
            self.partner_ = None
            return
        layout, rej_layout = canonical_layout(joint_names), canonical_layout(reject_names)
        names = layout.names
        seqs: list[Any] = [layout.apply(s) for s in sequences]
        rej: list[Any] = [rej_layout.apply(r) for r in reject_sequences]
        fused = self.needs_hands_
        if fused:   # each item carries its hands through the calibration's folds
            if len(rej) and reject_hands is None:
                raise InputError(hands_required_message("the --reject-data"))
            seqs = list(zip(seqs, hands or ()))
            rej = list(zip(rej, reject_hands or ()))

        if self.second_opinion:   # on the same sequences as the model: its non-gesture class too
            self._fit_partner(list(sequences) + list(reject_sequences),
                              np.concatenate([y, np.full(len(reject_sequences), REJECT_LABEL)]), joint_names, None)
        two = self.partner_ is not None

        def fit(xs: list[Any], ys: np.ndarray) -> "BodySequenceRecognizer":
            m = self._candidate(self.chosen_method_)
            m.reject = False
            if fused:
                m.hand_weight = self.hand_weight_
                return m._fit([x[0] for x in xs], ys, names, None, None, [x[1] for x in xs])
            m._fit(xs, ys, names, None, None)
            if two:
                m._fit_partner(xs, ys, names, None)
            return m

        def score(m: "BodySequenceRecognizer", xs: list[Any]) -> tuple[np.ndarray, np.ndarray]:
            if fused:
                return m._predict_with_novelty([x[0] for x in xs], names, None, [x[1] for x in xs])
            if two:
                pred, terms = m._two_model_terms(xs, names, None)
                return m.classes_[pred], terms
            return m._predict_with_novelty(xs, names, None)

        try:
            cal = calibrate_threshold(fit, score, seqs, y, np.asarray([str(v) for v in subjects]), rej,
                                      None if reject_subjects is None else np.asarray(reject_subjects),
                                      weights=TWO_MODEL_WEIGHTS if two else None, reject_as_class=bool(rej))
        except InputError as exc:   # e.g. every fold's held-out subject has only taught classes
            self.reject_how_ = f"not calibrated ({exc}); the model rejects nothing unless given a threshold"
            log.warning("body rejection: %s", self.reject_how_)
            self.partner_ = None
            return
        if two:
            self.reject_novelty_ = "two-model"
            self.reject_centre_ = np.asarray(cal["centre"], dtype=float)
            self.reject_scale_ = np.asarray(cal["scale"], dtype=float)
            self.reject_weights_ = np.asarray(TWO_MODEL_WEIGHTS, dtype=float)
            cal["how"] = f"two-model novelty ({self.chosen_method_} + {self.partner_.chosen_method_}), " + cal["how"]
        self.reject_threshold_, self.reject_how_ = float(cal["threshold"]), str(cal["how"])
        log.info("body rejection threshold %.4g: %s", self.reject_threshold_, self.reject_how_)

    def _fit(self, sequences: Sequence[np.ndarray], labels: Sequence[Any], joint_names: Sequence[str],
             ids: Sequence[str] | None, subjects: Sequence[Any] | None,
             hands: Sequence[np.ndarray] | None = None) -> "BodySequenceRecognizer":
        self._check_method()
        y = np.asarray([str(v) for v in labels])
        if len(y) != len(sequences):
            raise InputError(f"{len(sequences)} sequences but {len(y)} labels")
        if len(np.unique(y)) < 2:
            raise InputError(f"need at least 2 gesture classes to train, got {sorted(set(y))}")
        if self.method == "auto":
            self._choose(sequences, y, joint_names, ids, subjects)
        else:
            self.chosen_method_ = self.method
        if self._active in HAND_METHODS:
            self._fit_fused(sequences, y, joint_names, ids, subjects, hands)
        else:
            self._fit_active(sequences, y, joint_names, ids)
        self.joint_names_ = tuple(str(j) for j in joint_names)
        return self

    def _fit_partner(self, sequences: Sequence[np.ndarray], y: np.ndarray, joint_names: Sequence[str],
                     ids: Sequence[str] | None) -> None:
        """Train ``partner_``, the other of :data:`~handsyn.body.novelty.TWO_MODEL_METHODS` (None for any other
        method), on the same sequences and joints."""
        self.partner_ = None
        if self._active not in TWO_MODEL_METHODS:
            return
        other = next(m for m in TWO_MODEL_METHODS if m != self._active)
        partner = self._candidate(other)
        partner.second_opinion = False
        self.partner_ = partner._fit(sequences, y, joint_names, ids, None)

    def _two_views(self) -> tuple["BodySequenceRecognizer", "BodySequenceRecognizer"]:
        """(the prototypes model, the temporal-lda model) of a two-model novelty: this model and its partner."""
        partner = getattr(self, "partner_", None)
        if partner is None:
            raise InputError("this body model has no partner model: its novelty is its own ratio")
        return (self, partner) if self._active == TWO_MODEL_METHODS[0] else (partner, self)

    def _two_model_terms(self, sequences: Sequence[np.ndarray], joint_names: Sequence[str] | None,
                         ids: Sequence[str] | None) -> tuple[np.ndarray, np.ndarray]:
        """Class index named (n,) and the (prototypes, temporal-lda) novelty terms (n, 2) of each sequence."""
        rp, rl = self._two_views()
        names = self._names(joint_names)
        dist = rp.estimator_.sequence_distances(rp._descriptor_input(sequences, names, ids))
        z = rl._log_scores(rl._descriptor_input(sequences, names, ids))
        pred = dist.argmin(1) if rp is self else z.argmax(1)
        return pred, self.terms_from_scores(pred, dist, z)

    def terms_from_scores(self, pred: np.ndarray, distances: np.ndarray, log_scores: np.ndarray) -> np.ndarray:
        """Two-model terms (n, 2) from the prototypes' class distances (n, C) and the LDA's log scores (n, C) at
        the named classes ``pred`` (n,) (:mod:`handsyn.body.novelty`; the live recogniser computes the distances
        incrementally)."""
        rp, rl = self._two_views()
        return np.stack([prototype_term(distances, pred, rp.estimator_.train_ratio_),
                         lda_term(log_scores, pred, rl.lda_train_margin_)], axis=1)

    def _fit_fused(self, sequences: Sequence[np.ndarray], y: np.ndarray, joint_names: Sequence[str],
                   ids: Sequence[str] | None, subjects: Sequence[Any] | None,
                   hands: Sequence[np.ndarray] | None) -> None:
        """``fused-energy``: choose the hand weight by subject-disjoint inner CV (unless given), then fit."""
        if self.fused_parts not in FUSED_PARTS:
            raise InputError(f"fused_parts must be one of {', '.join(FUSED_PARTS)}, got {self.fused_parts!r}")
        self.joints_ = (*FUSED_BODY_JOINTS, FUSED_REFERENCE_JOINT)
        rows = self._descriptor_input(sequences, joint_names, ids, hands)
        make = lambda w: FusedPostureClassifier(3 * len(FUSED_BODY_JOINTS), hand_weight=w,  # noqa: E731
                                                parts=self.fused_parts, k=self.k)
        groups = None if subjects is None else np.asarray([str(v) for v in subjects])
        n_subj = 0 if groups is None else len(np.unique(groups))
        if self.hand_weight is not None:
            self.hand_weight_ = float(self.hand_weight)
            self.hand_weight_selection_ = f"given: {self.hand_weight_:g}"
        elif self.fused_parts != "both":
            self.hand_weight_, self.hand_weight_selection_ = 1.0, f"one part only ({self.fused_parts})"
        elif n_subj < 2:
            self.hand_weight_ = 1.0
            self.hand_weight_selection_ = ("1 (both parts weigh the same): no subject-disjoint inner "
                                           "cross-validation without >= 2 subjects")
            log.warning("fused-energy: hand weight %s", self.hand_weight_selection_)
        else:
            loso = n_subj <= AUTO_LOSO_MAX_SUBJECTS
            folds = [(tr, te) for tr, te in group_splits(groups, None if loso else 5)
                     if len(np.unique(y[tr])) >= 2]
            scores = {}
            for w in HAND_WEIGHTS:
                right = 0
                for tr, te in folds:
                    m = make(w).fit([rows[i] for i in tr], y[tr])
                    right += int(np.sum(m.predict([rows[i] for i in te]) == y[te]))
                scores[w] = 100.0 * right / sum(len(te) for _, te in folds)
            best = max(scores.values())
            # ties: the weight nearest 1 (equal parts)
            self.hand_weight_ = min((w for w in HAND_WEIGHTS if scores[w] == best), key=lambda w: abs(np.log(w)))
            self.hand_weight_selection_ = (f"{'leave one subject out' if loso else 'grouped 5-fold'}, {n_subj} "
                                           f"subjects: " + ", ".join(f"{w:g} {v:.1f} %" for w, v in scores.items()))
            log.info("fused-energy hand weight %g: %s", self.hand_weight_, self.hand_weight_selection_)
        self.estimator_ = make(self.hand_weight_).fit(rows, y)
        self.classes_ = np.asarray(self.estimator_.classes_, dtype=str)

    def _candidate(self, method: str) -> "BodySequenceRecognizer":
        return BodySequenceRecognizer(method, joints=self.joints, descriptive_joints=self.descriptive_joints,
                                      reference_joint=self.reference_joint, k=self.k, n_neighbors=self.n_neighbors,
                                      n_prototypes=self.n_prototypes, reject=False, hand_weight=self.hand_weight,
                                      fused_parts=self.fused_parts, second_opinion=self.second_opinion)

    def _choose(self, sequences: Sequence[np.ndarray], y: np.ndarray, joint_names: Sequence[str],
                ids: Sequence[str] | None, subjects: Sequence[Any] | None) -> None:
        """Set ``chosen_method_``, ``inner_scores_`` and ``selection_`` by subject-disjoint inner CV."""
        cands = tuple(dict.fromkeys(self.candidates))
        self.inner_scores_: dict[str, float] = {}
        groups = None if subjects is None else np.asarray([str(v) for v in subjects])
        if groups is not None and len(groups) != len(y):
            raise InputError(f"{len(y)} sequences but {len(groups)} subjects")
        n_subj = 0 if groups is None else len(np.unique(groups))
        if len(cands) == 1:
            self.chosen_method_, self.selection_ = cands[0], f"the only candidate, {cands[0]}"
            return
        if n_subj < 2:
            fallback = AUTO_FALLBACK if AUTO_FALLBACK in cands else cands[0]
            why = "no subjects given" if groups is None else f"only one subject ({groups[0]})"
            self.chosen_method_ = fallback
            self.selection_ = (f"fell back to {fallback}: {why}, so no subject-disjoint inner cross-validation; "
                               f"{AUTO_FALLBACK} is the better method on average (docs/body.md)")
            log.warning("body method auto: %s", self.selection_)
            return
        loso = n_subj <= AUTO_LOSO_MAX_SUBJECTS
        how = f"leave one subject out, {n_subj} subjects" if loso else f"grouped 5-fold over {n_subj} subjects"
        ids = list(ids) if ids is not None else [f"sequence {i}" for i in range(len(sequences))]
        folds = [(tr, te) for tr, te in group_splits(groups, None if loso else 5) if len(np.unique(y[tr])) >= 2]
        if not folds:
            raise InputError("auto: every inner training fold has a single gesture class; choose --method")
        for c in cands:
            right = total = 0
            for tr, te in folds:
                m = self._candidate(c)._fit([sequences[i] for i in tr], y[tr], joint_names, [ids[i] for i in tr], None)
                pred = m.predict([sequences[i] for i in te], joint_names, [ids[i] for i in te])
                right += int(np.sum(pred == y[te]))
                total += len(te)
            self.inner_scores_[c] = 100.0 * right / total
        best = max(self.inner_scores_.values())
        self.chosen_method_ = next(c for c in cands if self.inner_scores_[c] == best)
        scores = ", ".join(f"{c} {v:.1f} %" for c, v in self.inner_scores_.items())
        self.selection_ = f"{how} ({len(folds)} folds): {scores}"
        log.info("body method auto chose %s: %s", self.chosen_method_, self.selection_)

    def _fit_active(self, sequences: Sequence[np.ndarray], y: np.ndarray, joint_names: Sequence[str],
                    ids: Sequence[str] | None) -> None:
        if not self._active.startswith("keyframe"):
            # the reference joints first, so a skeleton without them hears what they could be derived from
            require_joints(canonical_layout(joint_names), (ROOT_JOINT, NECK_JOINT), f"the {self._active} model")
            self.joints_ = (tuple(canonical_name(j) for j in self.joints) if self.joints is not None
                            else canonical_layout(joint_names).names)
        else:
            self.joints_ = (*self.descriptive_joints, self.reference_joint)
        D = self._descriptor_input(sequences, joint_names, ids)
        if self._active == "moving-pose-prototypes":
            self.estimator_ = PosePrototypeClassifier(self.joints_, n_prototypes=self.n_prototypes).fit(D, y)
        elif self._active == "moving-pose":
            self.estimator_ = MovingPoseClassifier(self.joints_, n_neighbors=self.n_neighbors).fit(D, y)
        elif self._active.startswith("temporal"):
            clf = "lda" if self._active == "temporal-lda" else "logreg"
            self.estimator_ = TemporalFeatureClassifier(classifier=clf, **({"alpha": 10.0} if clf == "logreg"
                                                                           else {})).fit(D, y)
            if clf == "lda":
                self.lda_train_margin_ = lda_train_margin(self._log_scores(D))
        else:
            self.estimator_ = self._keyframe_pipeline().fit(D, y)
        self.classes_ = np.asarray(self.estimator_.classes_, dtype=str)

    def _keyframe_pipeline(self) -> Any:
        feat = FusedFeatures(joint_names=self.joints_, descriptive_joints=self.descriptive_joints,
                             reference_joint=self.reference_joint)
        last = EnergyClassifier(k=self.k) if self._active == "keyframe-energy" else None
        if last is None:
            return Pipeline([("features", feat), ("map", LMNN(k=self.k)),
                             ("clf", KNeighborsClassifier(n_neighbors=self.k))])
        return Pipeline([("features", feat), ("clf", last)])

    def predict_proba(self, sequences: Sequence[np.ndarray], joint_names: Sequence[str] | None = None,
                      ids: Sequence[str] | None = None, hands: Sequence[np.ndarray] | None = None) -> np.ndarray:
        """Per-class scores (n, C) in :attr:`classes_` order (probabilities, frame-vote shares for moving-pose, or
        softmax of negative energies); ``joint_names`` (J,) default: the training order, :attr:`joint_names_`;
        ``hands``: the sequences' hand landmarks, which a model with :attr:`needs_hands_` requires."""
        check_is_fitted(self, "estimator_")
        names = getattr(self, "joint_names_", None) if joint_names is None else joint_names
        if names is None:  # a model read from a file records the joints it reads, not the training order
            raise InputError("give the joint names of the sequences: this model does not know their joint order")
        D = self._descriptor_input(sequences, names, ids, hands)
        return np.asarray(self.estimator_.predict_proba(D), dtype=float)

    def predict(self, sequences: Sequence[np.ndarray], joint_names: Sequence[str] | None = None,
                ids: Sequence[str] | None = None, hands: Sequence[np.ndarray] | None = None) -> np.ndarray:
        """Best label per sequence (n,) (arguments as :meth:`predict_proba`); closed set, never rejects (see
        :meth:`predict_open`)."""
        proba = self.predict_proba(sequences, joint_names, ids, hands)  # first: NotFittedError before fit
        return self.classes_[proba.argmax(1)]

    def _names(self, joint_names: Sequence[str] | None) -> Sequence[str]:
        names = getattr(self, "joint_names_", None) if joint_names is None else joint_names
        if names is None:
            raise InputError("give the joint names of the sequences: this model does not know their joint order")
        return names

    def _predict_with_novelty(self, sequences: Sequence[np.ndarray], joint_names: Sequence[str] | None,
                              ids: Sequence[str] | None, hands: Sequence[np.ndarray] | None = None
                              ) -> tuple[np.ndarray, np.ndarray]:
        check_is_fitted(self, "estimator_")
        if getattr(self, "reject_novelty_", "ratio") == "two-model":
            pred, terms = self._two_model_terms(sequences, joint_names, ids)
            return self.classes_[pred], self.combine(terms)
        D = self._descriptor_input(sequences, self._names(joint_names), ids, hands)
        if isinstance(self.estimator_, PosePrototypeClassifier):
            dist = self.estimator_.sequence_distances(D)
            return self.classes_[dist.argmin(1)], self.estimator_.novelty_from_distances(dist)
        if isinstance(self.estimator_, FusedPostureClassifier):
            E = self.estimator_.sequence_energies(D)
            return self.classes_[E.argmin(1)], self.estimator_.novelty_from_energies(E)
        z = self._log_scores(D)
        top = np.sort(z, axis=1)
        # the second best class's probability over the best's, from log scores (the LDA's posteriors saturate)
        nov = np.exp(top[:, -2] - top[:, -1]) if z.shape[1] > 1 else np.zeros(len(z))
        return self.classes_[z.argmax(1)], nov

    def combine(self, terms: np.ndarray) -> np.ndarray:
        """Two-model novelty (n,) in (0, 1) of terms (n, 2) (:func:`~handsyn.body.novelty.combine_terms`)."""
        return combine_terms(terms, self.reject_centre_, self.reject_scale_, self.reject_weights_)

    def _log_scores(self, D: Any) -> np.ndarray:
        """Unnormalised log-probabilities (n, C) of descriptor input ``D``."""
        est = self.estimator_
        if isinstance(est, FusedPostureClassifier):
            return est.log_scores(D)
        if isinstance(est, TemporalFeatureClassifier) and est.classifier == "lda":
            Ds = (est.descriptors(D, est.n_features_in_) - est.scale_mean_) / est.scale_scale_
            z = Ds @ est.coef_.T + est.intercept_
            return np.hstack([np.zeros_like(z), z]) if z.shape[1] == 1 else z
        return np.log(np.clip(np.asarray(est.predict_proba(D), dtype=float), 1e-300, None))

    def novelty(self, sequences: Sequence[np.ndarray], joint_names: Sequence[str] | None = None,
                ids: Sequence[str] | None = None, hands: Sequence[np.ndarray] | None = None) -> np.ndarray:
        """How unlike any one taught gesture each sequence is (n,), in [0, 1]: with ``reject_novelty_ ==
        "two-model"`` the score of :mod:`handsyn.body.novelty` (this model and its partner); else for
        ``moving-pose-prototypes`` the best class's mean nearest-prototype distance over the second best's, for
        ``fused-energy`` the least class energy over the second least, else the second best class's probability
        over the best's (from log scores). Near 1: no taught class fits clearly better than another."""
        return self._predict_with_novelty(sequences, joint_names, ids, hands)[1]

    def predict_open(self, sequences: Sequence[np.ndarray], joint_names: Sequence[str] | None = None,
                     ids: Sequence[str] | None = None, threshold: float | None = None,
                     hands: Sequence[np.ndarray] | None = None) -> np.ndarray:
        """Best label per sequence (n,), or :data:`~handsyn.body.rejection.REJECT_LABEL` where its
        :meth:`novelty` exceeds ``threshold`` (default: the calibrated ``reject_threshold_``; NaN: never)."""
        pred, nov = self._predict_with_novelty(sequences, joint_names, ids, hands)
        t = getattr(self, "reject_threshold_", float("nan")) if threshold is None else float(threshold)
        if not np.isnan(t):
            pred = np.where(nov > t, REJECT_LABEL, pred)
        return pred
