"""handsyn.evaluation's k-fold splits (as test-fold numbers) and cross_validate, which every published dynamic
number comes from: subject-disjoint folds that cover each sequence once, deterministic given a seed, and an accuracy
equal to a by-hand per-fold computation."""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.linear_model import LogisticRegression

from handsyn.datasets.shrec17 import read_shrec17
from handsyn.errors import InputError
from handsyn.evaluation import fold_numbers, kfold_splits
from handsyn.gestures.dynamic import cross_validate


def fold_indices(y, n_splits, groups=None, seed=0):  # the test-fold number of each sample
    return fold_numbers(kfold_splits(y, n_splits, groups=groups, seed=seed), len(y))


class MeanPoseClassifier:
    """A small real model for cross_validate: logistic regression on each sequence's mean pose (wrist-relative).

    It records what it was trained on, so the test can check that no test sequence reached training.
    """

    def __init__(self, log: list[list[int]]):
        self.log = log

    @staticmethod
    def _x(seqs):
        return np.stack([(s - s[:, :1]).mean(0).ravel() for s in seqs])

    def fit(self, seqs, y):
        self.log.append([id(s) for s in seqs])
        self.clf_ = LogisticRegression(max_iter=2000).fit(self._x(seqs), y)
        self.classes_ = self.clf_.classes_
        return self

    def predict_proba(self, seqs):
        return self.clf_.predict_proba(self._x(seqs))


@pytest.fixture(scope="module")
def shrec(shrec17_root):
    seqs = read_shrec17(shrec17_root, gestures=[3, 5, 7, 8])
    return [s.landmarks for s in seqs], [s.label14 for s in seqs], [s.subject for s in seqs]


def test_group_folds_are_subject_disjoint_and_cover_every_sample_once(shrec):
    _, y, subjects = shrec
    fold = fold_indices(y, 4, groups=subjects)
    assert fold.shape == (len(y),) and set(fold.tolist()) == {0, 1, 2, 3}   # each sample in exactly one fold
    subj = np.asarray(subjects)
    for k in range(4):   # a subject's sequences are all in one fold: train and test never share a person
        assert set(subj[fold == k]).isdisjoint(subj[fold != k])
    assert fold_indices(y, 4, groups=subjects).tolist() == fold.tolist()


def test_group_folds_on_many_groups():
    rng = np.random.default_rng(5)
    groups = rng.integers(0, 23, 400)
    y = rng.integers(0, 6, 400)
    fold = fold_indices(y, 5, groups=groups)
    assert sorted(np.unique(fold)) == [0, 1, 2, 3, 4]
    for g in np.unique(groups):
        assert len(np.unique(fold[groups == g])) == 1
    sizes = np.bincount(fold)
    assert sizes.min() > 0.5 * sizes.max()   # GroupKFold balances fold sizes
    with pytest.raises(InputError, match="3 groups cannot make 5 group-disjoint folds"):
        fold_indices(y[:30], 5, groups=groups[:30] % 3)


def test_stratified_folds_are_deterministic_given_the_seed_and_stratified():
    y = np.repeat(["a", "b", "c"], [50, 30, 20])
    f0 = fold_indices(y, 5, seed=0)
    assert fold_indices(y, 5, seed=0).tolist() == f0.tolist()
    assert fold_indices(y, 5, seed=1).tolist() != f0.tolist()
    assert np.bincount(f0).tolist() == [20] * 5
    for k in range(5):   # every fold holds each class in proportion: 10 a, 6 b, 4 c
        assert [int(np.sum(y[f0 == k] == c)) for c in "abc"] == [10, 6, 4]


def test_cross_validate_equals_manual_per_fold_computation(shrec):
    X, y, subjects = shrec
    fold = fold_indices(y, 4, groups=subjects)
    log: list[list[int]] = []
    cv = cross_validate(lambda: MeanPoseClassifier(log), X, y, fold)
    ys = np.asarray([str(v) for v in y])
    # each fold's model saw exactly the other folds' sequences
    assert len(log) == 4
    for k, seen in zip(np.unique(fold), log):
        assert sorted(seen) == sorted(id(X[i]) for i in np.flatnonzero(fold != k))
    # by hand, with sklearn directly
    correct = np.zeros(len(y), bool)
    per_fold = []
    for k in range(4):
        tr, te = fold != k, fold == k
        xtr = np.stack([(X[i] - X[i][:, :1]).mean(0).ravel() for i in np.flatnonzero(tr)])
        xte = np.stack([(X[i] - X[i][:, :1]).mean(0).ravel() for i in np.flatnonzero(te)])
        pred = LogisticRegression(max_iter=2000).fit(xtr, ys[tr]).predict(xte)
        correct[te] = pred == ys[te]
        per_fold.append(float(np.mean(pred == ys[te])))
    assert cv.accuracy() == pytest.approx(correct.mean())
    assert cv.fold_accuracies() == pytest.approx(per_fold)
    assert cv.fold.tolist() == fold.tolist() and len(cv.fit_seconds) == 4
    np.testing.assert_allclose(cv.proba.sum(1), 1.0)


def test_cross_validate_places_columns_when_a_fold_lacks_a_class():
    rng = np.random.default_rng(0)
    X = [rng.normal(c, 0.05, (5, 21, 3)) for c in (0, 0, 0, 1, 1, 1, 2, 2)]
    y = ["p", "p", "p", "q", "q", "q", "r", "r"]
    fold = np.array([0, 0, 1, 0, 1, 1, 0, 0])   # both r in fold 0: fold 0's model is trained without r
    cv = cross_validate(lambda: MeanPoseClassifier([]), X, y, fold)
    assert cv.classes.tolist() == ["p", "q", "r"]
    assert np.all(cv.proba[fold == 0][:, 2] == 0)   # a model that never saw r gives it no probability
    np.testing.assert_allclose(cv.proba.sum(1), 1.0)
