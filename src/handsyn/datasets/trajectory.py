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

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from handsyn.datasets.landmark_table import read_parquet_table, _to_numeric
from handsyn.errors import InputError, excerpt

__all__ = ["MAX_COORDINATE", "TRAJECTORY_COLUMNS", "TrajectorySet", "normalize_trajectory", "read_trajectory_table",
           "trajectories_from_frame"]

TRAJECTORY_COLUMNS = ("sequence", "label", "subject", "t", "x", "y", "z")
MIN_SAMPLES = 2
# Largest |coordinate| accepted, in any unit (pixels, millimetres, metres): real positions are far smaller, and the
# features square differences of positions, which overflow to inf beyond ~1e154.
MAX_COORDINATE = 1e9
MAX_TIME = 1e12   # seconds: a time column beyond this is not a recording's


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


def _nested_cell(col: pd.Series) -> int | None:
    """Row of the first cell holding a list, array, dict or set (a Parquet list / struct / map column), or None."""
    if col.dtype != object and not isinstance(col.dtype, pd.ArrowDtype):
        return None
    nested = col.map(lambda v: isinstance(v, (list, tuple, dict, set, np.ndarray))).to_numpy(dtype=bool)
    return int(np.flatnonzero(nested)[0]) if nested.any() else None


def _row(r: int) -> str:
    return f"row {r + 2} (line {r + 2} of a CSV, its header line 1)"


def trajectories_from_frame(df: pd.DataFrame, name: str = "table", normalize: bool = True) -> TrajectorySet:
    """Group a trajectory table (a DataFrame) into sequences; see the module docstring for the columns.

    Raises
    ------
    InputError
        A missing required column, a cell holding a list or struct, a non-numeric, non-finite or absurd (beyond
        +-1e9) coordinate or time (naming the row), a sequence with fewer than 2 samples or mixing labels or
        subjects, or a partly labelled table.
    """
    missing = [c for c in ("sequence", "x", "y") if c not in df.columns]
    if missing:
        have = ", ".join(excerpt(str(c), 40) for c in df.columns[:10])
        raise InputError(f"{name}: trajectory table lacks column(s) {', '.join(missing)} "
                         f"(needs sequence, x, y; optional label, subject, t, z; has {have})")
    if df.empty:
        raise InputError(f"{name}: the trajectory table has no row")
    df = df.reset_index(drop=True)
    used = [c for c in TRAJECTORY_COLUMNS if c in df.columns]
    for c in df.columns:   # 'T' or 'Subject' would be ignored as an extra column: the recording unordered, unsplit
        low = str(c).strip().lower()
        if low in TRAJECTORY_COLUMNS and low not in df.columns:
            raise InputError(f"{name}: column {excerpt(str(c), 40)}: the trajectory columns are named in lower case "
                             f"without spaces ({low!r})")
    if len(set(df.columns)) != len(df.columns):
        dup = [c for c in used if list(df.columns).count(c) > 1]
        if dup:
            raise InputError(f"{name}: column {dup[0]!r} appears more than once")
    for c in used:
        r = _nested_cell(df[c])
        if r is not None:
            raise InputError(f"{name}: column {c!r} {_row(r)} holds {type(df[c].iloc[r]).__name__} "
                             f"{excerpt(df[c].iloc[r])}; a trajectory table has one number or name per cell "
                             "(a Parquet list or struct column cannot be read)")
    coords = ["x", "y"] + (["z"] if "z" in df.columns else [])
    values: dict[str, np.ndarray] = {}
    for c in coords + (["t"] if "t" in df.columns else []):
        vals = _to_numeric(df[c]).to_numpy(dtype=float)
        bad = ~np.isfinite(vals)
        if bad.any():
            r = int(np.flatnonzero(bad)[0])
            v = df[c].iloc[r]   # a value as the file gave it, not NumPy's repr (np.float64(nan))
            shown = "empty or NaN" if _isna(v) else excerpt(v if isinstance(v, str) else str(v))
            raise InputError(f"{name}: column {c!r} {_row(r)} is {shown}, not a finite number")
        huge = np.abs(vals) > (MAX_TIME if c == "t" else MAX_COORDINATE)
        if huge.any():
            r = int(np.flatnonzero(huge)[0])
            what = f"a time beyond +-{MAX_TIME:g} s" if c == "t" else \
                f"beyond +-{MAX_COORDINATE:g} (any unit: a real position is far smaller)"
            raise InputError(f"{name}: column {c!r} {_row(r)} is {vals[r]:.3g}, {what}")
        values[c] = vals
    seq = df["sequence"]
    if seq.isna().any():
        r = int(np.flatnonzero(seq.isna().to_numpy())[0])
        raise InputError(f"{name}: column 'sequence' is empty on row {r + 2}")
    key = seq.astype(str).to_numpy(dtype=object)
    labelled = False
    if "label" in df.columns:
        lab = df["label"]
        empty = (lab.isna() | (lab.astype(str).str.strip() == "")).to_numpy(dtype=bool)
        labelled = not empty.all()
        if labelled and empty.any():
            r = int(np.flatnonzero(empty)[0])
            raise InputError(f"{name}: column 'label' is empty on row {r + 2} (sequence {excerpt(key[r])}); "
                             "label every row, or none at predict time")
    # group by sequence in order of first appearance, ordered by t (stable) within one: vectorised, so 100,000
    # short sequences take well under a second
    codes, uniques = pd.factorize(key, sort=False)
    order = np.lexsort((values["t"], codes)) if "t" in values else np.argsort(codes, kind="stable")
    counts = np.bincount(codes, minlength=len(uniques))
    short = np.flatnonzero(counts < MIN_SAMPLES)
    if len(short):
        k = int(short[0])
        raise InputError(f"{name}: sequence {excerpt(str(uniques[k]))} has {counts[k]} sample(s); a trajectory "
                         f"needs at least {MIN_SAMPLES}")
    bounds = np.concatenate([[0], np.cumsum(counts)])
    per_sequence: dict[str, np.ndarray | None] = {"label": None, "subject": None}
    for col in per_sequence:
        if col not in df.columns or (col == "label" and not labelled):
            continue
        text = df[col].astype(str).to_numpy(dtype=object)[order]
        first = text[bounds[:-1]]
        mixed = np.flatnonzero(text != np.repeat(first, counts))
        if len(mixed):
            k = int(np.searchsorted(bounds, mixed[0], side="right") - 1)
            vals = pd.unique(text[bounds[k]:bounds[k + 1]])
            raise InputError(f"{name}: sequence {excerpt(str(uniques[k]))} mixes {col}s "
                             f"{', '.join(excerpt(str(v), 40) for v in vals[:5])}")
        per_sequence[col] = first.astype(str)
    points = np.column_stack([values[c] for c in coords])[order]
    trajs = [points[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
    if normalize:
        trajs = [normalize_trajectory(p) for p in trajs]
    return TrajectorySet([str(u) for u in uniques], trajs, per_sequence["label"], per_sequence["subject"])


def _isna(v: object) -> bool:
    try:
        return bool(pd.isna(v))
    except (TypeError, ValueError):
        return False


def _check_csv_header(p: Path) -> None:
    """A column named twice in a CSV header (pandas would rename the second ``x.1`` and read the first alone)."""
    with open(p, "rb") as fh:
        line = fh.readline(1 << 20).decode("utf-8", "replace")
    names = [c.strip() for c in next(csv.reader([line]), [])]
    dup = next((c for c in TRAJECTORY_COLUMNS if names.count(c) > 1), None)
    if dup is not None:
        raise InputError(f"{p}: column {dup!r} appears more than once in the header")


def read_trajectory_table(path: str | os.PathLike[str], normalize: bool = True) -> TrajectorySet:
    """Read a trajectory table from CSV or Parquet (see the module docstring)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: trajectory table not found")
    suffix = p.suffix.lower()
    try:
        if suffix == ".csv":
            df = pd.read_csv(p)
            _check_csv_header(p)
        elif suffix in (".parquet", ".pq"):
            df = read_parquet_table(p)   # falls back to the stored columns when the pandas metadata is damaged
        else:
            raise InputError(f"{p}: a trajectory table must be .csv or .parquet")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{p}: cannot read the trajectory table ({exc})") from None
    return trajectories_from_frame(df, name=str(p), normalize=normalize)
