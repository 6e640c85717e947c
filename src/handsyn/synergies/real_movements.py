"""Synergies learned from real recordings, scored on held-out real movements (Olikkal et al., paper 000).

A recording (camera landmarks or glove angles, in the 11 paper joints) is resampled to a common frame rate,
smoothed and cut into windows (:func:`handsyn.synergies.movements.movement_windows`), each a time-normalised
velocity profile; windows in which the hand hardly moves (no velocity to reconstruct) are dropped. A library is
learned from the windows of some recordings and scored by the mean reconstruction accuracy (1 - Eq. 5) of the
windows of *other* recordings (whole recordings or subjects held out, never random frames), beside the synthetic
28-gesture library.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from handsyn.errors import InputError
from handsyn.synergies.bank import paper_shifts
from handsyn.synergies.movements import movement_windows
from handsyn.synergies.reconstruct import SparseSynergyReconstructor, default_reconstructor, reconstruction_accuracy

__all__ = ["resample_angles", "recording_profiles", "library_accuracy", "compare_libraries", "time_blocks",
           "MIN_WINDOW_MOTION_DEG"]

MIN_WINDOW_MOTION_DEG = 5.0
"""A window whose joints move less than this in all (sum of |velocity| over joints and samples, deg) is a hold."""


def resample_angles(angles_deg: np.ndarray, times_s: np.ndarray, fps: float = 30.0) -> np.ndarray:
    """Angles (n, J) at times (n,) s, linearly resampled to ``fps`` frames per second."""
    a = np.asarray(angles_deg, dtype=float)
    t = np.asarray(times_s, dtype=float).ravel()
    if a.ndim != 2 or t.shape != (a.shape[0],) or not np.all(np.isfinite(t)):
        raise InputError(f"resample_angles: need (n, J) angles and n finite times, got {a.shape}, {t.shape}")
    keep = np.concatenate([[True], np.diff(t) > 0])          # a repeated time stamp (the glove's) is one sample
    a, t = a[keep], t[keep]
    if a.shape[0] < 2 or np.any(np.diff(t) <= 0):
        raise InputError("resample_angles: the times must increase (at least two distinct frames)")
    tt = np.arange(t[0], t[-1], 1.0 / fps)
    return np.stack([np.interp(tt, t, a[:, j]) for j in range(a.shape[1])], axis=1)


def recording_profiles(angles_deg: np.ndarray, window_frames: int = 20, smooth_frames: int | None = 11,
                       n_samples: int = 100, min_motion_deg: float = MIN_WINDOW_MOTION_DEG) -> np.ndarray:
    """Moving windows (n, J, T) of one recording at 30 fps, holds dropped (:data:`MIN_WINDOW_MOTION_DEG`)."""
    P = movement_windows(angles_deg, window_frames, n_samples=n_samples, smooth_frames=smooth_frames)
    return P[np.abs(P).sum(axis=(1, 2)) > min_motion_deg]


def library_accuracy(model: SparseSynergyReconstructor, profiles: np.ndarray) -> np.ndarray:
    """Reconstruction accuracy (1 - Eq. 5) of each profile (n,) with a fitted library."""
    return np.array([reconstruction_accuracy(p, model.decode(model.encode(p))) for p in profiles])


def compare_libraries(recordings: Mapping[str, np.ndarray], groups: Mapping[str, str] | None = None,
                      n_synergies: int = 6, shifts: Sequence[int] | None = None,
                      l1_penalty: float = 0.01) -> dict[str, dict[str, float]]:
    """Held-out reconstruction of each recording: a library learned from the other recordings vs the synthetic one.

    Parameters
    ----------
    recordings : mapping name -> profiles (n, 11, T)
    groups : mapping name -> group, optional
        A recording's kind (e.g. ``"camera"``, ``"glove"``): besides the library of all other recordings, one of
        the other recordings of the same kind is scored too.
    n_synergies, shifts, l1_penalty
        The learned library's (default shifts: the paper's five).

    Returns
    -------
    dict name -> {"n_windows", "learned", "learned_same_kind" (with groups), "synthetic"}: mean accuracies.
    """
    if len(recordings) < 2:
        raise InputError("compare_libraries needs at least two recordings (one to learn from, one to score)")
    T = next(iter(recordings.values())).shape[2]
    sh = list(paper_shifts(T)) if shifts is None else list(shifts)
    synthetic = default_reconstructor(n_samples=T)
    out: dict[str, dict[str, float]] = {}
    for name, P in recordings.items():
        if P.shape[0] == 0:
            continue
        others = [k for k in recordings if k != name and recordings[k].shape[0]]
        row = {"n_windows": float(P.shape[0])}
        fit = SparseSynergyReconstructor(n_synergies=n_synergies, shifts=sh, l1_penalty=l1_penalty)
        row["learned"] = float(library_accuracy(fit.fit(np.concatenate([recordings[k] for k in others])), P).mean())
        if groups is not None:
            same = [k for k in others if groups[k] == groups[name]]
            if same and sum(recordings[k].shape[0] for k in same) > n_synergies:
                fit = SparseSynergyReconstructor(n_synergies=n_synergies, shifts=sh, l1_penalty=l1_penalty)
                row["learned_same_kind"] = float(library_accuracy(
                    fit.fit(np.concatenate([recordings[k] for k in same])), P).mean())
        row["synthetic"] = float(library_accuracy(synthetic, P).mean())
        out[name] = row
    return out


def time_blocks(recordings: Mapping[str, np.ndarray], n_blocks: int) -> dict[str, np.ndarray]:
    """Each recording's windows (in time order) cut into ``n_blocks`` consecutive blocks, ``"<name> [i/n]"``: held
    out one block at a time, the others of the same recording stay in training (never random windows)."""
    if n_blocks < 1:
        raise InputError(f"n_blocks must be a positive integer, got {n_blocks}")
    out = {}
    for name, P in recordings.items():
        for i, idx in enumerate(np.array_split(np.arange(P.shape[0]), n_blocks)):
            out[f"{name} [{i + 1}/{n_blocks}]"] = P[idx]
    return out
