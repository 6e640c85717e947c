"""A recorded body skeleton placed in front of the robot: frames with their times, where the person's hand is,
and a drawing.

:func:`read_recording` reads one whole recording with the joint names of :mod:`handsyn.body.skeletons`:
a UTKinect-Action3D ``joints_sSS_eEE.txt`` (frame id + 20 joints x y z; ids count the camera's 30 frames/s, the
dataset reader cuts such a file into labelled actions, here the whole file is replayed), an MSRAction3D
``aAA_sSS_eEE_skeleton3D.txt`` (15 frames/s) or a skeleton-npz file (its sequences one after the other, at
``fps``). A recording lasts at most :data:`MAX_REPLAY_S` with no gap over :data:`MAX_FRAME_GAP_S` between frames
(UTKinect frame ids must increase), so a replay can neither sleep for hours nor run for ever. Coordinates are
the Kinect's frame (x to the sensor's left, y up, z away from the sensor). The person is put ``distance`` metres
in front of the robot's shoulders, facing it, feet on the floor; robot frame x forward, y left, z up. Joints are found by name
(:data:`~handsyn.body.skeletons.KINECT_V1_JOINTS`), so any tracker naming them works.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from handsyn.body.skeletons import (KINECT_V1_JOINTS, joint_indices, read_msr3d, read_skeleton_npz,
                                    read_utkinect_recording)
from handsyn.errors import InputError

__all__ = ["MAX_REPLAY_S", "MAX_FRAME_GAP_S", "MAX_PERSON_M", "KINECT_V1_BONES", "RIGHT_HAND", "SkeletonRecording",
           "read_recording", "read_kinect_joints", "skeleton_in_robot_frame", "handshake_frame", "draw_skeleton"]

_BONE_NAMES = (("hip_center", "spine"), ("spine", "shoulder_center"), ("shoulder_center", "head"),
               ("shoulder_center", "left_shoulder"), ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"),
               ("left_wrist", "left_hand"), ("shoulder_center", "right_shoulder"),
               ("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"), ("right_wrist", "right_hand"),
               ("hip_center", "left_hip"), ("left_hip", "left_knee"), ("left_knee", "left_ankle"),
               ("left_ankle", "left_foot"), ("hip_center", "right_hip"), ("right_hip", "right_knee"),
               ("right_knee", "right_ankle"), ("right_ankle", "right_foot"))
KINECT_V1_BONES = tuple((KINECT_V1_JOINTS.index(a), KINECT_V1_JOINTS.index(b)) for a, b in _BONE_NAMES)
RIGHT_HAND = KINECT_V1_JOINTS.index("right_hand")
UTKINECT_FPS = 30.0   # UTKinect frame ids count camera frames
MSR3D_FPS = 15.0
MAX_REPLAY_S = 3600.0     # a recording replayed to the robot lasts at most this (UTKinect's last about 2 min)
MAX_FRAME_GAP_S = 60.0    # and has no gap between consecutive frames longer than this (UTKinect's: 10 s)
MAX_PERSON_M = 10.0       # a joint further than this from the robot is no person in front of it


@dataclass(frozen=True)
class SkeletonRecording:
    """One recording: ``times`` (n,) s from its first frame, ``joints`` (n, J, 3) m, ``joint_names`` (J,),
    ``frame_ids`` (n,) int: the file's own frame numbers (UTKinect) or 0, 1, 2, ..., and ``hands`` (n, 2, 21, 3)
    (left, right; NaN where unseen) when the recording has them (a skeleton-npz of ``handsyn pose --with-hands``),
    else None."""

    times: np.ndarray
    joints: np.ndarray
    joint_names: tuple[str, ...]
    source: str
    frame_ids: np.ndarray
    hands: np.ndarray | None = None

    def in_kinect_order(self) -> np.ndarray:
        """The joints (n, 20, 3) in :data:`KINECT_V1_JOINTS` order (raises naming any joint the recording lacks)."""
        return self.joints[:, joint_indices(self.joint_names, KINECT_V1_JOINTS, "the social robot's view")]


def _read_utkinect_file(p: Path) -> SkeletonRecording:
    frame_ids, joints = read_utkinect_recording(p)
    steps = np.diff(frame_ids)
    if len(steps) and steps.min() <= 0:
        i = int(np.argmax(steps <= 0))
        raise InputError(f"{p}: frame ids must increase through the file; frame {frame_ids[i + 1]} (row "
                         f"{i + 2} of the distinct frames) follows frame {frame_ids[i]}")
    if len(steps) and steps.max() > MAX_FRAME_GAP_S * UTKINECT_FPS:
        i = int(np.argmax(steps))
        raise InputError(f"{p}: frames {frame_ids[i]} and {frame_ids[i + 1]} are {steps[i] / UTKINECT_FPS:g} s "
                         f"apart; a replayed recording has no gap over {MAX_FRAME_GAP_S:g} s")
    return SkeletonRecording((frame_ids - frame_ids[0]) / UTKINECT_FPS, joints, KINECT_V1_JOINTS, str(p), frame_ids)


def read_kinect_joints(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """Frame ids (n,) and joints (n, 20, 3) m of a UTKinect ``joints_sSS_eEE.txt`` file (repeated frames once)."""
    return read_utkinect_recording(path)


def read_recording(path: str | os.PathLike[str], fps: float = UTKINECT_FPS) -> SkeletonRecording:
    """Read one recording (UTKinect joints file, MSRAction3D skeleton file or skeleton-npz; see the module)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"skeleton file {p} does not exist")
    if not (isinstance(fps, (int, float)) and 1.0 <= fps <= 1000.0):   # NaN fails too
        raise InputError(f"frame rate must be 1-1000 frames/s, got {fps}")
    if p.name.endswith("_skeleton3D.txt"):
        s = read_msr3d(p, used_only=False)
        seq = s.sequences[0]
        rec = SkeletonRecording(np.arange(len(seq)) / MSR3D_FPS, seq, s.joints, str(p), np.arange(len(seq)))
    elif p.suffix == ".npz":
        s = read_skeleton_npz(p)
        seq = np.concatenate(s.sequences)
        hands = None if s.hands is None else np.concatenate(s.hands)   # checked against the frames by the reader
        rec = SkeletonRecording(np.arange(len(seq)) / fps, seq, s.joints, str(p), np.arange(len(seq)), hands)
    else:
        rec = _read_utkinect_file(p)
    if rec.times[-1] > MAX_REPLAY_S:
        raise InputError(f"{p}: the recording lasts {rec.times[-1]:,.0f} s; a replay is at most {MAX_REPLAY_S:g} s")
    return rec


def skeleton_in_robot_frame(joints: np.ndarray, distance: float = 1.0) -> np.ndarray:
    """Kinect-order joints (n, 20, 3) -> robot frame, the shoulder centre ``distance`` m ahead, feet at z = 0.

    Frames the tracker lost (NaN) stay NaN. Raises :class:`InputError` when the shoulder centre or the feet are
    never tracked, or a joint ends up more than :data:`MAX_PERSON_M` from the robot (not metres, or not a person).
    """
    j = np.asarray(joints, dtype=float)
    out = np.stack([j[..., 2], j[..., 0], j[..., 1]], axis=-1)   # (z, x, y): forward, left, up
    if not np.isfinite(out).any():
        raise InputError("the recording holds no tracked frame")
    sc_track = out[:, KINECT_V1_JOINTS.index("shoulder_center")]
    feet_z = out[:, [KINECT_V1_JOINTS.index("left_foot"), KINECT_V1_JOINTS.index("right_foot")], 2]
    if not (np.isfinite(sc_track).all(axis=-1).any() and np.isfinite(feet_z).any()):
        raise InputError("the recording never tracks the shoulder centre and the feet together: cannot place "
                         "the person in front of the robot")
    sc = np.nanmean(sc_track[np.isfinite(sc_track).all(axis=-1)], axis=0)
    feet = np.nanmin(feet_z)
    placed = out - np.array([sc[0] - distance, sc[1], feet])
    with np.errstate(invalid="ignore"):
        far = np.abs(placed) > MAX_PERSON_M
    if far.any():
        n, k, _ = np.argwhere(far)[0]
        raise InputError(f"frame {n + 1}: joint {KINECT_V1_JOINTS[k]} lies {np.abs(placed[n, k]).max():.3g} m from "
                         f"the robot (at most {MAX_PERSON_M:g} m: are the joints in metres?)")
    return placed


def handshake_frame(robot_joints: np.ndarray) -> int:
    """The frame whose right hand is furthest out toward the robot (the offered hand)."""
    reach = robot_joints[:, KINECT_V1_JOINTS.index("shoulder_center"), 0] - robot_joints[:, RIGHT_HAND, 0]
    return int(np.nanargmax(reach))


def draw_skeleton(robot_joints: np.ndarray, size: int = 480, highlight: int | None = RIGHT_HAND,
                  caption: str = "") -> np.ndarray:
    """The person seen from the robot (front view: image right = robot's right), (size, size, 3) uint8 RGB."""
    img = np.full((size, size, 3), 30, np.uint8)
    j = np.asarray(robot_joints, dtype=float)
    if np.isfinite(j).all():
        scale = size / 2.2                              # 2.2 m tall view
        px = (size / 2 - j[:, 1] * scale).astype(int)   # robot's left (+y) to the image left
        py = (size - 10 - j[:, 2] * scale).astype(int)
        for a, b in KINECT_V1_BONES:
            cv2.line(img, (px[a], py[a]), (px[b], py[b]), (90, 200, 255), 3, cv2.LINE_AA)
        for k in range(len(j)):
            cv2.circle(img, (px[k], py[k]), 5, (255, 255, 255), -1, cv2.LINE_AA)
        if highlight is not None:
            cv2.circle(img, (px[highlight], py[highlight]), 10, (60, 220, 80), 2, cv2.LINE_AA)
    if caption:
        cv2.putText(img, caption, (10, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2, cv2.LINE_AA)
    return img
