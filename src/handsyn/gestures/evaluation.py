"""Evaluation helpers: the confusion table and its plot (static and dynamic gestures), accuracy of the finger-state
rules."""
from __future__ import annotations

import os
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from handsyn.datasets.landmark_table import landmarks_array
from handsyn.errors import InputError
from handsyn.viz.figures import pyplot, save_figure

__all__ = ["confusion_table", "confusion_figure", "plot_confusion", "rule_accuracy", "CONFUSION_DPI"]


def confusion_table(y_true: Sequence[Any], y_pred: Sequence[Any], labels: Sequence[str] | None = None,
                    garbage: str | None = None, normalize: bool = False) -> pd.DataFrame:
    """Confusion table of static or dynamic gestures: rows are true labels, columns predicted labels.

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
