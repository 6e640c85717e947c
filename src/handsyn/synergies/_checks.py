"""Input checks shared by the synergy modules: shapes, finiteness, joint counts (raise :class:`InputError`)."""
from __future__ import annotations

import numpy as np

from handsyn.errors import InputError

__all__ = ["as_profile", "as_profiles", "as_vector"]


def as_vector(x: object, length: int | None, name: str) -> np.ndarray:
    """``x`` as a finite float vector of ``length`` entries (any length if None)."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1 or (length is not None and arr.shape[0] != length):
        want = f"({length},)" if length is not None else "(n,)"
        raise InputError(f"{name}: expected shape {want}, got {arr.shape}")
    if arr.size == 0:
        raise InputError(f"{name}: is empty")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise InputError(f"{name}: holds NaN or infinite values at index {np.flatnonzero(bad)[:5].tolist()}")
    return arr


def as_profile(x: object, n_joints: int | None, name: str = "profile", n_samples: int | None = None) -> np.ndarray:
    """``x`` as a finite (n_joints, T) float array with T >= 1 (and T == n_samples when given)."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 2:
        raise InputError(f"{name}: expected a (joints, samples) array, got shape {arr.shape}")
    if n_joints is not None and arr.shape[0] != n_joints:
        raise InputError(f"{name}: has {arr.shape[0]} joints, expected {n_joints} (shape {arr.shape})")
    if arr.shape[1] == 0:
        raise InputError(f"{name}: is zero-length (shape {arr.shape}); a profile needs at least one sample")
    if n_samples is not None and arr.shape[1] != n_samples:
        raise InputError(f"{name}: has {arr.shape[1]} samples, the model was fitted on {n_samples}; "
                         "resample it to the same length")
    _check_finite(arr, name)
    return arr


def as_profiles(x: object, n_joints: int | None, name: str = "profiles", n_samples: int | None = None
                ) -> np.ndarray:
    """``x`` as a finite (n_profiles, n_joints, T) float array with n_profiles >= 1 and T >= 1."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 3:
        raise InputError(f"{name}: expected a (profiles, joints, samples) array, got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise InputError(f"{name}: the training set is empty (shape {arr.shape})")
    if n_joints is not None and arr.shape[1] != n_joints:
        raise InputError(f"{name}: has {arr.shape[1]} joints, expected {n_joints} (shape {arr.shape})")
    if arr.shape[2] == 0:
        raise InputError(f"{name}: profiles are zero-length (shape {arr.shape})")
    if n_samples is not None and arr.shape[2] != n_samples:
        raise InputError(f"{name}: has {arr.shape[2]} samples per profile, expected {n_samples}")
    _check_finite(arr, name)
    return arr


def _check_finite(arr: np.ndarray, name: str) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        where = np.argwhere(bad)[0].tolist()
        raise InputError(f"{name}: holds {int(bad.sum())} NaN or infinite values (first at index {where})")
