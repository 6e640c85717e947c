"""A recorded Kinect v1 body skeleton placed in front of the robot: where the person's hand is, and a drawing.

Reads the UTKinect-Action3D joints format (one row per frame: frame id, then 20 joints x (x, y, z) m in the
Kinect's frame: x to the sensor's left, y up, z away from the sensor). The person is put ``distance`` metres in
front of the robot's shoulders, facing it, feet on the floor; robot frame x forward, y left, z up.
"""
from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from handsyn.errors import InputError

__all__ = ["KINECT_JOINTS", "KINECT_BONES", "read_kinect_joints", "skeleton_in_robot_frame", "handshake_frame",
           "draw_skeleton"]

KINECT_JOINTS = ("hip_center", "spine", "shoulder_center", "head", "left_shoulder", "left_elbow", "left_wrist",
                 "left_hand", "right_shoulder", "right_elbow", "right_wrist", "right_hand", "left_hip", "left_knee",
                 "left_ankle", "left_foot", "right_hip", "right_knee", "right_ankle", "right_foot")
KINECT_BONES = ((0, 1), (1, 2), (2, 3), (2, 4), (4, 5), (5, 6), (6, 7), (2, 8), (8, 9), (9, 10), (10, 11),
                (0, 12), (12, 13), (13, 14), (14, 15), (0, 16), (16, 17), (17, 18), (18, 19))
RIGHT_HAND = KINECT_JOINTS.index("right_hand")


def read_kinect_joints(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """Frame ids (n,) and joints (n, 20, 3) m of a UTKinect ``joints_sSS_eEE.txt`` file (repeated frames kept once)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"skeleton file {p} does not exist")
    try:
        raw = np.loadtxt(p, ndmin=2)
    except ValueError as exc:
        raise InputError(f"{p}: not a Kinect joints table (frame id + 60 numbers per row): {exc}") from None
    if raw.shape[1] != 61:
        raise InputError(f"{p}: expected 61 columns (frame id + 20 joints x 3), got {raw.shape[1]}")
    if not np.all(np.isfinite(raw)):
        raise InputError(f"{p}: NaN or inf in the joints")
    _, first = np.unique(raw[:, 0], return_index=True)
    raw = raw[np.sort(first)]
    return raw[:, 0].astype(int), raw[:, 1:].reshape(-1, 20, 3)


def skeleton_in_robot_frame(joints: np.ndarray, distance: float = 1.0) -> np.ndarray:
    """Kinect joints (n, 20, 3) -> robot frame, the person's shoulder centre ``distance`` m ahead, feet at z = 0."""
    j = np.asarray(joints, dtype=float)
    out = np.stack([j[..., 2], j[..., 0], j[..., 1]], axis=-1)   # (z, x, y): forward, left, up
    sc = out[:, KINECT_JOINTS.index("shoulder_center")].mean(axis=0)
    feet = out[:, [KINECT_JOINTS.index("left_foot"), KINECT_JOINTS.index("right_foot")], 2].min()
    return out - np.array([sc[0] - distance, sc[1], feet])


def handshake_frame(robot_joints: np.ndarray) -> int:
    """The frame whose right hand is furthest out toward the robot (the offered hand)."""
    reach = robot_joints[:, KINECT_JOINTS.index("shoulder_center"), 0] - robot_joints[:, RIGHT_HAND, 0]
    return int(np.argmax(reach))


def draw_skeleton(robot_joints: np.ndarray, size: int = 480, highlight: int | None = RIGHT_HAND,
                  caption: str = "") -> np.ndarray:
    """The person seen from the robot (front view: image right = robot's right), (size, size, 3) uint8 RGB."""
    img = np.full((size, size, 3), 30, np.uint8)
    j = np.asarray(robot_joints, dtype=float)
    scale = size / 2.2                              # 2.2 m tall view
    px = (size / 2 - j[:, 1] * scale).astype(int)   # robot's left (+y) to the image left
    py = (size - 10 - j[:, 2] * scale).astype(int)
    for a, b in KINECT_BONES:
        cv2.line(img, (px[a], py[a]), (px[b], py[b]), (90, 200, 255), 3, cv2.LINE_AA)
    for k in range(len(j)):
        cv2.circle(img, (px[k], py[k]), 5, (255, 255, 255), -1, cv2.LINE_AA)
    if highlight is not None:
        cv2.circle(img, (px[highlight], py[highlight]), 10, (60, 220, 80), 2, cv2.LINE_AA)
    if caption:
        cv2.putText(img, caption, (10, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2, cv2.LINE_AA)
    return img
