"""Evaluation helpers for static gestures: confusion tables and plots, accuracy of the finger-state rules."""
from __future__ import annotations

import os
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from handsyn.datasets.landmark_table import landmarks_array
from handsyn.viz.figures import pyplot, save_figure

__all__ = ["confusion_table", "plot_confusion", "rule_accuracy"]


def confusion_table(y_true: Any, y_pred: Any, labels: list[str] | None = None) -> pd.DataFrame:
    """Confusion counts: rows are true labels, columns predicted labels (predicted-only labels appended)."""
    t = np.asarray(y_true).astype(str)
    p = np.asarray(y_pred).astype(str)
    rows = labels or sorted(set(t))
    cols = rows + sorted(set(p) - set(rows))
    table = pd.crosstab(pd.Categorical(t, categories=rows), pd.Categorical(p, categories=cols), dropna=False)
    table.index.name, table.columns.name = "true", "predicted"
    return table


def plot_confusion(table: pd.DataFrame, path: str | os.PathLike[str], title: str = "",
                   normalize: bool = True) -> Path:
    """Save a confusion matrix as a PNG (rows normalised to fractions when ``normalize``)."""
    plt = pyplot()
    m = table.to_numpy(dtype=float)
    if normalize:
        m = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
    n_r, n_c = m.shape
    fig, ax = plt.subplots(figsize=(max(4, 0.32 * n_c + 2), max(3.5, 0.32 * n_r + 1.5)))
    im = ax.imshow(m, cmap="Blues", vmin=0, vmax=1 if normalize else None)
    ax.set_xticks(range(n_c), [str(c) for c in table.columns], rotation=90, fontsize=7)
    ax.set_yticks(range(n_r), [str(r) for r in table.index], fontsize=7)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    if title:
        ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.046)
    fig.tight_layout()
    return save_figure(fig, path, dpi=130)


def rule_accuracy(recognizer: Any, df: pd.DataFrame, label_col: str = "label",
                  image_size: tuple[float, float] | None = None) -> dict[str, Any]:
    """Accuracy of a :class:`~handsyn.gestures.StaticRuleRecognizer` on the labelled rows it covers.

    Returns
    -------
    dict
        ``exact`` (fraction predicted exactly), ``group`` (counting a prediction inside the true gesture's
        indistinguishable group as right), ``n_rows``, ``n_letters``, ``covered`` (labels the rules know),
        ``confusions`` (list of (true, predicted, count), most frequent first).
    """
    known = set(recognizer.gestures)
    rows = df[df[label_col].astype(str).isin(known)]
    truth = rows[label_col].astype(str).to_numpy()
    pred = np.asarray(recognizer.predict(landmarks_array(rows), image_size=image_size))
    group_of = {g: {g} for g in known}
    for grp in recognizer.ambiguous_groups():
        for g in grp:
            group_of[g] = set(grp)
    exact = pred == truth
    grouped = np.array([p in group_of[t] for t, p in zip(truth, pred)])
    conf = Counter((t, p) for t, p, ok in zip(truth, pred, grouped) if not ok)
    return {"exact": float(exact.mean()) if len(truth) else float("nan"),
            "group": float(grouped.mean()) if len(truth) else float("nan"),
            "n_rows": int(len(truth)), "n_letters": int(len(set(truth))), "covered": sorted(set(truth)),
            "confusions": [(a, b, int(n)) for (a, b), n in conf.most_common()]}
