"""Reader of the MediaPipe ``point_history.csv`` dynamic gesture windows (Kazuhito00's hand-gesture demo).

One row per window: a class id, then 16 time steps x (x, y) of the index fingertip, relative to the first point
and normalised by the image size. Class names are read from ``point_history_classifier_label.csv`` beside the file
when present (default: Stop, Clockwise, Counter Clockwise, Move).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handsyn.datasets.public import is_number, read_kazuhito_labels, read_text
from handsyn.datasets.trajectory import MAX_COORDINATE
from handsyn.errors import InputError, excerpt

MAX_CLASS_ID = 9999  # Kazuhito's demo has 4 classes; ids beyond the label file are named by number, one class each

__all__ = ["POINT_HISTORY_CLASSES", "PointHistory", "read_point_history"]

POINT_HISTORY_CLASSES: tuple[str, ...] = ("Stop", "Clockwise", "Counter Clockwise", "Move")


@dataclass(frozen=True)
class PointHistory:
    """Windows of fingertip trajectories.

    Attributes
    ----------
    points : ndarray, shape (n, T, 2)
        Fingertip x, y per time step (image-normalised, relative to the first step).
    class_ids : ndarray of int, shape (n,)
    class_names : tuple of str
        Name of each class id.
    """

    points: np.ndarray
    class_ids: np.ndarray
    class_names: tuple[str, ...]

    @property
    def labels(self) -> np.ndarray:
        """Class names per window, shape (n,)."""
        return np.asarray(self.class_names, dtype=object)[self.class_ids].astype(str)

    @property
    def ids(self) -> list[str]:
        """Row identifiers ``row_<i>`` (0-based data row)."""
        return [f"row_{i}" for i in range(len(self.class_ids))]


def _class_names(path: Path) -> tuple[str, ...]:
    lab = path.with_name("point_history_classifier_label.csv")
    names = tuple(read_kazuhito_labels(lab)) if lab.is_file() else ()
    return names or POINT_HISTORY_CLASSES


def read_point_history(path: str | os.PathLike[str], steps: int = 16) -> PointHistory:
    """Read ``point_history.csv``.

    Parameters
    ----------
    path : path-like
        The CSV file (no header).
    steps : int
        Time steps per window (16 in the original demo).

    Raises
    ------
    InputError
        Missing file, a row with the wrong number of values, non-numeric values, NaN, or a class id that is not a
        whole number >= 0. Ids without a name in the label file are named by their number (``"4"``).
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: point history file not found")
    names = _class_names(p)
    numbered = [(n, ln.split(",")) for n, ln in enumerate(read_text(p, "point history file").splitlines(), 1)
                if ln.strip()]
    if not numbered:
        raise InputError(f"{p}: point history file is empty")
    lines = [n for n, _ in numbered]   # file line of each row ("row N" is line N; blank lines are skipped)
    rows = [r for _, r in numbered]
    want = 1 + 2 * steps
    for n, r in numbered:
        if len(r) != want:
            raise InputError(f"{p}: row {n} has {len(r)} values, expected {want} (class id + {steps} x (x, y))")
    try:
        arr = np.asarray(rows, dtype=float)
    except ValueError:
        n, c, v = next((n, c, v) for n, row in numbered for c, v in enumerate(row) if not is_number(v))
        raise InputError(f"{p}: row {n}, field {c + 1} is not a number: {excerpt(v.strip())}") from None
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        raise InputError(f"{p}: NaN or infinite value on row {lines[int(np.flatnonzero(bad)[0])]}")
    far = (np.abs(arr[:, 1:]) > MAX_COORDINATE).any(axis=1)
    if far.any():
        r = int(np.flatnonzero(far)[0])
        v = float(arr[r, 1:][np.abs(arr[r, 1:]).argmax()])
        raise InputError(f"{p}: row {lines[r]}: coordinate {v:.3g} is beyond +-{MAX_COORDINATE:g} (the points are "
                         "image-normalised, relative to the first step)")
    cid = arr[:, 0]
    bad = (cid != np.round(cid)) | (cid < 0) | (cid > MAX_CLASS_ID)
    if bad.any():
        r = int(np.flatnonzero(bad)[0])
        raise InputError(f"{p}: row {lines[r]} has class id {float(cid[r]):g}; class ids are whole numbers >= 0 "
                         f"(at most {MAX_CLASS_ID})")
    ids = cid.astype(int)
    if ids.max() >= len(names):
        # ids beyond the label file (or the four default names) are classes of their own, named by their id
        names = tuple(names) + tuple(str(i) for i in range(len(names), int(ids.max()) + 1))
    return PointHistory(arr[:, 1:].reshape(len(arr), steps, 2), ids, names)
