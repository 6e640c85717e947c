"""The human hand state a mapping reads: landmarks plus the named joint angles derived from them."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from handsyn.errors import InputError
from handsyn.hand.angles import ABDUCTION_PAIRS, FLEXION_JOINTS, PAPER_JOINTS

__all__ = ["HandState", "HUMAN_ANGLES", "ABDUCTION_NAMES", "human_angle_index", "angles_from_paper_posture"]

ABDUCTION_NAMES: tuple[str, ...] = ("abd_thumb_index", "abd_index_middle", "abd_middle_ring", "abd_ring_pinky")
HUMAN_ANGLES: tuple[str, ...] = (*FLEXION_JOINTS, "wrist_cmc", *ABDUCTION_NAMES)
"""Names a mapping may read (degrees): the 15 flexion joints, the paper's ``wrist_cmc`` and 4 abductions."""
_INDEX = {n: i for i, n in enumerate(HUMAN_ANGLES)}
_PAPER_IDX = np.array([_INDEX[n] for n in PAPER_JOINTS])

# The definitions of handsyn.hand.angles (flexion_angles, hand_pitch, abduction_angles), fused into one pass
# for a single hand: the real-time loop computes them every frame. tests/test_mapping.py checks they agree.
_TRIPLES = {  # joint: (proximal, joint, distal) landmark
    "thumb_cmc": (0, 1, 2), "thumb_mcp": (1, 2, 3), "thumb_ip": (2, 3, 4),
    "index_mcp": (0, 5, 6), "index_pip": (5, 6, 7), "index_dip": (6, 7, 8),
    "middle_mcp": (0, 9, 10), "middle_pip": (9, 10, 11), "middle_dip": (10, 11, 12),
    "ring_mcp": (0, 13, 14), "ring_pip": (13, 14, 15), "ring_dip": (14, 15, 16),
    "pinky_mcp": (0, 17, 18), "pinky_pip": (17, 18, 19), "pinky_dip": (18, 19, 20),
}
_TRI = np.array([_TRIPLES[n] for n in FLEXION_JOINTS])
_PROX = {"thumb": (2, 3), "index": (5, 6), "middle": (9, 10), "ring": (13, 14), "pinky": (17, 18)}
_ABD_A = np.array([_PROX[a] for a, _ in ABDUCTION_PAIRS])
_ABD_B = np.array([_PROX[b] for _, b in ABDUCTION_PAIRS])


_C1, _C2 = [1, 2, 0], [2, 0, 1]


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., _C1] * v[..., _C2] - u[..., _C2] * v[..., _C1]  # np.cross costs ~10x more for tiny arrays


def _angle_deg(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    c = _cross(u, v)
    return np.arctan2(np.sqrt((c * c).sum(-1)), (u * v).sum(-1)) * (180.0 / np.pi)


def _hand_angles(lm: np.ndarray) -> np.ndarray:
    """All :data:`HUMAN_ANGLES` (deg) of one hand (21, 3)."""
    p = lm[_TRI]                                  # (15, 3 landmarks, 3)
    flex = _angle_deg(p[:, 1] - p[:, 0], p[:, 2] - p[:, 1])
    d = lm[9] - lm[0]
    pitch = np.arctan2(abs(d[0]), -d[1]) * (180.0 / np.pi)
    n = _cross(lm[5] - lm[0], lm[17] - lm[0])
    n = n / np.sqrt(n @ n)
    a = lm[_ABD_A[:, 1]] - lm[_ABD_A[:, 0]]
    b = lm[_ABD_B[:, 1]] - lm[_ABD_B[:, 0]]
    a = a - (a @ n)[:, None] * n
    b = b - (b @ n)[:, None] * n
    out = np.empty(len(HUMAN_ANGLES))
    out[:15] = flex
    out[15] = pitch
    out[16:] = _angle_deg(a, b)
    return out


def human_angle_index(name: str) -> int:
    """Position of a human angle name in :data:`HUMAN_ANGLES` (raises :class:`InputError`)."""
    try:
        return _INDEX[name]
    except KeyError:
        raise InputError(f"unknown human angle {name!r}; known: {', '.join(HUMAN_ANGLES)}") from None


@dataclass(frozen=True)
class HandState:
    """One hand at one instant, as the mappings see it.

    Attributes
    ----------
    landmarks : ndarray (21, 3)
        Isotropic 3-D landmarks: MediaPipe world landmarks (m) when available.
    angles_deg : ndarray (len(HUMAN_ANGLES),)
        Named angles in degrees (see :data:`HUMAN_ANGLES`); the paper's 11 joints are replaced by the synergy
        reconstruction when one was given.
    handedness : {"Right", "Left"} or None
        The subject's hand.
    gesture : str or None
        Recognised static gesture.
    """

    landmarks: np.ndarray
    angles_deg: np.ndarray
    handedness: str | None = None
    gesture: str | None = None

    @classmethod
    def from_landmarks(cls, landmarks: np.ndarray, handedness: str | None = None, gesture: str | None = None,
                       posture_deg: np.ndarray | None = None) -> HandState:
        """Build the state from one hand's landmarks.

        Parameters
        ----------
        landmarks : ndarray (21, 3)
            Isotropic landmarks (world metres preferred).
        posture_deg : ndarray (11,), optional
            The paper's 11 joint angles after synergy reconstruction; they replace the measured ones.

        Raises
        ------
        InputError
            Wrong shape, or non-finite landmarks / posture.
        """
        lm = np.asarray(landmarks, dtype=float)
        if lm.shape != (21, 3):
            raise InputError(f"hand landmarks must have shape (21, 3), got {lm.shape}")
        if not np.all(np.isfinite(lm)):
            raise InputError("hand landmarks contain NaN or inf")
        with np.errstate(all="ignore"):
            ang = _hand_angles(lm)
        if not np.all(np.isfinite(ang)):
            raise InputError("hand landmarks are degenerate (joint angles are not finite)")
        state = cls(landmarks=lm, angles_deg=ang, handedness=handedness, gesture=gesture)
        return state if posture_deg is None else state.with_posture(posture_deg)

    def with_posture(self, posture_deg: np.ndarray, gesture: str | None = None) -> HandState:
        """A copy whose 11 paper joints are ``posture_deg`` (deg), e.g. after synergy reconstruction."""
        post = np.asarray(posture_deg, dtype=float)
        if post.shape != (len(PAPER_JOINTS),) or not np.all(np.isfinite(post)):
            raise InputError(f"posture_deg must be 11 finite angles (deg), got shape {post.shape}")
        ang = self.angles_deg.copy()
        ang[_PAPER_IDX] = post
        return replace(self, angles_deg=ang, gesture=self.gesture if gesture is None else gesture)

    def angle(self, name: str) -> float:
        return float(self.angles_deg[human_angle_index(name)])

    def paper_posture(self) -> np.ndarray:
        """The paper's 11 joint angles (deg), in :data:`handsyn.hand.angles.PAPER_JOINTS` order."""
        return self.angles_deg[_PAPER_IDX].copy()


# relaxed values of the angles the paper's 11 joints do not cover (deg)
_RELAXED_THUMB_CMC = 10.0
_RELAXED_SPREAD = 12.0
_DIP_PER_PIP = 2.0 / 3.0  # the classic DIP ~ 2/3 PIP coupling of the human finger


def angles_from_paper_posture(posture_deg: np.ndarray) -> np.ndarray:
    """A full :data:`HUMAN_ANGLES` vector (..., n) from the paper's 11 joints (..., 11), degrees.

    DIPs follow their PIP (2/3), the thumb CMC and the spreads take relaxed values. Used to pair robot postures
    with posture-only human data (the synthetic gestures) for the synergy mapping.
    """
    p = np.asarray(posture_deg, dtype=float)
    if p.shape[-1] != len(PAPER_JOINTS):
        raise InputError(f"a paper posture has {len(PAPER_JOINTS)} angles, got shape {p.shape}")
    out = np.empty(p.shape[:-1] + (len(HUMAN_ANGLES),))
    out[..., _INDEX["thumb_cmc"]] = _RELAXED_THUMB_CMC
    out[..., [_INDEX[n] for n in ABDUCTION_NAMES]] = _RELAXED_SPREAD
    out[..., _PAPER_IDX] = p
    for f in ("index", "middle", "ring", "pinky"):
        out[..., _INDEX[f"{f}_dip"]] = _DIP_PER_PIP * out[..., _INDEX[f"{f}_pip"]]
    return out
