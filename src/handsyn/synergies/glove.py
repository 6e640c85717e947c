"""Postural synergies of real glove data: the West & Hogan check and a comparison with Santello's synergies."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from handsyn.datasets.cyberglove import CyberGloveGrasps
from handsyn.datasets.santello import SantelloSynergies
from handsyn.synergies.extraction import PosturalSynergies, n_for_variance

__all__ = ["GloveSubjectCheck", "check_cyberglove_subjects", "MATCHED_JOINTS", "compare_with_santello"]

MATCHED_JOINTS: tuple[tuple[str, str], ...] = tuple(
    (f"{f}_{j}", f"{f}_{j}") for f in ("I", "M", "R", "L") for j in ("MCP", "PIP", "DIP"))
"""(CyberGlove DoF, Santello joint) pairs compared: the 12 finger flexions (MCP, PIP, DIP of index..little).
Thumb joints are left out (SynGrasp's thumb rotations are not the glove's T_Rot/T_ABD sensors), and so are the
abductions (Santello's middle-finger abduction is the reference, the glove's ABD sensors measure spread between
neighbours) and the wrist/palm arch (not in Santello's set)."""


@dataclass
class GloveSubjectCheck:
    """Our postural PCA of one subject against the authors' published values."""

    subject: int
    vaf: np.ndarray
    vaf_max_abs_diff: float
    direction_abs_cos: np.ndarray  # first three
    n_for_80: int
    n_for_98: int
    components: np.ndarray = field(repr=False)


def check_cyberglove_subjects(data: CyberGloveGrasps, n_compare: int = 3) -> list[GloveSubjectCheck]:
    """Per subject: PCA of the mean-centred angles vs the authors' ``VAF_by_subject`` and ``V_by_subject``."""
    out = []
    for s in range(data.angles.shape[0]):
        pca = PosturalSynergies(n_synergies=data.angles.shape[2], joint_names=data.dof).fit(data.angles[s])
        vaf = pca.explained_variance_ratio_
        cos = np.abs(np.einsum("ij,ij->i", pca.components_[:n_compare], data.synergies[s, :n_compare])
                     / (np.linalg.norm(pca.components_[:n_compare], axis=1)
                        * np.linalg.norm(data.synergies[s, :n_compare], axis=1)))
        out.append(GloveSubjectCheck(subject=int(data.subjects[s]), vaf=vaf,
                                     vaf_max_abs_diff=float(np.max(np.abs(vaf - data.vaf[s]))),
                                     direction_abs_cos=cos, n_for_80=n_for_variance(vaf, 0.80),
                                     n_for_98=n_for_variance(vaf, 0.98), components=pca.components_))
    return out


def compare_with_santello(components: np.ndarray, dof: tuple[str, ...], santello: SantelloSynergies,
                          n_compare: int = 2) -> np.ndarray:
    """|cos| between our first synergies and Santello's, on :data:`MATCHED_JOINTS` only (each renormalised).

    Parameters
    ----------
    components : ndarray, shape (k, len(dof))
        Our synergies (rows) over the glove's DoF.
    dof : tuple of str
    santello : SantelloSynergies
    n_compare : int

    Returns
    -------
    ndarray, shape (n_compare, n_compare)
        Entry (i, j): |cos| between our synergy i and Santello's synergy j on the matched joints.
    """
    ours_idx = [dof.index(a) for a, _ in MATCHED_JOINTS]
    theirs_idx = [santello.joints.index(b) for _, b in MATCHED_JOINTS]
    A = components[:n_compare][:, ours_idx]
    B = santello.synergies[:n_compare][:, theirs_idx]
    A = A / np.linalg.norm(A, axis=1, keepdims=True)
    B = B / np.linalg.norm(B, axis=1, keepdims=True)
    return np.abs(A @ B.T)
