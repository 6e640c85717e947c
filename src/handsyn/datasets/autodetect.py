"""Open any supported static landmark table: our landmark table (CSV/Parquet) or a headerless Kazuhito CSV."""
from __future__ import annotations

import os
from pathlib import Path

import pandas as pd

from handsyn.datasets.landmark_table import read_landmark_table
from handsyn.datasets.public import read_kazuhito_keypoints
from handsyn.errors import InputError

__all__ = ["read_any_landmark_table"]


def _is_headerless_numeric(path: Path) -> bool:
    """True for a headerless Kazuhito file; InputError for a headerless numeric file of the wrong width."""
    with open(path, encoding="utf-8", errors="replace") as fh:
        first = fh.readline().strip()
    fields = first.split(",")
    try:
        [float(f) for f in fields]
    except ValueError:
        return False
    if len(fields) != 43:
        raise InputError(f"{path}: first line is all numbers (no header), as in a Kazuhito keypoint.csv, but has "
                         f"{len(fields)} columns; expected 43 (class id + 21 landmarks x (x, y)), or give a table "
                         "with a header row x0,y0[,z0],...,x20,y20[,z20]")
    return True


def read_any_landmark_table(path: str | os.PathLike[str], fmt: str = "auto") -> pd.DataFrame:
    """Read a landmark table.

    Parameters
    ----------
    path : path-like
        ``.csv`` / ``.parquet`` landmark table, or a Kazuhito ``keypoint.csv`` (headerless, 43 numeric columns).
    fmt : {"auto", "table", "kazuhito"}
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: file not found")
    if fmt not in ("auto", "table", "kazuhito"):
        raise InputError(f"unknown table format {fmt!r} (auto, table or kazuhito)")
    if fmt == "kazuhito" or (fmt == "auto" and p.suffix.lower() == ".csv" and p.is_file()
                             and _is_headerless_numeric(p)):
        return read_kazuhito_keypoints(p)
    return read_landmark_table(p)
