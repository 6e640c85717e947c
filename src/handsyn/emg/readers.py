"""Surface-EMG recordings from files: the 3DC armband (10 channels, 1000 Hz) and the Myo armband (8 channels, ~200 Hz).

Every reader returns an :class:`EmgRecording`: samples ``(n_samples, n_channels)`` in the file's own units (ADC
counts), the sampling rate, channel names and where it came from. Formats:

``3dc``
    ``3dc_EMG_gesture_<cycle>_<class>.txt`` (Côté-Allard et al. 2019): comma-separated integers, 10 per line,
    1000 Hz, one held gesture per file; the cycle and class come from the file name.
``myo``
    ``<gesture>.txt`` of the myo-readings data set: ``e1,...,e8,label`` per line (raw int8, about 200 Hz); the
    label alternates between 0 (rest) and the file's gesture. Lines that are two lines glued together (17
    fields) are skipped with a warning; labels may carry spaces.

A wrong channel count, a non-numeric value, or a value that is not finite or lies beyond ``±EMG_MAX_ABS`` (2^31,
the range of a 32-bit ADC) is an :class:`~handsyn.errors.InputError` naming the file, the line and the column;
flat and saturated channels are reported by :func:`handsyn.emg.channel_quality`.
"""
from __future__ import annotations

import io
import logging
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handsyn.errors import InputError, excerpt

__all__ = [
    "EMG_FORMATS", "EmgRecording", "EmgFileInfo", "THREEDC_CLASSES", "MYO_CLASSES", "THREEDC_RATE_HZ",
    "MYO_RATE_HZ", "read_emg_file", "read_3dc_file", "read_myo_file", "list_emg_files", "parse_3dc_name",
    "detect_emg_format", "EMG_MAX_ABS",
]

log = logging.getLogger(__name__)

EMG_FORMATS: tuple[str, ...] = ("3dc", "myo")
THREEDC_RATE_HZ = 1000.0
THREEDC_CHANNELS = 10
MYO_RATE_HZ = 200.0
MYO_CHANNELS = 8
#: 3DC class number -> name (SOURCE.md of the 3DC data set)
THREEDC_CLASSES: dict[int, str] = {
    0: "neutral", 1: "radial_deviation", 2: "wrist_flexion", 3: "ulnar_deviation", 4: "wrist_extension",
    5: "supination", 6: "pronation", 7: "power_grip", 8: "open_hand", 9: "chuck_grip", 10: "pinch_grip",
}
#: Myo label -> name (SOURCE.md of the myo-readings data set)
MYO_CLASSES: dict[int, str] = {
    0: "rest", 1: "flexion", 2: "extension", 3: "radial_deviation", 4: "ulnar_deviation", 5: "pronation",
    6: "supination", 7: "fist",
}
# ADC range of the int8 Myo samples; the 3DC range is not documented, so saturation there is found from plateaus
_MYO_FULL_SCALE = (-128.0, 127.0)
#: Largest |sample| read from a file: EMG files hold ADC counts, and no converter gives more than 32 bits; larger
#: values (1e308) would overflow the envelope filters into empty cells.
EMG_MAX_ABS = 2.0 ** 31
_THREEDC_NAME = re.compile(r"^3dc_EMG_gesture_(\d+)_(\d+)\.txt$", re.IGNORECASE)


@dataclass(frozen=True)
class EmgRecording:
    """One EMG recording.

    Attributes
    ----------
    data : ndarray, shape (n_samples, n_channels)
        Samples in the file's units (ADC counts), float64.
    rate_hz : float
        Sampling rate, Hz.
    channel_names : tuple of str
        One name per column of ``data``.
    source : str
        The file (or stream) it came from; used in error messages.
    label : int or None
        The gesture held through the whole recording (3DC files), if known.
    cycle : int or None
        Repetition cycle of that gesture (3DC files).
    sample_labels : ndarray of int, shape (n_samples,), or None
        A label per sample (Myo files: 0 rest or the file's gesture).
    full_scale : (float, float) or None
        Lowest and highest value the ADC can give, if known (saturation check).
    """

    data: np.ndarray
    rate_hz: float
    channel_names: tuple[str, ...]
    source: str
    label: int | None = None
    cycle: int | None = None
    sample_labels: np.ndarray | None = None
    full_scale: tuple[float, float] | None = None
    skipped_lines: int = field(default=0, compare=False)

    @property
    def n_samples(self) -> int:
        return int(self.data.shape[0])

    @property
    def n_channels(self) -> int:
        return int(self.data.shape[1])

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.rate_hz

    def times(self) -> np.ndarray:
        """Sample times (n_samples,), s from the first sample."""
        return np.arange(self.n_samples) / self.rate_hz


@dataclass(frozen=True)
class EmgFileInfo:
    """A file found by :func:`list_emg_files`: its path and, for 3DC, the cycle and class from its name."""

    path: Path
    label: int | None
    cycle: int | None


def parse_3dc_name(path: str | os.PathLike[str]) -> tuple[int, int]:
    """``(cycle, class)`` of a ``3dc_EMG_gesture_<cycle>_<class>.txt`` file name.

    Raises
    ------
    InputError
        The name does not follow that pattern or the class is not 0-10.
    """
    name = Path(path).name
    m = _THREEDC_NAME.match(name)
    if not m:
        raise InputError(f"{path}: not a 3DC file name (expected 3dc_EMG_gesture_<cycle>_<class>.txt)")
    cycle, label = int(m.group(1)), int(m.group(2))
    if label not in THREEDC_CLASSES:
        raise InputError(f"{path}: 3DC class {label} is not one of 0-10")
    return cycle, label


def _read_text(path: Path) -> str:
    if not path.is_file():
        raise InputError(f"{path}: EMG file not found" if not path.exists() else f"{path}: not a file")
    try:
        return path.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a text EMG file ({exc.reason} at byte {exc.start})") from None


def _read_lines(path: Path) -> list[str]:
    return _read_text(path).splitlines()


def _fast_rows(text: str, n_fields: int) -> np.ndarray | None:
    """The samples of a well-formed file in one C pass (numpy's reader), or None when any line is unusual (a glued
    line, a bad value, a value out of range, a blank line with spaces): the line-by-line parser then reads it and
    names the problem."""
    if not text.strip():
        return None
    try:
        a = np.loadtxt(io.StringIO(text), delimiter=",", comments=None, dtype=float, ndmin=2)
    except ValueError:
        return None
    if a.shape[0] == 0 or a.shape[1] != n_fields or not (np.abs(a) <= EMG_MAX_ABS).all():
        return None
    return a


def _parse_rows(path: Path, text: str, n_fields: int, skip_doubled: bool) -> tuple[np.ndarray, int]:
    """Parse comma-separated numbers, ``n_fields`` per line; returns (rows, number of skipped glued lines).

    Every value must be finite and within ``±EMG_MAX_ABS`` (ADC counts); a bad one is named by its file line and
    column.
    """
    fast = _fast_rows(text, n_fields)
    if fast is not None:
        return fast, 0
    rows: list[list[float]] = []
    line_of: list[int] = []
    skipped = 0
    first_skipped = 0
    for i, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s:
            continue
        parts = s.split(",")
        if len(parts) != n_fields:
            if skip_doubled and len(parts) == 2 * n_fields - 1:
                skipped += 1
                first_skipped = first_skipped or i
                continue
            raise InputError(f"{path}: line {i} has {len(parts)} values, expected {n_fields} "
                             f"(wrong channel count for this format?)")
        try:
            row = [float(p) for p in parts]
        except ValueError:
            bad = next(p for p in parts if not _is_number(p))
            raise InputError(f"{path}: line {i}: {excerpt(bad.strip())} is not a number") from None
        for c, v in enumerate(row):
            if not (abs(v) <= EMG_MAX_ABS):   # also False for NaN
                what = "not a finite number" if not math.isfinite(v) else \
                    f"beyond ±{EMG_MAX_ABS:.0f}, the range of a 32-bit ADC (EMG files hold ADC counts)"
                raise InputError(f"{path}: line {i}, column {c + 1}: value {excerpt(parts[c].strip())} is {what}")
        rows.append(row)
        line_of.append(i)
    if not rows:
        raise InputError(f"{path}: no EMG samples in the file")
    if skipped:
        log.warning("%s: skipped %d malformed line(s) holding two samples glued together (first at line %d)",
                    path, skipped, first_skipped)
    return np.asarray(rows, dtype=float), skipped


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def read_3dc_file(path: str | os.PathLike[str], rate_hz: float = THREEDC_RATE_HZ) -> EmgRecording:
    """Read one 3DC armband file (10 channels, 1000 Hz).

    The cycle and class are taken from a ``3dc_EMG_gesture_<cycle>_<class>.txt`` name when it has one.

    Raises
    ------
    InputError
        Missing file, a line with other than 10 values, a value that is not a number, an empty file.
    """
    p = Path(path)
    data, _ = _parse_rows(p, _read_text(p), THREEDC_CHANNELS, skip_doubled=False)
    cycle = label = None
    if _THREEDC_NAME.match(p.name):
        cycle, label = parse_3dc_name(p)
    return EmgRecording(data=data, rate_hz=float(rate_hz),
                        channel_names=tuple(f"ch{i + 1}" for i in range(THREEDC_CHANNELS)), source=str(p),
                        label=label, cycle=cycle)


def read_myo_file(path: str | os.PathLike[str], rate_hz: float = MYO_RATE_HZ) -> EmgRecording:
    """Read one myo-readings file (``e1..e8,label`` per line, about 200 Hz).

    ``label`` of the result is the file's gesture (the most frequent non-zero sample label, 0 for a rest file);
    ``sample_labels`` keeps the per-sample labels.

    Raises
    ------
    InputError
        Missing file, a line with other than 9 values (other than a glued double line, which is skipped with a
        warning), a value that is not a number, a label outside 0-7.
    """
    p = Path(path)
    rows, skipped = _parse_rows(p, _read_text(p), MYO_CHANNELS + 1, skip_doubled=True)
    labels = rows[:, -1]
    if np.any(labels != np.round(labels)) or not np.isin(labels, list(MYO_CLASSES)).all():
        i = int(np.flatnonzero(~np.isin(labels, list(MYO_CLASSES)) | (labels != np.round(labels)))[0])
        raise InputError(f"{p}: sample {i} has label {labels[i]:g}; Myo labels are 0-7")
    labels = labels.astype(int)
    nonzero = labels[labels != 0]
    label = int(np.bincount(nonzero).argmax()) if nonzero.size else 0
    return EmgRecording(data=rows[:, :MYO_CHANNELS], rate_hz=float(rate_hz),
                        channel_names=tuple(f"e{i + 1}" for i in range(MYO_CHANNELS)), source=str(p),
                        label=label, sample_labels=labels, full_scale=_MYO_FULL_SCALE, skipped_lines=skipped)


def detect_emg_format(path: str | os.PathLike[str]) -> str:
    """``"3dc"`` or ``"myo"`` from the file name, else from the number of values on the first line."""
    p = Path(path)
    if _THREEDC_NAME.match(p.name):
        return "3dc"
    lines = [ln for ln in _read_lines(p)[:5] if ln.strip()]
    if not lines:
        raise InputError(f"{p}: no EMG samples in the file")
    n = len(lines[0].split(","))
    if n == THREEDC_CHANNELS:
        return "3dc"
    if n == MYO_CHANNELS + 1:
        return "myo"
    raise InputError(f"{p}: cannot tell the EMG format from {n} values per line "
                     f"(3dc has {THREEDC_CHANNELS}, myo {MYO_CHANNELS} + a label); pass --format")


def read_emg_file(path: str | os.PathLike[str], fmt: str | None = None, rate_hz: float | None = None
                  ) -> EmgRecording:
    """Read an EMG file of format ``fmt`` (``"3dc"``, ``"myo"``; None = detect).

    ``rate_hz`` overrides the format's nominal sampling rate.
    """
    if rate_hz is not None and not (np.isfinite(rate_hz) and rate_hz > 0):
        raise InputError(f"{path}: sampling rate must be a positive number of Hz, got {rate_hz}")
    fmt = detect_emg_format(path) if fmt is None else fmt
    if fmt not in EMG_FORMATS:
        raise InputError(f"unknown EMG format {fmt!r}; expected one of {', '.join(EMG_FORMATS)}")
    reader = read_3dc_file if fmt == "3dc" else read_myo_file
    return reader(path) if rate_hz is None else reader(path, rate_hz=rate_hz)


def list_emg_files(folder: str | os.PathLike[str], fmt: str) -> list[EmgFileInfo]:
    """EMG files under ``folder`` (searched recursively), sorted by path.

    3DC: ``3dc_EMG_gesture_<cycle>_<class>.txt`` with cycle and class from the name. Myo: ``<gesture>.txt``
    with the gesture from the name (0-7).

    Raises
    ------
    InputError
        ``folder`` is missing or holds no file of that format.
    """
    root = Path(folder)
    if not root.is_dir():
        raise InputError(f"{root}: EMG data folder not found" if not root.exists() else f"{root}: not a folder")
    out: list[EmgFileInfo] = []
    if fmt == "3dc":
        for p in sorted(root.rglob("*.txt")):
            if _THREEDC_NAME.match(p.name):
                cycle, label = parse_3dc_name(p)
                out.append(EmgFileInfo(p, label, cycle))
    elif fmt == "myo":
        for p in sorted(root.rglob("*.txt")):
            if p.stem.strip().isdigit() and int(p.stem) in MYO_CLASSES:
                out.append(EmgFileInfo(p, int(p.stem), None))
    else:
        raise InputError(f"unknown EMG format {fmt!r}; expected one of {', '.join(EMG_FORMATS)}")
    if not out:
        pattern = "3dc_EMG_gesture_<cycle>_<class>.txt" if fmt == "3dc" else "<gesture 0-7>.txt"
        raise InputError(f"{root}: no {fmt} EMG files ({pattern}) in this folder")
    return out
