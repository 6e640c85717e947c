"""Grasp force from EMG on the robot's synergies (Kim et al., paper 003 §2.2, Eqs. 9-10).

The person's grasp posture gives synergy coefficients ``c`` (:class:`~handsyn.robots.SynergyMapping`). While the
posture is held, the EMG activation V(t) (:class:`handsyn.emg.RestThreshold`) increases the coefficients along
their own direction, so every coefficient changes at the same ratio and the grasp closes further into the object,
which a position-controlled hand turns into grasp force:

    c_r = c + K V(t) c / |c|        (Eq. 9)
    q_r = B_r c_r                   (Eq. 10)

The paper's synergies are uncentred (``q = B c``), so ``c`` is measured from the straight hand (all joint angles 0)
and raising it along ``c / |c|`` scales the whole grasp: every joint closes further. Our
:class:`~handsyn.robots.SynergyMapping` is centred (``q = q_mean + B_r S (p - p_mean)``, ``S`` the human synergies);
we keep the paper's meaning by taking ``c = S p`` (the coefficients of the posture ``p`` from the straight hand), so

    q_r = q_mean + B_r (c_r - S p_mean) = q(p) + K V(t) B_r c / |c|.

Every command then passes the robot's :class:`~handsyn.robots.SafetyFilter` (joint and velocity limits): however
strong the EMG, the robot never leaves its limits. The straight hand (``|c| = 0``) has no grasp direction and is
left as it is.
"""
from __future__ import annotations

import numpy as np

from handsyn.errors import InputError
from handsyn.hand.angles import PAPER_JOINTS
from handsyn.robots.mapping.synergy import SynergyMapping
from handsyn.robots.safety import SafetyFilter

__all__ = ["GRASP_POSTURES", "grasp_coefficients", "EmgGraspController"]

# Pre-grasp postures (deg, the paper's 11 joints: thumb mcp, ip, index/middle/ring/pinky mcp, pip, wrist cmc) for
# the 3DC grasp classes. Chosen by hand, not measured: power = the fingers wrapped round a ~5 cm cylinder (the
# synthetic "O"), chuck = thumb, index, middle closing, pinch = thumb and index (the synthetic "F"), open = "5".
GRASP_POSTURES: dict[str, np.ndarray] = {
    "power_grip": np.array([35, 35, 50, 65, 50, 65, 50, 65, 50, 65, 0], dtype=float),
    "chuck_grip": np.array([30, 30, 50, 60, 50, 60, 0, 0, 0, 0, 0], dtype=float),
    "pinch_grip": np.array([30, 30, 50, 60, 0, 0, 0, 0, 0, 0, 0], dtype=float),
    "open_hand": np.array([-10, 0, -15, 0, -15, 0, -15, 0, -15, 0, 0], dtype=float),
}


def grasp_coefficients(c: np.ndarray, activation: np.ndarray | float, gain: float) -> np.ndarray:
    """Eq. 9: ``c_r = c + K V c / |c|``.

    Parameters
    ----------
    c : ndarray (k,) or (n, k)
        Synergy coefficients of the held posture.
    activation : float or ndarray (n,)
        V(t) >= 0 (negative values count as 0).
    gain : float
        K, coefficient units per unit of V.

    Returns
    -------
    ndarray, the shape of ``c`` broadcast against ``activation``: (k,) or (n, k)
    """
    c = np.asarray(c, dtype=float)
    v = np.maximum(np.asarray(activation, dtype=float), 0.0)
    if not np.isfinite(gain):
        raise InputError(f"gain K must be finite, got {gain}")
    norm = np.linalg.norm(c, axis=-1, keepdims=True)
    direction = np.divide(c, norm, out=np.zeros_like(c), where=norm > 1e-12)
    return c + float(gain) * v[..., None] * direction if v.ndim else c + float(gain) * float(v) * direction


class EmgGraspController:
    """Robot commands from a held grasp posture and the EMG activation (Eqs. 9-10 + the safety filter).

    Parameters
    ----------
    mapping : SynergyMapping
        Fitted; gives the human synergies (``c`` of a posture) and the robot synergies ``B_r`` (Eq. 8).
    gain : float
        K of Eq. 9, coefficient units (deg along the synergies) per unit V(t).
    max_dt : float
        Longest time step credited to the rate limiter, s.
    """

    def __init__(self, mapping: SynergyMapping, gain: float = 60.0, max_dt: float = 0.1) -> None:
        if not hasattr(mapping, "robot_synergies_"):
            raise InputError("EmgGraspController needs a fitted SynergyMapping (SynergyMapping.from_gestures)")
        self.mapping = mapping
        self.gain = float(gain)
        self.filter = SafetyFilter(mapping.spec, max_dt=max_dt)

    def targets(self, posture_deg: np.ndarray, activation: np.ndarray | float) -> np.ndarray:
        """Unfiltered robot targets, Eq. 10: (n_joints,) for a scalar V, (n, n_joints) for V of shape (n,).

        Parameters
        ----------
        posture_deg : ndarray (11,)
            Held human posture, deg (paper joints).
        activation : float or ndarray (n,)
        """
        p = np.asarray(posture_deg, dtype=float)
        if p.shape != (len(PAPER_JOINTS),) or not np.isfinite(p).all():
            raise InputError(f"posture must be 11 finite joint angles (deg), got shape {p.shape}")
        m = self.mapping
        c = m.human_synergies_ @ p                    # from the straight hand, as in the paper's q = B c
        c_r = grasp_coefficients(c, activation, self.gain)
        return m.robot_mean_ + (c_r - m.human_synergies_ @ m.human_mean_) @ m.robot_synergies_.T

    def command(self, posture_deg: np.ndarray, activation: float, dt: float) -> np.ndarray:
        """The next safe command (n_joints,), rad, ``dt`` s after the previous one.

        A non-finite activation holds the previous command (the filter counts it) rather than raising.
        """
        v = float(activation)
        if not np.isfinite(v):
            return self.filter(np.full(self.mapping.spec.n_joints, np.nan), dt)
        return self.filter(self.targets(posture_deg, v), dt)

    def run(self, posture_deg: np.ndarray, activation: np.ndarray, rate_hz: float) -> np.ndarray:
        """Safe commands (n, n_joints) for an activation series V (n,) sampled at ``rate_hz``, from the current
        filter state."""
        v = np.asarray(activation, dtype=float)
        targets = self.targets(posture_deg, np.where(np.isfinite(v), v, 0.0))
        targets[~np.isfinite(v)] = np.nan
        dt = 1.0 / float(rate_hz)
        return np.stack([self.filter(t, dt) for t in targets]) if len(v) else targets
