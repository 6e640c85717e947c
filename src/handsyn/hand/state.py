"""The human hand state a mapping reads: landmarks plus the named joint angles derived from them."""
from __future__ import annotations

import importlib
from dataclasses import dataclass, replace
from types import ModuleType

import numpy as np

from handsyn.errors import InputError
from handsyn.hand.angles import HUMAN_ANGLES, PAPER_JOINTS, all_joint_angles
from handsyn.hand_topology import N_LANDMARKS
from handsyn.jit import jit_enabled
from handsyn.landmark_checks import check_finite_frames, check_landmarks, shape_error

__all__ = ["HandState", "HandAngles", "HUMAN_ANGLES", "ABDUCTION_NAMES", "PAPER_ANGLE_INDEX", "human_angle_index",
           "angles_from_paper_posture"]

ABDUCTION_NAMES: tuple[str, ...] = HUMAN_ANGLES[16:]
_INDEX = {n: i for i, n in enumerate(HUMAN_ANGLES)}
PAPER_ANGLE_INDEX = np.array([_INDEX[n] for n in PAPER_JOINTS], dtype=np.int64)
"""Where the paper's 11 joints (:data:`handsyn.hand.angles.PAPER_JOINTS`) sit in a :data:`HUMAN_ANGLES` vector."""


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
        Isotropic 3-D landmarks (x, y, z in one unit): MediaPipe world landmarks (m) when available, else image
        landmarks in pixels (see :meth:`from_landmarks`).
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
        landmarks : ndarray, shape (21, 3)
            One hand's 21 landmarks in MediaPipe's order (wrist first; :data:`handsyn.hand_topology.LANDMARK_NAMES`),
            x, y and z in **one unit** (isotropic), finite. What to pass:

            - **MediaPipe's world landmarks** (preferred): metres, origin near the hand's centre, x right, y down
              (``HandObservation.world_landmarks``; the ``wx0, wy0, wz0, ..., wz20`` columns of a landmark table).
              ``handsyn run`` passes these, and the fingertip-vector mapping needs them: it scales wrist-to-tip
              vectors in metres.
            - or image landmarks **in pixels**: MediaPipe's image landmarks are *normalised* (x / image width and
              y / image height, 0..1 inside the image; z relative depth in about x's scale;
              ``HandObservation.landmarks``, the ``x0, y0, z0, ...`` columns). Convert them with
              :func:`handsyn.hand.to_pixels` (x, y, z times width, height, width) first. The joint angles are
              unit-free, so pixels give the same angles as any other common unit, but normalised coordinates do
              not: on a non-square image x and y are in different units and every angle is distorted.
        handedness : {"Right", "Left"}, optional
            The subject's hand (mirrors the mappings for the other side).
        gesture : str, optional
            The recognised static gesture.
        posture_deg : ndarray, shape (11,), optional
            The paper's 11 joint angles (degrees) after synergy reconstruction; they replace the measured ones.

        Raises
        ------
        InputError
            Wrong shape, or non-finite landmarks / posture.
        """
        lm = check_landmarks(landmarks, name="hand landmarks", dims=(3,), lead=None, allow_nan=False)
        with np.errstate(all="ignore"):
            ang = all_joint_angles(lm)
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
        ang[PAPER_ANGLE_INDEX] = post
        return replace(self, angles_deg=ang, gesture=self.gesture if gesture is None else gesture)

    def angle(self, name: str) -> float:
        return float(self.angles_deg[human_angle_index(name)])

    def paper_posture(self) -> np.ndarray:
        """The paper's 11 joint angles (deg), in :data:`handsyn.hand.angles.PAPER_JOINTS` order."""
        return self.angles_deg[PAPER_ANGLE_INDEX].copy()


class HandAngles:
    """One hand's landmarks -> checked joint angles, per frame: the compiled kernel, or the NumPy reference.

    The checks and errors are :meth:`HandState.from_landmarks`'s (wrong shape, NaN/inf, degenerate landmarks:
    :class:`~handsyn.errors.InputError`); the angles equal the reference's to 1e-10 deg (``tests/test_kernels.py``).

    Parameters
    ----------
    jit : bool, optional
        The compiled kernel (default: yes unless ``HANDSYN_NO_JIT`` is set; loaded here, not on the first frame);
        False: :meth:`HandState.from_landmarks` (the reference). Without jit numba is never imported.
    """

    def __init__(self, jit: bool | None = None) -> None:
        self.jit = jit_enabled(jit)
        self._kernels: ModuleType | None = None
        if self.jit:    # imported here: ``handsyn.hand`` itself loads no compiler
            self._kernels = importlib.import_module("handsyn.hand._kernels")
            self._kernels.checked_angles(np.zeros((N_LANDMARKS, 3)), np.empty(len(HUMAN_ANGLES)))

    def angles(self, landmarks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Checked landmarks (21, 3) float and their angles (len(HUMAN_ANGLES),) deg."""
        if self._kernels is None:
            state = HandState.from_landmarks(landmarks)
            return state.landmarks, state.angles_deg
        lm = np.ascontiguousarray(landmarks, dtype=float)
        if lm.shape != (N_LANDMARKS, 3):   # per frame: the shape compared here, the message the shared one
            raise shape_error(lm.shape, name="hand landmarks", dims=(3,), lead=None)
        ang = np.empty(len(HUMAN_ANGLES))
        status = self._kernels.checked_angles(lm, ang)
        if status == self._kernels.LANDMARKS_NOT_FINITE:
            check_finite_frames(lm, name="hand landmarks")
        if status == self._kernels.ANGLES_NOT_FINITE:
            raise InputError("hand landmarks are degenerate (joint angles are not finite)")
        return lm, ang

    def state(self, landmarks: np.ndarray, handedness: str | None = None) -> HandState:
        """:meth:`HandState.from_landmarks` (same checks, same errors) with these angles."""
        if self._kernels is None:
            return HandState.from_landmarks(landmarks, handedness=handedness)
        lm, ang = self.angles(landmarks)
        return HandState(landmarks=lm, angles_deg=ang, handedness=handedness)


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
    out[..., PAPER_ANGLE_INDEX] = p
    for f in ("index", "middle", "ring", "pinky"):
        out[..., _INDEX[f"{f}_dip"]] = _DIP_PER_PIP * out[..., _INDEX[f"{f}_pip"]]
    return out
