"""Per-person calibration of a dynamic model's open-set threshold: a new user records a few taught gestures.

The stored threshold (:mod:`.openset`) is placed on held-out *training* subjects, and how novel a new person's
known gestures look differs from person to person (and between the inner-fold models of the calibration and the
full model). :func:`calibrate_to_person` scores a handful of the user's own recordings of taught gestures (1-2
per gesture suffice) and re-sets the threshold from their mean:

``"within-person"`` (models whose calibration held out subjects: ``rejection_["person_offset"]`` is stored)
    ``threshold = m + offset * sqrt(1 + 1/n)``: ``m`` the mean novelty of the user's ``n`` recordings, ``offset``
    the ``target`` quantile of the held-out training subjects' known scores about their own subject's mean
    (:func:`~handsyn.gestures.dynamic.openset.person_offset`), widened for the error of a mean of ``n``.
``"shift"`` (no stored offset: calibration by sequences or on the training data)
    ``threshold = stored + (m - known_mean)``: the stored point moved by the user's offset from the held-out
    known scores' mean.

The class means move to the person too (``adapt_means``, the default for the ``"distance"`` and
``"distance-energy"`` scores): a new person performs each taught gesture a little differently from the training
people, so their own known gestures sit far from the training means and untaught ones are no further. The mean of
taught gesture ``c`` in each feature space of the distance becomes

``mu'_c = (w * mu_c + sum_i f_i) / (w + n_c)``

over the person's ``n_c`` recordings ``f_i`` of it (``w`` = :data:`PRIOR_WEIGHT` recordings' worth of the
training mean; a gesture they did not record keeps its mean). The person's mean novelty ``m`` is then taken
leave-one-out (each recording scored against means adapted without it), so it is not biased low by the means
it pulled. Chosen on development folds benchmarks/bench_openset.py never tests on (the 4th subject fold, the three
gesture splits, ``net-ensemble``, 2 recordings of each taught gesture, 3 draws per person), by the share ``a`` of
the person's own mean in ``mu'_c``: the AUROC of known vs untaught within each person 0.758 (a = 0) -> 0.802 /
0.841 / 0.858 (a = 0.5 / 0.7 / 1); untaught rejected at 95 % of the person's known passing 29 -> 39 / 46 / 49 %.
``w = 1`` gives a = 1/2 with one recording of a gesture and 2/3 with two: the training mean is kept as a prior,
so that a single odd recording does not become the class mean. With adapted means the threshold is ``m`` plus the
offset measured for them (``rejection_["person_offset_adapted"]``, one per ``k`` recordings of each gesture:
:func:`~handsyn.gestures.dynamic.mean_adaptation.adapted_offsets`, this calibration simulated on held-out
training subjects); a model stored before it has none and uses the ``"within-person"`` offset above (there the
person's known gestures passed at 97.0-97.1 % where 95 % was asked).

The calibrated model is the same kind of file (``rejection.person`` records ``n_sequences``, ``mean``,
``base_threshold``, ``rule``, ``adapted``; with adapted means the training means are kept as
``openset.base_means.*`` arrays; validated on load); the margin rule, the classes and ``--threshold`` overrides
are unchanged. Calibrating a calibrated model again starts from the training means and threshold. Measured in
benchmarks/bench_openset.py (``person`` rows; ``net-ensemble``, 6 taught / 8 untaught SHREC'17 gestures, unseen
people, 2 recordings of each taught gesture): 95.3 % named right / 62.8 % untaught rejected with adapted means,
94.8 / 57.3 with the threshold alone, 96.9 / 41.6 uncalibrated.
"""
from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from handsyn.errors import InputError, excerpt
from handsyn.gestures.dynamic.decision import GARBAGE
from handsyn.gestures.dynamic.mean_adaptation import MIN_SEQUENCES, PRIOR_WEIGHT, adapted_means, loo_distances
from handsyn.gestures.dynamic.openset import energy, net_member

__all__ = ["PERSON_RULES", "MIN_SEQUENCES", "PRIOR_WEIGHT", "calibrate_to_person", "person_threshold",
           "adapted_means"]

PERSON_RULES = ("within-person", "shift")


def person_threshold(rejection: dict[str, Any], scores: np.ndarray, k: int | None = None) -> tuple[float, str]:
    """The threshold of a stored operating point re-set from one person's novelty scores (n,) of taught gestures.

    Parameters
    ----------
    rejection : dict
        A model's ``rejection_`` (``threshold``, ``score``, ``known_mean`` and ``person_offset`` when stored;
        a ``distance-energy`` point without ``known_mean`` has mean 0 by construction).
    scores : ndarray (n,)
        Novelty of the person's recordings of taught gestures, n >= 1 (leave-one-out with adapted means).
    k : int, optional
        With adapted class means: the fewest recordings of one gesture among those the person recorded. The
        offset is then the one measured for ``k`` (``person_offset_adapted``, ``k`` capped at the largest
        measured) where the model stores it.

    Returns
    -------
    threshold : float
    rule : {"within-person", "shift"}
    """
    s = np.asarray(scores, dtype=float)
    m, n = float(s.mean()), len(s)
    base = float(rejection.get("person", {}).get("base_threshold", rejection["threshold"]))
    off, adapted = rejection.get("person_offset"), rejection.get("person_offset_adapted")
    if k is not None and adapted:
        measured = sorted(int(v) for v in adapted)   # the largest measured k not above the person's
        t = m + float(adapted[str(max([v for v in measured if v <= int(k)], default=measured[0]))])
        rule = "within-person"
    elif off is not None:
        t, rule = m + float(off) * math.sqrt(1.0 + 1.0 / n), "within-person"
    else:
        ref = rejection.get("known_mean")
        if ref is None:
            if rejection["score"] != "distance-energy":
                raise InputError("this model was trained before per-person calibration (its operating point has "
                                 "no known_mean); train it again")
            ref = 0.0   # z-scored on the held-out known scores: their sum has mean 0
        t, rule = base + m - float(ref), "shift"
    if rejection["score"] == "certainty":
        t = min(t, 1.0)   # a certainty novelty is at most 1
    return float(t), rule


def _person_scores(model: Any, seqs: list[np.ndarray], labels: list[str], ids: Sequence[str] | None,
                   adapt: bool) -> tuple[np.ndarray, list[np.ndarray] | None]:
    """The novelty of each calibration recording (n,) and the adapted means (None without ``adapt``): with
    ``adapt`` leave-one-out, each recording scored against means adapted without it."""
    scorer = model.scorer_
    base = scorer.base_means or scorer.means
    if not adapt:
        plain = dataclasses.replace(scorer, means=base, base_means=None)
        return np.asarray(plain(model.classifier_, model._features(seqs, ids), paths=model._paths(plain, seqs)),
                          dtype=float), None
    clf, X = model.classifier_, model._features(seqs, ids)
    spaces = scorer.spaces(clf, X, model._paths(scorer, seqs))
    row = {str(c): i for i, c in enumerate(scorer.known)}   # the classes as stored, sorted or not
    index = np.asarray([row[str(v)] for v in labels], dtype=int)
    loo, means = loo_distances(base, spaces, index, scorer.precisions)
    if scorer.score == "distance-energy":
        net = net_member(clf)
        loo = scorer.combine({"distance": loo, "energy": energy(net.decision_function(X), net.classes_,
                                                                scorer.known)})
    return np.asarray(loo, dtype=float), means


def calibrate_to_person(model: Any, sequences: Sequence[np.ndarray], labels: Sequence[Any],
                        ids: Sequence[str] | None = None, person: str | None = None,
                        adapt_means: bool = True) -> Any:
    """A copy of a fitted dynamic model whose novelty threshold is set from one person's own recordings.

    Parameters
    ----------
    model : DynamicGestureModel
        Fitted, with an open-set rejection (``rejection_`` not None).
    sequences : list of ndarray
        The person's raw recordings of taught gestures: landmarks (T, 21, 3) or trajectories (T, 2), as the model
        reads; at least :data:`MIN_SEQUENCES`, best the same number of each taught gesture (1-2 each).
    labels : sequence of str (n,)
        The gesture of each recording; every one a taught gesture of the model.
    ids : sequence of str, optional
        Names of the recordings, for messages.
    person : str, optional
        Who they are; stored in ``rejection_["person"]["name"]``.
    adapt_means : bool
        Also move the novelty score's class means to the person (:func:`adapted_means`; the ``"distance"`` and
        ``"distance-energy"`` scores; a ``"certainty"`` score has none). False: the threshold alone.

    Returns
    -------
    DynamicGestureModel
        A new model (the input is unchanged): ``rejection_["threshold"]`` re-set (:func:`person_threshold`),
        ``rejection_["person"]`` = ``{"n_sequences", "mean", "base_threshold", "rule", "adapted"[, "name"]}``.
        When ``adapted`` (``adapt_means`` and a ``"distance"`` or ``"distance-energy"`` score): the threshold from
        the leave-one-out novelty, ``scorer_.means`` adapted, ``scorer_.base_means`` the training ones.
        Calibrating a calibrated model again starts from the stored (training) point and means, not from the
        previous person's.

    Raises
    ------
    InputError
        No open-set rejection in the model, fewer than :data:`MIN_SEQUENCES` recordings, as many labels as
        recordings missing, or a label the model was not taught.
    """
    from sklearn.utils.validation import check_is_fitted

    check_is_fitted(model, "classifier_")
    r = getattr(model, "rejection_", None)
    if not r:
        raise InputError("the model has the margin rule alone (no novelty threshold to calibrate); train it with "
                         "--rejection auto")
    seqs = list(sequences)
    if labels is None or len(labels) != len(seqs):
        raise InputError(f"{len(seqs)} recordings but {'no' if labels is None else len(labels)} labels: each "
                         f"calibration recording needs the taught gesture it shows")
    labels = [str(v) for v in labels]
    taught = [str(c) for c in model.classes_ if str(c) != GARBAGE]
    bad = sorted(set(labels) - set(taught))
    if bad:
        raise InputError(f"label(s) {excerpt(', '.join(bad[:10]))} are not taught gestures of the model (taught: "
                         f"{', '.join(taught)}); calibrate with recordings of taught gestures only")
    if len(seqs) < MIN_SEQUENCES:
        raise InputError(f"{len(seqs)} calibration recording(s); need at least {MIN_SEQUENCES} of taught gestures "
                         f"(1-2 of each)")
    if not isinstance(adapt_means, (bool, np.bool_)):
        raise InputError(f"adapt_means must be True or False, got {excerpt(adapt_means)}")
    base = float(r.get("person", {}).get("base_threshold", r["threshold"]))
    adapt = bool(adapt_means) and r["score"] != "certainty"
    scores, means = _person_scores(model, seqs, labels, ids, adapt)
    if not np.isfinite(scores).all():
        raise InputError("a calibration recording has a non-finite novelty score")
    fewest = int(np.unique(labels, return_counts=True)[1].min()) if adapt else None   # recordings of a gesture
    threshold, rule = person_threshold(r, scores, fewest)
    out = copy.deepcopy(model)
    if r["score"] != "certainty":
        training = out.scorer_.base_means or out.scorer_.means   # the deep copy's: shared with nothing
        out.scorer_ = dataclasses.replace(out.scorer_, means=means if adapt else training,
                                          base_means=training if adapt else None)
    out.rejection_ = {**{k: v for k, v in r.items() if k != "person"}, "threshold": threshold,
                      "person": {"n_sequences": len(seqs), "mean": float(scores.mean()), "base_threshold": base,
                                 "rule": rule, "adapted": adapt,
                                 **({"name": str(person)} if person is not None else {})}}
    if getattr(out, "threshold_override_", None) is not None:
        out.threshold_override_ = None
    return out
