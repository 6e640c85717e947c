"""Readers of the public landmark data sets handsyn is developed and tested on.

- :func:`read_kazuhito_keypoints`: ``keypoint.csv`` of Kazuhito00/hand-gesture-recognition-using-mediapipe --
  headerless rows ``class_id, x0, y0, ..., x20, y20``, already wrist-relative and divided by the largest absolute
  value (2-D).
- :func:`read_asl_letters`: ``asl_letters.csv`` (borisgraudt/asl-ai) -- ``label, frame, x0, y0, z0, ...``, raw
  MediaPipe image-normalised coordinates, consecutive video frames per letter.

Both return a landmark table (see :mod:`handsyn.datasets.landmark_table`) with a ``label`` column.
"""
from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd

from handsyn.datasets.landmark_table import _first_line, _to_numeric, coord_columns, validate_landmark_table
from handsyn.errors import InputError, decode_utf8, excerpt
from handsyn.hand_topology import N_LANDMARKS

__all__ = ["read_kazuhito_keypoints", "read_kazuhito_labels", "read_asl_letters",
           "read_text", "is_number", "read_npz"]


def is_number(text: str) -> bool:
    """Whether ``float(text)`` succeeds (for naming the first bad field of a numeric file)."""
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_text(path: Path, what: str = "file") -> str:
    """A UTF-8 text file (a BOM is dropped); :class:`InputError` naming the file, byte and line if it is not."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    return decode_utf8(data, path, what)


def read_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of a ``.npz`` file, read with ``allow_pickle=False``; :class:`InputError` if it is not one."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        # numpy's pickle message suggests loading unsafely: handsyn never does
        why = "not a ZIP of .npy arrays, or one holding pickled objects" if "pickle" in str(exc) else exc
        raise InputError(f"{path}: not a readable .npz file ({why})") from None


def read_kazuhito_labels(path: str | os.PathLike[str]) -> list[str]:
    """Class names, one per line (``keypoint_classifier_label.csv``)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    return [line.strip().strip('"').lstrip("\ufeff") for line in read_text(p, "label file").splitlines()
            if line.strip()]


def read_kazuhito_keypoints(path: str | os.PathLike[str], labels: str | os.PathLike[str] | list[str] | None = None
                            ) -> pd.DataFrame:
    """Read a headerless Kazuhito ``keypoint.csv``.

    Parameters
    ----------
    path : path-like
        The CSV: ``class_id`` then 42 floats per row.
    labels : path-like or list of str, optional
        Class names (``keypoint_classifier_label.csv``); defaults to that file beside ``path`` if present,
        else the class ids as strings.

    Returns
    -------
    DataFrame
        ``label``, ``class_id``, ``source``, ``frame``, ``x0, y0, ..., x20, y20`` (a 2-D landmark table in the
        Kazuhito-normalised space).
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    try:
        raw = pd.read_csv(p, header=None)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError, ValueError) as exc:
        raise InputError(f"{p}: cannot read Kazuhito keypoint CSV ({_first_line(exc)})") from None
    if raw.shape[1] != 1 + 2 * N_LANDMARKS:
        raise InputError(f"{p}: expected {1 + 2 * N_LANDMARKS} columns (class id + {N_LANDMARKS} x (x, y)), found "
                         f"{raw.shape[1]}")
    values = raw.apply(_to_numeric)
    bad = values.isna().to_numpy() | ~np.isfinite(values.to_numpy(dtype=float))
    if bad.any():
        r, c = np.argwhere(bad)[0]
        what = "class id" if c == 0 else f"{'xy'[(c - 1) % 2]}{(c - 1) // 2}"
        shown = "empty" if pd.isna(raw.iat[r, c]) else excerpt(str(raw.iat[r, c]))
        raise InputError(f"{p}: line {r + 1}, field {c + 1} ({what}) is not a finite number: {shown}")
    ids_f = values.iloc[:, 0].to_numpy(dtype=float)
    if np.any(ids_f != np.round(ids_f)) or np.any(ids_f < 0):
        r = int(np.flatnonzero((ids_f != np.round(ids_f)) | (ids_f < 0))[0])
        raise InputError(f"{p}: line {r + 1}: class id {excerpt(str(raw.iat[r, 0]))} is not a non-negative integer")
    raw = values
    if labels is None:
        beside = p.with_name("keypoint_classifier_label.csv")
        labels = read_kazuhito_labels(beside) if beside.is_file() else None
    elif not isinstance(labels, list):
        labels = read_kazuhito_labels(labels)
    ids = raw.iloc[:, 0].astype(int).to_numpy()
    names = [labels[i] if labels is not None and 0 <= i < len(labels) else str(i) for i in ids]
    df = pd.DataFrame(raw.iloc[:, 1:].to_numpy(dtype=float), columns=coord_columns(2))
    df.insert(0, "frame", np.arange(len(df)))
    df.insert(0, "source", p.name)
    df.insert(0, "class_id", ids)
    df.insert(0, "label", names)
    validate_landmark_table(df, str(p), header_lines=0)
    return df


def read_asl_letters(path: str | os.PathLike[str]) -> pd.DataFrame:
    """Read ``asl_letters.csv`` (label, frame, x0, y0, z0, ...) as a landmark table."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    try:
        df = pd.read_csv(p)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError, ValueError) as exc:
        raise InputError(f"{p}: cannot read asl_letters CSV ({_first_line(exc)})") from None
    for col in ("label", "frame"):
        if col not in df.columns:
            raise InputError(f"{p}: missing column {col!r}")
    df["label"] = df["label"].astype(str)
    df.insert(0, "source", p.name)
    validate_landmark_table(df, str(p))
    return df
