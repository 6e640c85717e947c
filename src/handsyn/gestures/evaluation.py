"""Gesture evaluation: the plot of a confusion table (static and dynamic gestures; the table itself is
:func:`handsyn.evaluation.confusion_table`), accuracy of the finger-state rules."""
from __future__ import annotations

import os
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from handsyn.datasets.landmark_table import landmarks_array
from handsyn.viz.figures import pyplot, save_figure

__all__ = ["confusion_figure", "plot_confusion", "rule_accuracy", "CONFUSION_DPI"]


CONFUSION_DPI = 130
"""Resolution of the PNG :func:`plot_confusion` writes."""


def confusion_figure(table: pd.DataFrame, title: str = "") -> Any:
    """The heat map of a confusion table (counts or row %) as a matplotlib figure (Agg; the caller closes it).

    The colour of a cell is its fraction of the row (so counts and row percentages look the same); cells of at
    least 0.5 % of their row are labelled with the table's value, rounded to a whole number (up to 30 x 30
    cells). Rows are the true labels, columns the predicted ones, both in the table's order.
    """
    plt = pyplot()
    v = table.to_numpy(dtype=float)
    frac = v / np.maximum(v.sum(axis=1, keepdims=True), 1e-12)
    n_r, n_c = v.shape
    fig, ax = plt.subplots(figsize=(max(4.0, 1.0 + 0.45 * n_c), max(3.5, 0.8 + 0.4 * n_r)))
    im = ax.imshow(frac, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(n_c), [str(c) for c in table.columns], rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(n_r), [str(r) for r in table.index], fontsize=7)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    if n_r * n_c <= 900:  # numbers stay readable up to ~30 x 30
        for i in range(n_r):
            for j in range(n_c):
                if frac[i, j] >= 0.005:
                    ax.text(j, i, f"{v[i, j]:.0f}", ha="center", va="center", fontsize=6,
                            color="white" if frac[i, j] > 0.6 else "black")
    if title:
        ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.046, label="fraction of the row")
    fig.tight_layout()
    return fig


def plot_confusion(table: pd.DataFrame, path: str | os.PathLike[str], title: str = "") -> Path:
    """Save a confusion table (counts or row %) as a PNG heat map (:func:`confusion_figure`), atomically."""
    return save_figure(confusion_figure(table, title), path, dpi=CONFUSION_DPI)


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
