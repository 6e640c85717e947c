"""Reader of the West & Hogan CyberGlove reach-to-grasp data (``../shared/data/cyberglove_grasps``).

``reach_to_grasp.npz`` holds, per subject, preprocessed joint angles ``X_by_subject`` (samples, 23, subjects; radians),
the authors' synergies ``V_by_subject`` (23, 23, subjects; columns are directions) and their variance accounted for
``VAF_by_subject`` (23, subjects), from an SVD of each subject's mean-centred X.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handsyn.datasets.public import read_npz
from handsyn.errors import InputError

__all__ = ["CYBERGLOVE_DOF", "CyberGloveGrasps", "load_cyberglove_grasps"]

CYBERGLOVE_DOF: tuple[str, ...] = (
    "T_Rot", "T_MCP", "T_IP", "T_ABD", "I_MCP", "I_PIP", "I_DIP", "I_ABD", "M_MCP", "M_PIP", "M_DIP", "M_ABD",
    "R_MCP", "R_PIP", "R_DIP", "R_ABD", "L_MCP", "L_PIP", "L_DIP", "L_ABD", "PA", "W_Pitch", "W_Yaw")
"""The 23 CyberGlove degrees of freedom, in the data's order."""


@dataclass(frozen=True)
class CyberGloveGrasps:
    """The reach-to-grasp data set.

    Attributes
    ----------
    angles : ndarray, shape (n_subjects, n_samples, 23)
        Joint angles, radians.
    synergies : ndarray, shape (n_subjects, 23, 23)
        The authors' synergies, one per *row* (transposed from the file's columns).
    vaf : ndarray, shape (n_subjects, 23)
        Their variance accounted for (fractions summing to 1).
    subjects : ndarray of int, shape (n_subjects,)
    dof : tuple of str
    objects : tuple of str
    """

    angles: np.ndarray
    synergies: np.ndarray
    vaf: np.ndarray
    subjects: np.ndarray
    dof: tuple[str, ...]
    objects: tuple[str, ...]


def load_cyberglove_grasps(path: str | os.PathLike[str]) -> CyberGloveGrasps:
    """Read ``reach_to_grasp.npz`` (or the folder holding it).

    Raises
    ------
    InputError
        Missing file, missing array or inconsistent shapes (naming which).
    """
    p = Path(path)
    if p.is_dir():
        p = p / "reach_to_grasp.npz"
    if not p.is_file():
        raise InputError(f"{p}: CyberGlove data file not found")
    npz = read_npz(p)
    missing = {"X_by_subject", "V_by_subject", "VAF_by_subject", "subjects"} - set(npz)
    if missing:
        raise InputError(f"{p}: missing arrays {', '.join(sorted(missing))}")
    X, V, vaf, subj = (npz[k] for k in ("X_by_subject", "V_by_subject", "VAF_by_subject", "subjects"))
    dof = tuple(str(d) for d in npz["dof"]) if "dof" in npz else CYBERGLOVE_DOF
    objects = tuple(str(o) for o in npz["objects"]) if "objects" in npz else ()
    n_dof = len(dof)
    if X.ndim != 3 or X.shape[1] != n_dof:
        raise InputError(f"{p}: X_by_subject has shape {X.shape}, expected (samples, {n_dof}, subjects)")
    ns = X.shape[2]
    if V.shape != (n_dof, n_dof, ns) or vaf.shape != (n_dof, ns) or subj.shape != (ns,):
        raise InputError(f"{p}: V_by_subject {V.shape}, VAF_by_subject {vaf.shape} and subjects {subj.shape} do not "
                         f"match {ns} subjects x {n_dof} DoF")
    return CyberGloveGrasps(angles=np.transpose(X, (2, 0, 1)).astype(float),
                            synergies=np.transpose(V, (2, 1, 0)).astype(float),
                            vaf=vaf.T.astype(float), subjects=subj.astype(int), dof=dof, objects=objects)
