"""Synergy-space mapping (Kim et al., paper 003 §2.2, Eq. 8): human synergy coefficients drive robot synergies.

Human postural synergies are the principal directions of paired human postures; each pair's coefficients
``c_i`` are assumed equal for the robot, so the robot synergies are ``B_r = Q_r C^+`` (Eq. 8; ``Q_r`` the paired
robot postures, centred, as columns; ``C`` the human coefficients; ``+`` the pseudo-inverse).
"""
from __future__ import annotations

import numpy as np

from handsyn.errors import InputError
from handsyn.hand.angles import PAPER_JOINTS
from handsyn.hand.state import HUMAN_ANGLES, PAPER_ANGLE_INDEX, angles_from_paper_posture
from handsyn.jit import jit_enabled
from handsyn.robots._kernels import synergy_map_kernel
from handsyn.robots.mapping.base import Mapping, MovingAverage
from handsyn.robots.mapping.joint import JointMapping
from handsyn.robots.spec import RobotSpec
from handsyn.synergies.gesture_table import synthetic_gesture_postures
from handsyn.synergies.user_model import UserSynergyModel, robot_synergies

__all__ = ["SynergyMapping"]


class SynergyMapping(Mapping):
    """Map a posture's human synergy coefficients onto robot synergies.

    Parameters
    ----------
    spec : RobotSpec
    n_synergies : int
        Number of synergies k (6 in Olikkal et al.).
    smoothing : int
        Moving-average window over output targets, frames.
    jit : bool, optional
        :meth:`map_arrays` (Eq. 8 + moving average) as one compiled call (default: yes unless ``HANDSYN_NO_JIT``
        is set); False runs the NumPy reference (:meth:`map_posture` + :class:`MovingAverage`), which gives the
        same targets (``tests/test_kernels.py``).

    Attributes
    ----------
    human_mean_ : ndarray (11,)
        Mean human posture, deg (paper joints).
    human_synergies_ : ndarray (k, 11)
        Orthonormal human postural synergies (rows).
    robot_mean_ : ndarray (n_joints,)
        Mean paired robot posture, rad.
    robot_synergies_ : ndarray (n_joints, k)
        Robot synergies ``B_r`` (rad per unit coefficient), Eq. 8.
    explained_variance_ratio_ : ndarray (k,)
    """

    name = "synergy"

    def __init__(self, spec: RobotSpec, n_synergies: int = 6, smoothing: int = 3, jit: bool | None = None) -> None:
        self.spec = spec
        self.n_synergies = n_synergies
        self.smoothing = smoothing
        self.jit = jit_enabled(jit)

    def fit(self, human_postures: np.ndarray, robot_postures: np.ndarray) -> SynergyMapping:
        """Learn the synergies from paired postures.

        Parameters
        ----------
        human_postures : ndarray (n_pairs, 11)
            Human postures in the paper's 11 joints, deg.
        robot_postures : ndarray (n_pairs, n_joints)
            The robot posture matching each human posture, rad.
        """
        H = np.asarray(human_postures, dtype=float)
        Q = np.asarray(robot_postures, dtype=float)
        if H.ndim != 2 or H.shape[1] != len(PAPER_JOINTS):
            raise InputError(f"human_postures must have shape (n_pairs, 11), got {H.shape}")
        if Q.shape != (H.shape[0], self.spec.n_joints):
            raise InputError(f"robot_postures must have shape ({H.shape[0]}, {self.spec.n_joints}), got {Q.shape}")
        if not (np.all(np.isfinite(H)) and np.all(np.isfinite(Q))):
            raise InputError("paired postures contain NaN or inf")
        k = int(self.n_synergies)
        if not 1 <= k <= min(H.shape):
            raise InputError(f"n_synergies must be in 1..{min(H.shape)} for {H.shape[0]} pairs, got {k}")
        self.human_mean_ = H.mean(axis=0)
        _, s, vt = np.linalg.svd(H - self.human_mean_, full_matrices=False)
        self.human_synergies_ = vt[:k]
        var = s ** 2
        self.explained_variance_ratio_ = var[:k] / var.sum()
        C = (H - self.human_mean_) @ self.human_synergies_.T          # (n_pairs, k)
        self.robot_mean_ = Q.mean(axis=0)
        self.robot_synergies_ = (Q - self.robot_mean_).T @ np.linalg.pinv(C.T)  # Eq. 8: B_r = Q_r C^+
        return self._install()

    @classmethod
    def from_user(cls, spec: RobotSpec, user: UserSynergyModel, smoothing: int = 3, jit: bool | None = None
                  ) -> SynergyMapping:
        """Drive the robot with one person's synergies (a file of ``handsyn synergies adapt``).

        Coefficients by Eq. 6 (``B^+ (q - offset)``: :attr:`human_synergies_` holds ``B^+``), robot synergies by
        Eq. 8 from the user's own paired postures, each paired with the robot posture its joint mapping gives
        (:func:`handsyn.synergies.user_model.robot_synergies`).
        """
        if tuple(user.joints_) != tuple(PAPER_JOINTS):
            raise InputError(f"the user synergies are over joints {', '.join(user.joints_)}; the live hand drives "
                             f"the synergy mapping with the 11 paper joints ({', '.join(PAPER_JOINTS)})")
        H = user.pair_postures_
        Q = JointMapping(spec, smoothing=1, jit=False).map_angles(angles_from_paper_posture(H))
        Q = np.clip(Q, spec.lower, spec.upper)
        m = cls(spec, n_synergies=user.n_synergies, smoothing=smoothing, jit=jit)
        syn = user.synergies
        m.robot_mean_, m.robot_synergies_ = robot_synergies(syn, H, Q)
        m.human_mean_ = syn.offset.copy()
        m.human_synergies_ = np.linalg.pinv(syn.basis)                 # (k, 11): Eq. 6 as one product
        C = syn.coefficients(H)
        var = C.var(axis=0) * (syn.basis ** 2).sum(axis=0)
        m.explained_variance_ratio_ = var / max(float(H.var(axis=0).sum()), 1e-12)
        return m._install()

    def _install(self) -> SynergyMapping:
        self._smoother = MovingAverage(self.smoothing)
        if self.jit:
            c = np.ascontiguousarray
            self._human = c(np.vstack([self.human_mean_, self.human_synergies_]), dtype=float)    # (1 + k, 11)
            self._robot = c(np.column_stack([self.robot_mean_, self.robot_synergies_]), dtype=float)  # (n, 1 + k)
            self._out = np.empty(self.spec.n_joints)  # map_arrays' result (the caller copies what it keeps)
            self._ring = np.zeros((self._smoother.window, self.spec.n_joints))   # the last raw targets
            self._state = np.zeros(2, dtype=np.int64)                           # next slot, rows filled
            self.map_arrays(None, np.zeros(len(HUMAN_ANGLES)), None)   # compile / load the kernel now
            self.reset()
        return self

    @classmethod
    def from_gestures(cls, spec: RobotSpec, n_synergies: int = 6, smoothing: int = 3,
                      postures: dict[str, np.ndarray] | None = None, jit: bool | None = None) -> SynergyMapping:
        """Fit on the paper's synthetic gestures, each paired with the robot posture its joint mapping gives.

        ``postures`` (name -> 11 angles, deg) defaults to :func:`handsyn.synergies.synthetic_gesture_postures`.
        """
        if postures is None:
            postures = synthetic_gesture_postures()
        H = np.array(list(postures.values()), dtype=float)
        Q = JointMapping(spec, smoothing=1, jit=False).map_angles(angles_from_paper_posture(H))
        Q = np.clip(Q, spec.lower, spec.upper)  # the pairs are postures the robot can reach
        return cls(spec, n_synergies=n_synergies, smoothing=smoothing, jit=jit).fit(H, Q)

    def coefficients(self, posture_deg: np.ndarray) -> np.ndarray:
        """Human synergy coefficients (k,) of an 11-joint posture (deg)."""
        return self.human_synergies_ @ (np.asarray(posture_deg, dtype=float) - self.human_mean_)

    def map_posture(self, posture_deg: np.ndarray) -> np.ndarray:
        """Robot targets (n_joints,) for an 11-joint human posture (deg), without smoothing."""
        return self.robot_mean_ + self.robot_synergies_ @ self.coefficients(posture_deg)

    def map_arrays(self, landmarks: np.ndarray | None, angles_deg: np.ndarray, handedness: str | None = None
                   ) -> np.ndarray:
        """Smoothed targets (n_joints,) of the paper joints of one angle vector (len(HUMAN_ANGLES),) deg (the
        landmarks and the handedness are not read); compiled, the mapping's own buffer (see
        :meth:`Mapping.map_arrays`)."""
        if not hasattr(self, "robot_synergies_"):
            raise InputError("SynergyMapping is not fitted; call fit() or SynergyMapping.from_gestures()")
        if not self.jit:
            return self._smoother(self.map_posture(np.asarray(angles_deg, dtype=float)[PAPER_ANGLE_INDEX]))
        a = np.ascontiguousarray(angles_deg, dtype=float)
        if a.shape != (len(HUMAN_ANGLES),):
            raise InputError(f"angles_deg must have shape ({len(HUMAN_ANGLES)},), got {a.shape}")
        synergy_map_kernel(a, PAPER_ANGLE_INDEX, self._human, self._robot, self._ring, self._state, self._out)
        return self._out

    def reset(self) -> None:
        if hasattr(self, "_smoother"):
            self._smoother.reset()
        if hasattr(self, "_state"):
            self._state[:] = 0
