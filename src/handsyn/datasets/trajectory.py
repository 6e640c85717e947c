"""The trajectory table: fingertip or hand trajectories of moving gestures, one row per sample (long format).

Columns (CSV or Parquet):

- ``sequence`` -- id of the gesture sequence (any string or number); required.
- ``label`` -- gesture name (string); required to train, absent or empty at predict time.
- ``subject`` -- optional; who performed it (used for subject-disjoint evaluation).
- ``t`` -- optional time in seconds; rows are ordered by it within a sequence (else by row order).
- ``x``, ``y`` -- position, any unit (pixels, image-normalised, metres); required.
- ``z`` -- optional third coordinate.

Each sequence becomes a (T, 2|3) array relative to its first sample (:func:`normalize_trajectory`; the unit is
kept). The default method of these tables, ``trajectory``
(:mod:`handsyn.gestures.dynamic.trajectory_classifier`), then normalises each path itself -- smoothing, idle
ends trimmed, arc-length resampling, centring, division by its extent, keeping the log extent as one feature --
so another person's bigger, faster, differently sampled gesture, or a table without ``z``, still matches
(``benchmarks/bench_trajectory.py`` measures it clean and stressed; docs/dynamic.md).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from handsyn.errors import InputError, excerpt

__all__ = ["TRAJECTORY_COLUMNS", "TrajectorySet", "normalize_trajectory", "read_trajectory_table",
           "trajectories_from_frame"]

TRAJECTORY_COLUMNS = ("sequence", "label", "subject", "t", "x", "y", "z")
MIN_SAMPLES = 2


@dataclass(frozen=True)
class TrajectorySet:
    """Trajectories read from a table.

    Attributes
    ----------
    ids : list of str
        Sequence ids, in order of first appearance.
    trajectories : list of ndarray
        (T, d) positions relative to each sequence's first sample, d = 2 or 3.
    labels : ndarray of str or None
    subjects : ndarray of str or None
    """

    ids: list[str]
    trajectories: list[np.ndarray]
    labels: np.ndarray | None
    subjects: np.ndarray | None


def normalize_trajectory(points: np.ndarray) -> np.ndarray:
    """Positions relative to the first sample (same unit as the input).

    Parameters
    ----------
    points : ndarray, shape (T, d)

    Returns
    -------
    ndarray, shape (T, d)
    """
    p = np.asarray(points, dtype=float)
    return p - p[:1]


def trajectories_from_frame(df: pd.DataFrame, name: str = "table", normalize: bool = True) -> TrajectorySet:
    """Group a trajectory table (a DataFrame) into sequences; see the module docstring for the columns.

    Raises
    ------
    InputError
        A missing required column, a non-numeric or non-finite coordinate or time (naming the row), a sequence
        with fewer than 2 samples or mixing labels or subjects, or a partly labelled table.
    """
    missing = [c for c in ("sequence", "x", "y") if c not in df.columns]
    if missing:
        have = ", ".join(map(str, df.columns[:10]))
        raise InputError(f"{name}: trajectory table lacks column(s) {', '.join(missing)} "
                         f"(needs sequence, x, y; optional label, subject, t, z; has {have})")
    if df.empty:
        raise InputError(f"{name}: the trajectory table has no row")
    df = df.reset_index(drop=True)
    coords = ["x", "y"] + (["z"] if "z" in df.columns else [])
    for c in coords + (["t"] if "t" in df.columns else []):
        vals = pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(vals)
        if bad.any():
            r = int(np.flatnonzero(bad)[0])
            v = df[c].iloc[r]   # a value as the file gave it, not NumPy's repr (np.float64(nan))
            shown = "empty or NaN" if pd.isna(v) else excerpt(v if isinstance(v, str) else str(v))
            raise InputError(f"{name}: column {c!r} row {r + 2} (line {r + 2} of a CSV, its header line 1) is "
                             f"{shown}, not a finite number")
        df[c] = vals
    if df["sequence"].isna().any():
        r = int(np.flatnonzero(df["sequence"].isna().to_numpy())[0])
        raise InputError(f"{name}: column 'sequence' is empty on row {r + 2}")
    key = df["sequence"].astype(str)
    labelled = "label" in df.columns and df["label"].notna().any() and (df["label"].astype(str).str.strip() != "").any()
    if labelled:
        empty = df["label"].isna() | (df["label"].astype(str).str.strip() == "")
        if empty.any():
            r = int(np.flatnonzero(empty.to_numpy())[0])
            raise InputError(f"{name}: column 'label' is empty on row {r + 2} (sequence {key.iloc[r]!r}); "
                             "label every row, or none at predict time")
    ids: list[str] = []
    trajs: list[np.ndarray] = []
    labels: list[str] = []
    subjects: list[str] = []
    for k, g in df.groupby(key, sort=False):
        if "t" in g.columns:
            g = g.sort_values("t", kind="stable")
        if len(g) < MIN_SAMPLES:
            raise InputError(f"{name}: sequence {k!r} has {len(g)} sample(s); a trajectory needs at least "
                             f"{MIN_SAMPLES}")
        for col, out in (("label", labels), ("subject", subjects)):
            if col == "label" and not labelled or col not in g.columns:
                continue
            vals = g[col].astype(str).unique()
            if len(vals) > 1:
                raise InputError(f"{name}: sequence {k!r} mixes {col}s {', '.join(vals[:5])}")
            out.append(str(vals[0]))
        p = g[coords].to_numpy(dtype=float)
        ids.append(str(k))
        trajs.append(normalize_trajectory(p) if normalize else p)
    return TrajectorySet(ids, trajs, np.asarray(labels) if labelled else None,
                         np.asarray(subjects) if "subject" in df.columns else None)


def read_trajectory_table(path: str | os.PathLike[str], normalize: bool = True) -> TrajectorySet:
    """Read a trajectory table from CSV or Parquet (see the module docstring)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: trajectory table not found")
    suffix = p.suffix.lower()
    try:
        if suffix == ".csv":
            df = pd.read_csv(p)
        elif suffix in (".parquet", ".pq"):
            df = pd.read_parquet(p)
        else:
            raise InputError(f"{p}: a trajectory table must be .csv or .parquet")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{p}: cannot read the trajectory table ({exc})") from None
    return trajectories_from_frame(df, name=str(p), normalize=normalize)
