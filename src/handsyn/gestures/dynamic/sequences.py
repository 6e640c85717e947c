"""Labelled sequence sets from the three supported inputs: SHREC'17 folders, ``point_history.csv`` and landmark
tables.

A landmark table becomes sequences by its ``sequence`` column when present, otherwise by runs of consecutive rows
with the same ``source`` and ``label`` (and ``handedness``, when ``hand`` is given); rows are ordered by ``frame``
(or ``timestamp_ms``) within a sequence. World columns (metres) are used when present, image columns otherwise.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from handsyn.datasets.landmark_table import coord_columns, read_landmark_table, table_dims, world_columns
from handsyn.datasets.point_history import read_point_history
from handsyn.datasets.shrec17 import read_shrec17
from handsyn.datasets.trajectory import read_trajectory_table
from handsyn.errors import InputError
from handsyn.hand_topology import N_LANDMARKS

__all__ = ["SequenceSet", "FORMATS", "load_sequences", "sequences_from_table"]

FORMATS = ("shrec17", "history", "table", "trajectory")


@dataclass
class SequenceSet:
    """Sequences with their ids, labels and groups.

    Attributes
    ----------
    ids : list of str
    sequences : list of ndarray
        (T, 21, 3) landmarks, or (T, 2) trajectories when ``input_kind == "trajectory"``.
    labels : ndarray of str or None
    groups : ndarray or None
        Subject of each sequence (SHREC'17), for subject-disjoint folds.
    input_kind : str
        ``"landmarks"`` or ``"trajectory"``.
    """

    ids: list[str]
    sequences: list[np.ndarray]
    labels: np.ndarray | None
    groups: np.ndarray | None
    input_kind: str

    def __len__(self) -> int:
        return len(self.ids)


def sequences_from_table(df: pd.DataFrame, hand: str | None = None, name: str = "table"
                         ) -> tuple[list[str], list[np.ndarray], np.ndarray | None]:
    """Split a landmark table into sequences; returns ids, (T, 21, 3) arrays and labels (or None).

    Parameters
    ----------
    hand : {"Left", "Right"}, optional
        Keep only rows of that hand (needs a ``handedness`` column).
    """
    if hand is not None:
        if "handedness" not in df.columns:
            raise InputError(f"{name}: no 'handedness' column to select the {hand} hand")
        df = df[df["handedness"].astype(str) == hand]
        if df.empty:
            raise InputError(f"{name}: no row with handedness {hand!r}")
    if df.empty:
        raise InputError(f"{name}: the table has no row")
    wc = world_columns()
    if all(c in df.columns for c in wc):
        cols = wc
    else:
        if table_dims(df, name) != 3:
            raise InputError(f"{name}: dynamic gestures need 3-D landmarks (x,y,z or wx,wy,wz columns); "
                             "this table is 2-D")
        cols = coord_columns(3)
    df = df.reset_index(drop=True)
    if "sequence" in df.columns:
        key = df["sequence"].astype(str)
    else:
        parts = [df[c].astype(str) for c in ("source", "label", "handedness") if c in df.columns]
        if not parts:
            key = pd.Series(["0"] * len(df))
        else:
            joined = parts[0]
            for p in parts[1:]:
                joined = joined + "|" + p
            run = (joined != joined.shift()).cumsum()
            key = joined + "#" + run.astype(str)
    order = "frame" if "frame" in df.columns else "timestamp_ms" if "timestamp_ms" in df.columns else None
    ids, seqs, labels = [], [], []
    for k, g in df.groupby(key, sort=False):
        if order:
            g = g.sort_values(order, kind="stable")
        arr = g[cols].to_numpy(dtype=float).reshape(len(g), N_LANDMARKS, 3)
        ids.append(str(k))
        seqs.append(arr)
        if "label" in g.columns:
            labs = g["label"].dropna().astype(str).unique()
            if len(labs) > 1:
                raise InputError(f"{name}: sequence {k!r} mixes labels {', '.join(labs)}")
            labels.append(labs[0] if len(labs) else "")
    has_labels = "label" in df.columns and all(labels)
    return ids, seqs, (np.asarray(labels) if has_labels else None)


def load_sequences(path: str | os.PathLike[str], fmt: str, classes: int = 14, hand: str | None = None
                   ) -> SequenceSet:
    """Read a labelled (or unlabelled) sequence set.

    Parameters
    ----------
    path : path-like
        SHREC'17 folder, ``point_history.csv`` file, landmark table or trajectory table (CSV/Parquet).
    fmt : {"shrec17", "history", "table", "trajectory"}
    classes : {14, 28}
        SHREC'17 label set.
    hand : str, optional
        Landmark tables: keep only this hand.
    """
    p = Path(path)
    if fmt == "shrec17":
        if classes not in (14, 28):
            raise InputError(f"SHREC'17 has 14 or 28 classes, not {classes}")
        seqs = read_shrec17(p)
        return SequenceSet([s.id for s in seqs], [s.landmarks for s in seqs],
                           np.asarray([str(s.label14 if classes == 14 else s.label28) for s in seqs]),
                           np.asarray([s.subject for s in seqs]), "landmarks")
    if fmt == "history":
        ph = read_point_history(p)
        return SequenceSet(ph.ids, list(ph.points), ph.labels, None, "trajectory")
    if fmt == "trajectory":
        ts = read_trajectory_table(p)
        return SequenceSet(ts.ids, ts.trajectories, ts.labels, ts.subjects, "trajectory")
    if fmt == "table":
        df = read_landmark_table(p, allow_nan=True)
        ids, seqs, labels = sequences_from_table(df, hand=hand, name=str(p))
        return SequenceSet(ids, seqs, labels, None, "landmarks")
    raise InputError(f"unknown sequence format {fmt!r}; use one of {', '.join(FORMATS)}")
