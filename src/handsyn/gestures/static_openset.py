"""Open-set rejection for static gestures: a hand far from every taught class is refused (``none``).

No examples of what to refuse are needed. In the classifier's own standardised feature space each taught class
gets a mean and a Ledoit-Wolf shrunk covariance; a hand's **novelty** is its Mahalanobis distance to the nearest
class, divided by the square root of the feature count (so about 1 for a typical taught hand, whatever the feature
set). The operating point, a novelty threshold, is calibrated on **held-out training people**: for each inner fold
(one person / source left out, :func:`calibration_folds`) the class statistics are fitted on the other people and
the left-out person's hands scored; the threshold keeps :data:`DEFAULT_ACCEPT` of those held-out known hands, each
person weighted equally. It is stored in the model file and a ``reject_threshold`` argument (``--reject-threshold``
on the command line) overrides it; ``inf`` turns rejection off. Chosen and measured in
``benchmarks/bench_static_openset.py`` (classes and people left out together).

A second check, the classifier's own **confidence** (its largest class probability), refuses a hand the model is
unsure of: a hand below the confidence threshold is refused. The threshold is found the same way, on training
people held out in inner folds -- each held-out person's hands scored by a classifier fitted without that person
(:func:`confidence_threshold`), keeping :data:`DEFAULT_CONFIDENCE_ACCEPT` of them. On the by-person, class-left-out
folds of the benchmark the confidence separated untaught from taught hands far better than the distance (AUROC
0.93 vs 0.86 among hands not already named ``none``). A ``reject_confidence`` argument (``--reject-confidence``)
overrides the stored confidence threshold at run time; 0 turns the confidence check off.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sklearn.covariance import ledoit_wolf

from handsyn.errors import InputError, ModelFileError, excerpt
from handsyn.evaluation import time_block_splits

__all__ = ["DEFAULT_ACCEPT", "DEFAULT_CONFIDENCE_ACCEPT", "MIN_HELD_OUT", "REJECT_LABEL", "NoveltyModel",
           "calibration_folds", "check_reject_confidence", "check_reject_threshold", "confidence_threshold",
           "fit_novelty", "weighted_quantile"]

REJECT_LABEL = "none"
"""What a refused hand is called (the ``common`` model's own catch-all class; no action is issued for it)."""
DEFAULT_ACCEPT = 0.99
"""Fraction of held-out known hands (inner person-disjoint folds) the calibrated threshold keeps. Chosen on the
by-person folds of ``benchmarks/bench_static_openset.py`` and ``scripts/train_common.py --by-person``: at 0.95 the
common model refused as many untaught hands (within 0.1 point) but named 1-16 points fewer known hands of new
people (a thumbs-up held towards the camera is novel to every training person)."""
DEFAULT_CONFIDENCE_ACCEPT = 0.99
"""Fraction of held-out known hands (inner person-disjoint folds) the confidence threshold keeps: the distance
check's rule (:data:`DEFAULT_ACCEPT`), fixed before looking at any test fold. Lower levels refuse more untaught hands
and cost new people's known ones; measured on the five folds of ``benchmarks/bench_static_openset.py`` (people and
classes left out together) at 0.99 / 0.90 / 0.85 / 0.80: 89.6 / 64.9, 83.7 / 74.8, 81.6 / 87.6, 79.9 / 94.4 %
(named right / untaught refused; the distance check alone 91.0 / 60.2), and per class on held-out people
(``scripts/train_common.py --by-person``) at 0.99 / 0.95 / 0.85 / no refusal: closed_fist 72.8 / 64.3 / 45.8 /
74.4 %, pointing_up 91.1 / 85.8 / 69.8 / 93.7, open_palm 96.6 / 96.1 / 92.2 / 97.3, none 85.9 / 88.7 / 93.5 / 85.3.
A robot that must never act on an untaught shape can train with a lower level (``confidence_accept``); at 0.85 a
new person's fist is named right less than half the time."""
RIDGE = 0.3
"""Added to each class covariance's diagonal (standardised units): a class seen in few poses keeps a finite
precision, and a feature constant in training does not make every other value infinitely novel. 0.3 separated
untaught from taught hands of held-out people a little better than 0.05 (AUC 0.60 / 0.50 / 0.75 vs
0.53 / 0.43 / 0.74 on Kazuhito's three folds) and named more than 1.0."""
MIN_HELD_OUT = 100
"""Fewest held-out hands (all folds together) a threshold is calibrated on; with fewer, a 99 % point would be
the largest of a handful of values, and the model refuses nothing (``calibration['reason']`` says so)."""
MAX_FOLDS = 8
"""At most this many inner folds (groups are pooled round-robin beyond it)."""


def _override(value: Any) -> float | None:
    """An override as a float: None stays None; a bool or what is no number is NaN (refused by every range)."""
    if value is None:
        return None
    if isinstance(value, bool):
        return float("nan")
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


def check_reject_threshold(value: Any, option: str = "reject_threshold") -> float | None:
    """A threshold override: None (the stored one), or a positive number (``inf``: never refuse)."""
    v = _override(value)
    if v is None:
        return None
    if not v > 0:
        raise InputError(f"{option} must be a positive number (inf: never refuse), got {value!r}")
    return v


def check_reject_confidence(value: Any, option: str = "reject_confidence") -> float | None:
    """A confidence override: None (the stored threshold), or a probability in [0, 1] below which a hand's largest
    class probability is refused (0: no confidence check)."""
    v = _override(value)
    if v is None:
        return None
    if not 0.0 <= v <= 1.0:
        raise InputError(f"{option} must be a probability in [0, 1] (a hand whose largest class probability is "
                         f"below it is refused; 0: no confidence check), got {excerpt(value)}")
    return v


def _class_stats(Z: np.ndarray, y: np.ndarray, classes: np.ndarray, ridge: float = RIDGE
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Means (k, d) and precisions (k, d, d) of the classes present in ``y``."""
    d = Z.shape[1]
    means = np.empty((len(classes), d))
    precs = np.empty((len(classes), d, d))
    for i, c in enumerate(classes):
        zc = Z[y == c]
        means[i] = zc.mean(axis=0)
        cov = ledoit_wolf(zc - means[i], assume_centered=True)[0] if len(zc) > 1 else np.zeros((d, d))
        precs[i] = np.linalg.inv(cov + ridge * np.eye(d))
    return means, precs


def _novelty(Z: np.ndarray, means: np.ndarray, precs: np.ndarray) -> np.ndarray:
    """RMS Mahalanobis distance (n,) of rows (n, d) to the nearest of the classes."""
    if len(Z) == 0:
        return np.empty(0)
    best = np.full(len(Z), np.inf)
    for m, p in zip(means, precs):
        r = Z - m
        best = np.minimum(best, np.einsum("ni,ij,nj->n", r, p, r))
    return np.sqrt(np.maximum(best, 0.0) / Z.shape[1])


def calibration_folds(y: np.ndarray, groups: np.ndarray | None = None, order: np.ndarray | None = None
                      ) -> tuple[list[tuple[np.ndarray, np.ndarray]], str]:
    """Inner folds for the threshold: leave one group (person / recording) out when there are at least two,
    otherwise each label's later rows held out (first 75 % fit, last 20 % after a 5 % gap, in ``order``).

    Returns
    -------
    folds : list of (fit rows, held-out rows)
    how : str
    """
    y = np.asarray(y)
    if groups is not None:
        g = np.asarray(groups).astype(str)
        names = np.unique(g)
        if len(names) >= 2:
            fold_of = {n: i % MAX_FOLDS for i, n in enumerate(names)}
            f = np.array([fold_of[v] for v in g])
            return ([(np.flatnonzero(f != k), np.flatnonzero(f == k)) for k in np.unique(f)],
                    f"leave one of {len(names)} groups out")
    rank = np.arange(len(y)) if order is None else np.asarray(order)
    return list(time_block_splits(y, rank, 0.75, 0.05)), "each label's later rows held out"


@dataclass
class NoveltyModel:
    """Class means and precisions in a feature space, and the calibrated novelty threshold.

    Attributes
    ----------
    classes : ndarray of str, shape (k,)
    means : ndarray, shape (k, d)
    precisions : ndarray, shape (k, d, d)
    threshold : float
        Novelty above which a hand is refused (``inf``: never).
    calibration : dict
        How the threshold was found (folds, held-out rows, accept target).
    """

    classes: np.ndarray
    means: np.ndarray
    precisions: np.ndarray
    threshold: float
    calibration: dict[str, Any] = field(default_factory=dict)

    def score(self, Z: np.ndarray) -> np.ndarray:
        """Novelty (n,) of standardised feature rows (n, d)."""
        return _novelty(np.asarray(Z, dtype=float), self.means, self.precisions)

    def refuse(self, Z: np.ndarray, threshold: float | None = None) -> np.ndarray:
        """Boolean (n,): the rows whose novelty is above ``threshold`` (default: the calibrated one)."""
        t = self.threshold if threshold is None else threshold
        return self.score(Z) > t

    # -- model files --------------------------------------------------------------------------------------------
    def export(self, prefix: str = "novelty") -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """JSON params and arrays for :func:`handsyn.persist.save_model`."""
        thr = float(self.threshold)
        return ({"threshold": thr if np.isfinite(thr) else "inf", "classes": [str(c) for c in self.classes],
                 "calibration": self.calibration},
                {f"{prefix}_means": self.means, f"{prefix}_precisions": self.precisions})

    @classmethod
    def restore(cls, params: Any, arrays: dict[str, np.ndarray], n_features: int, classes: np.ndarray,
                path: Any, prefix: str = "novelty") -> NoveltyModel:
        """Read what :meth:`export` wrote, checked: :class:`ModelFileError` naming the file and the bad key."""
        def bad(key: str, value: Any) -> ModelFileError:
            return ModelFileError(f"{path}: corrupt open-set rejection ({key!r} is {excerpt(value)})")

        if not isinstance(params, dict):
            raise bad(prefix, params)
        thr = params.get("threshold")
        if thr == "inf":
            thr = float("inf")
        if isinstance(thr, bool) or not isinstance(thr, (int, float)) or not float(thr) > 0:
            raise bad(f"{prefix}.threshold", params.get("threshold"))
        names = params.get("classes")
        if not isinstance(names, list) or [str(c) for c in classes] != names:
            raise bad(f"{prefix}.classes", names)
        if not isinstance(params.get("calibration", {}), dict):
            raise bad(f"{prefix}.calibration", params.get("calibration"))
        k = len(classes)
        means = arrays.get(f"{prefix}_means")
        precs = arrays.get(f"{prefix}_precisions")
        if not isinstance(means, np.ndarray) or means.shape != (k, n_features) or means.dtype.kind != "f" \
                or not np.isfinite(means).all():
            raise bad(f"{prefix}_means", None if means is None else f"an array of shape {means.shape}")
        if not isinstance(precs, np.ndarray) or precs.shape != (k, n_features, n_features) \
                or precs.dtype.kind != "f" or not np.isfinite(precs).all():
            raise bad(f"{prefix}_precisions", None if precs is None else f"an array of shape {precs.shape}")
        return cls(np.asarray(classes).astype(str), means.astype(float), precs.astype(float), float(thr),
                   dict(params.get("calibration", {})))


def fit_novelty(Z: np.ndarray, y: np.ndarray, origin: np.ndarray | None = None, groups: np.ndarray | None = None,
                order: np.ndarray | None = None, accept: float = DEFAULT_ACCEPT, ridge: float = RIDGE
                ) -> NoveltyModel:
    """Class statistics of standardised features and the threshold from inner person-disjoint folds.

    Parameters
    ----------
    Z : ndarray, shape (n, d)
        Standardised feature rows, augmented copies included.
    y : ndarray of str, shape (n,)
    origin : ndarray of int, shape (n,), optional
        The original training hand (0 .. m-1) each row is, or is a copy of; the first row of each origin is the
        original (the one scored when its fold is held out). Default: every row its own original.
    groups : ndarray, shape (m,), optional
        Person / recording of each original hand; without at least two, each label's later hands (``order``)
        are held out.
    order : ndarray, shape (m,), optional
        Time order of the original hands, for that fallback.
    accept : float
        Fraction in (0, 1) of held-out known hands to keep.
    ridge : float
        Added to each class covariance's diagonal (:data:`RIDGE`).

    Returns
    -------
    NoveltyModel
        Fitted on all rows; ``threshold`` inf when no fold could be scored (``calibration['reason']`` says why).
    """
    Z = np.asarray(Z, dtype=float)
    y = np.asarray(y).astype(str)
    if not 0 < accept < 1:
        raise InputError(f"accept must be in (0, 1), got {accept!r}")
    origin = np.arange(len(y)) if origin is None else np.asarray(origin)
    first = np.unique(origin, return_index=True)[1]          # row of each original, in origin order
    classes = np.unique(y)
    folds, how = calibration_folds(y[first], groups, order)
    scores, n_scored = [], 0
    for tr, te in folds:
        fit_rows = np.isin(origin, tr)
        te_rows = first[te]
        present = np.unique(y[fit_rows])
        te_rows = te_rows[np.isin(y[te_rows], present)]      # a class the inner fit never saw is not "known"
        if len(te_rows) == 0 or len(present) == 0:
            continue
        s = _novelty(Z[te_rows], *_class_stats(Z[fit_rows], y[fit_rows], present, ridge))
        scores.append(s)
        n_scored += len(s)
    means, precs = _class_stats(Z, y, classes, ridge)
    if not scores:
        return NoveltyModel(classes, means, precs, float("inf"),
                            {"reason": "too few rows or groups to hold some out", "folds": how})
    if n_scored < MIN_HELD_OUT:
        return NoveltyModel(classes, means, precs, float("inf"),
                            {"reason": f"only {n_scored} held-out hands to calibrate on (need {MIN_HELD_OUT})",
                             "folds": how})
    thr = weighted_quantile(scores, accept)
    thr = thr if thr > 0 else float(np.finfo(float).tiny)
    return NoveltyModel(classes, means, precs, thr,
                        {"folds": how, "n_folds": len(scores), "held_out_rows": int(n_scored),
                         "accept": float(accept)})


def weighted_quantile(scores: list[np.ndarray], q: float) -> float:
    """The ``q`` quantile of the pooled ``scores`` with every array (one held-out person / fold) weighted equally.

    Parameters
    ----------
    scores : list of ndarray, each of shape (n_k,), none empty
    q : float in [0, 1]
    """
    s = np.concatenate(scores)
    w = np.concatenate([np.full(len(x), 1.0 / len(x)) for x in scores])
    idx = np.argsort(s, kind="stable")
    cum = np.cumsum(w[idx]) / w.sum()
    return float(s[idx][min(np.searchsorted(cum, q), len(s) - 1)])


def confidence_threshold(held_out: list[np.ndarray], accept: float = DEFAULT_CONFIDENCE_ACCEPT
                         ) -> tuple[float, dict[str, Any]]:
    """The confidence below which a hand is refused: keeps ``accept`` of the held-out known hands.

    Parameters
    ----------
    held_out : list of ndarray, each of shape (n_k,)
        Per inner fold, the largest class probability of each held-out known hand, from a classifier fitted
        without that fold's people (each fold weighted equally).
    accept : float
        Fraction in (0, 1) to keep.

    Returns
    -------
    threshold : float
        In [0, 1); 0 (never refuse) when fewer than :data:`MIN_HELD_OUT` hands were held out.
    calibration : dict
        How it was found (``reason`` when it could not be).
    """
    if not 0 < accept < 1:
        raise InputError(f"accept must be in (0, 1), got {accept!r}")
    held_out = [np.asarray(h, dtype=float) for h in held_out if len(h)]
    n = int(sum(len(h) for h in held_out))
    if n < MIN_HELD_OUT:
        return 0.0, {"reason": f"only {n} held-out hands to calibrate on (need {MIN_HELD_OUT})"}
    thr = weighted_quantile(held_out, 1.0 - accept)
    return float(min(max(thr, 0.0), 1.0 - 1e-9)), {"n_folds": len(held_out), "held_out_rows": n,
                                                    "accept": float(accept)}
