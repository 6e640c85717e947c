"""A person's arm -> the robot arm's palm target: wrist/palm position and hand orientation relative to the shoulder.

The person's torso frame is built from the skeleton each frame: ``left`` from the right to the left shoulder,
``up`` from the hip centre (or spine) to the shoulder centre made orthogonal to it, ``forward = left x up``. The
palm point (midway between the wrist and the hand joint; the wrist alone when the hand joint is missing) relative
to the shoulder of the chosen side, in that frame, is scaled by ``reach_fraction * robot reach / person's arm
length`` (shoulder -> elbow -> wrist -> palm, the median over the frames seen so far) and added to the robot's
shoulder point: the robot's x forward, y left, z up are the person's. A target lower than ``min_height`` is lifted
to it (counted as clamped). The hand orientation is the palm frame of the person's hand landmarks
(:func:`handsyn.robots.palm_frame`, the frame the robot's palm is measured in) when a hand is seen, else the
direction wrist -> hand joint for the palm's finger axis (a skeleton has no palm). Targets are smoothed by a One Euro
filter (position) and a first-order filter on the rotation.

Skeleton coordinates are Kinect-like (y up; any right-handed frame: only the torso frame is used), as
:mod:`handsyn.body.skeletons` and :mod:`handsyn.body.pose` give them; MediaPipe's hand world landmarks are in camera
axes (x right, y down), turned into the Pose frame by :data:`CAMERA_TO_POSE`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from handsyn.errors import InputError
from handsyn.robots.arm_hand import ArmHandModel
from handsyn.robots.kinematics import palm_frame

__all__ = ["ArmTarget", "ArmTargets", "OneEuro", "CAMERA_TO_POSE", "arm_joint_names", "torso_frame", "hand_palm_frame"]

CAMERA_TO_POSE = np.diag([-1.0, -1.0, 1.0])   # handsyn.body.pose: 180 degrees about the camera axis
_MIRROR = np.diag([1.0, -1.0, 1.0])           # across the person's sagittal plane (torso frame y = left)
_FLIP_NORMAL = np.diag([1.0, 1.0, -1.0])


def arm_joint_names(side: str) -> tuple[str, str, str, str]:
    return (f"{side}_shoulder", f"{side}_elbow", f"{side}_wrist", f"{side}_hand")


class OneEuro:
    """One Euro filter (Casiez et al. 2012) of a vector signal: less lag when it moves fast, less jitter at rest.

    Parameters
    ----------
    min_cutoff : float
        Cutoff at rest, Hz.
    beta : float
        Cutoff increase per unit of speed (1/(unit)).
    d_cutoff : float
        Cutoff of the speed estimate, Hz.
    """

    def __init__(self, min_cutoff: float = 1.5, beta: float = 2.0, d_cutoff: float = 1.0) -> None:
        self.min_cutoff, self.beta, self.d_cutoff = float(min_cutoff), float(beta), float(d_cutoff)
        self.reset()

    def reset(self) -> None:
        self.x: np.ndarray | None = None
        self.dx: np.ndarray | None = None

    @staticmethod
    def _alpha(cutoff: float, dt: float) -> float:
        tau = 1.0 / (2 * math.pi * cutoff)
        return 1.0 / (1.0 + tau / dt)

    def __call__(self, x: np.ndarray, dt: float) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self.x is None or not dt > 0:
            self.x, self.dx = x.copy(), np.zeros_like(x)
            return x.copy()
        dx = (x - self.x) / dt
        self.dx = self.dx + self._alpha(self.d_cutoff, dt) * (dx - self.dx)
        cutoff = self.min_cutoff + self.beta * float(np.linalg.norm(self.dx))
        self.x = self.x + self._alpha(cutoff, dt) * (x - self.x)
        return self.x.copy()


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else v * np.nan


def torso_frame(left_shoulder: np.ndarray, right_shoulder: np.ndarray, up_from: np.ndarray,
                up_to: np.ndarray) -> np.ndarray:
    """The person's torso axes (3, 3), columns forward, left, up, in the skeleton's coordinates (NaN if degenerate)."""
    left = _unit(left_shoulder - right_shoulder)
    up = up_to - up_from
    up = _unit(up - (up @ left) * left)
    fwd = np.cross(left, up)
    return np.column_stack([fwd, left, up])


@dataclass(frozen=True)
class ArmTarget:
    """One frame's palm target in the robot's frame.

    Attributes
    ----------
    position : ndarray (3,)
        Filtered, scaled, workspace-limited palm target, m.
    frame : ndarray (3, 3) or None
        Filtered palm frame target (a hand was seen), columns x, y, z.
    axis : ndarray (3,) or None
        The palm's finger-axis target when no palm frame is known (skeletons).
    clamped : bool
        The target was lifted to ``min_height``.
    beyond_reach : bool
        The target is further from the robot's shoulder than its reach.
    """

    position: np.ndarray
    frame: np.ndarray | None
    axis: np.ndarray | None
    clamped: bool
    beyond_reach: bool


class ArmTargets:
    """Per-frame palm targets for one robot arm from a person's skeleton (and hand landmarks when seen).

    Parameters
    ----------
    model : ArmHandModel
        The robot (its shoulder point, reach, teleop settings).
    joint_names : sequence of str
        The skeleton's joint names (Kinect v1 / :data:`handsyn.body.pose.POSE_JOINTS` names).
    side : {"right", "left"}, optional
        The person's arm that drives the robot (default: the robot hand's handedness, else right).
    mirror : bool
        Mirror the person's arm across their sagittal plane (a left arm driving an arm placed as a right one).
    """

    def __init__(self, model: ArmHandModel, joint_names: Sequence[str], side: str | None = None,
                 mirror: bool | None = None) -> None:
        self.model = model
        side = side or model.spec.hand.handedness or "right"
        if side not in ("right", "left"):
            raise InputError(f"side must be right or left, got {side!r}")
        self.side = side
        robot_side = model.spec.hand.handedness or "right"
        self.mirror = (side != robot_side) if mirror is None else bool(mirror)
        names = list(joint_names)
        need = (*arm_joint_names(side), "left_shoulder", "right_shoulder")
        missing = [n for n in need if n not in names and n != f"{side}_hand"]
        up = next((n for n in ("hip_center", "spine") if n in names), None)
        if missing or up is None or "shoulder_center" not in names:
            lacks = missing + ([] if up else ["hip_center or spine"]) + \
                ([] if "shoulder_center" in names else ["shoulder_center"])
            raise InputError(f"the skeleton has no {side} arm to follow: it lacks the joint(s) {', '.join(lacks)} "
                             f"(it has {', '.join(names[:24]) or 'none'})")
        self._idx = [names.index(n) if n in names else -1 for n in arm_joint_names(side)]
        self._ls, self._rs = names.index("left_shoulder"), names.index("right_shoulder")
        self._up_from, self._up_to = names.index(up), names.index("shoulder_center")
        t = model.spec.teleop
        self.reach_fraction, self.min_height = float(t["reach_fraction"]), float(t["min_height"])
        self._lengths: list[float] = []
        self.pos_filter = OneEuro()
        self.rot_cutoff = 3.0      # Hz, palm frame smoothing
        self._R: np.ndarray | None = None
        self._axis: np.ndarray | None = None
        self.scale: float | None = None

    def reset(self) -> None:
        """Forget the filters (a person lost: the next target starts afresh, no stale average)."""
        self.pos_filter.reset()
        self._R = None
        self._axis = None

    def person_arm(self, joints: np.ndarray, measure: bool = False) -> tuple[np.ndarray, np.ndarray] | None:
        """The palm point relative to the shoulder (3,) and the torso frame (3, 3); None when the arm is not seen.
        ``measure``: add this frame's arm length to the ones the scale is the median of (once per frame)."""
        j = np.asarray(joints, dtype=float)
        s, e, w = (j[i] for i in self._idx[:3])
        h = j[self._idx[3]] if self._idx[3] >= 0 else np.full(3, np.nan)
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(e)) and np.all(np.isfinite(w))):
            return None
        palm = (w + h) / 2 if np.all(np.isfinite(h)) else w
        B = torso_frame(j[self._ls], j[self._rs], j[self._up_from], j[self._up_to])
        if not np.all(np.isfinite(B)):
            return None
        length = float(np.linalg.norm(e - s) + np.linalg.norm(w - e) + np.linalg.norm(palm - w))
        if measure and 0.2 < length < 2.0:      # a person's arm, not a tracking glitch
            self._lengths.append(length)
            if len(self._lengths) > 300:
                del self._lengths[0]
        return B.T @ (palm - s), B

    def update(self, joints: np.ndarray, dt: float, palm: np.ndarray | None = None) -> ArmTarget | None:
        """The target of one frame: ``joints`` (J, 3) m; ``palm`` (3, 3), the person's palm frame in the skeleton's
        coordinates when a hand was seen. None when the arm is not seen (or no arm length is known yet)."""
        got = self.person_arm(joints, measure=True)
        if got is None or not self._lengths:
            return None
        rel, B = got
        self.scale = self.reach_fraction * self.model.reach / float(np.median(self._lengths))
        if self.mirror:
            rel = _MIRROR @ rel
        raw = self.model.shoulder + self.scale * rel
        pos = self.pos_filter(raw, dt)
        clamped = bool(pos[2] < self.min_height)
        if clamped:
            pos = pos.copy()
            pos[2] = self.min_height
        beyond = bool(np.linalg.norm(pos - self.model.shoulder) > self.model.reach)
        frame = axis = None
        if palm is not None and np.all(np.isfinite(palm)):
            Rb = B.T @ np.asarray(palm, dtype=float)
            if self.mirror:
                Rb = _MIRROR @ Rb @ _FLIP_NORMAL
            frame = self._smooth_rotation(Rb, dt)
        else:
            self._R = None     # a palm frame seen again starts afresh, not blended with an old one
            j = np.asarray(joints, dtype=float)
            w = j[self._idx[2]]
            h = j[self._idx[3]] if self._idx[3] >= 0 else np.full(3, np.nan)
            d = _unit(B.T @ (h - w)) if np.all(np.isfinite(h)) else _unit(B.T @ (w - j[self._idx[1]]))
            if np.all(np.isfinite(d)):
                if self.mirror:
                    d = _MIRROR @ d
                a = self._alpha(dt)
                self._axis = d if self._axis is None else _unit(self._axis + a * (d - self._axis))
                axis = self._axis
        return ArmTarget(pos, frame, axis, clamped, beyond)

    def _alpha(self, dt: float) -> float:
        if not dt > 0:
            return 1.0
        tau = 1.0 / (2 * math.pi * self.rot_cutoff)
        return 1.0 / (1.0 + tau / dt)

    def _smooth_rotation(self, R: np.ndarray, dt: float) -> np.ndarray:
        if self._R is None:
            self._R = R
            return R
        M = self._R + self._alpha(dt) * (R - self._R)
        U, _, Vt = np.linalg.svd(M)          # back onto the rotations (nearest rotation to the blend)
        if np.linalg.det(U @ Vt) < 0:
            U[:, -1] *= -1
        self._R = U @ Vt
        return self._R


def hand_palm_frame(world_landmarks: np.ndarray, side_landmark: int = 17) -> np.ndarray:
    """The person's palm frame (3, 3) in the Pose skeleton's coordinates from MediaPipe hand world landmarks (21, 3)
    (camera axes): :func:`handsyn.robots.palm_frame` of landmarks 0, 5, 9 and ``side_landmark``."""
    lm = np.asarray(world_landmarks, dtype=float) @ CAMERA_TO_POSE
    return palm_frame(lm[0], lm[5], lm[9], lm[side_landmark])
