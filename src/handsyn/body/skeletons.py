"""Body skeleton sequences: a common set with joint names, readers of the Kinect data sets and the skeleton-npz format.

A :class:`SkeletonSet` holds ``n`` sequences, each (T_i, J, 3) joint positions in metres, with the J snake_case
joint names shared by all of them, and optional labels, subjects and ids. Three readers fill it:

- :func:`read_msr3d` -- MSRAction3D ``real_world_coordinates/aAA_sSS_eEE_skeleton3D.txt`` (20 rows per frame of
  ``x y z confidence``, the dataset's own joint order :data:`MSR3D_JOINTS`, y up);
- :func:`read_utkinect` -- UTKinect-Action3D ``joints/joints_sSS_eEE.txt`` (frame id + 20 joints x y z in the
  Kinect SDK order :data:`KINECT_V1_JOINTS`) cut into actions by ``actionLabel.txt``
  (:func:`read_utkinect_recording` reads one such file whole);
- :func:`read_skeleton_npz` -- the generic format any tracker can write (:func:`write_skeleton_npz`): keys
  ``seqNNN`` holding (T, J, 3) float arrays in metres, ``label`` (one string per sequence, in key order),
  ``subject`` (int per sequence), ``joints`` (J names), and optionally ``handsNNN`` beside ``seqNNN``: the same
  frames' hand landmarks (T, 2, 21, 3), MediaPipe world landmarks in metres of the subject's left (0) and right (1)
  hand, NaN where that hand was not seen (``handsyn pose --with-hands``; read by models trained with hands).

Frames the tracker lost (all joints at the origin in MSRAction3D) are stored as NaN; consumers drop them and count.
"""
from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handsyn.atomic import atomic_path
from handsyn.errors import InputError, decode_utf8, excerpt, shorten

__all__ = [
    "KINECT_V1_JOINTS", "MSR3D_JOINTS", "MSR3D_ACTIONS", "MSR3D_ACTION_SETS", "MSR3D_UPPER_BODY_ACTIONS",
    "UTKINECT_ACTIONS", "SKELETON_FORMATS", "SkeletonSet", "joint_indices", "read_msr3d", "read_utkinect",
    "read_utkinect_recording", "read_utkinect_idle", "read_skeleton_npz", "write_skeleton_npz", "load_skeletons",
    "load_idle_skeletons", "IDLE_LABEL",
]

#: UTKinect frame ids count the camera's 30 frames/s; the dataset's reach about 5,000 (a frame id past this, about
#: 9 hours of camera time, is not a UTKinect recording).
UTK_MAX_FRAME = 1_000_000
UTK_MAX_BYTES = 64 * 2 ** 20   # the dataset's joints files are about 1 MB

#: The label of "no gesture" pieces (:func:`read_utkinect_idle`); a model's ``idle`` decision is no gesture.
IDLE_LABEL = "idle"

#: Kinect v1 (SDK) joint order, used by UTKinect.
KINECT_V1_JOINTS: tuple[str, ...] = (
    "hip_center", "spine", "shoulder_center", "head",
    "left_shoulder", "left_elbow", "left_wrist", "left_hand",
    "right_shoulder", "right_elbow", "right_wrist", "right_hand",
    "left_hip", "left_knee", "left_ankle", "left_foot",
    "right_hip", "right_knee", "right_ankle", "right_foot",
)
#: MSRAction3D's own joint order (its body model: head 20, hip centre 7, left wrist 10, ...).
MSR3D_JOINTS: tuple[str, ...] = (
    "left_shoulder", "right_shoulder", "shoulder_center", "spine", "left_hip", "right_hip", "hip_center",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hand", "right_hand",
    "left_knee", "right_knee", "left_ankle", "right_ankle", "left_foot", "right_foot", "head",
)
MSR3D_ACTIONS: tuple[str, ...] = (
    "high_arm_wave", "horizontal_arm_wave", "hammer", "hand_catch", "forward_punch", "high_throw", "draw_x",
    "draw_tick", "draw_circle", "hand_clap", "two_hand_wave", "side_boxing", "bend", "forward_kick", "side_kick",
    "jogging", "tennis_swing", "tennis_serve", "golf_swing", "pickup_and_throw",
)
#: The standard subsets AS1, AS2, AS3 of Li et al. (2010), 1-based action numbers.
MSR3D_ACTION_SETS: dict[str, tuple[int, ...]] = {
    "AS1": (2, 3, 5, 6, 10, 13, 18, 20), "AS2": (1, 4, 7, 8, 9, 11, 12, 14), "AS3": (6, 14, 15, 16, 17, 18, 19, 20),
}
#: Actions 1-12: performed with the arms only (the upper-body set used for the paper's Table 2 analogue).
MSR3D_UPPER_BODY_ACTIONS: tuple[int, ...] = tuple(range(1, 13))
UTKINECT_ACTIONS: tuple[str, ...] = (
    "walk", "sit_down", "stand_up", "pick_up", "carry", "throw", "push", "pull", "wave_hands", "clap_hands",
)
_UTK_LABEL = {"walk": "walk", "sitdown": "sit_down", "standup": "stand_up", "pickup": "pick_up", "carry": "carry",
              "throw": "throw", "push": "push", "pull": "pull", "wavehands": "wave_hands", "claphands": "clap_hands"}
SKELETON_FORMATS: tuple[str, ...] = ("msr3d", "utkinect", "skeleton-npz")
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


def joint_indices(joints: Sequence[str], needed: Iterable[str], what: str = "this model") -> np.ndarray:
    """Indices of ``needed`` joint names in ``joints``; raises :class:`InputError` naming every missing one."""
    pos = {n: i for i, n in enumerate(joints)}
    needed = list(needed)
    missing = [n for n in needed if n not in pos]
    if missing:
        raise InputError(f"{what} needs joint(s) {', '.join(missing)}, which the skeleton lacks "
                         f"(it has: {', '.join(joints)})")
    return np.array([pos[n] for n in needed], dtype=int)


@dataclass
class SkeletonSet:
    """Skeleton sequences with shared joint names.

    Attributes
    ----------
    sequences : list of ndarray (T_i, J, 3)
        Joint positions in metres; NaN marks a frame (or joint) the tracker lost.
    joints : tuple of str (J,)
        Snake-case joint names, e.g. ``head``, ``shoulder_center``, ``right_hand``.
    labels : ndarray of str (n,) or None
    subjects : ndarray of int (n,) or None
    ids : ndarray of str (n,)
        Sequence key (npz) or file/segment name.
    source : str
    hands : list of ndarray (T_i, 2, 21, 3) or None
        Hand landmarks of the same frames (left, right; NaN where unseen), or None: no hand was recorded.
    """

    sequences: list[np.ndarray]
    joints: tuple[str, ...]
    labels: np.ndarray | None = None
    subjects: np.ndarray | None = None
    ids: np.ndarray = field(default_factory=lambda: np.array([], dtype=str))
    source: str = ""
    hands: list[np.ndarray] | None = None

    def __post_init__(self) -> None:
        self.joints = tuple(str(j) for j in self.joints)
        if len(set(self.joints)) != len(self.joints):
            raise InputError(f"{self.source or 'skeleton'}: duplicate joint names in {list(self.joints)}")
        n = len(self.sequences)
        if len(self.ids) == 0:
            self.ids = np.array([f"seq{i:03d}" for i in range(n)])
        self.ids = np.asarray(self.ids, dtype=str)
        for name, arr in (("labels", self.labels), ("subjects", self.subjects), ("ids", self.ids)):
            if arr is not None and len(arr) != n:
                raise InputError(f"{self.source or 'skeleton'}: {n} sequences but {len(arr)} {name}")
        if self.labels is not None:
            self.labels = np.asarray(self.labels, dtype=str)
        if self.subjects is not None:
            self.subjects = np.asarray(self.subjects, dtype=int)
        for i, s in zip(self.ids, self.sequences):
            if s.ndim != 3 or s.shape[1:] != (len(self.joints), 3):
                raise InputError(f"{self.source or 'skeleton'}: sequence {i} has shape {s.shape}, expected "
                                 f"(frames, {len(self.joints)} joints, 3)")
        if self.hands is not None:
            if len(self.hands) != n:
                raise InputError(f"{self.source or 'skeleton'}: {n} sequences but {len(self.hands)} hand arrays")
            for i, s, h in zip(self.ids, self.sequences, self.hands):
                if np.shape(h) != (len(s), 2, 21, 3):
                    raise InputError(f"{self.source or 'skeleton'}: the hands of sequence {i} have shape "
                                     f"{np.shape(h)}, expected ({len(s)} frames, 2 hands, 21 landmarks, 3)")

    def __len__(self) -> int:
        return len(self.sequences)

    def subset(self, mask: np.ndarray | Sequence[int]) -> "SkeletonSet":
        """The sequences selected by a boolean mask or an index array."""
        idx = np.flatnonzero(mask) if np.asarray(mask).dtype == bool else np.asarray(mask, dtype=int)
        return SkeletonSet([self.sequences[i] for i in idx], self.joints,
                           None if self.labels is None else self.labels[idx],
                           None if self.subjects is None else self.subjects[idx], self.ids[idx], self.source,
                           None if self.hands is None else [self.hands[i] for i in idx])


def _msr_name(path: Path) -> tuple[int, int, int]:
    m = re.match(r"^a(\d+)_s(\d+)_e(\d+)_skeleton3D\.txt$", path.name)
    if not m:
        raise InputError(f"{path}: not an MSRAction3D skeleton file name (aAA_sSS_eEE_skeleton3D.txt)")
    return int(m.group(1)), int(m.group(2)), int(m.group(3))


def _read_msr_file(path: Path) -> np.ndarray:
    try:
        raw = np.loadtxt(path, dtype=float, ndmin=2)
    except ValueError as exc:
        raise InputError(f"{path}: not a table of numbers ({exc})") from None
    if raw.size == 0:
        raise InputError(f"{path}: empty skeleton file")
    if raw.shape[1] != 4 or len(raw) % 20:
        raise InputError(f"{path}: expected 20 rows of 'x y z confidence' per frame, got {raw.shape[0]} rows "
                         f"of {raw.shape[1]} values")
    bad = np.flatnonzero(~np.all(np.isfinite(raw), axis=1) | np.any(np.abs(raw[:, :3]) > NPZ_MAX_COORD, axis=1))
    if bad.size:   # inf / 1e308 would pass through the features as a silent wrong answer
        r = int(bad[0])
        raise InputError(f"{path}: data row {r + 1} (frame {r // 20 + 1}, joint {r % 20 + 1}): "
                         f"{' '.join(f'{v:g}' for v in raw[r])} is not a position (finite, |x, y, z| <= "
                         f"{NPZ_MAX_COORD:g}); {bad.size} such row(s)")
    xyz = raw[:, :3].reshape(-1, 20, 3)
    lost = np.all(np.abs(xyz) < 1e-9, axis=(1, 2))  # the tracker writes all-zero frames when it loses the body
    xyz[lost] = np.nan
    return xyz


def read_msr3d(path: str | os.PathLike[str], actions: Sequence[int] | None = None, used_only: bool = True
               ) -> SkeletonSet:
    """Read MSRAction3D skeletons (``real_world_coordinates``).

    Parameters
    ----------
    path : path-like
        The ``real_world_coordinates`` folder, its parent, or one ``aAA_sSS_eEE_skeleton3D.txt`` file.
    actions : sequence of int, optional
        1-based action numbers to keep (e.g. :data:`MSR3D_ACTION_SETS` ``["AS1"]``); default all.
    used_only : bool
        Keep only the 557 sequences of ``files_used_in_cvpr12_paper.txt`` (the standard set; the others are
        badly tracked) when that list is present.

    Returns
    -------
    SkeletonSet
        Labels are action names (:data:`MSR3D_ACTIONS`), subjects 1-10, ids the file stems.
    """
    p = Path(path)
    if p.is_dir() and (p / "real_world_coordinates").is_dir():
        p = p / "real_world_coordinates"
    if p.is_file():
        files = [p]
    elif p.is_dir():
        files = sorted(p.glob("a*_s*_e*_skeleton3D.txt"))
        if not files:
            raise InputError(f"{p}: no MSRAction3D skeleton files (aAA_sSS_eEE_skeleton3D.txt)")
    else:
        raise InputError(f"{p}: no such file or folder")
    used = p.parent / "files_used_in_cvpr12_paper.txt" if p.is_file() else p / "files_used_in_cvpr12_paper.txt"
    keep = set(used.read_text().split()) if used_only and p.is_dir() and used.is_file() else None
    seqs, labels, subjects, ids = [], [], [], []
    for f in files:
        a, s, _ = _msr_name(f)
        stem = f.name[: -len("_skeleton3D.txt")]
        if keep is not None and stem not in keep:
            continue
        if actions is not None and a not in actions:
            continue
        if not 1 <= a <= len(MSR3D_ACTIONS):
            raise InputError(f"{f}: action number {a} outside 1..{len(MSR3D_ACTIONS)}")
        seqs.append(_read_msr_file(f))
        labels.append(MSR3D_ACTIONS[a - 1])
        subjects.append(s)
        ids.append(stem)
    if not seqs:
        raise InputError(f"{p}: no sequence left after selecting actions {list(actions or [])}")
    return SkeletonSet(seqs, MSR3D_JOINTS, np.array(labels), np.array(subjects), np.array(ids), str(p))


def _read_utk_text(path: Path, what: str) -> str:
    """A UTKinect text file (segments or joints) as text: bounded in size, UTF-8 (the dataset's are ASCII)."""
    size = path.stat().st_size
    if size > UTK_MAX_BYTES:
        raise InputError(f"{path}: {size:,} bytes is too large for a UTKinect {what} (at most {UTK_MAX_BYTES:,})")
    return decode_utf8(path.read_bytes(), path, f"a UTKinect {what} (plain ASCII)")


def _utk_frame_number(text: str) -> float:
    """A segment bound: a whole frame number in [0, UTK_MAX_FRAME], or NaN (the dataset's missing segment)."""
    v = float(text)   # ValueError for anything that is not a number
    if np.isnan(v):
        return v
    if not (v.is_integer() and 0 <= v <= UTK_MAX_FRAME):
        raise ValueError(text)
    return v


_UTK_SEQUENCE = re.compile(r"[A-Za-z0-9_-]{1,64}")   # names joints_<name>.txt beside it


def _read_utk_labels(path: Path) -> dict[str, list[tuple[str, float, float]]]:
    out: dict[str, list[tuple[str, float, float]]] = {}
    cur = None
    for ln, line in enumerate(_read_utk_text(path, "segment file").splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        if ":" not in line:
            if not _UTK_SEQUENCE.fullmatch(line):
                raise InputError(f"{path}:{ln}: expected a sequence name like s01_e01 (letters, digits, '_', "
                                 f"'-', at most 64) or 'action: start end', got {excerpt(line)}")
            cur = line
            out[cur] = []
            continue
        if cur is None:
            raise InputError(f"{path}:{ln}: action line before any sequence name")
        name, rest = line.split(":", 1)
        vals = rest.split()
        key = name.strip().lower()
        expected = f"expected 'action: start end' (an action of {', '.join(_UTK_LABEL)} and two frame numbers)"
        if key not in _UTK_LABEL or len(vals) != 2:
            raise InputError(f"{path}:{ln}: {expected}, got {excerpt(line)}")
        try:
            start, end = _utk_frame_number(vals[0]), _utk_frame_number(vals[1])
        except ValueError:
            raise InputError(f"{path}:{ln}: {expected}: whole frame numbers 0-{UTK_MAX_FRAME:,} or NaN, got "
                             f"{excerpt(line)}") from None
        if start > end:
            raise InputError(f"{path}:{ln}: segment ends (frame {end:g}) before it starts ({start:g})")
        out[cur].append((_UTK_LABEL[key], start, end))
    return out


def _read_utk_file(f: Path) -> tuple[np.ndarray, np.ndarray]:
    """Frame ids (n,) float and joints (n, 20, 3) m of one UTKinect joints file, rows as written.

    Frame ids must be whole numbers in [0, :data:`UTK_MAX_FRAME`] (the dataset's reach about 5,000).
    """
    text = _read_utk_text(f, "joints file")
    try:
        raw = np.loadtxt(text.splitlines(), dtype=float, ndmin=2)
    except ValueError as exc:
        raise InputError(f"{f}: not a Kinect joints table (frame id + 60 numbers per row): "
                         f"{shorten(str(exc), 160)}") from None
    if raw.shape[0] == 0:
        raise InputError(f"{f}: no frame (a Kinect joints table has a frame id + 60 numbers per row)")
    if raw.shape[1] != 61:
        raise InputError(f"{f}: expected 61 columns (frame id + 20 joints x 3) per row, got {raw.shape[1]}")
    frame = raw[:, 0]
    bad = np.flatnonzero(~(np.isfinite(frame) & (frame >= 0) & (frame <= UTK_MAX_FRAME)
                           & (frame == np.round(frame))))
    if len(bad):
        raise InputError(f"{f}: row {bad[0] + 1}: the frame id must be a whole number 0-{UTK_MAX_FRAME:,}, got "
                         f"{frame[bad[0]]:g}")
    return frame, raw[:, 1:].reshape(-1, 20, 3)


def read_utkinect_recording(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """Read one whole UTKinect-Action3D ``joints_sSS_eEE.txt`` file, uncut (:func:`read_utkinect` cuts it).

    Returns
    -------
    frame_ids : ndarray of int, shape (n,)
        The file's frame numbers (they count the camera's 30 frames/s); frames the dataset repeats are kept once.
    joints : ndarray, shape (n, 20, 3)
        Joint positions in metres, Kinect frame, in :data:`KINECT_V1_JOINTS` order.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"skeleton file {p} does not exist")
    frame, xyz = _read_utk_file(p)
    if not (np.all(np.isfinite(frame)) and np.all(np.isfinite(xyz))):
        raise InputError(f"{p}: NaN or inf in the joints")
    _, first = np.unique(frame, return_index=True)   # the dataset repeats some frames
    keep = np.sort(first)
    return frame[keep].astype(int), xyz[keep]


def _utk_recordings(path: str | os.PathLike[str], labels_file: str, subjects: set[int] | None = None
                    ) -> tuple[Path, Path, list[tuple[str, int, Path, list[tuple[str, float, float]]]]]:
    """The ``joints`` folder, its segment file, and per recording named there (of ``subjects`` only, if given):
    (name, subject, joints file, segments), each joints file checked to exist."""
    p = Path(path)
    if p.is_dir() and (p / "joints").is_dir():
        p = p / "joints"
    lab = p / labels_file
    if not lab.is_file():
        raise InputError(f"{p}: no {labels_file} (the UTKinect action segments) in this folder")
    out = []
    for seq_name, segs in _read_utk_labels(lab).items():
        m = re.match(r"s(\d+)", seq_name)
        subj = int(m.group(1)) if m else 0
        if subjects is not None and subj not in subjects:
            continue
        f = p / f"joints_{seq_name}.txt"
        if not f.is_file():
            raise InputError(f"{lab}: names sequence {seq_name}, but {f.name} is missing")
        out.append((seq_name, subj, f, segs))
    return p, lab, out


def read_utkinect(path: str | os.PathLike[str], labels_file: str = "actionLabel.txt") -> SkeletonSet:
    """Read UTKinect-Action3D skeletons cut into labelled actions.

    Parameters
    ----------
    path : path-like
        The ``joints`` folder (holding ``joints_sSS_eEE.txt`` and ``actionLabel.txt``) or its parent.
    labels_file : str
        The segment file inside that folder: the dataset's ``actionLabel.txt`` (default) or a corrected copy.

    Returns
    -------
    SkeletonSet
        One sequence per labelled segment (the frames whose id lies in ``[start, end]``); segments marked NaN in
        the label file are skipped. Ids are ``sSS_eEE_action``, subjects 1-10.
    """
    p, lab, recordings = _utk_recordings(path, labels_file)
    seqs, labels, subjects, ids = [], [], [], []
    for seq_name, subj, f, segs in recordings:
        frame, xyz = _read_utk_file(f)
        for label, start, end in segs:
            if not (np.isfinite(start) and np.isfinite(end)):
                continue
            sel = (frame >= start) & (frame <= end)
            if not sel.any():
                raise InputError(f"{lab}: segment {seq_name} {label} {start:g}-{end:g} holds no frame of {f.name}")
            seqs.append(xyz[sel].copy())
            labels.append(label)
            subjects.append(subj)
            ids.append(f"{seq_name}_{label}")
    return SkeletonSet(seqs, KINECT_V1_JOINTS, np.array(labels), np.array(subjects), np.array(ids), str(p))


def read_utkinect_idle(path: str | os.PathLike[str], labels_file: str = "actionLabel.txt",
                       subjects: Iterable[int] | None = None, min_frames: int = 20,
                       max_frames: int = 60) -> SkeletonSet:
    """Cut :data:`IDLE_LABEL` pieces from the unannotated frames of UTKinect's whole recordings.

    Parameters
    ----------
    path, labels_file : as in :func:`read_utkinect`.
    subjects : iterable of int or None
        Only these subjects' recordings (None: all in the label file).
    min_frames, max_frames : int
        Runs of at least ``min_frames`` consecutive frames outside every annotated segment (segments marked NaN
        do not count) are cut into pieces of ``max_frames`` frames; a last piece shorter than ``min_frames``
        is dropped.

    Returns
    -------
    SkeletonSet
        Pieces (T, 20, 3) in metres labelled ``idle``, ids ``sSS_eEE_idle_FIRSTFRAME``.
    """
    if not 1 <= min_frames <= max_frames:
        raise InputError(f"idle pieces need 1 <= min_frames <= max_frames, got {min_frames}, {max_frames}")
    keep = None if subjects is None else {int(s) for s in subjects}
    p, lab, recordings = _utk_recordings(path, labels_file, keep)
    seqs, subj_out, ids = [], [], []
    for seq_name, subj, f, segs in recordings:
        frame_ids, frames = read_utkinect_recording(f)
        free = np.ones(len(frame_ids), bool)
        for _, start, end in segs:
            if np.isfinite(start) and np.isfinite(end):
                free &= ~((frame_ids >= start) & (frame_ids <= end))
        edges = np.flatnonzero(np.diff(np.concatenate([[0], free.astype(int), [0]])))
        for a, b in zip(edges[::2], edges[1::2]):
            for i in range(a, b, max_frames):
                j = min(i + max_frames, b)
                if j - i >= min_frames:
                    seqs.append(frames[i:j].copy())
                    subj_out.append(subj)
                    ids.append(f"{seq_name}_{IDLE_LABEL}_{int(frame_ids[i])}")
    if not seqs:
        raise InputError(f"{lab}: no run of >= {min_frames} unannotated frames to cut idle pieces from")
    return SkeletonSet(seqs, KINECT_V1_JOINTS, np.array([IDLE_LABEL] * len(seqs), dtype=str),
                       np.array(subj_out, dtype=int), np.array(ids, dtype=str), str(p))


def load_idle_skeletons(path: str | os.PathLike[str], format: str,
                        subjects: Iterable[int] | None = None) -> SkeletonSet:
    """:data:`IDLE_LABEL` pieces of ``path`` in one of :data:`SKELETON_FORMATS`; only utkinect has them."""
    if format == "utkinect":
        return read_utkinect_idle(path, subjects=subjects)
    if format == "msr3d":
        raise InputError("--idle needs whole recordings with annotated segments (utkinect); msr3d holds "
                         "already-segmented actions, so there are no unannotated frames to cut idle pieces from")
    if format == "skeleton-npz":
        raise InputError("--idle needs whole recordings with annotated segments (utkinect); a skeleton-npz file "
                         "holds separate labelled sequences, with no unannotated frames between them to cut idle "
                         "pieces from")
    raise InputError(f"unknown skeleton format {format!r}; use {', '.join(SKELETON_FORMATS)}")


#: Limits of a skeleton-npz file, checked from the member headers before any array is read: the declared size of
#: all arrays together (256 MiB is about 6 hours of a 20-joint float32 skeleton at 30 fps), the number of members,
#: a label's length, and the largest |coordinate| (metres; millimetres fit too).
NPZ_MAX_BYTES = 256 * 2 ** 20
NPZ_MAX_MEMBERS = 100_000
NPZ_MAX_LABEL_CHARS = 256
NPZ_MAX_COORD = 1e6
_SEQ_KEY = re.compile(r"^seq\d{1,9}$")
_HANDS_KEY = re.compile(r"^hands\d{1,9}$")


def _npz_arrays(p: Path) -> dict[str, np.ndarray]:
    """The arrays of a skeleton-npz file, after checking every member's declared dtype and shape (its ``.npy``
    header) against :data:`NPZ_MAX_BYTES`: a header declaring a 1.9 GB array is refused before anything is read."""
    import zipfile
    import zlib
    from numpy.lib import format as npy

    readers = {(1, 0): npy.read_array_header_1_0, (2, 0): npy.read_array_header_2_0}
    try:
        with zipfile.ZipFile(p) as zf:
            infos = zf.infolist()
            if len(infos) > NPZ_MAX_MEMBERS:
                raise InputError(f"{p}: {len(infos)} arrays; a skeleton-npz file holds at most {NPZ_MAX_MEMBERS}")
            total = 0
            for info in infos:
                name = info.filename
                if not name.endswith(".npy") or "/" in name or name in (".npy",):
                    raise InputError(f"{p}: member {excerpt(name)} is not a .npy array")
                with zf.open(info) as fh:
                    version = npy.read_magic(fh)
                    if version not in readers:
                        raise InputError(f"{p}: {excerpt(name)} has .npy format version {version}; expected 1.0 or "
                                         f"2.0")
                    shape, _, dtype = readers[version](fh)
                if dtype.hasobject:
                    raise InputError(f"{p}: {excerpt(name[:-4])} holds Python objects (pickled); handsyn reads only "
                                     f"plain arrays")
                nbytes = math.prod(shape) * dtype.itemsize
                total += nbytes
                if total > NPZ_MAX_BYTES:
                    raise InputError(f"{p}: {excerpt(name[:-4])} declares shape {excerpt(shape)} of {dtype} "
                                     f"({nbytes / 2 ** 20:,.0f} MiB); a skeleton-npz file may hold at most "
                                     f"{NPZ_MAX_BYTES // 2 ** 20} MiB of arrays")
            with np.load(p, allow_pickle=False) as z:
                return {k: z[k] for k in z.files}
    except InputError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error, RuntimeError, NotImplementedError,
            KeyError) as exc:   # RuntimeError: an encrypted member; NotImplementedError: an unknown compression
        raise InputError(f"{p}: not a readable .npz file ({shorten(str(exc)) or type(exc).__name__})") from None


def read_skeleton_npz(path: str | os.PathLike[str]) -> SkeletonSet:
    """Read a skeleton-npz file (see the module docstring); every problem raises :class:`InputError` naming it.

    Everything is checked before the set is returned (sizes from the member headers first, see
    :data:`NPZ_MAX_BYTES`): ``joints`` one snake_case name per joint, every ``seqNNN`` a (frames, joints, 3) real
    array with no infinite or absurd coordinate (NaN marks a lost joint), ``label`` one string per sequence,
    ``subject`` one integer per sequence.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such skeleton-npz file")
    data = _npz_arrays(p)
    if "joints" not in data:
        raise InputError(f"{p}: no 'joints' array (the J joint names)")
    jn = data["joints"]
    if jn.ndim > 1 or jn.dtype.kind not in "US" or jn.size == 0:
        raise InputError(f"{p}: 'joints' must be a list of joint names, got {jn.dtype} of shape {jn.shape}")
    joints = [str(j) for j in np.atleast_1d(jn)]
    bad = [excerpt(j) for j in joints if not _NAME.match(j)]
    if bad:
        raise InputError(f"{p}: joint names must be snake_case, got {', '.join(bad[:5])}")
    keys = sorted((k for k in data if _SEQ_KEY.match(k)), key=lambda k: int(k[3:]))
    hand_keys = {k for k in data if _HANDS_KEY.match(k)}
    other = sorted(set(data) - set(keys) - hand_keys - {"joints", "label", "subject"})
    if other:
        raise InputError(f"{p}: unknown key(s) {', '.join(excerpt(k) for k in other[:5])}"
                         f"{' ...' if len(other) > 5 else ''} (expected seqNNN, handsNNN, label, subject, joints)")
    if not keys:
        raise InputError(f"{p}: no sequence (keys seq000, seq001, ...)")
    seqs = []
    for k in keys:
        a = data[k]
        if a.ndim != 3 or a.shape[2] != 3:
            raise InputError(f"{p}: {k} has shape {a.shape}, expected (frames, joints, 3)")
        if a.shape[1] != len(joints):
            raise InputError(f"{p}: {k} has {a.shape[1]} joints per frame but 'joints' names {len(joints)}")
        if a.shape[0] == 0:
            raise InputError(f"{p}: {k} has no frame")
        if a.dtype.kind not in "fiu":
            raise InputError(f"{p}: {k} has dtype {a.dtype}, expected floats (metres)")
        a = a.astype(float)
        big = np.abs(a) > NPZ_MAX_COORD   # False for NaN, a joint the tracker lost
        if big.any():
            f, j, c = np.argwhere(big)[0]
            raise InputError(f"{p}: {k} frame {f}, joint {joints[j]}, {'xyz'[c]} = {a[f, j, c]:g}: not a finite "
                             f"position (|value| <= {NPZ_MAX_COORD:g}; NaN marks a lost joint)")
        seqs.append(a)
    hands = _npz_hands(p, data, keys, seqs, hand_keys)
    labels = subjects = None
    if "label" in data:
        lab = data["label"]
        if lab.ndim > 1 or lab.dtype.kind not in "USiu":
            raise InputError(f"{p}: 'label' must hold one string per sequence ({len(keys)}), got {lab.dtype} of "
                             f"shape {lab.shape}")
        labels = np.atleast_1d(lab).astype(str)
        if len(labels) != len(keys):
            raise InputError(f"{p}: {len(keys)} sequences but {len(labels)} labels")
        long = [i for i, v in enumerate(labels) if len(v) > NPZ_MAX_LABEL_CHARS]
        if long:
            i = long[0]
            raise InputError(f"{p}: the label of {keys[i]} has {len(labels[i]):,} characters (at most "
                             f"{NPZ_MAX_LABEL_CHARS}): {excerpt(str(labels[i]))}")
    if "subject" in data:
        subjects = data["subject"]
        if subjects.ndim > 1 or len(np.atleast_1d(subjects)) != len(keys) \
                or not np.issubdtype(subjects.dtype, np.integer):
            raise InputError(f"{p}: 'subject' must hold one integer per sequence ({len(keys)}), got "
                             f"{subjects.dtype} of shape {subjects.shape}")
        subjects = np.atleast_1d(subjects)
    return SkeletonSet(seqs, tuple(joints), labels, subjects, np.array(keys), str(p), hands)


#: Hand landmarks further than this from their hand's centre are no world landmarks (metres).
NPZ_MAX_HAND_COORD = 1.0


def _npz_hands(p: Path, data: dict[str, np.ndarray], keys: list[str], seqs: list[np.ndarray],
               hand_keys: set[str]) -> list[np.ndarray] | None:
    """The ``handsNNN`` arrays, one per ``seqNNN`` (all or none), checked; None when the file has none."""
    if not hand_keys:
        return None
    want = {"hands" + k[3:] for k in keys}
    if hand_keys != want:
        odd = sorted(hand_keys ^ want)
        raise InputError(f"{p}: hand arrays must come one per sequence (handsNNN beside each seqNNN); "
                         f"{', '.join(odd[:5])} {'has' if len(odd) == 1 else 'have'} no partner")
    out = []
    for k, s in zip(keys, seqs):
        hk = "hands" + k[3:]
        h = data[hk]
        if h.shape != (len(s), 2, 21, 3):
            raise InputError(f"{p}: {hk} has shape {h.shape}, expected ({len(s)} frames of {k}, 2 hands "
                             f"(left, right), 21 landmarks, 3)")
        if h.dtype.kind != "f":
            raise InputError(f"{p}: {hk} has dtype {h.dtype}, expected floats (metres; NaN: hand not seen)")
        h = h.astype(float)
        big = np.abs(h) > NPZ_MAX_HAND_COORD   # False for NaN
        if big.any():
            f, side, j, c = np.argwhere(big)[0]
            raise InputError(f"{p}: {hk} frame {f}, {('left', 'right')[side]} hand landmark {j}, {'xyz'[c]} = "
                             f"{h[f, side, j, c]:g}: not a hand world landmark (|value| <= {NPZ_MAX_HAND_COORD:g} "
                             f"m; NaN: hand not seen)")
        part = np.isnan(h).any(axis=(2, 3)) & ~np.isnan(h).all(axis=(2, 3))
        if part.any():
            f, side = np.argwhere(part)[0]
            raise InputError(f"{p}: {hk} frame {f}: the {('left', 'right')[side]} hand is partly NaN (a hand is "
                             f"seen whole or marked NaN whole)")
        out.append(h)
    return out


def write_skeleton_npz(path: str | os.PathLike[str], data: SkeletonSet) -> Path:
    """Write ``data`` as skeleton-npz (atomically); sequence keys become ``seq000``, ``seq001``, ..."""
    arrays: dict[str, np.ndarray] = {f"seq{i:03d}": np.asarray(s, dtype=np.float32)
                                     for i, s in enumerate(data.sequences)}
    arrays["joints"] = np.asarray(data.joints, dtype=str)
    if data.labels is not None:
        arrays["label"] = np.asarray(data.labels, dtype=str)
    if data.subjects is not None:
        arrays["subject"] = np.asarray(data.subjects, dtype=np.int64)
    if data.hands is not None:
        arrays.update({f"hands{i:03d}": np.asarray(h, dtype=np.float32) for i, h in enumerate(data.hands)})
    dest = Path(path)
    with atomic_path(dest, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
    return dest


def load_skeletons(path: str | os.PathLike[str], format: str) -> SkeletonSet:
    """Read skeletons in one of :data:`SKELETON_FORMATS`."""
    if format == "msr3d":
        return read_msr3d(path)
    if format == "utkinect":
        return read_utkinect(path)
    if format == "skeleton-npz":
        return read_skeleton_npz(path)
    raise InputError(f"unknown skeleton format {format!r}; use {', '.join(SKELETON_FORMATS)}")
