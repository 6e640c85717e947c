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

The calibrated model is the same kind of file (``rejection.person`` records ``n_sequences``, ``mean``,
``base_threshold``, ``rule``, validated on load); the margin rule, the classes and ``--threshold`` overrides are
unchanged. Measured in benchmarks/bench_openset.py (``person`` rows).
"""
from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from handsyn.errors import InputError, excerpt
from handsyn.gestures.dynamic.decision import GARBAGE

__all__ = ["PERSON_RULES", "MIN_SEQUENCES", "calibrate_to_person", "person_threshold"]

PERSON_RULES = ("within-person", "shift")
MIN_SEQUENCES = 3   # a mean of fewer recordings moves the threshold by noise more than by the person


def person_threshold(rejection: dict[str, Any], scores: np.ndarray) -> tuple[float, str]:
    """The threshold of a stored operating point re-set from one person's novelty scores (n,) of taught gestures.

    Parameters
    ----------
    rejection : dict
        A model's ``rejection_`` (``threshold``, ``score``, ``known_mean`` and ``person_offset`` when stored;
        a ``distance-energy`` point without ``known_mean`` has mean 0 by construction).
    scores : ndarray (n,)
        Novelty of the person's recordings of taught gestures, n >= 1.

    Returns
    -------
    threshold : float
    rule : {"within-person", "shift"}
    """
    s = np.asarray(scores, dtype=float)
    m, n = float(s.mean()), len(s)
    base = float(rejection.get("person", {}).get("base_threshold", rejection["threshold"]))
    off = rejection.get("person_offset")
    if off is not None:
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


def calibrate_to_person(model: Any, sequences: Sequence[np.ndarray], labels: Sequence[Any],
                        ids: Sequence[str] | None = None, person: str | None = None) -> Any:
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

    Returns
    -------
    DynamicGestureModel
        A new model (the input is unchanged): ``rejection_["threshold"]`` re-set (:func:`person_threshold`),
        ``rejection_["person"]`` = ``{"n_sequences", "mean", "base_threshold", "rule"[, "name"]}``. Calibrating
        a calibrated model again starts from the stored (training) point, not from the previous person's.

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
    base = float(r.get("person", {}).get("base_threshold", r["threshold"]))
    scores = np.asarray(model.novelty(seqs, ids), dtype=float)
    if not np.isfinite(scores).all():
        raise InputError("a calibration recording has a non-finite novelty score")
    threshold, rule = person_threshold(r, scores)
    out = copy.deepcopy(model)
    out.rejection_ = {**{k: v for k, v in r.items() if k != "person"}, "threshold": threshold,
                      "person": {"n_sequences": len(seqs), "mean": float(scores.mean()), "base_threshold": base,
                                 "rule": rule, **({"name": str(person)} if person is not None else {})}}
    if getattr(out, "threshold_override_", None) is not None:
        out.threshold_override_ = None
    return out
