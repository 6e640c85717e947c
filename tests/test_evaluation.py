"""handsyn.evaluation: every splitter yields (train_idx, test_idx) and reproduces, index for index, the fold helper
it replaced (issue 20 §3). The old helpers are copied below verbatim (only renamed ``old_*``) as the oracle, so a
change to a published split shows up here; they ran on the fixtures against the old code before it was deleted."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sklearn.model_selection import GroupKFold, LeaveOneGroupOut, StratifiedKFold

from handsyn.gestures.static_classifier import table_time_order
from handsyn.datasets.shrec17 import read_shrec17
from handsyn.errors import InputError
from handsyn.evaluation import (confusion_table, cyclic_splits, every_nth_splits, fold_numbers, group_splits,
                                kfold_splits, recording_splits, subject_splits, time_block_splits)

FIX = Path(__file__).parent / "fixtures"


# --- the old helpers, verbatim ----------------------------------------------------------------------------------
def old_fold_indices(y, n_splits=5, groups=None, seed=0):  # gestures/dynamic/evaluation.py
    y = np.asarray([str(v) for v in y])
    fold = np.empty(len(y), dtype=int)
    if groups is not None:
        g = np.asarray(groups)
        splits = GroupKFold(n_splits=n_splits).split(np.zeros(len(y)), y, g)
    else:
        splits = StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=seed).split(np.zeros(len(y)), y)
    for k, (_, te) in enumerate(splits):
        fold[te] = k
    return fold


def old_subject_folds(subjects, protocol):  # gestures/body/evaluation.py (masks)
    s = np.asarray(subjects, dtype=int)
    if protocol == "odd-loso":
        odd = np.unique(s[s % 2 == 1])
        return [((s % 2 == 1) & (s != v), s == v) for v in odd]
    if protocol == "odd-even":
        tr = s % 2 == 1
        return [(tr, ~tr)]
    subj = np.unique(s)
    return [(s != v, s == v) for v in subj]


def old_cyclic_folds(n_items=28, n_test=8):  # synergies/paper_reproduction.py (test indices only)
    offsets = [(j * n_items) // n_test for j in range(n_test)]
    return [np.sort([(k + d) % n_items for d in offsets]) for k in range(n_items)]


def old_temporal_block_split(df, train_fraction=0.6, gap_fraction=0.1, label_col="label", order_col="frame"):
    train, test = [], []  # datasets/public.py
    order = df[order_col].to_numpy() if order_col in df.columns else np.arange(len(df))
    labels = df[label_col].to_numpy()
    for lab in pd.unique(labels):
        rows = np.flatnonzero(labels == lab)
        rows = rows[np.argsort(order[rows], kind="stable")]
        n = len(rows)
        a, b = int(round(n * train_fraction)), int(round(n * (train_fraction + gap_fraction)))
        train.extend(rows[:a])
        test.extend(rows[b:])
    return np.array(sorted(train), dtype=int), np.array(sorted(test), dtype=int)


def old_adaptation_split(n_samples, step=16):  # synergies/new_user.py
    ad = np.arange(0, n_samples, step)
    return ad, np.setdiff1d(np.arange(n_samples), ad)


def old_holdout_by_recording(sources, every=5):  # cli/static.py holdout_split, recording branch
    names = np.unique(sources)
    held = names[every - 1::every]
    test = np.isin(sources, held)
    return np.flatnonzero(~test), np.flatnonzero(test)


def old_inner_cv(y, groups, loso):  # gestures/body/sequences.py, inline
    splitter = LeaveOneGroupOut() if loso else GroupKFold(n_splits=5)
    return list(splitter.split(np.zeros(len(y)), y, groups))


def old_emg_cycles(cycles):  # scripts/evaluate_emg.py select(), inline leave-one-cycle-out
    return [([i for i in range(len(cycles)) if cycles[i] != c], [i for i in range(len(cycles)) if cycles[i] == c])
            for c in np.unique(cycles)]


# --- fixtures ---------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def shrec() -> tuple[np.ndarray, np.ndarray]:
    seqs = read_shrec17(FIX / "shrec17")
    return np.asarray([s.label14 for s in seqs]), np.asarray([s.subject for s in seqs])


@pytest.fixture(scope="module")
def asl() -> pd.DataFrame:
    return pd.read_csv(FIX / "static" / "asl_letters_sample.csv")


def _same(new, old) -> None:
    new, old = list(new), list(old)
    assert len(new) == len(old) > 0
    for (a, b), (c, d) in zip(new, old):
        assert a.dtype.kind == b.dtype.kind == "i"
        assert np.array_equal(a, np.asarray(c, dtype=int)) and np.array_equal(b, np.asarray(d, dtype=int))


# --- the new splitters reproduce the old folds ------------------------------------------------------------------
@pytest.mark.parametrize("grouped", [True, False])
def test_kfold_splits_give_the_old_fold_indices(shrec, grouped):
    y, subj = shrec
    for n in (2, 3, 4):
        groups = subj if grouped else None
        for seed in (0, 1):
            new = fold_numbers(kfold_splits(y, n, groups=groups, seed=seed), len(y))
            assert new.tolist() == old_fold_indices(y, n, groups=groups, seed=seed).tolist()
    with pytest.raises(InputError, match="4 groups cannot make 5 group-disjoint folds"):
        list(kfold_splits(y, 5, groups=subj))


@pytest.mark.parametrize("protocol", ["odd-even", "loso", "odd-loso"])
def test_subject_splits_are_the_old_subject_folds_as_indices(shrec, protocol):
    _, subj = shrec
    for s in (subj, np.repeat(np.arange(1, 11), 3), np.random.default_rng(0).integers(1, 21, 200)):
        _same(subject_splits(s, protocol), [(np.flatnonzero(a), np.flatnonzero(b))
                                            for a, b in old_subject_folds(s, protocol)])
    with pytest.raises(InputError, match="at least 2 odd-numbered"):
        subject_splits(np.array([1, 2, 4]), "odd-loso")
    with pytest.raises(InputError, match="unknown protocol 'x'"):
        subject_splits(subj, "x")


def test_group_splits_are_the_inline_leave_one_group_out_and_group_kfold(shrec):
    y, subj = shrec
    g = np.asarray([str(v) for v in subj])
    _same(group_splits(g), old_inner_cv(y, g, loso=True))
    many = np.random.default_rng(1).integers(0, 12, 300).astype(str)
    _same(group_splits(many, 5), old_inner_cv(np.zeros(300), many, loso=False))
    cycles = np.repeat([0, 1, 2, 3], 11)  # 3DC: 11 recordings per cycle
    _same(group_splits(cycles), old_emg_cycles(cycles))


def test_time_block_splits_give_the_old_temporal_block_split(asl):
    shuffled = asl.sample(frac=1.0, random_state=3).reset_index(drop=True)
    for df in (asl, shuffled):
        for tf, gf in ((0.6, 0.1), (0.75, 0.05), (0.5, 0.0)):
            _same(time_block_splits(df["label"], df["frame"], tf, gf), [old_temporal_block_split(df, tf, gf)])
        _same(time_block_splits(df["label"]), [old_temporal_block_split(df.drop(columns="frame"))])
        rank = table_time_order(df)  # what `handsyn train static` orders by
        _same(time_block_splits(df["label"], rank, 0.75, 0.05),
              [old_temporal_block_split(df.assign(_order=rank), 0.75, 0.05, "label", "_order")])
    with pytest.raises(InputError, match="bad split fractions"):
        list(time_block_splits(asl["label"], None, 0.9, 0.2))


def test_recording_splits_give_the_old_holdout_by_recording(asl):
    src = np.asarray([f"rec{v:02d}" for v in np.random.default_rng(2).integers(0, 17, len(asl))])
    _same(recording_splits(src, 5), [old_holdout_by_recording(src, 5)])
    [(tr, te)] = recording_splits(src, 5)
    assert not set(src[tr]) & set(src[te]) and len(tr) + len(te) == len(src)


def test_every_nth_and_cyclic_splits_give_the_old_ones():
    for n in (32, 100, 4000):
        _same(every_nth_splits(n, 16), [old_adaptation_split(n, 16)])
    with pytest.raises(InputError, match="needs at least 32"):
        list(every_nth_splits(20, 16))
    for n, k in ((28, 8), (10, 3), (7, 1)):
        new = list(cyclic_splits(n, k))
        _same(new, [(np.setdiff1d(np.arange(n), te), te) for te in old_cyclic_folds(n, k)])
        counts = np.bincount(np.concatenate([te for _, te in new]), minlength=n)
        assert (counts == k).all()
    with pytest.raises(InputError, match="need 0 < n_test < n_items"):
        cyclic_splits(8, 8)


def test_fold_numbers_marks_untested_samples():
    assert fold_numbers([(np.array([1, 2]), np.array([0])), (np.array([0]), np.array([2]))], 3).tolist() == [0, -1, 1]


def test_confusion_table_matches_the_emg_scripts_old_counting():
    rng = np.random.default_rng(4)
    true, pred = rng.integers(0, 11, 500), rng.integers(0, 11, 500)
    conf = np.zeros((11, 11), dtype=int)  # scripts/evaluate_emg.py, before
    np.add.at(conf, (true, pred), 1)
    names = [f"g{k}" for k in range(11)]
    t = confusion_table(np.take(names, true), np.take(names, pred), labels=names)
    assert np.array_equal(t.to_numpy(), conf) and list(t.columns) == names
