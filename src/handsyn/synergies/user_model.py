r"""A new user's synergies as a model file, their robot synergies (Eq. 8), and the Figs. 8–9 comparison (paper 003).

:class:`UserSynergyModel` is what ``handsyn synergies adapt`` writes and ``handsyn run --synergies USER_FILE
--mapping synergy`` reads: the user's offset and ``k`` synergies in the live hand's 11 paper joints (degrees), the
method that gave them, and the user's own (DTW-aligned) postures that pair with robot postures for Eq. 8.

Eq. 8 (the robot synergies) takes the human coefficients of paired postures as the robot's:
``[r0  B_r] = Q_r [1; C]^+`` — the pseudo-inverse of the coefficients ``C`` (k, n) of the paired human postures,
with a row of ones so that ``r0`` is the robot posture of the human offset (the offset-free Tucker synergies of
Eq. 5 get their robot reference posture there). A live posture ``q`` then drives the robot to
``r0 + B_r c(q)`` with ``c(q) = B^+ (q - offset)`` (Eq. 6).

The gallery's motions and a user's own recordings are put sample for sample by DTW (:mod:`handsyn.synergies.dtw`):
each of the user's recordings of a motion is aligned to the gallery's template of it (the mean over the gallery
subjects), which gives the Tucker model its sample index.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from handsyn.errors import InputError
from handsyn.evaluation import every_nth_splits
from handsyn.hand.angles import PAPER_JOINTS
from handsyn.persist.declared import Array, Param, Schema, Value, json_object, load_declared, names, number, \
    save_declared, text
from handsyn.synergies.dtw import align_to_template
from handsyn.synergies.new_user import METHODS, NewUserSynergies, UserSynergies, _top

__all__ = ["UserSynergyModel", "USER_MODEL_KIND", "robot_synergies", "motion_blocks", "align_user_recordings",
           "robot_posture_errors", "GLOVE_TO_PAPER", "glove_to_paper"]

USER_MODEL_KIND = "user-synergies"

GLOVE_TO_PAPER: dict[str, str] = {
    "thumb_mcp": "T_MCP", "thumb_ip": "T_IP", "index_mcp": "I_MCP", "index_pip": "I_PIP",
    "middle_mcp": "M_MCP", "middle_pip": "M_PIP", "ring_mcp": "R_MCP", "ring_pip": "R_PIP",
    "pinky_mcp": "L_MCP", "pinky_pip": "L_PIP",
}
"""Paper joint <- CyberGlove DoF. The glove reads flexion as negative radians, the camera's angles are positive
degrees from straight, so a paper angle is ``-degrees(glove)``. ``wrist_cmc`` (the hand's pitch in the camera image)
has no glove sensor: it is 0, so synergies learned from the glove carry no hand orientation."""


def glove_to_paper(angles: np.ndarray, dof: Sequence[str]) -> np.ndarray:
    """CyberGlove angles (..., n_dof) in radians, DoF named by ``dof`` -> the 11 paper joints (..., 11) in degrees
    (:data:`GLOVE_TO_PAPER`)."""
    a = np.asarray(angles, dtype=float)
    dof = [str(d) for d in dof]
    if a.shape[-1] != len(dof):
        raise InputError(f"glove angles have {a.shape[-1]} values per sample, the DoF list names {len(dof)}")
    missing = sorted(set(GLOVE_TO_PAPER.values()) - set(dof))
    if missing:
        raise InputError(f"the glove data lacks DoF {', '.join(missing)} (the paper joints read "
                         f"{', '.join(GLOVE_TO_PAPER.values())})")
    out = np.zeros(a.shape[:-1] + (len(PAPER_JOINTS),))
    for i, j in enumerate(PAPER_JOINTS):
        if j in GLOVE_TO_PAPER:
            out[..., i] = -np.degrees(a[..., dof.index(GLOVE_TO_PAPER[j])])
    return out


class UserSynergyModel:
    """One person's postural synergies, ready to drive a robot.

    Parameters
    ----------
    method : {"tucker", "pca", "rpca", "user-pca", "auto"}
        How they were obtained (:class:`~handsyn.synergies.new_user.NewUserSynergies`).
    n_synergies : int
        ``k``.

    Attributes
    ----------
    joints_ : tuple of str
        Joint names (the 11 paper joints for a file that drives the live loop).
    unit_ : str
        ``"deg"``.
    offset_ : ndarray (n_joints,)
    basis_ : ndarray (n_joints, k)
        The synergies (columns).
    pair_postures_ : ndarray (n_pairs, n_joints)
        The user's postures paired with robot postures for Eq. 8 (the adaptation samples).
    info_ : dict
        Where they came from (gallery, subjects, motions, DTW), free-form JSON.
    """

    def __init__(self, method: str = "auto", n_synergies: int = 2) -> None:
        self.method = method
        self.n_synergies = n_synergies

    @classmethod
    def from_synergies(cls, synergies: UserSynergies, method: str, joints: Sequence[str],
                       pair_postures: np.ndarray, info: Mapping[str, Any] | None = None) -> UserSynergyModel:
        m = cls(method, synergies.n_synergies)
        m.joints_ = tuple(joints)
        m.unit_ = "deg"
        m.offset_ = np.asarray(synergies.offset, dtype=float).copy()
        m.basis_ = np.asarray(synergies.basis, dtype=float).copy()
        m.pair_postures_ = np.asarray(pair_postures, dtype=float).copy()
        m.info_ = dict(info or {})
        _finish(m)
        return m

    @property
    def synergies(self) -> UserSynergies:
        return UserSynergies(self.offset_, self.basis_)

    def coefficients(self, postures: np.ndarray) -> np.ndarray:
        """Eq. 6: coefficients (n, k) of postures (n, n_joints) in :attr:`unit_`."""
        return self.synergies.coefficients(postures)

    def save(self, path: str | os.PathLike[str]) -> Path:
        return save_declared(self, path, USER_SCHEMA)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> UserSynergyModel:
        """Read a file written by :meth:`save` (every value checked; ModelFileError naming file and key)."""
        return load_declared(path, USER_SCHEMA)


def _finish(m: UserSynergyModel) -> None:
    if m.method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {m.method!r}")
    J = len(m.joints_)
    k = int(m.n_synergies)
    if m.offset_.shape != (J,):
        raise ValueError(f"offset has shape {m.offset_.shape}, expected ({J},) for {J} joints")
    if m.basis_.shape != (J, k) or not 1 <= k <= J:
        raise ValueError(f"basis has shape {m.basis_.shape}, expected ({J}, {k}) for {J} joints and "
                         f"n_synergies {k}")
    if np.linalg.matrix_rank(m.basis_) < k:
        raise ValueError(f"the {k} synergies are linearly dependent (basis rank "
                         f"{np.linalg.matrix_rank(m.basis_)})")
    if m.pair_postures_.ndim != 2 or m.pair_postures_.shape[1] != J or m.pair_postures_.shape[0] < k + 1:
        raise ValueError(f"pair_postures has shape {m.pair_postures_.shape}, expected (n >= {k + 1}, {J})")
    if m.unit_ != "deg":
        raise ValueError(f"unit must be 'deg', got {m.unit_!r}")


USER_SCHEMA = Schema(UserSynergyModel, USER_MODEL_KIND, 1, (
    Param("method", text(*METHODS)),
    Param("n_synergies", number(integer=True, low=1)),
    Value("joints_", names(distinct=True, nonempty=True, as_tuple=True), key="joints"),
    Value("unit_", text("deg"), key="unit"),
    Value("info_", json_object(), key="info", default={}),
    Array("offset_", "f", 1),
    Array("basis_", "f", 2),
    Array("pair_postures_", "f", 2),
), finish=_finish)


def robot_synergies(synergies: UserSynergies, human_pairs: np.ndarray, robot_pairs: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 8 with the offset's row: the robot posture ``r0`` (n_robot,) of the human offset and the robot synergies
    ``B_r`` (n_robot, k) from paired postures.

    Parameters
    ----------
    synergies : UserSynergies
    human_pairs : ndarray (n, n_joints)
        Human postures, in the synergies' unit.
    robot_pairs : ndarray (n, n_robot)
        The robot posture matching each, rad.
    """
    H = np.asarray(human_pairs, dtype=float)
    Q = np.asarray(robot_pairs, dtype=float)
    if Q.ndim != 2 or Q.shape[0] != H.shape[0]:
        raise InputError(f"robot_pairs must be ({H.shape[0]}, n_robot_joints) like the human pairs, got {Q.shape}")
    C = synergies.coefficients(H)                                          # (n, k)
    A = np.concatenate([np.ones((C.shape[0], 1)), C], axis=1)              # (n, 1 + k)
    sol = np.linalg.pinv(A) @ Q                                            # (1 + k, n_robot): Q_r [1; C]^+
    return sol[0], sol[1:].T


def motion_blocks(n_samples: int, motions: Sequence[str]) -> dict[str, slice]:
    """The gallery's samples of each motion: equal consecutive blocks in ``motions`` order (the
    ``reach_to_grasp.npz`` layout: 5 objects x 800 samples)."""
    n = len(motions)
    if n < 1 or n_samples % n:
        raise InputError(f"{n_samples} gallery samples do not split into {n} equal motion blocks")
    b = n_samples // n
    return {m: slice(i * b, (i + 1) * b) for i, m in enumerate(motions)}


def align_user_recordings(recordings: Mapping[str, np.ndarray], gallery: np.ndarray, motions: Sequence[str],
                          band: float | None = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """A user's recordings of the gallery's motions, DTW-aligned to the gallery's templates.

    Parameters
    ----------
    recordings : mapping motion -> ndarray (n_frames, n_joints)
        The user's own recording of each motion (any length), in the gallery's joints and unit.
    gallery : ndarray (n_subjects, n_samples, n_joints)
    motions : sequence of str
        The gallery's motions, in block order (:func:`motion_blocks`).
    band : float, optional
        DTW band (:func:`handsyn.synergies.dtw.dtw`).

    Returns
    -------
    aligned : ndarray (n, n_joints)
        The user's postures on the gallery's time axis, the recorded motions in gallery order.
    sample_index : ndarray (n,) of int
        The gallery sample each one repeats.
    """
    blocks = motion_blocks(gallery.shape[1], motions)
    unknown = [m for m in recordings if m not in blocks]
    if unknown:
        raise InputError(f"motion(s) {', '.join(map(repr, unknown))} are not in the gallery; it holds "
                         f"{', '.join(motions)}")
    if not recordings:
        raise InputError("no recording of any gallery motion")
    out, idx = [], []
    for m in motions:
        if m not in recordings:
            continue
        sl = blocks[m]
        template = gallery[:, sl].mean(axis=0)
        rec = np.asarray(recordings[m], dtype=float)
        if rec.ndim != 2 or rec.shape[1] != gallery.shape[2]:
            raise InputError(f"the recording of {m!r} must be (frames, {gallery.shape[2]}), got {rec.shape}")
        out.append(align_to_template(rec, template, band))
        idx.append(np.arange(sl.start, sl.stop))
    return np.concatenate(out), np.concatenate(idx)


def robot_posture_errors(gallery: np.ndarray, users: np.ndarray, robot: Callable[[np.ndarray], np.ndarray],
                         methods: Sequence[str] = METHODS, k: int = 2, step: int = 16,
                         tucker_rank: int = 8) -> dict[str, dict[str, np.ndarray]]:
    """Figs. 8–9 analogue: robot postures from each method's synergies for unseen users, against the robot posture
    the user's true synergies give.

    Each user (not in the gallery) adapts from every ``step``-th sample; each method's robot synergies come from
    Eq. 8 on those same adaptation samples paired with ``robot(samples)``; the scored samples (all the others) go
    through Eq. 6 and the robot synergies. The user's *true* synergies are the PCA (k) of all of their samples,
    driving the robot through the same pairs.

    Parameters
    ----------
    gallery : ndarray (n_subjects, n_samples, n_joints)
    users : ndarray (n_users, n_samples, n_joints)
        Aligned to the gallery sample for sample.
    robot : callable
        Human postures (n, n_joints) -> the robot postures (n, n_robot) that match them, rad.

    Returns
    -------
    dict method -> {"vs_true": (n_users,), "vs_direct": (n_users,), "human": (n_users,)}
        Mean absolute robot joint error (deg) against the true synergies' robot posture, against the robot
        posture of the unreduced human posture, and the human reconstruction error (the data's unit).
    """
    [(ad, sc)] = every_nth_splits(gallery.shape[1], step)
    out: dict[str, dict[str, list[float]]] = {m: {"vs_true": [], "vs_direct": [], "human": []} for m in methods}
    fitted = {m: NewUserSynergies(m, k, tucker_rank=tucker_rank, step=step).fit(gallery) for m in methods}
    for U in users:
        true = UserSynergies(U.mean(axis=0), _top(np.cov(U.T, bias=True), k))
        H, Q = U[ad], robot(U[ad])
        direct = robot(U[sc])
        r0, Br = robot_synergies(true, H, Q)
        want = r0 + true.coefficients(U[sc]) @ Br.T
        for m in methods:
            syn = fitted[m].adapt(H, ad)
            r0m, Brm = robot_synergies(syn, H, Q)
            got = r0m + syn.coefficients(U[sc]) @ Brm.T
            out[m]["vs_true"].append(float(np.degrees(np.mean(np.abs(got - want)))))
            out[m]["vs_direct"].append(float(np.degrees(np.mean(np.abs(got - direct)))))
            out[m]["human"].append(syn.mean_absolute_error(U[sc]))
    return {m: {key: np.asarray(v) for key, v in d.items()} for m, d in out.items()}
