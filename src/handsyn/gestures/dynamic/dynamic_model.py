"""A complete dynamic gesture model: a feature extractor + a sequence classifier + label names, saved safely.

``DynamicGestureModel(method, features)`` takes raw sequences -- landmarks (T, 21, 3) for the landmark feature
kinds, fingertip trajectories (T, 2) for ``"trajectory"`` -- and is saved with :func:`handsyn.persist.save_declared`
(kind ``"dynamic-gesture-model"``, version 1): JSON parameters and NumPy arrays only.

Methods (see docs/dynamic.md for the numbers behind the defaults):

``"hmm"``          the thesis pipeline: per-recording k-means + silhouette, histogram filter (9), compression, global
                   dictionary (KD-tree + threshold calibrated to 256 entries), one left-right discrete HMM per
                   gesture; continuous F1-F5 (landmarks) or discretised velocity + position (trajectories).
``"hmm-global"``   the same HMMs on a global k-means codebook of the richer ``"joints"`` features.
``"temporal"``     temporal descriptors (4 key frames, statistics, velocity pyramid, log duration) of the paths + key
                   joint distances + shrinkage LDA (landmarks), or logistic regression (trajectories)
                   (:class:`TemporalFeatureClassifier`).
``"temporal-logreg"`` descriptors (8 key frames) of the ``"joints"`` features + logistic regression.
``"temporal-ensemble"`` the same descriptors, shrinkage LDA and an MLP averaged (geometric mean of their
                   probabilities); LDA + MLP on position/velocity descriptors for trajectories.
``"trajectory"``   normalised paths (smoothed, idle ends trimmed, arc-length resampled, centred, scaled; plus time
                   share and log extent) + LDA + MLP, with a planar member for 2-D input
                   (:class:`TrajectoryPathClassifier`; the palm-centre path of landmark sequences).
``"net"``          a compact DD-Net-style temporal network on normalised poses (:mod:`.motion_net`); landmarks only;
                   trained and run with NumPy (PyTorch an optional trainer).
``"net-ensemble"`` the network and the temporal-ensemble's LDA + MLP, log-probabilities averaged.

Open-set rejection (:mod:`.openset`): besides the margin rule, a fitted model answers ``garbage`` for a sequence
whose novelty score (distance to the taught gestures in the classifier's feature space, plus the network's
energy for ``net-ensemble``, or one minus its best certainty) exceeds a threshold chosen on held-out training
subjects so that ``reject_target`` (95 %) of known gestures of new people pass. The operating point is stored in the model file (``rejection``); ``predict(...,
threshold=)`` overrides it. ``rejection="margin"`` (the default of the thesis ``hmm`` methods under ``"auto"``)
keeps only the margin rule.
"""
from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, clone
from sklearn.utils.validation import check_is_fitted

from handsyn.errors import InputError, ModelFileError, excerpt, finite_float, shorten
from handsyn.estimators import ShapedInputMixin
from handsyn.gestures.dynamic.decision import DEFAULT_MARGIN, GARBAGE, apply_margin, check_margin
from handsyn.gestures.dynamic.features import (joint_features, path_distance_features, path_features, sequence_features,
                                               trajectory_features)
from handsyn.gestures.dynamic.hmm_classifier import HMMGestureClassifier
from handsyn.gestures.dynamic.motion_net import MotionNetClassifier, NetEnsembleClassifier, pose_features
from handsyn.gestures.dynamic.openset import (DEFAULT_TARGET, PATH_LENGTH, SCORES, ZSCORE_PARTS, NoveltyScorer,
                                              calibrate_distance_energy, calibrate_threshold, check_threshold,
                                              distance_member, fit_scorer, supported_scores,
                                              lda_member, member_features, palm_path_descriptors, score_kind)
from handsyn.gestures.dynamic.person_calibration import PERSON_RULES
from handsyn.gestures.dynamic.temporal import TemporalFeatureClassifier
from handsyn.gestures.dynamic.trajectory_classifier import TrajectoryPathClassifier, palm_path, trajectory_positions
from handsyn.persist.declared import REQUIRED, Param, Schema, State, Value, load_declared, save_declared, text
from handsyn.blas_threads import small_matrix_threads

__all__ = ["MODEL_KIND", "MODEL_KIND_VERSION", "DYNAMIC_SCHEMA", "METHODS", "FEATURE_KINDS", "DynamicGestureModel",
           "load_dynamic_model", "featurize"]

MODEL_KIND = "dynamic-gesture-model"
MODEL_KIND_VERSION = 1

FEATURE_KINDS: dict[str, Callable[..., np.ndarray]] = {
    "f1f5-discrete": lambda x, name: sequence_features(x, discrete=True, name=name),
    "f1f5": lambda x, name: sequence_features(x, name=name),
    "joints": lambda x, name: joint_features(x, name=name),
    "paths": lambda x, name: path_features(x, name=name),
    "paths-distances": lambda x, name: path_distance_features(x, name=name),
    "trajectory": lambda x, name: trajectory_features(x, name=name),
    "pose": lambda x, name: pose_features(x, name=name),
    "trajectory-discrete": lambda x, name: trajectory_features(x, discrete=True, name=name),
    "trajectory-path": lambda x, name: trajectory_positions(x, name=name),   # raw positions, normalised later
    "palm-path": lambda x, name: palm_path(x, name=name),
}

# method -> (classifier factory (input_kind, **params), default landmark features, default trajectory features)
METHODS: dict[str, tuple[Callable[..., Any], str, str]] = {
    # thesis pipeline; measured (docs/dynamic.md): continuous F1-F5 with k = 4..12 per recording and a calibrated
    # 256-entry dictionary for landmark sequences; k = 2..8 for the 16-step fingertip windows
    "hmm": (lambda kind, **kw: HMMGestureClassifier(**{
        "quantizer": "per-sequence", "dictionary_threshold": "auto", "dictionary_size": 256,
        **({"k_min": 4, "k_max": 12} if kind == "landmarks" else {}), **kw}), "f1f5", "trajectory-discrete"),
    "hmm-global": (lambda kind, **kw: HMMGestureClassifier(
        **{"quantizer": "global", "compress_repeats": False, "filter_window": 1, "n_states": 8, "global_k": (64,),
           **kw}), "joints", "trajectory"),
    # measured (docs/dynamic.md): shrinkage LDA is best on 3-D landmark sequences, logistic regression on the
    # short 2-D fingertip trajectories
    "temporal": (lambda kind, **kw: TemporalFeatureClassifier(
        **{**({"classifier": "lda", "n_keyframes": 4, "duration": True} if kind == "landmarks" else
              {"classifier": "logreg", "alpha": 1.0}), **kw}),
        "paths-distances", "trajectory"),
    "temporal-logreg": (lambda kind, **kw: TemporalFeatureClassifier(classifier="logreg", alpha=1.0, **kw),
                        "joints", "trajectory"),
    # trajectories: LDA+MLP measured best subject-disjoint on SHREC'17 paths and on point_history
    # (benchmarks/bench_trajectory.py, docs/dynamic.md)
    "temporal-ensemble": (lambda kind, **kw: TemporalFeatureClassifier(
        **{**({"classifier": "lda+mlp", "alpha": 1.0, "hidden_layer_sizes": (256,), "max_iter": 300,
               "n_keyframes": 4, "duration": True}   # 4 key frames + log duration: measured, docs/dynamic.md
              if kind == "landmarks" else
              {"classifier": "lda+mlp", "alpha": 1.0, "hidden_layer_sizes": (256,), "max_iter": 400}), **kw}),
        "paths-distances", "trajectory"),
    # the trajectory-table default: normalised paths (trajectory_classifier.py), chosen subject-disjoint over clean
    # and stressed paths (benchmarks/bench_trajectory.py, docs/dynamic.md)
    "trajectory": (lambda kind, **kw: TrajectoryPathClassifier(**kw), "palm-path", "trajectory-path"),
    # the compact temporal network (trained and run with NumPy; PyTorch an optional backend)
    "net": (lambda kind, **kw: _landmarks_only(kind, "net", MotionNetClassifier, kw), "pose", "pose"),
    "net-ensemble": (lambda kind, **kw: _landmarks_only(kind, "net-ensemble", NetEnsembleClassifier, kw),
                     "pose", "pose"),
}
REJECTIONS = ("auto", "distance-energy", "distance", "certainty", "margin")
# the classifier class each method's model file holds
CLASSIFIER_CLASSES: dict[str, type] = {"net": MotionNetClassifier, "net-ensemble": NetEnsembleClassifier}


def _landmarks_only(kind: str, method: str, cls: type, params: dict[str, Any]) -> Any:
    if kind != "landmarks":
        raise InputError(f"the {method!r} method reads hand landmark sequences, not {kind} input; use "
                         f"'trajectory' (the trajectory default) or 'temporal-ensemble' for trajectories")
    return cls(**params)


def featurize(sequences: Sequence[np.ndarray], features: str, ids: Sequence[str] | None = None
              ) -> list[np.ndarray]:
    """Per-frame features of raw sequences with the named feature kind (see :data:`FEATURE_KINDS`)."""
    if features not in FEATURE_KINDS:
        raise InputError(f"unknown feature kind {features!r}; known: {', '.join(FEATURE_KINDS)}")
    fn = FEATURE_KINDS[features]
    names = list(ids) if ids is not None else [f"sequence {i}" for i in range(len(sequences))]
    return [fn(s, name=n) for s, n in zip(sequences, names)]


class DynamicGestureModel(ShapedInputMixin, BaseEstimator):
    """Feature extractor + sequence classifier for dynamic gestures.

    Follows scikit-learn's conventions (parameters are checked in :meth:`fit`, ``clone`` and ``get_params`` work),
    but :meth:`predict` returns labels *and* scores, and the input is a list of raw sequences.

    Parameters
    ----------
    method : {"hmm", "hmm-global", "temporal", "temporal-logreg", "temporal-ensemble", "trajectory", "net",
              "net-ensemble"}
    features : str, optional
        Feature kind; default the method's choice for ``input_kind``.
    input_kind : {"landmarks", "trajectory"}
        Raw input: landmark sequences (T, 21, 3) or fingertip trajectories (T, 2).
    margin : float
        Garbage margin (thesis: 0.10).
    classifier_params : dict, optional
        Extra hyper-parameters of the classifier.
    rejection : {"auto", "distance-energy", "distance", "certainty", "margin"}
        Open-set rejection (:mod:`.openset`): ``"auto"`` is ``"distance-energy"`` (the LDA distance plus the
        network's energy, z-scored) for ``net-ensemble``, ``"distance"`` (in the LDA's discriminant space) for
        the temporal methods with an LDA,
        ``"margin"`` (the margin rule alone, as in the thesis) for the ``hmm`` methods and ``"certainty"`` for the
        others.
    reject_target : float
        Fraction of known gestures of held-out training subjects that the calibrated threshold lets pass.
    calibration_folds : int, optional
        Inner subject-disjoint folds for the calibration; default 10 for ``"distance"`` (each refits the LDA
        only, fast), 3 for ``"distance-energy"`` (each trains the network again) and for ``"certainty"`` (each
        refits the whole classifier).
    nested_target : bool
        Choose the quantile of the held-out known scores the threshold sits at on the training subjects: a model
        of the same parameters trained on 2/3 of them (its own calibration inside) scores the other third, and
        the quantile of its calibration scores at which ``reject_target`` of that third's known gestures pass
        becomes this model's (stored in ``rejection_["nested"]``). The inner-fold networks of the calibration
        find held-out people more novel than the full network finds new people, so the plain quantile passes
        more than ``reject_target``; this corrects that, at the cost of one more fit on 2/3 of the data (needs
        ``groups`` with at least 3 subjects; else the plain quantile).
    nested_splits : int
        Inner splits of ``nested_target`` (1..3, each holding out another third of the subjects, one fit each);
        the quantile is their mean.

    Attributes
    ----------
    classifier_ : HMMGestureClassifier, TemporalFeatureClassifier, MotionNetClassifier or NetEnsembleClassifier
    classes_ : ndarray of str
    features_ : str
        The feature kind used (``features`` or the method's default).
    rejection_ : dict or None
        The stored operating point (``score``, ``threshold``, ``target``, ``calibration``, ...); None with the margin
        rule alone.
    """

    _input_kind = "sequences"  # a list of raw sequences (T, 21, 3) or (T, 2)

    def __init__(self, method: str = "net-ensemble", features: str | None = None,
                 input_kind: str = "landmarks", margin: float = DEFAULT_MARGIN,
                 classifier_params: dict[str, Any] | None = None, rejection: str = "auto",
                 reject_target: float = DEFAULT_TARGET, calibration_folds: int | None = None,
                 nested_target: bool = False, nested_splits: int = 1):
        self.method = method
        self.features = features
        self.input_kind = input_kind
        self.margin = margin
        self.classifier_params = classifier_params
        self.rejection = rejection
        self.reject_target = reject_target
        self.calibration_folds = calibration_folds
        self.nested_target = nested_target
        self.nested_splits = nested_splits

    def _resolved_features(self) -> str:
        """The feature kind of these parameters; raises :class:`InputError` on an unknown method or kind."""
        if self.method not in METHODS:
            raise InputError(f"unknown dynamic gesture method {excerpt(self.method)}; known: {', '.join(METHODS)}")
        if self.input_kind not in ("landmarks", "trajectory"):
            raise InputError(f"unknown input kind {self.input_kind!r}; use 'landmarks' or 'trajectory'")
        features = self.features or METHODS[self.method][1 if self.input_kind == "landmarks" else 2]
        if features not in FEATURE_KINDS:
            raise InputError(f"unknown feature kind {features!r}; known: {', '.join(FEATURE_KINDS)}")
        return features

    def _new_classifier(self) -> Any:
        return METHODS[self.method][0](self.input_kind, margin=self.margin, **(self.classifier_params or {}))

    @property
    def min_frames(self) -> int:
        """Fewest frames a sequence must have."""
        if hasattr(self, "classifier_"):
            return int(self.classifier_.min_frames)
        self._resolved_features()
        return int(self._new_classifier().min_frames)

    def _features(self, sequences: Sequence[np.ndarray], ids: Sequence[str] | None) -> list[np.ndarray]:
        names = list(ids) if ids is not None else [f"sequence {i}" for i in range(len(sequences))]
        for s, n in zip(sequences, names):
            if len(s) < self.min_frames:
                raise InputError(f"{n}: has {len(s)} frame(s), the {self.method!r} model needs at least "
                                 f"{self.min_frames}")
        return featurize(sequences, self.features_, names)

    def _check_rejection_params(self) -> None:
        if self.rejection not in REJECTIONS:
            raise InputError(f"unknown rejection {excerpt(self.rejection)}; known: {', '.join(REJECTIONS)}")
        t = self.reject_target
        if isinstance(t, bool) or not isinstance(t, (int, float, np.floating)) or not 0.5 <= float(t) < 1.0:
            raise InputError(f"reject_target must be a fraction in [0.5, 1) (known gestures to pass), got "
                             f"{excerpt(t)}")
        k = self.calibration_folds
        if k is not None and (isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 2 <= int(k) <= 20):
            raise InputError(f"calibration_folds must be None or an integer in 2..20, got {excerpt(k)}")
        if not isinstance(self.nested_target, (bool, np.bool_)):
            raise InputError(f"nested_target must be True or False, got {excerpt(self.nested_target)}")
        k = self.nested_splits
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= int(k) <= 3:
            raise InputError(f"nested_splits must be an integer in 1..3, got {excerpt(k)}")

    def _rejection_kind(self) -> str | None:
        """The score of this model's open-set rejection, or None for the margin rule alone."""
        if self._margin_rule_only():
            return None
        kind = score_kind(self.classifier_) if self.rejection == "auto" else self.rejection
        if kind not in supported_scores(self.classifier_):
            needs = "a method with an LDA (temporal, temporal-ensemble, net-ensemble)" if kind == "distance" else \
                "the net-ensemble method"
            raise InputError(f"rejection {kind!r} needs {needs}, not {self.method!r}; use 'certainty'")
        return kind

    def fit(self, sequences: Sequence[np.ndarray], labels: Sequence[Any], ids: Sequence[str] | None = None,
            groups: Sequence[Any] | None = None, reject_sequences: Sequence[np.ndarray] | None = None,
            reject_groups: Sequence[Any] | None = None) -> "DynamicGestureModel":
        """Fit on raw sequences and their labels (converted to str), then calibrate the open-set rejection.

        Parameters
        ----------
        sequences, labels, ids
            Raw sequences, their gesture labels and names (for messages).
        groups : sequence (n,), optional
            Subject (or recording) of each sequence: the calibration holds out whole subjects. Without, it holds
            out stratified sequences, which overstates how many gestures of new people pass.
        reject_sequences : list of raw sequences, optional
            Explicit non-gesture examples (idle motion, other gestures): trained as a ``garbage`` class and used to
            place the threshold.
        reject_groups : sequence, optional
            Subjects of ``reject_sequences``.
        """
        self.features_ = self._resolved_features()
        check_margin(self.margin)   # before training: the saved model must load again
        self._check_rejection_params()
        if len(sequences) != len(labels):
            raise InputError(f"{len(sequences)} sequences but {len(labels)} labels")
        labels = [str(v) for v in labels]
        if GARBAGE in labels:
            raise InputError(f"{GARBAGE!r} is reserved for rejected sequences; rename that training label "
                             f"(non-gesture examples go to reject_sequences / --reject-data)")
        if len(set(labels)) < 2:
            raise InputError(f"need at least 2 gesture classes to train, got {sorted(set(labels))}")
        if groups is not None and len(groups) != len(sequences):
            raise InputError(f"{len(sequences)} sequences but {len(groups)} groups")
        reject = list(reject_sequences) if reject_sequences is not None else []
        if reject_groups is not None and len(reject_groups) != len(reject):
            raise InputError(f"{len(reject)} non-gesture sequences but {len(reject_groups)} groups")
        known = np.unique(labels)
        names = list(ids) if ids is not None else [f"sequence {i}" for i in range(len(sequences))]
        names += [f"non-gesture sequence {i}" for i in range(len(reject))]
        y = np.asarray(labels + [GARBAGE] * len(reject))
        g = None
        if groups is not None:
            rg = list(reject_groups) if reject_groups is not None else ["non-gesture"] * len(reject)
            g = np.asarray([str(v) for v in list(groups) + rg])
        target, nested = float(self.reject_target), None
        if self.nested_target and not self._margin_rule_only() and groups is not None:
            target, nested = self._nested_target(sequences, labels, ids, np.asarray([str(v) for v in groups]))
        with small_matrix_threads():  # small matrices: one BLAS thread is 3-4.6x faster (handsyn.blas_threads)
            X = self._features(list(sequences) + reject, names)
            self.classifier_ = self._new_classifier().fit(X, y)
            kind = self._rejection_kind()
            self.rejection_, self.scorer_ = None, None
            if kind is not None:
                paths = palm_path_descriptors(list(sequences) + reject) if kind != "certainty" and \
                    self.input_kind == "landmarks" else None
                self.scorer_ = fit_scorer(self.classifier_, X, y, known, paths, kind) if kind != "certainty" \
                    else NoveltyScorer("certainty", known)
                clf = self.classifier_
                folds = self.calibration_folds or (10 if kind == "distance" else 3)
                if kind == "distance-energy":   # the LDA refit and the network trained again per inner fold
                    point = calibrate_distance_energy(clf, X, y, g, known, self.scorer_, target, int(folds),
                                                      paths=paths, person_target=float(self.reject_target))
                elif kind == "distance":   # refit only the LDA (a net ensemble's temporal member: no network)
                    point = calibrate_threshold(lambda: lda_member(clf), member_features(clf, X), y, g, known,
                                                target, int(folds), fallback=(distance_member(clf), self.scorer_),
                                                paths=paths, person_target=float(self.reject_target))
                else:
                    point = calibrate_threshold(self._new_classifier, X, y, g, known, target,
                                                int(folds), fallback=(clf, self.scorer_), paths=paths,
                                                person_target=float(self.reject_target))
                self.calibration_scores_ = np.asarray(point.pop("known_scores"))   # in memory only
                self.rejection_ = {"score": kind, **point, **({"nested": nested} if nested else {})}
        self.classes_ = self.classifier_.classes_
        return self

    def _margin_rule_only(self) -> bool:
        """Whether these parameters give the margin rule alone (no threshold to place); known before fitting."""
        return self.rejection == "margin" or (self.rejection == "auto" and self.method.startswith("hmm"))

    def _nested_target(self, sequences: Sequence[np.ndarray], labels: list[str], ids: Sequence[str] | None,
                       groups: np.ndarray) -> tuple[float, dict[str, Any] | None]:
        """The calibration quantile chosen on the training subjects (``nested_target``: the mean over
        ``nested_splits`` inner splits, each holding out a third of the subjects), and what it was chosen from; the
        plain ``reject_target`` with fewer than 3 subjects."""
        subjects = np.unique(groups)
        if len(subjects) < 3:
            return float(self.reject_target), None
        pick = lambda mask: [sequences[i] for i in np.flatnonzero(mask)]   # noqa: E731
        lab = np.asarray(labels)
        qs, n_held = [], 0
        for part in np.array_split(subjects, 3)[:int(self.nested_splits)]:
            held = np.isin(groups, part)
            inner = clone(self).set_params(nested_target=False)   # the same model, its plain stored point
            inner.fit(pick(~held), lab[~held], groups=groups[~held],
                      ids=None if ids is None else [ids[i] for i in np.flatnonzero(~held)])
            if not getattr(inner, "rejection_", None):
                continue
            cut = float(np.quantile(inner.novelty(pick(held)), float(self.reject_target)))
            qs.append(float(np.clip(np.mean(inner.calibration_scores_ <= cut), 0.5, 0.995)))
            n_held += len(part)
        if not qs:
            return float(self.reject_target), None
        q = float(np.mean(qs))
        return q, {"target": float(self.reject_target), "quantile": q, "quantiles": qs, "held_out_subjects": n_held}

    def novelty(self, sequences: Sequence[np.ndarray], ids: Sequence[str] | None = None) -> np.ndarray:
        """Novelty score of each sequence (n,): larger is less like any taught gesture; NaN-free. A model with the
        margin rule alone (``rejection_`` None) scores with ``"certainty"``."""
        check_is_fitted(self, "classifier_")
        scorer = getattr(self, "scorer_", None) or NoveltyScorer(
            "certainty", np.asarray([c for c in self.classes_ if c != GARBAGE], dtype=str))
        return scorer(self.classifier_, self._features(sequences, ids), paths=self._paths(scorer, sequences))

    @staticmethod
    def _paths(scorer: NoveltyScorer, sequences: Sequence[np.ndarray]) -> np.ndarray | None:
        return palm_path_descriptors(sequences) if scorer.path_lda is not None else None

    def predict_proba(self, sequences: Sequence[np.ndarray], ids: Sequence[str] | None = None) -> np.ndarray:
        """Certainty of each gesture (n, M), columns in :attr:`classes_` order."""
        check_is_fitted(self, "classifier_")
        return self.classifier_.predict_proba(self._features(sequences, ids))

    @property
    def threshold(self) -> float:
        """The novelty threshold ``predict`` applies: the override of :meth:`set_threshold`, else the stored one
        (``inf`` with the margin rule alone)."""
        check_is_fitted(self, "classifier_")
        override = getattr(self, "threshold_override_", None)
        if override is not None:
            return override
        return float(self.rejection_["threshold"]) if getattr(self, "rejection_", None) else math.inf

    @property
    def threshold_origin(self) -> str:
        """Where :attr:`threshold` comes from, for a live run's first line and summary: ``"set at run time"``,
        ``"calibrated for ana from 12 recordings"`` (:func:`~handsyn.gestures.dynamic.calibrate_to_person`; the name
        only when stored), ``"training subjects"``, or ``"none: the margin rule alone"``."""
        check_is_fitted(self, "classifier_")
        if getattr(self, "threshold_override_", None) is not None:
            return "set at run time"
        r = getattr(self, "rejection_", None)
        if not r:
            return "none: the margin rule alone"
        p = r.get("person")
        if p:
            who = f" for {p['name']}" if p.get("name") else ""
            return f"calibrated{who} from {p['n_sequences']} recordings"
        return "training subjects"

    def set_threshold(self, threshold: float | None) -> "DynamicGestureModel":
        """Override the stored novelty threshold for every later ``predict`` (None: back to the stored one); the
        model file keeps its calibrated point."""
        self.threshold_override_ = None if threshold is None else check_threshold(threshold)
        return self

    def predict(self, sequences: Sequence[np.ndarray], ids: Sequence[str] | None = None,
                margin: float | None = None, threshold: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Labels and scores (the best certainty).

        ``"garbage"`` where the margin rule rejects (``margin=0`` never rejects), where the novelty score exceeds
        the threshold (default the stored one; ``threshold=inf`` never rejects; a model with the margin rule alone
        scores novelty by certainty when given a threshold), or where a ``garbage`` class trained from
        non-gesture examples wins. :meth:`decide` says which.
        """
        labels, score, _ = self.decide(sequences, ids, margin=margin, threshold=threshold)
        return labels, score

    def decide(self, sequences: Sequence[np.ndarray], ids: Sequence[str] | None = None,
               margin: float | None = None, threshold: float | None = None
               ) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """:meth:`predict` and why each ``garbage`` is one.

        Returns
        -------
        labels, score : ndarray (n,)
            As :meth:`predict`.
        reasons : list of str (n,)
            ``""`` for a gesture; for ``garbage``: ``"untaught (distance novelty 3.2 > threshold 1.9)"`` (the
            open-set check, naming its score; ``distance-energy`` adds the z-score of each part), ``"ambiguous
            (margin rule: best - runner-up certainty 0.04 <= 0.10)"`` or ``"the garbage class won"`` (trained
            from non-gesture examples). The open-set reason wins where both apply.
        """
        check_is_fitted(self, "classifier_")
        margin = self.margin if margin is None else check_margin(margin)   # before the features are computed
        threshold = self.threshold if threshold is None else check_threshold(threshold)
        # no small_matrix_threads() here: entering it costs ~10 ms, ten times a live decision
        X = self._features(sequences, ids)
        scorer = getattr(self, "scorer_", None) or NoveltyScorer(
            "certainty", np.asarray([c for c in self.classes_ if c != GARBAGE], dtype=str))
        logits = None
        if math.isfinite(threshold) and scorer.score == "distance-energy":   # one pass of the network for both
            proba, logits = self.classifier_.proba_and_net_logits(X)
        else:
            proba = self.classifier_.predict_proba(X)
        labels, score, gap = apply_margin(proba, self.classifier_.classes_, margin)
        best = np.asarray(self.classifier_.classes_).astype(str)[np.argmax(proba, axis=1)]
        reasons = ["" if lab != GARBAGE else
                   ("the garbage class won" if b == GARBAGE else
                    f"ambiguous (margin rule: best - runner-up certainty {g:.2f} <= {margin:.2f})")
                   for lab, b, g in zip(labels, best, gap)]
        if math.isfinite(threshold):
            paths = self._paths(scorer, sequences)
            if scorer.score == "distance-energy":
                parts = scorer.components(self.classifier_, X, paths, logits)
                novelty = scorer.combine(parts)
                z = {k: (parts[k] - scorer.zscore[k][0]) / scorer.zscore[k][1] for k in ZSCORE_PARTS}
                why = [f": distance z {z['distance'][i]:+.2f}, energy z {z['energy'][i]:+.2f}"
                       for i in range(len(novelty))]
            else:
                novelty = scorer(self.classifier_, X, proba, paths=paths)
                why = [""] * len(novelty)
            novel = novelty > threshold
            labels = np.where(novel, GARBAGE, labels)
            for i in np.flatnonzero(novel):
                reasons[i] = (f"untaught ({scorer.score} novelty {novelty[i]:.3g} > threshold {threshold:.3g}"
                              f"{why[i]})")
        return labels, score, reasons

    # -- persistence -------------------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str], metadata: dict[str, Any] | None = None) -> Path:
        """Write the model file (atomic, pickle-free; layout :data:`DYNAMIC_SCHEMA`)."""
        if not hasattr(self, "classifier_"):
            raise InputError("cannot save an unfitted dynamic gesture model; call fit first")
        return save_declared(self, path, DYNAMIC_SCHEMA, metadata=dict(metadata or {}))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "DynamicGestureModel":
        """Read a model file written by :meth:`save`.

        Raises
        ------
        ModelFileError
            Not a dynamic gesture model, unsupported version, or inconsistent content.
        """
        return load_declared(path, DYNAMIC_SCHEMA)


def _dynamic_words(key: str, value: Any, problem: str) -> str:
    """The hand-written loader's words for a bad parameter, kept."""
    if key in ("classifier_params", "metadata"):
        return f"corrupt dynamic gesture model ({key!r} must be an object)"
    return (f"corrupt dynamic gesture model (parameter {key!r} is "
            f"{'missing' if value is REQUIRED else excerpt(value)})")


def _margin(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError("must be a number")
    return float(v)


def _object_or_null(v: Any) -> dict[str, Any]:
    if not isinstance(v or {}, dict):
        raise ValueError("must be an object")
    return dict(v or {})


def _export_classifier(clf: Any) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    return clf.to_state()


def _restore_classifier(spec: Any, arrays: Any, values: dict[str, Any], path: Any) -> Any:
    """The classifier of ``method`` from its own state, and one synthetic prediction (:func:`_self_check`)."""
    if not isinstance(spec, dict):
        raise ModelFileError(f"{path}: corrupt dynamic gesture model (parameter 'classifier' is "
                             f"{'missing' if spec is None else excerpt(spec)})")
    for part in (spec, spec.get("net"), spec.get("temporal")):   # class names: at the top, or in each member
        if isinstance(part, dict) and "classes" in part:
            _check_class_names(part["classes"], path)
    method = values["method"]   # the parameters are checked first (an unknown method is named as such)
    check_margin(values["margin"], "its margin")
    DynamicGestureModel(method, values["features"], values["input_kind"], values["margin"],
                        values["classifier_params"])._resolved_features()
    clf_cls = CLASSIFIER_CLASSES.get(method) or (
        TemporalFeatureClassifier if method.startswith("temporal") else
        TrajectoryPathClassifier if method == "trajectory" else HMMGestureClassifier)
    clf = clf_cls.from_state(spec, dict(arrays))
    _self_check(clf, path)
    return clf


def _export_rejection(m: DynamicGestureModel) -> tuple[dict[str, Any] | None, dict[str, np.ndarray]]:
    if not getattr(m, "rejection_", None):
        return None, {}
    arrays: dict[str, np.ndarray] = {}
    for i, (mu, P) in enumerate(zip(m.scorer_.means, m.scorer_.precisions)):
        arrays[f"openset.means.{i}"], arrays[f"openset.precision.{i}"] = mu, P
    for key, a in (m.scorer_.path_lda or {}).items():
        arrays[f"openset.path.{key}"] = a
    for i, mu in enumerate(m.scorer_.base_means or []):
        arrays[f"openset.base_means.{i}"] = mu
    return dict(m.rejection_), arrays


def _build_dynamic(v: dict[str, Any]) -> DynamicGestureModel:
    self = DynamicGestureModel(v["method"], v["features"], v["input_kind"], v["margin"], v["classifier_params"])
    check_margin(self.margin, "its margin")
    self.features_ = self._resolved_features()
    self.classifier_ = v["classifier_"]
    self.classes_ = self.classifier_.classes_
    self.metadata = v["metadata"]
    self.rejection_, self.scorer_ = v["rejection_state"]
    self.rejection = self.rejection_["score"] if self.rejection_ else "margin"
    return self


#: The dynamic-gesture model file (kind ``dynamic-gesture-model`` v1): the parameters (``features`` resolved),
#: the classifier of ``method`` in its own state (``to_state`` / ``from_state``: its JSON under ``classifier``, its
#: arrays as it names them), the open-set operating point (``rejection``, absent for the margin rule alone) with
#: its ``openset.*`` arrays, and the metadata.
DYNAMIC_SCHEMA = Schema(DynamicGestureModel, MODEL_KIND, MODEL_KIND_VERSION, (
    Param("method", text()),
    Param("features", text(), get=lambda m: m.features_),
    Param("input_kind", text()),
    Param("margin", _margin),
    Param("classifier_params", _object_or_null, default={}, get=lambda m: dict(m.classifier_params or {})),
    State("classifier_", "classifier", _export_classifier, _restore_classifier),
    State("rejection_state", "rejection", _export_rejection,
          lambda spec, arrays, values, path: _load_rejection(spec, arrays, values["classifier_"], path),
          get=lambda m: m),
    Value(None, _object_or_null, key="metadata", default={}),
), build=_build_dynamic, label="corrupt dynamic gesture model", words=_dynamic_words)


def _load_rejection(spec: Any, arrays: dict[str, np.ndarray], clf: Any, path: str | os.PathLike[str]
                    ) -> tuple[dict[str, Any] | None, NoveltyScorer | None]:
    """The stored operating point and novelty scorer, checked against the classifier (files written before the
    open-set rejection have none: the margin rule alone)."""
    if spec is None:
        return None, None

    def bad(key: str, what: str) -> ModelFileError:
        return ModelFileError(f"{path}: corrupt dynamic gesture model (key {key!r} {what})")

    if not isinstance(spec, dict):
        raise bad("rejection", f"must be an object, got {excerpt(spec)}")
    if spec.get("score") not in SCORES:
        raise bad("rejection.score", f"must be one of {', '.join(SCORES)}, got {excerpt(spec.get('score'))}")
    t = spec.get("threshold")
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(float(t)):
        raise bad("rejection.threshold", f"must be a finite number, got {excerpt(t)}")
    tg = spec.get("target")
    if isinstance(tg, bool) or not isinstance(tg, (int, float)) or not 0.0 < float(tg) < 1.0:
        raise bad("rejection.target", f"must be a fraction in (0, 1), got {excerpt(tg)}")
    _check_person_keys(spec, bad)
    known = np.asarray([c for c in np.asarray(clf.classes_, dtype=str) if c != GARBAGE], dtype=str)
    if spec["score"] == "certainty":
        if float(t) > 1.0:
            raise bad("rejection.threshold", f"of a certainty score must be at most 1, got {excerpt(t)}")
        if spec.get("person", {}).get("adapted"):
            raise bad("rejection.person.adapted", "must be false for a certainty score (it has no class means)")
        return dict(spec), NoveltyScorer("certainty", known)
    if spec["score"] not in supported_scores(clf):
        raise bad("rejection.score", f"is {spec['score']!r} but the classifier has no "
                                     f"{'LDA' if spec['score'] == 'distance' else 'network and LDA'} to measure it in")
    zscore = None
    if spec["score"] == "distance-energy":
        z = spec.get("zscore")
        if not isinstance(z, dict) or set(z) != set(ZSCORE_PARTS):
            raise bad("rejection.zscore", f"must be an object with keys {', '.join(ZSCORE_PARTS)}, got {excerpt(z)}")
        zscore = {}
        for k in ZSCORE_PARTS:
            v = z[k]
            if not isinstance(v, list) or len(v) != 2 or any(isinstance(w, bool) or not isinstance(w, (int, float))
                                                             or not math.isfinite(float(w)) for w in v) \
                    or not float(v[1]) > 0:
                raise bad(f"rejection.zscore.{k}", f"must be [mean, sd] (finite, sd > 0), got {excerpt(v)}")
            zscore[k] = (float(v[0]), float(v[1]))
    dims = [distance_member(clf).coef_.shape[0]]
    path_lda = None
    if "openset.path.coef" in arrays:
        path_lda = {}
        for key, shape in (("mean", (PATH_LENGTH,)), ("scale", (PATH_LENGTH,)), ("coef", (None, PATH_LENGTH))):
            a = arrays.get(f"openset.path.{key}")
            if a is None or a.ndim != len(shape) or any(w is not None and v != w for v, w in zip(a.shape, shape)) \
                    or not np.issubdtype(a.dtype, np.floating) or not np.isfinite(a).all() or \
                    (key == "scale" and not (a > 0).all()) or (key == "coef" and not 1 <= len(a) <= 10_000):
                raise bad(f"openset.path.{key}", f"must be a finite float array of shape {shape} (scale > 0), got "
                                                 f"{'nothing' if a is None else f'{a.dtype} {a.shape}'}")
            path_lda[key] = np.asarray(a, dtype=float)
        dims.append(len(path_lda["coef"]))
    means, precisions = [], []
    for i, d in enumerate(dims):
        for key, shape in ((f"openset.means.{i}", (len(known), d)), (f"openset.precision.{i}", (d, d))):
            a = arrays.get(key)
            if a is None or a.shape != shape or not np.issubdtype(a.dtype, np.floating) or \
                    not np.isfinite(a).all():
                raise bad(key, f"must be a finite float array of shape {shape}, got "
                               f"{'nothing' if a is None else f'{a.dtype} {a.shape}'}")
        means.append(np.asarray(arrays[f"openset.means.{i}"], dtype=float))
        precisions.append(np.asarray(arrays[f"openset.precision.{i}"], dtype=float))
    for key in arrays:
        for prefix in ("openset.means.", "openset.base_means."):
            if key.startswith(prefix) and key[len(prefix):] not in map(str, range(len(dims))):
                raise bad(key, f"is one feature space more than the {len(dims)} this model has")
    base_means = None
    if spec.get("person", {}).get("adapted"):   # the class means were moved to one person: the training ones
        base_means = []
        for i, d in enumerate(dims):
            a = arrays.get(key := f"openset.base_means.{i}")
            if a is None or a.shape != (len(known), d) or not np.issubdtype(a.dtype, np.floating) or \
                    not np.isfinite(a).all():
                raise bad(key, f"must be a finite float array of shape {(len(known), d)} (rejection.person.adapted "
                               f"is true), got {'nothing' if a is None else f'{a.dtype} {a.shape}'}")
            base_means.append(np.asarray(a, dtype=float))
    elif any(key.startswith("openset.base_means.") for key in arrays):
        raise bad("openset.base_means", "is stored but rejection.person.adapted is not true")
    return dict(spec), NoveltyScorer(spec["score"], known, means, precisions, path_lda, zscore, base_means)


def _check_person_keys(spec: dict[str, Any], bad: Callable[[str, str], ModelFileError]) -> None:
    """The per-person calibration's and the nested target's keys of an operating point (all optional: older files
    have none)."""
    for key in ("known_mean", "person_offset"):
        if key in spec and not (spec[key] is None and key == "person_offset") and finite_float(spec[key]) is None:
            raise bad(f"rejection.{key}", f"must be a finite number, got {excerpt(spec[key])}")
    pa = spec.get("person_offset_adapted")
    if pa is not None and (not isinstance(pa, dict) or not pa or
                           not all(isinstance(k, str) and k.isdigit() and 1 <= int(k) <= 10 for k in pa) or
                           not all(finite_float(v) is not None for v in pa.values())):
        raise bad("rejection.person_offset_adapted", f"must be null or an object of offsets per number of "
                                                     f"recordings ('1', '2', ...: finite numbers), got {excerpt(pa)}")
    if "nested" in spec:
        nd = spec["nested"]
        if not isinstance(nd, dict):
            raise bad("rejection.nested", f"must be an object, got {excerpt(nd)}")
        for key in ("target", "quantile"):
            v = nd.get(key)
            if finite_float(v) is None or not 0.0 < float(v) < 1.0:
                raise bad(f"rejection.nested.{key}", f"must be a fraction in (0, 1), got {excerpt(v)}")
        qs = nd.get("quantiles", [nd.get("quantile")])
        if not isinstance(qs, list) or not 1 <= len(qs) <= 3 or \
                not all(finite_float(v) is not None and 0.0 < float(v) < 1.0 for v in qs):
            raise bad("rejection.nested.quantiles", f"must be 1 to 3 fractions in (0, 1), got {excerpt(qs)}")
        h = nd.get("held_out_subjects")
        if isinstance(h, bool) or not isinstance(h, int) or h < 1:
            raise bad("rejection.nested.held_out_subjects", f"must be a whole number >= 1, got {excerpt(h)}")
    if "person" not in spec:
        return
    p = spec["person"]
    if not isinstance(p, dict):
        raise bad("rejection.person", f"must be an object, got {excerpt(p)}")
    n = p.get("n_sequences")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 1_000_000:
        raise bad("rejection.person.n_sequences", f"must be a whole number >= 1, got {excerpt(n)}")
    for key in ("mean", "base_threshold"):
        if finite_float(p.get(key)) is None:
            raise bad(f"rejection.person.{key}", f"must be a finite number, got {excerpt(p.get(key))}")
    if p.get("rule") not in PERSON_RULES:
        raise bad("rejection.person.rule", f"must be one of {', '.join(PERSON_RULES)}, got {excerpt(p.get('rule'))}")
    if "name" in p and not isinstance(p["name"], str):
        raise bad("rejection.person.name", f"must be a string, got {excerpt(p['name'])}")
    if "adapted" in p and not isinstance(p["adapted"], bool):
        raise bad("rejection.person.adapted", f"must be true or false, got {excerpt(p['adapted'])}")


def _check_class_names(classes: Any, path: str | os.PathLike[str]) -> None:
    """The class names a model file stores: a list of 2 or more distinct strings (training writes nothing else);
    a number or an object would come out of ``predict-seq`` as a made-up label."""
    if not isinstance(classes, list) or len(classes) < 2:
        raise ModelFileError(f"{path}: corrupt dynamic gesture model (its classes must be a list of 2 or more "
                             f"names, got {excerpt(classes)})")
    for i, c in enumerate(classes):
        if not isinstance(c, str):
            raise ModelFileError(f"{path}: corrupt dynamic gesture model (class {i + 1} must be a name (a "
                                 f"string), got {excerpt(c)})")
    if len(set(classes)) != len(classes):
        raise ModelFileError(f"{path}: corrupt dynamic gesture model (its classes repeat a name: "
                             f"{excerpt(classes)})")


def _self_check(clf: Any, path: str | os.PathLike[str]) -> None:
    """Score one synthetic feature sequence: a model whose arrays do not fit together fails here, at load time."""
    n_features = getattr(clf, "n_features_in_", None) or len(clf.scaler_mean_)
    x = np.random.default_rng(0).normal(size=(max(int(clf.min_frames), 24), n_features))
    try:
        with np.errstate(all="ignore"):
            proba = clf.predict_proba([x])
    except (ValueError, TypeError, IndexError, KeyError, AttributeError, InputError) as exc:
        raise ModelFileError(f"{path}: corrupt dynamic gesture model ({type(exc).__name__}: "
                             f"{shorten(str(exc))})") from None
    if proba.shape != (1, len(clf.classes_)) or not np.isfinite(proba).all():
        raise ModelFileError(f"{path}: corrupt dynamic gesture model (its scores have shape {proba.shape} for "
                             f"{len(clf.classes_)} classes, or are not finite)")


def load_dynamic_model(path: str | os.PathLike[str]) -> DynamicGestureModel:
    """Shorthand for :meth:`DynamicGestureModel.load`."""
    return DynamicGestureModel.load(path)
