"""Evaluation of dynamic gesture models: cross-validation over given folds, the thesis's 70/30 protocol and the
rejection / accuracy trade-off. The folds come from :mod:`handsyn.evaluation` (``fold_numbers(kfold_splits(y, k,
groups))``: stratified or subject-disjoint); confusion tables with a garbage row and column are
:func:`handsyn.evaluation.confusion_table` (``garbage=GARBAGE``)."""
from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from handsyn.gestures.dynamic.decision import GARBAGE, apply_margin
from handsyn.viz.figures import pyplot, save_figure

__all__ = ["CVResult", "cross_validate", "margin_tradeoff", "plot_tradeoff"]


@dataclass
class CVResult:
    """Out-of-fold predictions of a cross-validation.

    Attributes
    ----------
    y_true : ndarray of str (n,)
    proba : ndarray (n, M)
        Out-of-fold certainties, columns ``classes``.
    classes : ndarray of str (M,)
    fold : ndarray of int (n,)
        Test fold of each sequence.
    fit_seconds : list of float
        Training time per fold.
    predict_seconds : list of float
        Time per fold to score that fold's test sequences (features included), seconds.
    """

    y_true: np.ndarray
    proba: np.ndarray
    classes: np.ndarray
    fold: np.ndarray
    fit_seconds: list[float] = field(default_factory=list)
    predict_seconds: list[float] = field(default_factory=list)

    def predict_ms_per_sequence(self) -> float:
        """Mean scoring time of one sequence (batch scoring of a fold, features included), milliseconds."""
        return 1000.0 * float(np.sum(self.predict_seconds)) / max(1, len(self.y_true))

    def predictions(self, margin: float = 0.0) -> np.ndarray:
        """Predicted labels; with ``margin > 0`` ambiguous ones are ``"garbage"``."""
        return apply_margin(self.proba, self.classes, margin)[0]

    def accuracy(self, margin: float = 0.0) -> float:
        """Fraction of sequences predicted right (a rejected one counts as wrong)."""
        return float(np.mean(self.predictions(margin) == self.y_true))

    def fold_accuracies(self, margin: float = 0.0) -> list[float]:
        p = self.predictions(margin)
        return [float(np.mean(p[self.fold == k] == self.y_true[self.fold == k])) for k in np.unique(self.fold)]


def cross_validate(make_model: Callable[[], Any], sequences: Sequence[np.ndarray], labels: Sequence[Any],
                   fold: np.ndarray, progress: Callable[[str], None] | None = None) -> CVResult:
    """Fit a fresh model per fold on the other folds and collect out-of-fold certainties.

    Parameters
    ----------
    make_model : callable
        Returns an unfitted model with ``fit(sequences, labels)``, ``predict_proba(sequences)`` and ``classes_``.
    sequences : list of ndarray
    labels : sequence (n,)
    fold : ndarray of int (n,)
        Test fold of each sequence (:func:`handsyn.evaluation.fold_numbers`).
    """
    import time

    y = np.asarray([str(v) for v in labels])
    classes = np.unique(y)
    proba = np.zeros((len(y), len(classes)))
    secs, psecs = [], []
    for k in np.unique(fold):
        tr, te = np.flatnonzero(fold != k), np.flatnonzero(fold == k)
        t0 = time.perf_counter()
        m = make_model().fit([sequences[i] for i in tr], y[tr])
        secs.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        p = m.predict_proba([sequences[i] for i in te])
        psecs.append(time.perf_counter() - t0)
        cols = np.searchsorted(classes, np.asarray(m.classes_, dtype=str))
        proba[np.ix_(te, cols)] = p
        if progress:
            progress(f"fold {k + 1}/{len(np.unique(fold))}: accuracy "
                     f"{np.mean(classes[proba[te].argmax(1)] == y[te]):.3f} (fit {secs[-1]:.1f} s)")
    return CVResult(y, proba, classes, np.asarray(fold), secs, psecs)


def margin_tradeoff(proba: np.ndarray, classes: Sequence[str], y_true: Sequence[Any],
                    margins: Sequence[float] | None = None) -> pd.DataFrame:
    """Rejection rate and accuracy over the margin.

    Returns
    -------
    DataFrame
        Columns ``margin``, ``rejection_rate`` (fraction said "garbage"), ``accuracy_accepted`` (right among the
        accepted; NaN when none is accepted), ``accuracy_overall`` (right among all, rejections count wrong).
    """
    y = np.asarray([str(v) for v in y_true])
    margins = np.linspace(0.0, 0.9, 19) if margins is None else np.asarray(margins, dtype=float)
    rows = []
    for m in margins:
        pred = apply_margin(proba, np.asarray(classes), float(m))[0]
        acc_mask = pred != GARBAGE
        rows.append({"margin": float(m), "rejection_rate": float(1 - acc_mask.mean()),
                     "accuracy_accepted": float(np.mean(pred[acc_mask] == y[acc_mask])) if acc_mask.any()
                     else float("nan"),
                     "accuracy_overall": float(np.mean(pred == y))})
    return pd.DataFrame(rows)


def plot_tradeoff(curves: dict[str, pd.DataFrame], path: str | os.PathLike[str], title: str = "") -> Path:
    """Plot accuracy on accepted sequences against rejection rate, one line per named curve (PNG, atomic)."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(5, 3.6))
    for name, df in curves.items():
        ax.plot(100 * df["rejection_rate"], 100 * df["accuracy_accepted"], marker="o", ms=3, label=name)
        if 0.1 in set(np.round(df["margin"], 6)):
            r = df[np.isclose(df["margin"], 0.1)].iloc[0]
            ax.annotate("10 %", (100 * r["rejection_rate"], 100 * r["accuracy_accepted"]), fontsize=7)
    ax.set_xlabel("rejected as garbage (%)")
    ax.set_ylabel("accuracy on accepted (%)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)
