"""The landmark table: one row per hand per frame, CSV or Parquet.

Columns (see ``docs/formats.md``)
---------------------------------
metadata (all optional) : ``source`` (str), ``frame`` (int), ``timestamp_ms`` (float), ``hand`` (int, index of
    the hand within the frame), ``handedness`` (``"Left"``/``"Right"``, the subject's hand), ``handedness_score``
    (float), ``image_width``, ``image_height`` (int, pixels), ``label`` (str, a gesture name) and any others.
image landmarks (required) : ``x0,y0,z0, ..., x20,y20,z20`` -- x, y normalised by image width and height, z
    MediaPipe's relative depth (about the scale of x). A 2-D table has ``x0,y0, ..., x20,y20`` and no z.
world landmarks (optional) : ``wx0,wy0,wz0, ..., wx20,wy20,wz20`` in metres, origin near the hand's centre.

CSV floats are written with full precision, so CSV and Parquet round trips are lossless.
"""
from __future__ import annotations

import logging
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd

from handsyn.atomic import atomic_path
from handsyn.errors import InputError, excerpt, shorten
from handsyn.hand_topology import N_LANDMARKS
from handsyn.landmark_checks import check_landmarks

_log = logging.getLogger(__name__)

__all__ = [
    "METADATA_COLUMNS", "coord_columns", "world_columns", "table_dims", "landmarks_array", "world_landmarks_array",
    "check_world_columns",
    "landmarks_to_frame", "read_landmark_table", "write_landmark_table", "validate_landmark_table", "data_row",
]

METADATA_COLUMNS: tuple[str, ...] = ("source", "frame", "timestamp_ms", "hand", "handedness", "handedness_score",
                                     "image_width", "image_height", "label")
_AXES = ("x", "y", "z")
MAX_COORDINATE = 1e6  # largest |x|, |y|, |z| accepted (coordinates are image-normalised, about 0..1)


def coord_columns(dims: int = 3, prefix: str = "") -> list[str]:
    """Column names ``x0,y0[,z0],...`` for ``dims`` = 2 or 3 (``prefix="w"`` gives the world columns)."""
    if dims not in (2, 3):
        raise ValueError(f"dims must be 2 or 3, got {dims}")
    return [f"{prefix}{a}{i}" for i in range(N_LANDMARKS) for a in _AXES[:dims]]


def world_columns() -> list[str]:
    """World landmark column names ``wx0,wy0,wz0,...,wz20``."""
    return coord_columns(3, "w")


def table_dims(df: pd.DataFrame, name: str = "table") -> int:
    """Return 3 if the table has all ``x,y,z`` columns, 2 if it has all ``x,y`` and no z.

    Raises
    ------
    InputError
        Some landmark columns are missing, naming the first few.
    """
    cols = set(df.columns)
    _check_landmark_count(cols, name)
    missing_xy = [c for c in coord_columns(2) if c not in cols]
    if missing_xy:
        shown = ", ".join(missing_xy[:5]) + (" ..." if len(missing_xy) > 5 else "")
        raise InputError(f"{name}: missing landmark column(s) {shown} ({len(missing_xy)} of 42 x/y columns missing;"
                         f" expected x0,y0[,z0],...,x20,y20[,z20])")
    z = [f"z{i}" for i in range(N_LANDMARKS)]
    present = [c for c in z if c in cols]
    if len(present) == N_LANDMARKS:
        return 3
    if not present:
        return 2
    missing = [c for c in z if c not in cols]
    raise InputError(f"{name}: has {len(present)} of {N_LANDMARKS} z columns; missing {', '.join(missing[:5])}"
                     " (a table is either 2-D or 3-D)")


_LANDMARK_COLUMN = re.compile(r"^(w?)([xyz])(\d{1,6})$")


def _check_landmark_count(cols: set[object], name: str) -> None:
    """Refuse landmark columns past index 20 (another skeleton, e.g. 22 or 25 joints) and partial world columns."""
    extra = sorted((c for c in cols if isinstance(c, str) and (m := _LANDMARK_COLUMN.match(c))
                    and int(m.group(3)) >= N_LANDMARKS), key=lambda c: (int(_LANDMARK_COLUMN.match(c).group(3)), c))
    if extra:
        n = 1 + max(int(_LANDMARK_COLUMN.match(c).group(3)) for c in extra)
        shown = ", ".join(extra[:5]) + (" ..." if len(extra) > 5 else "")
        raise InputError(f"{name}: has landmark column(s) {shown} beyond the {N_LANDMARKS} MediaPipe hand landmarks "
                         f"(0..{N_LANDMARKS - 1}); this looks like a {n}-point skeleton, not a MediaPipe hand")
    world = [c for c in world_columns() if c in cols]
    if world and len(world) != 3 * N_LANDMARKS:
        missing = [c for c in world_columns() if c not in cols]
        raise InputError(f"{name}: has {len(world)} of {3 * N_LANDMARKS} world landmark columns; missing "
                         f"{', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''} (give all wx0..wz20 or none)")


def data_row(r: int, header_lines: int | None = 1) -> str:
    """Where the 0-based row position ``r`` of a table is, for a message: the 1-based data row and its file line.

    ``header_lines`` lines come before the first data row in the file (1 for a CSV with a header, 0 for a
    headerless one such as Kazuhito's ``keypoint.csv``); None: a table not read from a text file.
    """
    if header_lines is None:
        return f"data row {r + 1}"
    if header_lines == 0:
        return f"data row {r + 1} (line {r + 1} of the file, which has no header)"
    return f"data row {r + 1} (line {r + 1 + header_lines} of a CSV, its header line {header_lines})"


def validate_landmark_table(df: pd.DataFrame, name: str = "table", allow_nan: bool = False,
                            header_lines: int | None = 1) -> int:
    """Check columns, numeric types and NaNs of a landmark table; return its dims (2 or 3).

    ``header_lines``: lines before the first data row in the file, for the messages (:func:`data_row`).

    Raises
    ------
    InputError
        Missing columns, non-numeric values or (unless ``allow_nan``) NaN/inf, naming the column, the 1-based data
        row and its line in the file.
    """
    dims = table_dims(df, name)
    cols = coord_columns(dims)
    for c in cols:
        if not pd.api.types.is_numeric_dtype(df[c]):
            bad = _to_numeric(df[c]).isna() & df[c].notna()
            row = int(np.flatnonzero(bad.to_numpy())[0]) if bad.any() else 0
            raise InputError(f"{name}: column {c} is not numeric at {data_row(row, header_lines)}: "
                             f"{excerpt(df[c].iloc[row])}")
    for c in ("image_width", "image_height"):
        if c in df.columns:
            v = _to_numeric(df[c]).to_numpy(dtype=float)
            bad = ~(np.isfinite(v) & (v > 0))
            if allow_nan:
                bad &= ~np.isnan(v)
            if bad.any():
                row = int(np.flatnonzero(bad)[0])
                v = df[c].iloc[row]     # as the file gave it, not NumPy's repr (np.float64(nan))
                shown = "empty or NaN" if pd.isna(v) else excerpt(v if isinstance(v, str) else str(v))
                raise InputError(f"{name}: column {c} must hold image sizes in pixels (> 0); "
                                 f"{data_row(row, header_lines)}: {shown}")
    vals = df[cols].to_numpy(dtype=float)
    if not allow_nan:
        bad = ~np.isfinite(vals)
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise InputError(f"{name}: NaN or infinite value in column {cols[c]} at {data_row(r, header_lines)}"
                             f"; {int(bad.any(axis=1).sum())} row(s) affected")
    with np.errstate(invalid="ignore"):
        huge = np.abs(vals) > MAX_COORDINATE
    if huge.any():  # finite but absurd: distances and normalisation would overflow to inf / NaN
        r, c = np.argwhere(huge)[0]
        raise InputError(f"{name}: value {vals[r, c]:g} in column {cols[c]} at {data_row(r, header_lines)} is not a "
                         "landmark "
                         f"coordinate (image-normalised x, y, z are about 0..1; |value| must be <= {MAX_COORDINATE:g})")
    return dims


def landmarks_array(df: pd.DataFrame, dims: int | None = None, name: str = "table") -> np.ndarray:
    """Image landmarks as an array.

    Returns
    -------
    ndarray, shape (n_rows, 21, dims)
        ``dims`` is the table's (2 or 3) unless given; asking for 2 from a 3-D table drops z.
    """
    have = table_dims(df, name)
    d = have if dims is None else dims
    if d > have:
        raise InputError(f"{name}: asked for {d}-D landmarks but the table is {have}-D")
    return df[coord_columns(d)].to_numpy(dtype=float).reshape(len(df), N_LANDMARKS, d)


def check_world_columns(df: pd.DataFrame, path: str | os.PathLike[str]) -> None:
    """Raise :class:`InputError` naming the first world-landmark cell that is not a number (NaN is a lost hand):
    ``"<path>: world landmark column wx3 is not numeric at row 5 (line 6): 'abc'"``."""
    for c in world_columns():
        if c in df.columns and not pd.api.types.is_numeric_dtype(df[c]):
            num = pd.to_numeric(df[c].map(_number_or_nan), errors="coerce")
            bad = (num.isna() & df[c].notna()).to_numpy()
            r = int(np.flatnonzero(bad)[0]) if bad.any() else 0
            where = f"row {r + 1}" if str(path).lower().endswith((".parquet", ".pq")) else f"row {r + 1} (line {r + 2})"
            raise InputError(f"{path}: world landmark column {c} is not numeric at {where}: {excerpt(df[c].iloc[r])}")


def _number_or_nan(v: object) -> float:
    try:
        return float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        return float("nan")


def world_landmarks_array(df: pd.DataFrame, name: str = "table") -> np.ndarray:
    """World landmarks (metres), shape (n_rows, 21, 3).

    Raises
    ------
    InputError
        The table has no world columns.
    """
    cols = world_columns()
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise InputError(f"{name}: no world landmarks (missing {', '.join(missing[:3])} ...)")
    return df[cols].to_numpy(dtype=float).reshape(len(df), N_LANDMARKS, 3)


def landmarks_to_frame(landmarks: np.ndarray, world: np.ndarray | None = None,
                       metadata: dict[str, object] | pd.DataFrame | None = None) -> pd.DataFrame:
    """Build a landmark table from arrays.

    Parameters
    ----------
    landmarks : ndarray, shape (n, 21, 2 or 3)
        Image landmarks.
    world : ndarray, shape (n, 21, 3), optional
        World landmarks in metres.
    metadata : dict or DataFrame, optional
        Extra columns (scalars are broadcast), placed first.
    """
    lm = check_landmarks(landmarks)
    n, _, d = lm.shape
    parts = []
    if metadata is not None:
        meta = metadata if isinstance(metadata, pd.DataFrame) else pd.DataFrame(
            {k: (v if np.ndim(v) else [v] * n) for k, v in metadata.items()}, index=range(n))
        parts.append(meta.reset_index(drop=True))
    parts.append(pd.DataFrame(lm.reshape(n, N_LANDMARKS * d), columns=coord_columns(d)))
    if world is not None:
        w = check_landmarks(world, name="world landmarks", dims=(3,), lead=n)
        parts.append(pd.DataFrame(w.reshape(n, N_LANDMARKS * 3), columns=world_columns()))
    return pd.concat(parts, axis=1)


def _format_of(path: Path) -> str:
    suf = path.suffix.lower()
    if suf in (".parquet", ".pq"):
        return "parquet"
    if suf in (".csv", ".txt"):
        return "csv"
    raise InputError(f"{path}: unknown table format {suf!r} (use .csv or .parquet)")


def read_landmark_table(path: str | os.PathLike[str], allow_nan: bool = False) -> pd.DataFrame:
    """Read and validate a landmark table (CSV or Parquet, by extension).

    Raises
    ------
    InputError
        Missing or unreadable file, missing columns, non-numeric values or NaNs.
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: file not found")
    if p.is_dir():
        raise InputError(f"{p}: is a folder, expected a .csv or .parquet landmark table")
    fmt = _format_of(p)
    try:
        df = read_parquet_table(p) if fmt == "parquet" else pd.read_csv(p, low_memory=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError, ValueError) as exc:
        raise InputError(f"{p}: cannot read {fmt} table ({_first_line(exc)})") from None
    if len(df) == 0:
        raise InputError(f"{p}: table has no rows")
    validate_landmark_table(df, str(p), allow_nan=allow_nan, header_lines=None if fmt == "parquet" else 1)
    return df


def _to_numeric(col: pd.Series) -> pd.Series:
    """Numbers of a column, NaN where a cell is not a number (or an integer beyond float range)."""
    try:
        return pd.to_numeric(col, errors="coerce")
    except (TypeError, ValueError, OverflowError):   # e.g. integers beyond float range
        return col.map(_float_or_nan)


def _float_or_nan(v: object) -> float:
    try:
        return float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        return float("nan")


def _first_line(exc: Exception) -> str:
    text = str(exc).strip()
    return shorten(text.splitlines()[0]) if text else type(exc).__name__


def read_parquet_table(p: Path) -> pd.DataFrame:
    """A Parquet table; when its pandas metadata is damaged, the columns are read without it (with a warning)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(p)
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise InputError(f"{p}: cannot read parquet table ({_first_line(exc)})") from None
    try:
        df = table.to_pandas()
        # damaged metadata can also "succeed" with columns renamed to anything (dicts, numbers, duplicates)
        if len(df) == table.num_rows and all(isinstance(c, str) for c in df.columns) and \
                df.columns.is_unique and set(df.columns) <= set(table.column_names):
            return df
        _log.warning("%s: ignoring pandas metadata that does not match the stored columns", p)
    except (pa.ArrowException, TypeError, KeyError, AttributeError, ValueError, IndexError) as exc:
        # the "pandas" schema metadata only restores index and dtypes; the columns themselves are intact
        _log.warning("%s: ignoring damaged pandas metadata (%s)", p, _first_line(exc))
    try:
        return table.replace_schema_metadata(None).to_pandas()
    except (pa.ArrowException, TypeError, ValueError) as exc:
        raise InputError(f"{p}: cannot read parquet table ({_first_line(exc)})") from None


def write_landmark_table(df: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """Write a landmark table atomically as CSV or Parquet (by extension), losslessly."""
    p = Path(path)
    fmt = _format_of(p)
    validate_landmark_table(df, str(p), allow_nan=True, header_lines=None)
    with atomic_path(p) as tmp:
        if fmt == "parquet":
            df.to_parquet(tmp, index=False)
        else:
            df.to_csv(tmp, index=False, float_format=None)
    return p
