"""Reader of the SHREC'17 dynamic hand gesture data set (22-joint 3-D skeleton sequences).

Layout (De Smedt et al., 3DOR 2017): ``gesture_G/finger_F/subject_S/essai_E/skeletons_world.txt[.gz]``, one line
per frame with 22 joints x (x, y, z) world coordinates in metres, and ``train_gestures.txt`` (or
``test_gestures.txt``) with the columns ``gesture finger subject essai label14 label28 n_frames``.

Joint order (22): wrist, palm, then for thumb, index, middle, ring, pinky: base, first joint, second joint, tip.
The Intel RealSense "base" of a finger is its MCP knuckle (CMC for the thumb), so dropping the palm joint gives the
MediaPipe 21-landmark layout one to one (:data:`SHREC_TO_MEDIAPIPE`): MediaPipe landmark ``i`` is SHREC joint
``0`` for ``i == 0`` and ``i + 1`` otherwise.
"""
from __future__ import annotations

import gzip
import os
import zlib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handsyn.datasets.public import is_number, read_text
from handsyn.errors import InputError, excerpt, shorten

__all__ = [
    "SHREC_N_JOINTS", "SHREC_JOINT_NAMES", "SHREC_PALM", "SHREC_TO_MEDIAPIPE", "SHREC_GESTURES",
    "ShrecSequence", "read_shrec17", "read_skeleton_file", "shrec_to_mediapipe", "shrec_label28",
    "shrec_gesture_of_label28",
]

SHREC_N_JOINTS = 22
MAX_SKELETON_BYTES = 16 * 1024 * 1024  # one recording is ~100 KB of text; refuses gzip bombs
# Largest |coordinate| in metres: the RealSense sees hands within about 1 m (the data set's largest is 0.83 m); a
# value beyond this is a damaged file, and 1e308 overflows the features (squares of differences) to inf
SHREC_MAX_ABS_M = 100.0
SHREC_PALM = 1
SHREC_JOINT_NAMES: tuple[str, ...] = ("wrist", "palm") + tuple(
    f"{f}_{p}" for f in ("thumb", "index", "middle", "ring", "pinky") for p in ("base", "first", "second", "tip"))
SHREC_TO_MEDIAPIPE: tuple[int, ...] = (0,) + tuple(range(2, 22))
SHREC_GESTURES: dict[int, str] = {
    1: "Grab", 2: "Tap", 3: "Expand", 4: "Pinch", 5: "Rotation CW", 6: "Rotation CCW", 7: "Swipe Right",
    8: "Swipe Left", 9: "Swipe Up", 10: "Swipe Down", 11: "Swipe X", 12: "Swipe +", 13: "Swipe V", 14: "Shake",
}


def shrec_label28(gesture: int, finger: int) -> int:
    """The 28-class label of SHREC'17 (as in its index files): ``2 (gesture - 1) + finger``, so gesture 1 with one
    finger is 1 and with the whole hand 2; :func:`shrec_gesture_of_label28` inverts it."""
    return 2 * (int(gesture) - 1) + int(finger)


def shrec_gesture_of_label28(label28: int) -> int:
    """The gesture number 1..14 of a 28-class label."""
    return (int(label28) + 1) // 2


@dataclass(frozen=True)
class ShrecSequence:
    """One SHREC'17 recording.

    Attributes
    ----------
    id : str
        The relative folder ``gesture_G/finger_F/subject_S/essai_E``.
    gesture, finger, subject, essai : int
        Gesture number 1..14, finger 1 (one finger) or 2 (whole hand), subject and trial numbers.
    label14, label28 : int
        The 14-class (= gesture) and 28-class labels.
    skeleton : ndarray, shape (T, 22, 3)
        Joint positions, metres.
    """

    id: str
    gesture: int
    finger: int
    subject: int
    essai: int
    label14: int
    label28: int
    skeleton: np.ndarray

    @property
    def landmarks(self) -> np.ndarray:
        """The sequence in the MediaPipe 21-landmark layout, shape (T, 21, 3), metres."""
        return shrec_to_mediapipe(self.skeleton)

    @property
    def palm(self) -> np.ndarray:
        """The palm centre joint, shape (T, 3), metres."""
        return self.skeleton[:, SHREC_PALM]


def shrec_to_mediapipe(skeleton: np.ndarray) -> np.ndarray:
    """Map SHREC'17 skeletons (..., 22, 3) to the MediaPipe layout (..., 21, 3) by dropping the palm joint.

    Raises
    ------
    InputError
        The joint axis is not 22 long.
    """
    skeleton = np.asarray(skeleton, dtype=float)
    if skeleton.ndim < 2 or skeleton.shape[-2] != SHREC_N_JOINTS:
        raise InputError(f"SHREC'17 skeletons must have 22 joints on axis -2, got shape {skeleton.shape}")
    return skeleton[..., SHREC_TO_MEDIAPIPE, :]


def read_skeleton_file(path: str | os.PathLike[str]) -> np.ndarray:
    """Read one ``skeletons_world.txt`` (or ``.txt.gz``) file.

    Returns
    -------
    ndarray, shape (T, 22, 3)
        Joint positions per frame, metres.

    Raises
    ------
    InputError
        Missing file, unreadable numbers, a line without 66 values, NaN values, a coordinate beyond
        +-:data:`SHREC_MAX_ABS_M` metres or no frame at all.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: SHREC'17 skeleton file not found")
    opener = gzip.open if p.suffix == ".gz" else open
    try:
        with opener(p, "rb") as fh:
            data = fh.read(MAX_SKELETON_BYTES + 1)
    except (OSError, EOFError, zlib.error) as exc:
        # gzip.BadGzipFile is an OSError; zlib.error: a damaged deflate stream inside a valid gzip header
        raise InputError(f"{p}: cannot read skeleton file ({shorten(str(exc))})") from None
    if len(data) > MAX_SKELETON_BYTES:
        raise InputError(f"{p}: skeleton file is larger than {MAX_SKELETON_BYTES // 2 ** 20} MB uncompressed")
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as exc:
        raise InputError(f"{p}: skeleton file is not plain numbers (byte {exc.start}: "
                         f"{excerpt(data[exc.start:exc.start + 8])})") from None
    numbered = [(n, line.split()) for n, line in enumerate(text.splitlines(), 1) if line.strip()]
    if not numbered:
        raise InputError(f"{p}: skeleton file has no frame")
    lines = [n for n, _ in numbered]   # file line of each frame (blank lines are skipped)
    rows = [r for _, r in numbered]
    for n, r in numbered:
        if len(r) != SHREC_N_JOINTS * 3:
            raise InputError(f"{p}: line {n} has {len(r)} values, expected 66 (22 joints x 3)")
    try:
        arr = np.asarray(rows, dtype=float).reshape(len(rows), SHREC_N_JOINTS, 3)
    except ValueError:
        n, v = next((n, v) for n, r in numbered for v in r if not is_number(v))
        raise InputError(f"{p}: line {n}: non-numeric value {excerpt(v)} in skeleton file") from None
    bad = ~np.isfinite(arr).all(axis=(1, 2))
    if bad.any():
        raise InputError(f"{p}: NaN or infinite values on line {lines[int(np.flatnonzero(bad)[0])]}")
    far = (np.abs(arr) > SHREC_MAX_ABS_M).any(axis=(1, 2))
    if far.any():
        i = int(np.flatnonzero(far)[0])
        v = float(arr[i].flat[np.abs(arr[i]).argmax()])
        raise InputError(f"{p}: line {lines[i]}: coordinate {v:.3g} m is not a hand position (beyond +-"
                         f"{SHREC_MAX_ABS_M:g} m; SHREC'17 holds world coordinates in metres, within about 1 m)")
    return arr


def _skeleton_path(folder: Path) -> Path:
    for name in ("skeletons_world.txt.gz", "skeletons_world.txt"):
        if (folder / name).is_file():
            return folder / name
    raise InputError(f"{folder}: no skeletons_world.txt(.gz) in this SHREC'17 sequence folder")


def read_shrec17(root: str | os.PathLike[str], subjects: Iterable[int] | None = None,
                 gestures: Iterable[int] | None = None, fingers: Iterable[int] | None = None,
                 index_file: str | None = None, max_per_class: int | None = None) -> list[ShrecSequence]:
    """Read SHREC'17 sequences listed in the index file of ``root``.

    Parameters
    ----------
    root : path-like
        Folder holding ``gesture_*`` folders and ``train_gestures.txt`` / ``test_gestures.txt``.
    subjects, gestures, fingers : iterable of int, optional
        Keep only these subjects, gestures (1..14) or finger settings (1, 2).
    index_file : str, optional
        Name of the index file; default ``train_gestures.txt`` then ``test_gestures.txt``.
    max_per_class : int, optional
        Keep at most this many sequences per 28-class label (in index order), for quick subsets.

    Returns
    -------
    list of ShrecSequence
        In index-file order.

    Raises
    ------
    InputError
        Missing folder or index file, bad index lines, or a listed sequence that is missing or corrupt.
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{root}: SHREC'17 folder not found")
    names = [index_file] if index_file else ["train_gestures.txt", "test_gestures.txt"]
    index = next((root / n for n in names if (root / n).is_file()), None)
    if index is None:
        raise InputError(f"{root}: no {' or '.join(names)} index file (is this the SHREC'17 folder?)")
    keep_s = None if subjects is None else {int(s) for s in subjects}
    keep_g = None if gestures is None else {int(g) for g in gestures}
    keep_f = None if fingers is None else {int(f) for f in fingers}
    out: list[ShrecSequence] = []
    counts: dict[int, int] = {}
    for lineno, line in enumerate(read_text(index, "SHREC'17 index file").splitlines(), 1):
        if not line.strip():
            continue
        parts = line.split()
        if len(parts) < 6:
            raise InputError(f"{index}: line {lineno} has {len(parts)} columns, expected "
                             "gesture finger subject essai label14 label28 [n_frames]")
        try:
            g, f, s, e, l14, l28 = (int(v) for v in parts[:6])
        except ValueError:
            raise InputError(f"{index}: line {lineno} has a non-integer value: {excerpt(line.strip())}") from None
        if not all(0 <= v < 10_000 for v in (g, f, s, e, l14, l28)):
            raise InputError(f"{index}: line {lineno}: gesture, finger, subject, trial and labels must be numbers "
                             f"0..9999, got {excerpt(line.strip())}")
        if (keep_s is not None and s not in keep_s) or (keep_g is not None and g not in keep_g) or \
                (keep_f is not None and f not in keep_f):
            continue
        if max_per_class is not None and counts.get(l28, 0) >= max_per_class:
            continue
        counts[l28] = counts.get(l28, 0) + 1
        rel = f"gesture_{g}/finger_{f}/subject_{s}/essai_{e}"
        skel = read_skeleton_file(_skeleton_path(root / rel))
        out.append(ShrecSequence(rel, g, f, s, e, l14, l28, skel))
    if not out:
        raise InputError(f"{root}: no SHREC'17 sequence matches the requested subjects/gestures/fingers")
    return out
