"""Open-set rejection for body gestures: a novelty threshold calibrated on held-out training subjects *and* classes.

A body model scores each sequence's *novelty* (:meth:`BodySequenceRecognizer.novelty
<handsyn.body.sequences.BodySequenceRecognizer.novelty>`): for ``auto``'s two candidates (moving-pose-prototypes,
temporal-lda) the two-model score of :mod:`handsyn.body.novelty` (the model and the other candidate, trained
beside it, each asked how much better another class fits than the one named); for the other methods, or a model
file from before it, the best class's score over the second best's. A sequence whose novelty exceeds the model's
threshold is answered :data:`REJECT_LABEL` ("unknown": none of the taught gestures).

The threshold needs no examples of what to reject (:func:`calibrate_threshold`): the training data is split into
subject folds x class groups; in each, a model is trained on the other subjects' sequences of the other class
groups and scores the held-out subjects' sequences -- of taught classes (named right when accepted and correct)
and of the held-out classes (untaught: should be rejected). The threshold maximises the smaller of the two rates
(named right, untaught rejected) pooled over all folds. A score made of several terms (the two-model novelty)
is first centred and scaled on the folds' held-out taught sequences and combined
(:func:`handsyn.body.novelty.combine_terms`), then thresholded the same way. Sequences of ``--reject-data`` (non-gestures the user
recorded) count as untaught in every fold too. Nothing of the test people or the test gestures is used.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from handsyn.body.novelty import combine_terms, robust_scaling
from handsyn.errors import InputError
from handsyn.evaluation import group_splits

__all__ = ["REJECT_LABEL", "CALIBRATION_CLASS_GROUPS", "CALIBRATION_SUBJECT_FOLDS", "operating_point",
           "calibrate_threshold", "open_set_rates"]

#: The answer for a sequence the model rejects (none of its classes).
REJECT_LABEL = "unknown"
#: Class groups left out in turn during calibration (each group's classes are the untaught ones of its folds).
CALIBRATION_CLASS_GROUPS = 4
#: Subject folds of the calibration: leave one subject out up to this many subjects, grouped k-fold above.
CALIBRATION_SUBJECT_FOLDS = 5


def open_set_rates(novelty_known: np.ndarray, correct_known: np.ndarray, novelty_unknown: np.ndarray,
                   threshold: float) -> tuple[float, float]:
    """(named right, untaught rejected), fractions in [0, 1], at ``threshold`` (accept: novelty <= threshold)."""
    nk, ck, nu = (np.asarray(v, dtype=float) for v in (novelty_known, correct_known, novelty_unknown))
    named = float(np.mean((nk <= threshold) & (ck > 0))) if len(nk) else float("nan")
    rejected = float(np.mean(nu > threshold)) if len(nu) else float("nan")
    return named, rejected


def operating_point(novelty_known: np.ndarray, correct_known: np.ndarray, novelty_unknown: np.ndarray
                    ) -> tuple[float, float, float]:
    """The threshold maximising min(named right, untaught rejected); returns (threshold, named, rejected).

    Ties go to the larger named-right rate, then to the larger threshold. The threshold is set midway between
    neighbouring scores, so it does not sit on a calibration value.
    """
    nk, nu = np.asarray(novelty_known, dtype=float), np.asarray(novelty_unknown, dtype=float)
    if len(nk) == 0 or len(nu) == 0:
        raise InputError("calibrating a rejection threshold needs held-out sequences of taught and untaught classes")
    v = np.unique(np.concatenate([nk, nu]))
    cands = np.concatenate([[v[0] - 1e-9], (v[1:] + v[:-1]) / 2, [v[-1] + 1e-9]])
    best = None
    for t in cands:
        named, rej = open_set_rates(nk, correct_known, nu, float(t))
        key = (min(named, rej), named, t)
        if best is None or key > best[0]:
            best = (key, float(t), named, rej)
    assert best is not None
    return best[1], best[2], best[3]


def calibrate_threshold(fit: Callable[[list[np.ndarray], np.ndarray], Any],
                        score: Callable[[Any, list[np.ndarray]], tuple[np.ndarray, np.ndarray]],
                        sequences: Sequence[np.ndarray], labels: np.ndarray, subjects: np.ndarray,
                        reject_sequences: Sequence[np.ndarray] = (), reject_subjects: np.ndarray | None = None,
                        n_class_groups: int = CALIBRATION_CLASS_GROUPS, seed: int = 0,
                        weights: Sequence[float] | None = None, reject_as_class: bool = False) -> dict[str, Any]:
    """Open-set calibration over subject folds x class groups of the training data.

    Parameters
    ----------
    fit : callable (sequences, labels) -> model
        Trains a model of the chosen method (without rejection).
    score : callable (model, sequences) -> (predicted labels (n,), novelty (n,) or novelty terms (n, K))
        With terms, ``weights`` (K,) must be given: they are scaled by :func:`~handsyn.body.novelty.robust_scaling`
        over the held-out taught sequences of every fold, then combined (:func:`~handsyn.body.novelty.combine_terms`).
    sequences, labels, subjects : the training data (n sequences).
    reject_sequences, reject_subjects : optional non-gesture sequences (counted as untaught); with subjects, each
        fold scores only those of its held-out subjects.
    n_class_groups : int
        Class groups left out in turn (at most C - 2, so every fold trains at least 2 classes).
    weights : sequence of float (K,), optional
        Weights of the novelty terms (only for a ``score`` that returns terms).
    reject_as_class : bool
        The model trains the non-gestures as a class of their own, :data:`REJECT_LABEL` (what
        :class:`~handsyn.body.sequences.BodySequenceRecognizer` does with ``reject_sequences``): each fold also
        trains on the non-gestures of its training subjects (without subjects: all of them), they are not scored
        (their class refuses them at any threshold: counting them would make the threshold lenient on what
        nobody recorded), and a held-out sequence ``score`` names :data:`REJECT_LABEL` counts as rejected.

    Returns
    -------
    dict
        ``threshold``, the pooled calibration rates ``named_right`` and ``rejected`` (fractions), counts
        ``n_known``, ``n_unknown``, ``n_reject_data``, ``n_folds``, and ``how`` (a sentence); with terms also
        ``centre`` and ``scale`` (K,) lists.
    """
    y = np.asarray(labels).astype(str)
    g = np.asarray([str(v) for v in subjects])
    classes = np.unique(y)
    n_subj = len(np.unique(g))
    if n_subj < 2 or len(classes) < 3:
        raise InputError(f"rejection calibration needs >= 2 subjects and >= 3 classes (got {n_subj} subject(s), "
                         f"{len(classes)} class(es))")
    n_groups = max(1, min(int(n_class_groups), len(classes) - 2))
    rng = np.random.default_rng(seed)
    groups = np.array_split(rng.permutation(classes), n_groups)
    sub_folds = list(group_splits(g, None if n_subj <= CALIBRATION_SUBJECT_FOLDS else CALIBRATION_SUBJECT_FOLDS))
    rej = list(reject_sequences)
    rg = None if reject_subjects is None else np.asarray([str(v) for v in reject_subjects])
    nk, ck, nu, named_k, named_u, n_rej, folds = [], [], [], [], [], 0, 0
    for tr, te in sub_folds:
        held = set(g[te])
        # the non-gestures of this fold's held-out subjects (all, without subjects): scored as untaught, or, for a
        # model with their class, left out of its training (the class rejects them whatever the threshold, so
        # the threshold is placed on the untaught classes alone)
        out = [i for i in range(len(rej)) if rg is None or rg[i] in held]
        keep = [i for i in range(len(rej)) if rg is None or rg[i] not in held] if reject_as_class else []
        for untaught in groups:
            teach = tr[~np.isin(y[tr], untaught)]
            if len(np.unique(y[teach])) < 2:
                continue
            model = fit([sequences[i] for i in teach] + [rej[i] for i in keep],
                        np.concatenate([y[teach], np.full(len(keep), REJECT_LABEL)]))
            folds += 1
            known = te[~np.isin(y[te], untaught)]
            unknown = te[np.isin(y[te], untaught)]
            if len(known):
                pred, nov = score(model, [sequences[i] for i in known])
                nk.append(nov)
                ck.append(pred == y[known])
                named_k.append(pred == REJECT_LABEL)
            if len(unknown):
                pred, nov = score(model, [sequences[i] for i in unknown])
                nu.append(nov)
                named_u.append(pred == REJECT_LABEL)
            if out and untaught is groups[0] and not reject_as_class:   # the non-gestures once per subject fold
                nu.append(score(model, [rej[i] for i in out])[1])
                named_u.append(np.zeros(len(out), bool))
                n_rej += len(out)
    if not nk or not nu:
        raise InputError("rejection calibration: no fold held out both taught and untaught sequences")
    nk_a, ck_a, nu_a = np.concatenate(nk), np.concatenate(ck), np.concatenate(nu)
    extra: dict[str, Any] = {}
    if nk_a.ndim == 2:
        if weights is None or len(weights) != nk_a.shape[1]:
            raise InputError(f"rejection calibration: {nk_a.shape[1]} novelty terms need as many weights")
        centre, scale = robust_scaling(nk_a)
        nk_a, nu_a = (combine_terms(v, centre, scale, np.asarray(weights, dtype=float)) for v in (nk_a, nu_a))
        extra = {"centre": centre.tolist(), "scale": scale.tolist()}
    if reject_as_class:   # named the non-gesture class: rejected whatever the threshold (above every score)
        top = float(np.max(np.concatenate([nk_a, nu_a]))) + 1.0
        nk_a = np.where(np.concatenate(named_k), top, nk_a)
        nu_a = np.where(np.concatenate(named_u), top, nu_a)
    t, named, rejected = operating_point(nk_a, ck_a, nu_a)
    how = (f"{len(sub_folds)} subject folds x {n_groups} left-out class groups ({folds} fits): held-out subjects' "
           f"taught sequences named right {100 * named:.1f} %, untaught rejected {100 * rejected:.1f} %"
           + (f" (with {n_rej} --reject-data sequences)" if n_rej else "")
           + (f" (--reject-data: {len(rej)} non-gestures trained as the class {REJECT_LABEL!r})"
              if reject_as_class and rej else ""))
    return {"threshold": t, "named_right": named, "rejected": rejected, "n_known": int(len(nk_a)),
            "n_unknown": int(len(nu_a)), "n_reject_data": int(n_rej), "n_folds": int(folds), "how": how, **extra}
