"""Time-varying synergies of recorded movements: windows of a joint-angle recording, and what time shifts buy.

The synthetic gestures of Olikkal et al. share one Gaussian timing, so their synergies never need shifting.
Real movements do not: :func:`movement_windows` cuts a recording (e.g. MediaPipe on a video) into equal windows,
each turned into a time-normalised profile, and :func:`shift_benefit` measures the leave-one-window-out
reconstruction accuracy (1 − Eq. 5) for several shift sets, so the value of the bank's time shifts on real data
is a number rather than an assumption.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from handsyn.errors import InputError
from handsyn.synergies.profiles import DEFAULT_N_SAMPLES, angles_to_velocity_profile, smooth_angles
from handsyn.synergies.reconstruct import SparseSynergyReconstructor

__all__ = ["movement_windows", "shift_benefit"]


def movement_windows(angles_deg: np.ndarray, window_frames: int, step_frames: int | None = None,
                     n_samples: int = DEFAULT_N_SAMPLES, smooth_frames: int | None = None) -> np.ndarray:
    """Profiles of consecutive windows of a joint-angle recording.

    Parameters
    ----------
    angles_deg : ndarray, shape (n_frames, n_joints)
        Degrees, equally spaced frames, no NaN.
    window_frames : int
        Frames per window (each profile spans window_frames + 1 frames, end to end).
    step_frames : int, optional
        Start-to-start distance (default: ``window_frames``, non-overlapping).
    n_samples : int
        T.
    smooth_frames : int, optional
        Savitzky–Golay window applied to the whole recording first (see
        :func:`~handsyn.synergies.profiles.angles_to_velocity_profile`).

    Returns
    -------
    ndarray, shape (n_windows, n_joints, T)
    """
    ang = np.asarray(angles_deg, dtype=float)
    if ang.ndim != 2 or ang.shape[0] < 2:
        raise InputError(f"angles_deg: expected (n_frames >= 2, n_joints), got shape {ang.shape}")
    if window_frames < 1:
        raise InputError(f"window_frames: must be >= 1, got {window_frames}")
    step = window_frames if step_frames is None else int(step_frames)
    if step < 1:
        raise InputError(f"step_frames: must be >= 1, got {step_frames}")
    if smooth_frames is not None:
        ang = smooth_angles(ang, smooth_frames)
    if not np.isfinite(ang).all():
        raise InputError("angles_deg: holds NaN; drop frames without a hand first")
    starts = range(0, ang.shape[0] - window_frames, step)
    if len(starts) == 0:
        raise InputError(f"angles_deg: {ang.shape[0]} frames are fewer than one window of {window_frames + 1}")
    return np.stack([angles_to_velocity_profile(ang[s:s + window_frames + 1], n_samples) for s in starts])


def shift_benefit(profiles: np.ndarray, shift_sets: dict[str, Sequence[int]], n_synergies: int = 6,
                  l1_penalty: float = 0.01) -> dict[str, dict[str, float]]:
    """Leave-one-out accuracy of each window reconstructed from synergies of the others, per shift set.

    Parameters
    ----------
    profiles : ndarray, shape (n, n_joints, T)
        n >= n_synergies + 1 windows.
    shift_sets : dict of str to sequence of int
        E.g. ``{"none": [0], "paper": paper_shifts(T), "dense": range(-20, 21)}``.
    n_synergies : int
    l1_penalty : float
        Relative Eq. (4) regularisation.

    Returns
    -------
    dict
        Per shift set: ``mean_accuracy``, ``median_accuracy``, ``mean_nonzero`` (coefficients used).
    """
    P = np.asarray(profiles, dtype=float)
    if P.ndim != 3 or P.shape[0] <= n_synergies:
        raise InputError(f"profiles: need more than {n_synergies} windows, got shape {P.shape}")
    out = {}
    for name, shifts in shift_sets.items():
        acc, nnz = [], []
        for i in range(P.shape[0]):
            m = SparseSynergyReconstructor(n_synergies=n_synergies, shifts=list(shifts), l1_penalty=l1_penalty,
                                           n_joints=P.shape[1]).fit(np.delete(P, i, axis=0))
            code = m.encode(P[i])
            rec = m.decode(code)
            acc.append(1.0 - float(np.sum((P[i] - rec) ** 2) / np.sum(P[i] ** 2)))
            nnz.append(np.count_nonzero(code))
        out[name] = {"mean_accuracy": float(np.mean(acc)), "median_accuracy": float(np.median(acc)),
                     "mean_nonzero": float(np.mean(nnz)), "n_shifts": len(list(shifts))}
    return out
