"""Open-set rejection of dynamic gestures: say ``garbage`` to a motion the model was never taught.

The margin rule (:mod:`.decision`) only rejects a sequence whose two best gestures are close; an untaught gesture
usually lands confidently on one taught gesture. This module adds a *novelty score* in the classifier's own feature
space and a threshold on it chosen without any example of what to reject:

``"distance"`` (methods with an LDA: ``temporal``, ``temporal-ensemble``, and ``net-ensemble`` through its
temporal member, so the network needs no refit to calibrate)
    the log Mahalanobis distance to the nearest taught-gesture mean (one covariance shared by the classes,
    Ledoit-Wolf shrunk) in the LDA's discriminant space, plus (landmark input) the same in the discriminant space
    of a second LDA on the normalised palm path (:func:`palm_path_descriptors`): the two spaces see different
    things (hand shape and joint motion; where the hand travels), and their sum rejects 40 % of untaught gestures
    at 95 % of known ones passing where the first alone rejects 27 % (12 folds, oracle thresholds, exploratory). Measured on SHREC'17, 6 taught gestures, untaught
    gestures of unseen people (12 folds, the splits of benchmarks/bench_openset.py; exploratory, not stored):
    AUROC 0.85 against 0.82 for the ensemble's best certainty; the sum with the same distance in the MLP's hidden
    layer reached 0.88, but calibrating it needs the MLP refit per inner fold, so only 3 folds are affordable and
    the threshold they give is far too lenient (held-out subjects of a model trained on 2/3 of the subjects are
    further than new people are from the full model); the LDA alone refits in a fraction of a second, so its
    threshold comes from 10 subject folds, within 1-2 points of the best threshold for the test subjects.
``"distance-energy"`` (``net-ensemble``: the default)
    the ``"distance"`` score above plus the *energy* of the ensemble's network, ``-log sum exp`` of its logits over
    the taught gestures (low where some taught gesture's logit is high), each z-scored by the mean and standard
    deviation of its held-out known scores and summed. Chosen on development folds that benchmarks/bench_openset.py
    never tests on (the 4th subject fold, all three gesture splits; exploratory, not stored): AUROC 0.760 and 29 %
    of untaught gestures rejected at 95 % of known ones passing (oracle thresholds), against 0.677 / 20 % for
    ``"distance"``; the network's own hidden-layer Mahalanobis distances (0.73), k-nearest-neighbour distances in
    its embedding (0.72), its max-logit or entropy (0.74-0.75), Mahalanobis or PCA residuals in the full
    descriptor (0.67-0.69) and per-class thresholds (0.75) were no better. The network's scores of its own
    training subjects are far lower than of new people, so the calibration trains it again on each inner fold
    (``n_folds`` = 3 by default: about three more network trainings, each on 2/3 of the training subjects).
    On benchmarks/bench_openset.py (3 folds, untaught gestures of unseen people): AUROC 0.91 against 0.83 for
    ``"distance"`` on the same fitted models (a threshold chosen on the test subjects to pass 95 % of their
    known gestures rejects 65.0 % of untaught ones against 46.6 %); at the stored point 96.3 % named right / 41.6 % untaught rejected
    (``"distance"``: 93.1 / 41.7), at the 0.85 and 0.90 calibration quantiles 92.5 / 67.8 and 94.4 / 59.3. The
    stored point is lenient there: networks trained on 2/3 of the subjects find their held-out subjects more novel
    than the full network finds new people (98.9 % of the test subjects' known gestures pass, not 95 %); on the
    development folds the same calibration was strict instead (81 % passed, as for ``"distance"``): the five test
    subjects of a fold move the threshold more than the calibration's bias does.
``"certainty"`` (every other method)
    one minus the best certainty.

Calibration (:func:`calibrate_threshold`): inner folds over the *training subjects* (the subjects of each inner
fold are held out; without subjects, stratified folds of the sequences), the scored model (the LDA member, or the
whole classifier for ``"certainty"``) refit on the others, the scores of the held-out sequences; the threshold is
their ``target`` quantile (default 0.95: 95 % of known gestures of new people pass). With explicit non-gesture examples (``reject`` sequences) the threshold maximises known passed
+ non-gestures rejected on the held-out folds, never letting fewer than ``target - 0.05`` of the known pass.

Two corrections of that point (benchmarks/bench_openset.py measures both): ``nested_target`` of the dynamic model
chooses the quantile on the training subjects themselves (a model trained on 2/3 of them scores the other third),
and :func:`~handsyn.gestures.dynamic.person_calibration.calibrate_to_person` re-sets the threshold at use time
from a new user's few recordings of taught gestures (the held-out scores' spread about each subject's own mean,
``person_offset``, is stored for it).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from handsyn.errors import InputError, excerpt
from handsyn.gestures.dynamic.decision import GARBAGE
from handsyn.gestures.dynamic.lda import shrinkage_lda
from handsyn.gestures.dynamic.mean_adaptation import EPS, adapted_offsets, adapted_residuals, nearest_log_distance
from handsyn.gestures.dynamic.temporal import TemporalFeatureClassifier
from handsyn.gestures.dynamic.trajectory_classifier import palm_path
from handsyn.gestures.dynamic.trajectory_path import DEFAULT_POINTS, normalize_path

__all__ = ["SCORES", "DEFAULT_TARGET", "PATH_LENGTH", "NoveltyScorer", "feature_spaces", "fit_scorer",
           "distance_member", "member_features", "net_member", "energy", "supported_scores",
           "calibrate_threshold", "calibrate_distance_energy", "inner_folds", "check_threshold",
           "palm_path_descriptors", "person_offset"]

SCORES = ("distance", "certainty", "distance-energy")
ZSCORE_PARTS = ("distance", "energy")   # the parts of "distance-energy", in the order they are summed
PATH_LENGTH = 4 * DEFAULT_POINTS    # normalised palm path: (x, y, z, time share) at DEFAULT_POINTS points


def palm_path_descriptors(sequences: Sequence[np.ndarray]) -> np.ndarray:
    """The normalised palm-centre path of landmark sequences (T, 21, 3), flattened: (n, PATH_LENGTH)
    (:func:`~handsyn.gestures.dynamic.trajectory_path.normalize_path`: smoothed, idle ends trimmed, arc-length
    resampled, centred, scaled)."""
    return np.stack([normalize_path(palm_path(x)).ravel() for x in sequences]).reshape(len(sequences), -1)
DEFAULT_TARGET = 0.95


def check_threshold(value: object, name: str = "threshold") -> float:
    """A novelty threshold: a real number (``inf`` never rejects); else :class:`InputError` naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{name} must be a number (the novelty score above which a sequence is garbage; inf "
                         f"never rejects), got {excerpt(value)}")
    v = float(value)
    if math.isnan(v) or v == -math.inf:
        raise InputError(f"{name} must be a number or inf, got {excerpt(value)}")
    return v


def _ledoit_wolf_precision(R: np.ndarray) -> np.ndarray:
    from sklearn.covariance import LedoitWolf

    if len(R) < 2:
        return np.eye(R.shape[1])
    return LedoitWolf(assume_centered=True).fit(R).precision_


def distance_member(clf: Any) -> Any:
    """The classifier whose LDA the ``"distance"`` score reads: ``clf`` itself (temporal methods), or the temporal
    member of a net ensemble (``net-ensemble``), which reads its own path + distance features of the poses."""
    inner = getattr(clf, "temporal_", None)
    return inner if inner is not None and hasattr(clf, "net_") else clf


def member_features(clf: Any, X: Sequence[np.ndarray]) -> Sequence[np.ndarray]:
    """The feature sequences :func:`distance_member` of ``clf`` reads, from the sequences ``clf`` reads."""
    return clf.temporal_features(X) if distance_member(clf) is not clf else X


def feature_spaces(clf: Any, X: Sequence[np.ndarray]) -> list[np.ndarray]:
    """The representations of feature sequences the ``"distance"`` score reads: the LDA's discriminant values
    (n, d), d = classes - 1 (1 for two classes)."""
    m, X = distance_member(clf), member_features(clf, X)
    Ds = (m.descriptors(X, m.n_features_in_) - m.scale_mean_) / m.scale_scale_
    return [Ds @ m.coef_.T]


def lda_member(clf: Any) -> Any:
    """A fresh LDA-only temporal classifier with the descriptor of ``clf``'s :func:`distance_member`: what the
    ``"distance"`` score needs refit (the same standardiser and shrinkage LDA the LDA member is fitted with)."""
    m = distance_member(clf)
    return TemporalFeatureClassifier(n_resample=m.n_resample, n_keyframes=m.n_keyframes, classifier="lda",
                                     duration=m.duration)


def net_member(clf: Any) -> Any:
    """The network of a net ensemble (``net_``), else None."""
    return getattr(clf, "net_", None) if hasattr(clf, "temporal_") else None


def supported_scores(clf: Any) -> tuple[str, ...]:
    """The novelty scores a fitted classifier supports, its default first: ``"distance-energy"`` (a net ensemble
    with an LDA member), ``"distance"`` (an LDA member), ``"certainty"`` (any)."""
    m = distance_member(clf)
    lda = getattr(m, "classifier", None) in ("lda", "lda+mlp") and hasattr(m, "coef_")
    return (("distance-energy",) if lda and net_member(clf) is not None else ()) + \
        (("distance",) if lda else ()) + ("certainty",)


def score_kind(clf: Any) -> str:
    """The default novelty score of a fitted classifier (:func:`supported_scores`' first)."""
    return supported_scores(clf)[0]


def energy(logits: np.ndarray, classes: np.ndarray, known: np.ndarray) -> np.ndarray:
    """Energy of network logits (n, M) over the ``known`` columns: ``-log sum exp`` (n,); larger = less like any
    taught gesture."""
    z = np.asarray(logits, dtype=float)[:, np.isin(np.asarray(classes, dtype=str), known)]
    m = z.max(1)
    return -(m + np.log(np.exp(z - m[:, None]).sum(1)))


@dataclass
class NoveltyScorer:
    """Novelty score of feature sequences under a fitted classifier (larger = less like any taught gesture).

    Attributes
    ----------
    score : {"distance", "certainty", "distance-energy"}
    known : ndarray of str (K,)
        The taught gestures (the classifier's classes without ``garbage``).
    means : list of ndarray (K, d_s)
        Class means per feature space (``"distance"`` and ``"distance-energy"``; moved to one person by
        :func:`~handsyn.gestures.dynamic.person_calibration.calibrate_to_person`).
    precisions : list of ndarray (d_s, d_s)
        Shared inverse covariance per feature space.
    path_lda : dict of ndarray, optional
        ``mean``, ``scale`` (PATH_LENGTH,) and ``coef`` (d, PATH_LENGTH): a second LDA, on the normalised palm path
        (:func:`palm_path_descriptors`; landmark input), whose discriminant space is the last feature space.
    zscore : dict, optional
        ``"distance-energy"`` only: ``{"distance": (mean, sd), "energy": (mean, sd)}`` of the held-out known
        scores (set by :func:`calibrate_distance_energy`).
    base_means : list of ndarray (K, d_s), optional
        The training class means when ``means`` were adapted to one person
        (:func:`~handsyn.gestures.dynamic.person_calibration.calibrate_to_person`); None otherwise.
    """

    score: str
    known: np.ndarray
    means: list[np.ndarray] = field(default_factory=list)
    precisions: list[np.ndarray] = field(default_factory=list)
    path_lda: dict[str, np.ndarray] | None = None
    zscore: dict[str, tuple[float, float]] | None = None
    base_means: list[np.ndarray] | None = None

    def __call__(self, clf: Any, X: Sequence[np.ndarray], proba: np.ndarray | None = None,
                 paths: np.ndarray | None = None, logits: np.ndarray | None = None) -> np.ndarray:
        """Scores (n,); ``proba``: the classifier's certainties when already computed (``"certainty"``);
        ``paths``: :func:`palm_path_descriptors` of the raw sequences (needed with ``path_lda``); ``logits``: the
        net ensemble's network logits when already computed (``"distance-energy"``)."""
        if self.score == "certainty":
            p = clf.predict_proba(X) if proba is None else proba
            cols = np.isin(np.asarray(clf.classes_, dtype=str), self.known)
            return 1.0 - p[:, cols].max(1)
        if self.score == "distance-energy":
            return self.combine(self.components(clf, X, paths, logits))
        return self.distance(clf, X, paths)

    def components(self, clf: Any, X: Sequence[np.ndarray], paths: np.ndarray | None = None,
                   logits: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The raw parts of ``"distance-energy"``: ``distance`` and ``energy`` (n,) each."""
        net = net_member(clf)
        if net is None:
            raise InputError("internal: the distance-energy novelty score needs a net ensemble")
        z = net.decision_function(X) if logits is None else logits
        return {"distance": self.distance(clf, X, paths), "energy": energy(z, net.classes_, self.known)}

    def combine(self, parts: dict[str, np.ndarray]) -> np.ndarray:
        """The sum of the z-scored parts (n,)."""
        if self.zscore is None:
            raise InputError("internal: this distance-energy novelty score is not calibrated")
        return np.asarray(sum((parts[k] - self.zscore[k][0]) / self.zscore[k][1] for k in ZSCORE_PARTS),
                          dtype=float)

    def distance(self, clf: Any, X: Sequence[np.ndarray], paths: np.ndarray | None = None) -> np.ndarray:
        """The ``"distance"`` score (n,): summed log Mahalanobis distances to the nearest taught gesture."""
        return self.distance_in(self.spaces(clf, X, paths))

    def spaces(self, clf: Any, X: Sequence[np.ndarray], paths: np.ndarray | None = None) -> list[np.ndarray]:
        """The sequences in each feature space of the ``"distance"`` score: (n, d_s) per space (the LDA's, then
        the palm-path LDA's when the scorer has one)."""
        spaces = feature_spaces(clf, X)
        if self.path_lda is not None:
            if paths is None:
                raise InputError("internal: this novelty score needs the palm paths of the raw sequences")
            pl = self.path_lda
            spaces.append((np.asarray(paths) - pl["mean"]) / pl["scale"] @ pl["coef"].T)
        return spaces

    def distance_in(self, spaces: Sequence[np.ndarray], means: Sequence[np.ndarray] | None = None) -> np.ndarray:
        """The ``"distance"`` score (n,) of sequences already in the feature spaces (:meth:`spaces`), to the class
        ``means`` (K, d_s) per space (default the scorer's own)."""
        return nearest_log_distance(spaces, self.means if means is None else means, self.precisions)


def fit_scorer(clf: Any, X: Sequence[np.ndarray], y: np.ndarray, known: np.ndarray,
               paths: np.ndarray | None = None, kind: str | None = None) -> NoveltyScorer:
    """The novelty scorer of a classifier fitted on ``X``, ``y`` (class means of the ``known`` classes only); with
    ``paths`` (:func:`palm_path_descriptors` of the same sequences) also in a palm-path LDA fitted here. ``kind``:
    one of :func:`supported_scores` (default the first); a ``"distance-energy"`` scorer still needs its
    ``zscore`` (:func:`calibrate_distance_energy`)."""
    kind = score_kind(clf) if kind is None else kind
    if kind == "certainty":
        return NoveltyScorer(kind, np.asarray(known, dtype=str))
    y = np.asarray(y, dtype=str)
    keep = np.isin(y, known)
    spaces = feature_spaces(clf, [x for x, k in zip(X, keep) if k])
    path_lda = None
    if paths is not None and len(np.unique(y)) >= 2:
        paths = np.asarray(paths, dtype=float)
        mean, sd = paths.mean(0), paths.std(0)
        sd = np.where(sd > 0, sd, 1.0)
        _, coef, _ = shrinkage_lda((paths - mean) / sd, y)
        path_lda = {"mean": mean, "scale": sd, "coef": np.asarray(coef, dtype=float)}
        spaces.append(((paths - mean) / sd @ path_lda["coef"].T)[keep])
    means, precisions = [], []
    for F in spaces:
        yk = y[keep]
        mu = np.stack([F[yk == c].mean(0) for c in known])
        R = F - mu[np.searchsorted(known, yk)]
        means.append(mu)
        precisions.append(_ledoit_wolf_precision(R))
    return NoveltyScorer(kind, np.asarray(known, dtype=str), means, precisions, path_lda)


def inner_folds(y: np.ndarray, groups: np.ndarray | None, n_folds: int) -> tuple[list[np.ndarray], str]:
    """Test indices of the calibration folds and how they were made: ``"subjects"`` (each fold holds out whole
    groups), ``"sequences"`` (stratified, no groups or fewer than 2), or ``"none"`` (too little data)."""
    from sklearn.model_selection import GroupKFold, StratifiedKFold

    n = len(y)
    if groups is not None and len(np.unique(groups)) >= 2:
        k = min(n_folds, len(np.unique(groups)))
        return [te for _, te in GroupKFold(n_splits=k).split(np.zeros(n), y, groups)], "subjects"
    _, counts = np.unique(y, return_counts=True)
    k = min(n_folds, int(counts.min()))
    if k < 2:
        return [], "none"
    cv = StratifiedKFold(n_splits=k, shuffle=True, random_state=0)
    return [te for _, te in cv.split(np.zeros(n), y)], "sequences"


def calibrate_threshold(make_clf: Callable[[], Any], X: Sequence[np.ndarray], y: np.ndarray,
                        groups: np.ndarray | None, known: np.ndarray, target: float = DEFAULT_TARGET,
                        n_folds: int = 3, fallback: tuple[Any, NoveltyScorer] | None = None,
                        paths: np.ndarray | None = None, person_target: float | None = None) -> dict[str, Any]:
    """Choose the novelty threshold on held-out training subjects.

    Parameters
    ----------
    make_clf : callable
        Returns a fresh, unfitted classifier of feature sequences.
    X : list of ndarray (T_i, F)
        Feature sequences of the training set, non-gesture examples included (label ``garbage``).
    y : ndarray of str (n,)
    groups : ndarray (n,) or None
        Subject of each sequence.
    known : ndarray of str (K,)
        Taught gestures.
    target : float
        Fraction of held-out known gestures that must pass (the quantile of their scores).
    fallback : (classifier, scorer), optional
        The fitted full model, scored on its own training data when no inner fold can be made.
    paths : ndarray (n, PATH_LENGTH), optional
        Palm-path descriptors of the sequences, for a scorer with a palm-path LDA.
    person_target : float, optional
        The quantile of the within-person offset (``person_offset``); default ``target``.

    Returns
    -------
    dict
        ``threshold``, ``target``, ``calibration`` (how the folds were made), ``folds``, ``n_known`` /
        ``n_reject`` (held-out sequences scored), ``known_passed`` / ``reject_rejected`` at the threshold,
        ``known_quantiles``, ``known_mean``, ``known_scores`` (n_known,), ``person_offset`` and, for a
        ``"distance"`` score, ``person_offset_adapted`` (held-out subjects only, else None: what
        :func:`~handsyn.gestures.dynamic.person_calibration.calibrate_to_person` needs; the second for adapted
        class means, :func:`~handsyn.gestures.dynamic.mean_adaptation.adapted_offsets`).
    """
    y = np.asarray(y, dtype=str)
    folds, how = inner_folds(y, groups, n_folds)
    s_known, s_reject, g_known = [], [], []
    residuals: list[dict[int, np.ndarray]] = []
    used = 0
    for te in folds:
        tr = np.setdiff1d(np.arange(len(y)), te)
        known_tr = np.intersect1d(np.unique(y[tr]), known)
        if len(np.unique(y[tr])) < 2 or len(known_tr) < 1:
            continue
        Xtr = [X[i] for i in tr]
        clf = make_clf().fit(Xtr, y[tr])
        sc = fit_scorer(clf, Xtr, y[tr], known_tr, None if paths is None else paths[tr])
        s = sc(clf, [X[i] for i in te], paths=None if paths is None else paths[te])
        s_known.append(s[y[te] != GARBAGE])
        s_reject.append(s[y[te] == GARBAGE])
        if how == "subjects":
            g_known.append(np.asarray(groups)[te][y[te] != GARBAGE])
            if sc.score == "distance":
                residuals.append(_simulate_adaptation(sc, sc.spaces(clf, [X[i] for i in te], None if paths is None
                                                                    else paths[te]), y[te], np.asarray(groups)[te]))
        used += 1
    if not used:   # too little data for held-out folds: the training scores themselves (optimistic)
        if fallback is None:
            raise InputError("too few sequences to calibrate the garbage threshold")
        clf, sc = fallback
        s = sc(clf, X, paths=paths)
        s_known, s_reject, how = [s[y != GARBAGE]], [s[y == GARBAGE]], "training"
    sk, sr = np.concatenate(s_known), np.concatenate(s_reject)
    gk = np.concatenate(g_known) if how == "subjects" else None
    return {**_place_threshold(sk, sr, target, gk, person_target, residuals), "calibration": how,
            "folds": int(max(used, 1))}


def _simulate_adaptation(sc: NoveltyScorer, spaces: list[np.ndarray], y: np.ndarray, groups: Any,
                         other: np.ndarray | None = None) -> dict[int, np.ndarray]:
    """:func:`~handsyn.gestures.dynamic.mean_adaptation.adapted_residuals` of one inner fold's held-out
    sequences (labels ``y`` (n,), subjects ``groups``) under that fold's scorer ``sc``."""
    row = {str(c): i for i, c in enumerate(sc.known)}
    index = np.asarray([row.get(str(v), -1) for v in y], dtype=int)
    return adapted_residuals(spaces, sc.means, sc.precisions, index, np.asarray(groups), other)


def person_offset(sk: np.ndarray, groups: np.ndarray, target: float) -> float | None:
    """The ``target`` quantile of held-out known scores ``sk`` (n,) about their own subject's mean, for a
    threshold set from one person's mean (:func:`~handsyn.gestures.dynamic.person_calibration.calibrate_to_person`).

    Each residual is divided by ``sqrt(1 - 1/n_s)`` (``n_s``: that subject's held-out known sequences; their mean
    is part of each residual); subjects with one sequence are left out. None when fewer than 2 subjects remain."""
    groups = np.asarray(groups).astype(str)
    res = []
    for g in np.unique(groups):
        v = sk[groups == g]
        if len(v) >= 2:
            res.append((v - v.mean()) / math.sqrt(1.0 - 1.0 / len(v)))
    if len(res) < 2:
        return None
    return float(np.quantile(np.concatenate(res), target))


def _place_threshold(sk: np.ndarray, sr: np.ndarray, target: float, groups: np.ndarray | None = None,
                     person_target: float | None = None, residuals: Sequence[dict[int, np.ndarray]] = (),
                     zscore: dict[str, tuple[float, float]] | None = None) -> dict[str, Any]:
    """The operating point from held-out scores of known gestures ``sk`` and of non-gestures ``sr``; with the
    subjects of ``sk`` (``groups``) also the within-person offset (:func:`person_offset`) a per-person
    calibration needs (``person_offset``, None without subjects), the offset of a calibration with adapted class
    means from the simulated ``residuals`` of each inner fold (``person_offset_adapted``,
    :func:`~handsyn.gestures.dynamic.mean_adaptation.adapted_offsets`, in the units ``zscore`` gives), the mean of
    ``sk`` (``known_mean``) and ``sk`` itself (``known_scores``: kept in memory by ``fit``, not stored in the model
    file)."""
    pt = target if person_target is None else person_target
    threshold = float(np.quantile(sk, target))
    if len(sr):
        # candidate cuts between the held-out scores; keep at least target - 0.05 of the known gestures
        floor = float(np.quantile(sk, max(0.0, target - 0.05)))
        cands = np.unique(np.concatenate([sk, sr]))
        cands = cands[cands >= floor]
        gain = [np.mean(sk <= c) + np.mean(sr > c) for c in cands]
        threshold = float(cands[int(np.argmax(gain))])
    quantiles = {f"{q:.2f}": float(np.quantile(sk, q)) for q in (0.80, 0.85, 0.90, 0.95, 0.98, 0.99)}
    return {"threshold": threshold, "target": float(target),
            "n_known": int(len(sk)), "n_reject": int(len(sr)),
            "known_passed": float(np.mean(sk <= threshold)),
            "reject_rejected": float(np.mean(sr > threshold)) if len(sr) else None,
            "known_quantiles": quantiles, "known_mean": float(np.mean(sk)), "known_scores": np.asarray(sk),
            "person_offset": None if groups is None else person_offset(sk, groups, pt),
            "person_offset_adapted": adapted_offsets(residuals, pt, zscore)}


def calibrate_distance_energy(clf: Any, X: Sequence[np.ndarray], y: np.ndarray, groups: np.ndarray | None,
                              known: np.ndarray, scorer: NoveltyScorer, target: float = DEFAULT_TARGET,
                              n_folds: int = 3, paths: np.ndarray | None = None,
                              person_target: float | None = None) -> dict[str, Any]:
    """Calibrate the ``"distance-energy"`` score of a fitted net ensemble on held-out training subjects.

    Each inner fold refits the LDA member (distance) and trains the network again (energy) on the other subjects
    and scores the held-out sequences with them; the z-score of each part is the mean and standard deviation of
    its held-out known scores (stored in ``scorer.zscore`` and in the result), and the threshold is placed on the
    summed z-scores as :func:`calibrate_threshold` places it. Without inner folds: the full model's scores of its
    own training sequences (optimistic), as :func:`calibrate_threshold`.

    Parameters
    ----------
    clf : NetEnsembleClassifier
        Fitted on ``X``, ``y``.
    X : list of ndarray (T_i, 63)
        Its pose sequences (non-gestures included, label ``garbage``).
    y, groups, known, target, paths, person_target
        As :func:`calibrate_threshold`.
    scorer : NoveltyScorer
        The full model's ``"distance-energy"`` scorer (its ``zscore`` is set here).
    n_folds : int
        Inner subject folds (each one network training).

    Returns
    -------
    dict
        As :func:`calibrate_threshold`, plus ``zscore`` ({part: [mean, sd]}).
    """
    from sklearn.base import clone

    y = np.asarray(y, dtype=str)
    folds, how = inner_folds(y, groups, n_folds)
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ZSCORE_PARTS}
    is_known: list[np.ndarray] = []
    g_held: list[np.ndarray] = []
    residuals: list[dict[int, np.ndarray]] = []
    net = net_member(clf)
    for te in folds:
        tr = np.setdiff1d(np.arange(len(y)), te)
        known_tr = np.intersect1d(np.unique(y[tr]), known)
        if len(np.unique(y[tr])) < 2 or len(known_tr) < 1:
            continue
        Xtr, Xte = [X[i] for i in tr], [X[i] for i in te]
        Ftr = member_features(clf, Xtr)
        lda = lda_member(clf).fit(Ftr, y[tr])
        sc = fit_scorer(lda, Ftr, y[tr], known_tr, None if paths is None else paths[tr], kind="distance")
        spaces = sc.spaces(lda, member_features(clf, Xte), None if paths is None else paths[te])
        parts["distance"].append(sc.distance_in(spaces))
        inner = clone(net).fit(Xtr, y[tr])
        parts["energy"].append(energy(inner.decision_function(Xte), inner.classes_, known_tr))
        is_known.append(y[te] != GARBAGE)
        if how == "subjects":
            g_held.append(np.asarray(groups)[te])
            residuals.append(_simulate_adaptation(sc, spaces, y[te], np.asarray(groups)[te], parts["energy"][-1]))
    if not is_known:   # too little data for held-out folds: the training scores themselves (optimistic)
        p = scorer.components(clf, X, paths)
        parts, is_known, how = {k: [v] for k, v in p.items()}, [y != GARBAGE], "training"
    P = {k: np.concatenate(v) for k, v in parts.items()}
    kn = np.concatenate(is_known)
    if not kn.any():
        raise InputError("too few sequences of taught gestures to calibrate the garbage threshold")
    zscore = {}
    for k in ZSCORE_PARTS:
        sd = float(P[k][kn].std())
        zscore[k] = (float(P[k][kn].mean()), sd if sd > EPS else 1.0)
    scorer.zscore = zscore
    s = scorer.combine(P)
    gk = np.concatenate(g_held)[kn] if how == "subjects" else None
    return {**_place_threshold(s[kn], s[~kn], target, gk, person_target, residuals, zscore), "calibration": how,
            "folds": 1 if how == "training" else len(is_known), "zscore": {k: list(v) for k, v in zscore.items()}}
