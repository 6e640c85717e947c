"""Class means of the novelty distance moved to one person, and the threshold offset that goes with them.

A new person performs each taught gesture a little differently from the training people. Their few calibration
recordings ``f_i`` of gesture ``c`` move its mean in each feature space of the distance to

``mu'_c = (w * mu_c + sum_i f_i) / (w + n_c)``

(``w`` = :data:`PRIOR_WEIGHT` recordings' worth of the training mean). The threshold is then the person's mean
novelty, leave-one-out (each recording scored against means adapted without it, :func:`loo_distances`), plus an
offset. That offset (:func:`adapted_offsets`) is measured at training by simulating this calibration on held-out
training subjects: ``k`` recordings of each gesture drawn, the means adapted to them, the subject's other known
recordings scored against the adapted means; the offset is a quantile of (score - leave-one-out mean), one per
``k`` in :data:`OFFSET_KS`.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from handsyn.errors import InputError, excerpt

__all__ = ["PRIOR_WEIGHT", "OFFSET_KS", "OFFSET_DRAWS", "MIN_SEQUENCES", "nearest_log_distance", "adapted_means", "loo_distances",
           "adapted_residuals", "adapted_offsets"]

PRIOR_WEIGHT = 1.0   # the training mean counts as this many of the person's recordings (1/2 of the mean at k = 1)
OFFSET_KS = (1, 2, 3)   # calibration recordings per gesture the offset is measured for (more: the value at 3)
OFFSET_DRAWS = 5        # random draws of them per held-out subject
MIN_SEQUENCES = 3       # fewer calibration recordings move the threshold by noise more than by the person
EPS = 1e-12             # floor of a distance (or a standard deviation) before a log or a division


def nearest_log_distance(spaces: Sequence[np.ndarray], means: Sequence[np.ndarray],
                         precisions: Sequence[np.ndarray]) -> np.ndarray:
    """Summed over feature spaces, the log squared Mahalanobis distance to the nearest class mean (n,).

    Parameters
    ----------
    spaces : list of ndarray (n, d_s)
    means : list of ndarray (K, d_s)
    precisions : list of ndarray (d_s, d_s)
    """
    total = np.zeros(len(spaces[0]) if len(spaces) else 0)
    for F, mu, P in zip(spaces, means, precisions):
        d = np.stack([np.einsum("ij,jk,ik->i", F - m, P, F - m) for m in mu], axis=1)
        total = total + np.log(np.maximum(d.min(1), EPS))
    return np.asarray(total, dtype=float)


def adapted_means(base: Sequence[np.ndarray], spaces: Sequence[np.ndarray], index: np.ndarray,
                  weight: float = PRIOR_WEIGHT) -> list[np.ndarray]:
    """Class means moved to one person's recordings: ``(weight * mu_c + sum_i f_i) / (weight + n_c)``.

    Parameters
    ----------
    base : list of ndarray (K, d_s)
        The training class means, one array per feature space.
    spaces : list of ndarray (n, d_s)
        The person's recordings in the same feature spaces.
    index : ndarray of int (n,)
        The class (row of ``base``) of each recording; ``-1`` leaves a recording out.
    weight : float
        How many recordings' worth the training mean counts for (>= 0; 0 with no recording of a class keeps it).

    Returns
    -------
    list of ndarray (K, d_s)
    """
    if not isinstance(weight, (int, float, np.integer, np.floating)) or isinstance(weight, bool) or \
            not 0.0 <= float(weight) < math.inf:
        raise InputError(f"weight must be a finite number >= 0 (recordings' worth of the training mean), got "
                         f"{excerpt(weight)}")
    index = np.asarray(index, dtype=int)
    out = []
    for mu, F in zip(base, spaces):
        mu2 = np.array(mu, dtype=float, copy=True)
        for c in np.unique(index[index >= 0]):
            f = np.asarray(F)[index == c]
            mu2[c] = (weight * mu[c] + f.sum(0)) / (weight + len(f))
        out.append(mu2)
    return out


def loo_distances(base: Sequence[np.ndarray], spaces: Sequence[np.ndarray], index: np.ndarray,
                  precisions: Sequence[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
    """Each recording's distance (n,) to the means adapted to the *other* recordings, and the means adapted to
    all of them (K, d_s) per space. Closed form: without ``f_i``, ``mu_c = ((w + n_c) mu'_c - f_i) / (w + n_c - 1)``.

    ``index`` (n,) holds each recording's class, all >= 0."""
    index = np.asarray(index, dtype=int)
    means = adapted_means(base, spaces, index)
    n_c = np.bincount(index, minlength=len(base[0]) if len(base) else 0).astype(float)
    out = np.empty(len(index))
    for i, c in enumerate(index):
        rest = PRIOR_WEIGHT + n_c[c] - 1   # the weight of the mean without f_i
        without = []
        for F, mu, b in zip(spaces, means, base):
            m = mu.copy()
            m[c] = ((PRIOR_WEIGHT + n_c[c]) * mu[c] - F[i]) / rest if rest > 0 else b[c]
            without.append(m)
        out[i] = nearest_log_distance([F[i:i + 1] for F in spaces], without, precisions)[0]
    return out, means


def adapted_residuals(spaces: Sequence[np.ndarray], means: Sequence[np.ndarray], precisions: Sequence[np.ndarray],
                      index: np.ndarray, groups: np.ndarray, other: np.ndarray | None = None,
                      seed: int = 0) -> dict[int, np.ndarray]:
    """Simulated use-time calibrations on held-out subjects: for each ``k`` in :data:`OFFSET_KS`, the residuals
    (score - the calibration's leave-one-out mean) of each subject's other known recordings.

    Parameters
    ----------
    spaces : list of ndarray (n, d_s)
        The held-out sequences in the distance's feature spaces (of a model that did not train on them).
    means, precisions : list of ndarray
        That model's class means (K, d_s) and precisions (d_s, d_s).
    index : ndarray of int (n,)
        Class row of each sequence, ``-1`` for one that is not a taught gesture of that model (left out).
    groups : ndarray (n,)
        Subject of each sequence.
    other : ndarray (n,), optional
        A second, unadapted score part (the network's energy): its residual about the calibration's mean is
        returned beside the distance's.

    Returns
    -------
    dict
        ``{k: ndarray (m, 2)}``: the distance residual and the other part's (0 without ``other``) of every
        evaluated recording, pooled over subjects and :data:`OFFSET_DRAWS` draws.
    """
    rng = np.random.default_rng(seed)
    index, groups = np.asarray(index, dtype=int), np.asarray(groups).astype(str)
    out: dict[int, list[np.ndarray]] = {k: [] for k in OFFSET_KS}
    for g in np.unique(groups):
        mine = np.flatnonzero((groups == g) & (index >= 0))
        pools = [mine[index[mine] == c] for c in np.unique(index[mine])]
        for k in OFFSET_KS:
            for _ in range(OFFSET_DRAWS):
                cal = np.concatenate([rng.choice(v, min(k, len(v)), replace=False) for v in pools])
                ev = np.setdiff1d(mine, cal)
                if len(cal) < MIN_SEQUENCES or not len(ev):
                    continue
                loo, adapted = loo_distances(means, [F[cal] for F in spaces], index[cal], precisions)
                d_ev = nearest_log_distance([F[ev] for F in spaces], adapted, precisions)
                r_other = other[ev] - other[cal].mean() if other is not None else np.zeros(len(ev))
                out[k].append(np.stack([d_ev - loo.mean(), r_other], axis=1))
    return {k: np.concatenate(v) for k, v in out.items() if v}


def adapted_offsets(residuals: Sequence[dict[int, np.ndarray]], target: float,
                    zscore: dict[str, tuple[float, float]] | None = None) -> dict[str, float] | None:
    """The threshold offset of an adapted calibration per ``k`` (``{"1": .., "2": .., "3": ..}``): the ``target``
    quantile of the pooled residuals (:func:`adapted_residuals` of each inner fold), in the units of the score
    (``zscore``: the distance and energy parts divided by their held-out standard deviations and summed). None
    when no held-out subject could be simulated."""
    out = {}
    for k in OFFSET_KS:
        r = [v[k] for v in residuals if k in v]
        if not r:
            continue
        R = np.concatenate(r)
        s = R[:, 0] / zscore["distance"][1] + R[:, 1] / zscore["energy"][1] if zscore is not None else R[:, 0]
        out[str(k)] = float(np.quantile(s, target))
    return out or None
