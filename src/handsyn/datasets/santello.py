"""Reader of Santello et al. (1998) postural synergies as shipped with SynGrasp (``../shared/data/santello_synergies``).

``S_matrix.mat`` holds S (20 x 15): columns are synergies over the 20 joints of SynGrasp's paradigmatic hand;
``qm.mat`` holds the mean posture (1 x 20, radians). Joint order (SynGrasp ``SGparadigmatic``; each finger lists
abduction first, then its three flexions; the middle finger's abduction is the reference and is zero in every
synergy): thumb 4 joints, then index, middle, ring, little with (ABD, MCP, PIP, DIP).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handsyn.errors import InputError

__all__ = ["SANTELLO_JOINTS", "SantelloSynergies", "load_santello_synergies"]

SANTELLO_JOINTS: tuple[str, ...] = (
    "T_1", "T_2", "T_3", "T_4",
    "I_ABD", "I_MCP", "I_PIP", "I_DIP", "M_ABD", "M_MCP", "M_PIP", "M_DIP",
    "R_ABD", "R_MCP", "R_PIP", "R_DIP", "L_ABD", "L_MCP", "L_PIP", "L_DIP")
"""Names of the 20 rows; the thumb's four (``T_1``..``T_4``) follow SynGrasp's own thumb parameterisation
(rotations about the CMC, then MCP and IP) which does not map one-to-one onto CyberGlove sensors."""


@dataclass(frozen=True)
class SantelloSynergies:
    """Santello's synergy basis.

    Attributes
    ----------
    synergies : ndarray, shape (15, 20)
        One synergy per row, over :data:`SANTELLO_JOINTS`.
    mean_posture : ndarray, shape (20,)
        Radians.
    """

    synergies: np.ndarray
    mean_posture: np.ndarray
    joints: tuple[str, ...] = SANTELLO_JOINTS


def load_santello_synergies(folder: str | os.PathLike[str]) -> SantelloSynergies:
    """Read ``S_matrix.mat`` and ``qm.mat`` from ``folder``.

    Raises
    ------
    InputError
        A file is missing or S / qm has an unexpected shape.
    """
    from scipy.io import loadmat

    d = Path(folder)
    files = {"S": d / "S_matrix.mat", "qm": d / "qm.mat"}
    for key, f in files.items():
        if not f.is_file():
            raise InputError(f"{f}: Santello synergy file not found")
    try:
        S = np.asarray(loadmat(files["S"])["S"], dtype=float)
        qm = np.asarray(loadmat(files["qm"])["qm"], dtype=float).ravel()
    except (KeyError, ValueError, OSError) as exc:
        raise InputError(f"{d}: cannot read Santello synergies ({exc})") from None
    if S.ndim != 2 or S.shape[0] != len(SANTELLO_JOINTS):
        raise InputError(f"{files['S']}: S has shape {S.shape}, expected ({len(SANTELLO_JOINTS)}, n_synergies)")
    if qm.shape != (len(SANTELLO_JOINTS),):
        raise InputError(f"{files['qm']}: qm has {qm.size} values, expected {len(SANTELLO_JOINTS)}")
    return SantelloSynergies(synergies=S.T.copy(), mean_posture=qm)
