"""Read a demonstration for the synergy commands: a profile file, a landmark table, a photo or a video → a profile."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from handsyn.atomic import atomic_path
from handsyn.capture import detect_landmarks
from handsyn.capture.frames import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS
from handsyn.datasets import landmarks_array, validate_landmark_table, world_landmarks_array
from handsyn.datasets.public import read_npz
from handsyn.errors import InputError
from handsyn.hand.angles import PAPER_JOINTS, paper_joint_angles, to_pixels
from handsyn.synergies.profiles import (
    angles_to_velocity_profile,
    end_posture_from_landmarks,
    posture_to_velocity_profile,
    smooth_angles,
)

__all__ = ["TABLE_SUFFIXES", "read_profile_file", "write_profile_csv", "demonstration_profile",
           "table_landmarks", "write_angles_csv", "VELOCITY_SUFFIX", "ANGLE_SUFFIX"]

VELOCITY_SUFFIX = "_deg_per_sample"
"""Column suffix of a velocity-profile CSV (degrees per sample of normalised time)."""
ANGLE_SUFFIX = "_deg"
"""Column suffix of a joint-angle CSV (degrees)."""

END_FRACTION = 0.25
"""Posture mode: the end posture is the per-joint median over this last fraction of the frames with a hand."""
TABLE_SUFFIXES = (".csv", ".parquet", ".pq")


def read_profile_file(path: str | os.PathLike[str]) -> np.ndarray:
    """Read a profile written by :func:`write_profile_csv` (CSV: one column per joint, one row per sample) or an
    ``.npz`` with ``profile`` (n_joints, T). Returns (n_joints, T)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: profile file not found")
    if p.suffix.lower() == ".npz":
        z = read_npz(p)
        if "profile" not in z:
            raise InputError(f"{p}: no 'profile' array (has: {', '.join(z) or 'nothing'})")
        try:
            return np.asarray(z["profile"], dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{p}: the 'profile' array is not numeric ({exc})") from None
    df = _read_table(p)
    for suffix in ("", VELOCITY_SUFFIX):
        cols = [j + suffix for j in PAPER_JOINTS]
        if all(c in df.columns for c in cols):
            return df[cols].to_numpy(dtype=float).T
    if all(j + ANGLE_SUFFIX in df.columns for j in PAPER_JOINTS):
        raise InputError(f"{p}: holds joint angles (columns <joint>{ANGLE_SUFFIX}), not a velocity profile; write "
                         "the reconstruction with --write velocity, or give the landmark table with --mode movement")
    missing = [j for j in PAPER_JOINTS if j not in df.columns and j + VELOCITY_SUFFIX not in df.columns]
    raise InputError(f"{p}: a profile CSV needs columns {', '.join(PAPER_JOINTS)} (optionally ending in "
                     f"{VELOCITY_SUFFIX}); missing {', '.join(missing)}")


def write_profile_csv(profile: np.ndarray, path: str | os.PathLike[str]) -> Path:
    """Write a (11, T) velocity profile as CSV, atomically: one row per sample, columns ``<joint>_deg_per_sample``."""
    return _write_joint_csv(profile, path, VELOCITY_SUFFIX)


def write_angles_csv(angles_deg: np.ndarray, path: str | os.PathLike[str]) -> Path:
    """Write a (11, T + 1) joint-angle trajectory as CSV, atomically: one row per sample, columns ``<joint>_deg``."""
    return _write_joint_csv(angles_deg, path, ANGLE_SUFFIX)


def _write_joint_csv(values: np.ndarray, path: str | os.PathLike[str], suffix: str) -> Path:
    df = pd.DataFrame(np.asarray(values).T, columns=[j + suffix for j in PAPER_JOINTS])
    df.index.name = "sample"
    with atomic_path(path) as tmp:
        df.to_csv(tmp, float_format="%.17g")
    return Path(path)


def _read_table(p: Path) -> pd.DataFrame:
    try:
        return pd.read_parquet(p) if p.suffix.lower() in (".parquet", ".pq") else pd.read_csv(p)
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise InputError(f"{p}: cannot read table ({exc})") from None


def table_landmarks(df: pd.DataFrame, name: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Isotropic landmarks (n, 21, d) of a landmark table and its timestamps (ms) if present.

    World landmarks (metres) are used when present; otherwise image landmarks scaled by ``image_width`` /
    ``image_height`` (angles in normalised image units would be skewed by the aspect ratio).
    """
    validate_landmark_table(df, name=name, allow_nan=True)
    if "wx0" in df.columns and df["wx0"].notna().any():
        lm = world_landmarks_array(df, name=name)
    else:
        lm = landmarks_array(df, name=name)
        if "image_width" in df.columns and "image_height" in df.columns:
            lm = to_pixels(lm, df["image_width"].to_numpy(float), df["image_height"].to_numpy(float))
    ts = df["timestamp_ms"].to_numpy(float) if "timestamp_ms" in df.columns else None
    if ts is not None and not np.isfinite(ts).all():
        ts = None
    return lm, ts


def demonstration_profile(path: str | os.PathLike[str], n_samples: int, mode: str = "posture",
                          hand: int = 0, smooth_frames: int | None = None, *, return_start: bool = False
                          ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Profile (11, T) of one demonstration (and, with ``return_start``, its start posture (11,), degrees).

    Parameters
    ----------
    path : path-like
        A profile file (CSV with the 11 joint columns, or .npz), a landmark table (.csv/.parquet with x0..), a
        photo (posture mode only) or a video (photos and videos run through MediaPipe, one hand).
    n_samples : int
        T of the model.
    mode : {"posture", "movement"}
        "posture": the held end posture (per-joint median over the last :data:`END_FRACTION` of the frames with
        a hand; a photo is its one frame) → Gaussian profile from the open palm (the paper's way, one
        demonstration of a static gesture). "movement": the recorded joint-angle trajectory, first
        frame to last, → time-normalised velocities.
    hand : int
        Which hand of the table (``hand`` column) when there are several.
    smooth_frames : int, optional
        "movement" only: Savitzky–Golay window (odd, frames) applied to the joint angles first.
    return_start : bool
        Also return the posture the profile starts from: the (smoothed) first frame's angles in movement mode,
        the open palm (zeros) for postures and profile files. ``start + cumsum(profile)`` is the angle trajectory.
    """
    profile, start = _demonstration(path, n_samples, mode, hand, smooth_frames)
    return (profile, start) if return_start else profile


def _demonstration(path: str | os.PathLike[str], n_samples: int, mode: str, hand: int,
                   smooth_frames: int | None) -> tuple[np.ndarray, np.ndarray]:
    open_palm = np.zeros(len(PAPER_JOINTS))
    if mode not in ("posture", "movement"):
        raise InputError(f"mode: must be 'posture' or 'movement', got {mode!r}")
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: file not found")
    suffix = p.suffix.lower()

    if suffix in IMAGE_EXTENSIONS and mode == "movement":
        raise InputError(f"{p}: a photo holds one posture, not a movement; use --mode posture or give a video")
    if suffix in VIDEO_EXTENSIONS or suffix in IMAGE_EXTENSIONS:
        df, _ = detect_landmarks(p, num_hands=1, require_hand=True)
    elif suffix == ".npz":
        return read_profile_file(p), open_palm
    elif suffix in TABLE_SUFFIXES:
        df = _read_table(p)
        if "x0" not in df.columns and any(all(j + s in df.columns for j in PAPER_JOINTS)
                                          for s in ("", VELOCITY_SUFFIX, ANGLE_SUFFIX)):  # a profile CSV
            return read_profile_file(p), open_palm
    else:
        raise InputError(f"{p}: unknown input type {suffix or '(no extension)'!r}: give a landmark table "
                         f"(.csv/.parquet), a profile (.csv/.npz), a photo ({', '.join(sorted(IMAGE_EXTENSIONS))}) "
                         f"or a video ({', '.join(sorted(VIDEO_EXTENSIONS))})")
    if "hand" in df.columns:
        present = sorted(int(h) for h in pd.unique(df["hand"].dropna()))
        df = df[df["hand"] == hand]
        if len(df) == 0:
            raise InputError(f"{p}: no rows for hand {hand} (hands in the table: "
                             f"{', '.join(map(str, present)) or 'none'})")
    elif hand != 0:
        raise InputError(f"{p}: has no 'hand' column (one hand per row), so --hand {hand} cannot be chosen")
    if len(df) == 0:
        raise InputError(f"{p}: table has no rows")
    lm, ts = table_landmarks(df.reset_index(drop=True), str(p))
    ok = np.isfinite(lm).all(axis=(1, 2))
    if not ok.any():
        raise InputError(f"{p}: no frame has a complete hand")
    if mode == "posture":
        # a demonstration usually starts from an open hand: the end posture is the held last part (the final
        # quarter of the frames with a hand), not the median of the whole clip, which would blend in the approach
        held = lm[ok][-max(1, int(np.ceil(END_FRACTION * ok.sum()))):]
        return posture_to_velocity_profile(end_posture_from_landmarks(held), n_samples), open_palm
    if ok.sum() < 2:
        raise InputError(f"{p}: a movement needs at least 2 frames with a hand, got {int(ok.sum())}")
    angles = paper_joint_angles(lm[ok])
    if smooth_frames is not None:
        angles = smooth_angles(angles, smooth_frames)
    return angles_to_velocity_profile(angles, n_samples, None if ts is None else ts[ok]), angles[0]
