r"""The bank of Eq. (4): every synergy at every time shift, one flattened row each (Vinjamuri et al. 2010).

A shift of s samples delays the synergy by s (``S_i(t - s)``, Eq. 2); samples moved past either end are
dropped and the vacated ones are zero (no wrap-around, so a shifted synergy never starts before the movement).
The paper uses five shifts per synergy; the default here is ``paper_shifts(T)`` = round(T·(−0.2, −0.1, 0, 0.1,
0.2)), i.e. −20, −10, 0, 10, 20 samples for T = 100. Any set of integers in (−T, T) works, e.g.
``range(-20, 21)`` for a dense bank.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from handsyn.errors import InputError

__all__ = ["paper_shifts", "shift_profile", "build_bank"]

PAPER_SHIFT_FRACTIONS = (-0.2, -0.1, 0.0, 0.1, 0.2)


def paper_shifts(n_samples: int) -> tuple[int, ...]:
    """Five shifts, symmetric around 0, spaced by a tenth of the window (−20..20 by 10 for T = 100).

    Short windows (T < 15) round some of them together; duplicates are dropped (T = 5 gives −1, 0, 1).
    """
    return tuple(dict.fromkeys(int(round(f * n_samples)) for f in PAPER_SHIFT_FRACTIONS))


def shift_profile(profile: np.ndarray, shift: int) -> np.ndarray:
    """Delay a (n_joints, T) profile by ``shift`` samples (negative: advance), zero-filled."""
    P = np.asarray(profile, dtype=float)
    T = P.shape[-1]
    out = np.zeros_like(P)
    s = int(shift)
    if abs(s) >= T:
        return out
    if s >= 0:
        out[..., s:] = P[..., :T - s]
    else:
        out[..., :T + s] = P[..., -s:]
    return out


def build_bank(synergies: np.ndarray, shifts: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """Stack every synergy at every shift.

    Parameters
    ----------
    synergies : ndarray, shape (n_synergies, n_joints, T)
    shifts : sequence of int
        Distinct shifts in samples, each in (−T, T).

    Returns
    -------
    bank : ndarray, shape (n_synergies · n_shifts, n_joints, T)
        Synergy-major: row ``i * n_shifts + k`` is synergy i at ``shifts[k]``.
    index : ndarray of int, shape (n_bank, 2)
        (synergy, shift) of each row.
    """
    S = np.asarray(synergies, dtype=float)
    if S.ndim != 3 or S.shape[0] == 0:
        raise InputError(f"synergies: expected a non-empty (n_synergies, n_joints, T) array, got {S.shape}")
    T = S.shape[2]
    sh = [int(s) for s in shifts]
    if not sh:
        raise InputError("shifts: at least one shift is needed (0 for no time shift)")
    if len(set(sh)) != len(sh):
        raise InputError(f"shifts: contains duplicates: {sh}")
    bad = [s for s in sh if abs(s) >= T]
    if bad:
        raise InputError(f"shifts: {bad} move the synergy entirely out of the {T}-sample window")
    bank = np.stack([shift_profile(S[i], s) for i in range(S.shape[0]) for s in sh])
    index = np.array([(i, s) for i in range(S.shape[0]) for s in sh], dtype=int)
    return bank, index
