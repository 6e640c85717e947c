"""Evaluation for every stage: splits of one shape, cross-validation folds and the confusion table.

Every splitter yields ``(train_idx, test_idx)`` pairs of int row positions (ascending), scikit-learn's
``split`` shape, whether it makes many folds or a single hold-out (then it yields one pair:
``[(tr, te)] = time_block_splits(...)``):

=========================== =====================================================================================
:func:`kfold_splits`        stratified k-fold, or group-disjoint k-fold (``GroupKFold``) when ``groups`` is given
:func:`group_splits`        leave one group (subject, recording, cycle) out, or grouped k-fold with ``n_splits``
:func:`subject_splits`      the cross-subject protocols ``odd-even``, ``loso`` and ``odd-loso`` of MSRAction3D
:func:`recording_splits`    hold whole recordings out: every ``every``-th source (sorted)
:func:`time_block_splits`   per label, an early training block, a gap, a later test block (frames are near copies)
:func:`every_nth_splits`    every ``step``-th sample trains (adapts), all the others test
:func:`cyclic_splits`       the balanced cyclic design of Olikkal et al. (each item tested ``n_test`` times)
=========================== =====================================================================================

:func:`fold_numbers` turns any of them into the test-fold number of each sample (what a cross-validation loop
that collects out-of-fold predictions wants). :func:`confusion_table` counts predictions against the truth for
every recogniser (static, dynamic, body, EMG). Only NumPy, pandas and scikit-learn: every stage may import it.
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from typing import Any

import numpy as np
import pandas as pd

from handsyn.errors import InputError

__all__ = ["Split", "PROTOCOLS", "kfold_splits", "group_splits", "subject_splits", "recording_splits",
           "time_block_splits", "every_nth_splits", "cyclic_splits", "fold_numbers", "confusion_table"]

Split = tuple[np.ndarray, np.ndarray]
"""``(train_idx, test_idx)``: int row positions."""

PROTOCOLS: tuple[str, ...] = ("odd-even", "loso", "odd-loso")
"""Cross-subject protocols of :func:`subject_splits`."""


def _pair(train_mask: np.ndarray, test_mask: np.ndarray) -> Split:
    return np.flatnonzero(train_mask), np.flatnonzero(test_mask)


def kfold_splits(y: Sequence[Any], n_splits: int = 5, groups: Sequence[Any] | None = None, seed: int = 0
                 ) -> Iterator[Split]:
    """Stratified k-fold (shuffled with ``seed``), or group-disjoint k-fold (e.g. subjects) when ``groups``.

    Parameters
    ----------
    y : sequence (n,)
        Labels (stratified by their string form).
    n_splits : int
        Folds.
    groups : sequence (n,), optional
        Group of each sample; no group is in two test folds (scikit-learn's ``GroupKFold``, no shuffle).
    seed : int
        Shuffle of the stratified folds (ignored with ``groups``).

    Raises
    ------
    InputError
        Fewer groups than folds.
    """
    from sklearn.model_selection import GroupKFold, StratifiedKFold

    ys = np.asarray([str(v) for v in y])
    if groups is not None:
        g = np.asarray(groups)
        if len(np.unique(g)) < n_splits:
            raise InputError(f"{len(np.unique(g))} groups cannot make {n_splits} group-disjoint folds")
        yield from GroupKFold(n_splits=n_splits).split(np.zeros(len(ys)), ys, g)
    else:
        yield from StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=seed).split(np.zeros(len(ys)), ys)


def group_splits(groups: Sequence[Any], n_splits: int | None = None) -> Iterator[Split]:
    """Leave one group out (one fold per group, in sorted group order), or grouped ``n_splits``-fold.

    Parameters
    ----------
    groups : sequence (n,)
        Subject, recording or cycle of each sample.
    n_splits : int, optional
        None: leave one group out (scikit-learn's ``LeaveOneGroupOut``); else ``GroupKFold(n_splits)``.
    """
    from sklearn.model_selection import GroupKFold, LeaveOneGroupOut

    g = np.asarray(groups)
    splitter = LeaveOneGroupOut() if n_splits is None else GroupKFold(n_splits=n_splits)
    yield from splitter.split(np.zeros(len(g)), None, g)


def subject_splits(subjects: Sequence[int] | np.ndarray, protocol: str) -> Iterator[Split]:
    """Subject-disjoint splits of a cross-subject protocol (subjects are integers).

    ``odd-even``: odd subjects train, even ones test (the standard MSRAction3D cross-subject split, one pair);
    ``loso``: leave one subject out, one fold per subject; ``odd-loso``: leave one *odd* subject out among the odd
    subjects only (model selection inside the odd-even training half, never touching the even test subjects).

    Raises
    ------
    InputError
        An unknown protocol, or too few subjects for it (checked before the first pair is yielded).
    """
    s = np.asarray(subjects, dtype=int)
    if protocol == "odd-loso":
        odd = np.unique(s[s % 2 == 1])
        if len(odd) < 2:
            raise InputError("the odd-loso protocol needs at least 2 odd-numbered subjects")
        pairs = [_pair((s % 2 == 1) & (s != v), s == v) for v in odd]
    elif protocol == "odd-even":
        tr = s % 2 == 1
        if tr.all() or not tr.any():
            raise InputError("the odd-even protocol needs both odd- and even-numbered subjects")
        pairs = [_pair(tr, ~tr)]
    elif protocol == "loso":
        subj = np.unique(s)
        if len(subj) < 2:
            raise InputError("leave-one-subject-out needs at least 2 subjects")
        pairs = [_pair(s != v, s == v) for v in subj]
    else:
        raise InputError(f"unknown protocol {protocol!r}; use {', '.join(PROTOCOLS)}")
    return iter(pairs)


def recording_splits(sources: Sequence[Any], every: int = 5) -> Iterator[Split]:
    """One pair holding whole recordings out: of the sorted distinct ``sources``, every ``every``-th (the
    ``every``-th, ``2 every``-th, ...) is tested, so no frame of a tested recording is seen in training."""
    src = np.asarray([str(v) for v in sources])
    held = np.unique(src)[every - 1::every]
    test = np.isin(src, held)
    yield _pair(~test, test)


def time_block_splits(labels: Sequence[Any], order: Sequence[Any] | None = None, train_fraction: float = 0.6,
                      gap_fraction: float = 0.1) -> Iterator[Split]:
    """One pair per table: each label's rows in time order, the first ``train_fraction`` train, a
    ``gap_fraction`` gap is skipped and the rest test.

    Random frame splits leak (neighbouring frames are near copies); this one does not within a label.

    Parameters
    ----------
    labels : sequence (n,)
    order : sequence (n,), optional
        Time order of the rows (frame, timestamp, rank; ties keep row order); default the row order.
    train_fraction, gap_fraction : float
        Of each label's rows, rounded to whole rows.

    Raises
    ------
    InputError
        ``train_fraction`` outside (0, 1) or ``gap_fraction`` outside [0, 1 - train_fraction).
    """
    if not 0 < train_fraction < 1 or not 0 <= gap_fraction < 1 - train_fraction:
        raise InputError(f"bad split fractions train={train_fraction}, gap={gap_fraction}")
    lab = np.asarray(labels)
    rank = np.arange(len(lab)) if order is None else np.asarray(order)
    train, test = [], []
    for value in pd.unique(lab):
        rows = np.flatnonzero(lab == value)
        rows = rows[np.argsort(rank[rows], kind="stable")]
        n = len(rows)
        a, b = int(round(n * train_fraction)), int(round(n * (train_fraction + gap_fraction)))
        train.extend(rows[:a])
        test.extend(rows[b:])
    yield np.array(sorted(train), dtype=int), np.array(sorted(test), dtype=int)


def every_nth_splits(n_samples: int, step: int) -> Iterator[Split]:
    """One pair: every ``step``-th sample (0, step, 2 step, ...) trains (adapts), all the others test.

    Raises
    ------
    InputError
        Fewer than ``2 step`` samples.
    """
    if n_samples < 2 * step:
        raise InputError(f"a recording of {n_samples} samples is too short for the protocol (every {step}th "
                         f"sample adapts); it needs at least {2 * step}")
    ad = np.arange(0, n_samples, step)
    yield ad, np.setdiff1d(np.arange(n_samples), ad)


def cyclic_splits(n_items: int = 28, n_test: int = 8) -> Iterator[Split]:
    """The ``n_items`` folds of the balanced cyclic design of Olikkal et al. (2024, §5.1; the paper's 28 gestures:
    :mod:`handsyn.synergies.paper_reproduction`).

    Fold ``k`` tests items ``(k + floor(j n_items / n_test)) mod n_items``, ``j = 0 .. n_test-1``: offsets spread
    over the items, and every item is tested in exactly ``n_test`` folds.

    Raises
    ------
    InputError
        Not ``0 < n_test < n_items``.
    """
    if not 0 < n_test < n_items:
        raise InputError(f"cyclic folds: need 0 < n_test < n_items, got n_test={n_test}, n_items={n_items}")
    offsets = [(j * n_items) // n_test for j in range(n_test)]
    every = np.arange(n_items)
    pairs = []
    for k in range(n_items):
        test = np.sort([(k + d) % n_items for d in offsets])
        pairs.append((np.setdiff1d(every, test), test))
    return iter(pairs)


def fold_numbers(splits: Iterable[Split], n_samples: int) -> np.ndarray:
    """Test-fold number (0, 1, ...) of each sample of disjoint test folds; -1 where a sample is never tested.

    Returns
    -------
    ndarray of int (n_samples,)
    """
    fold = np.full(n_samples, -1, dtype=int)
    for k, (_, te) in enumerate(splits):
        fold[te] = k
    return fold


def confusion_table(y_true: Sequence[Any], y_pred: Sequence[Any], labels: Sequence[str] | None = None,
                    garbage: str | None = None, normalize: bool = False) -> pd.DataFrame:
    """Confusion table of any recogniser: rows are true labels, columns predicted labels.

    Every sample is counted once: rows are ``labels`` (then ``garbage``), columns the same labels followed by
    any predicted label that is not among them (sorted), so no prediction is dropped and each row sums to the
    number of samples of its label (or to 100 with ``normalize``).

    Parameters
    ----------
    y_true, y_pred : sequence (n,)
        True and predicted labels (compared as strings).
    labels : sequence of str, optional
        Row (and first column) order; default: the sorted true labels other than ``garbage``.
    garbage : str, optional
        The rejection label (e.g. ``"garbage"`` of the margin rule): appended as the last row and column even
        when it does not occur.
    normalize : bool
        Row percentages (each non-empty row sums to 100, an empty one stays 0) instead of counts.

    Returns
    -------
    DataFrame
        Index ``true``, columns ``predicted``; int counts, or float percentages with ``normalize``.

    Raises
    ------
    InputError
        ``y_true`` and ``y_pred`` differ in length, or a true label is not among ``labels`` (and not
        ``garbage``).
    """
    t = np.asarray([str(v) for v in y_true], dtype=object)
    p = np.asarray([str(v) for v in y_pred], dtype=object)
    if len(t) != len(p):
        raise InputError(f"confusion table: {len(t)} true labels but {len(p)} predictions")
    rows = [str(v) for v in labels] if labels is not None else sorted(set(t) - {garbage})
    if garbage is not None and garbage not in rows:
        rows.append(garbage)
    missing = sorted(set(t) - set(rows))
    if missing:
        raise InputError(f"confusion table: true label(s) {', '.join(missing[:10])} are not among the labels "
                         f"{', '.join(rows)}")
    cols = rows + sorted(set(p) - set(rows))
    ri, ci = {n: i for i, n in enumerate(rows)}, {n: i for i, n in enumerate(cols)}
    m = np.zeros((len(rows), len(cols)), dtype=np.int64)
    np.add.at(m, ([ri[v] for v in t], [ci[v] for v in p]), 1)
    values: np.ndarray = m
    if normalize:
        n = m.sum(axis=1, keepdims=True)
        values = np.where(n > 0, 100.0 * m / np.maximum(n, 1), 0.0)
    return pd.DataFrame(values, index=pd.Index(rows, name="true"), columns=pd.Index(cols, name="predicted"))
