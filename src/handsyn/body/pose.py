"""Camera-only body skeletons: MediaPipe Pose Landmarker -> the skeleton joint names of
:mod:`handsyn.body.skeletons`.

The model is Google's ``pose_landmarker.task`` (pose_landmarker_full, float16, Apache-2.0: a ZIP of
``pose_detector.tflite`` and ``pose_landmarks_detector.tflite`` dated 2023-04-28), shipped inside handsyn like the
hand model and beside it (``handsyn/capture/models``, see the ``NOTICE.md`` there). It is found without network
access, in order: an explicit path, ``$HANDSYN_POSE_MODEL``, the shipped copy; the first one set is the one used,
and its SHA-256 is checked.

MediaPipe's 33 world landmarks (metres, origin between the hips, x to the image right, y down) are mapped to
Kinect-style joints (:data:`POSE_JOINTS`, :data:`POSE_LANDMARK_MAP`) and rotated 180 degrees about the camera
axis, so y points up and the subject's right side has the larger x, as in MSRAction3D and UTKinect.
"""
from __future__ import annotations

import math
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from handsyn.body.skeletons import SkeletonSet
from handsyn.capture.detector import HandLandmarkDetector
from handsyn.capture.frames import Source, iter_frames, source_name
from handsyn.capture.landmarker_models import SHIPPED_MODEL_PATH, file_sha256
from handsyn.capture.quiet import native_stderr_silenced
from handsyn.errors import InputError, ModelNotFoundError

__all__ = ["POSE_MODEL_SHA256", "POSE_MODEL_ENV_VAR", "POSE_MODEL_FILENAME", "SHIPPED_POSE_MODEL_PATH", "POSE_JOINTS",
           "POSE_LANDMARK_MAP", "HAND_SIDES", "resolve_pose_model", "pose_landmarks_to_joints", "PoseTracker",
           "PoseHandsTracker", "pose_sequence"]

POSE_MODEL_SHA256 = "4eaa5eb7a98365221087693fcc286334cf0858e2eb6e15b506aa4a7ecdcec4ad"
POSE_MODEL_ENV_VAR = "HANDSYN_POSE_MODEL"
POSE_MODEL_FILENAME = "pose_landmarker.task"
SHIPPED_POSE_MODEL_PATH = SHIPPED_MODEL_PATH.parent / POSE_MODEL_FILENAME   # beside the hand model
INSTALL_HINT = (f"reinstall handsyn (`pip install --force-reinstall handsyn`; its package ships "
                f"{POSE_MODEL_FILENAME}), or set {POSE_MODEL_ENV_VAR}=/path/to/{POSE_MODEL_FILENAME}, "
                f"or pass --model PATH")

#: Each skeleton joint as the mean of these MediaPipe pose landmark indices.
POSE_LANDMARK_MAP: dict[str, tuple[int, ...]] = {
    "hip_center": (23, 24), "spine": (11, 12, 23, 24), "shoulder_center": (11, 12), "head": (7, 8),
    "left_shoulder": (11,), "left_elbow": (13,), "left_wrist": (15,), "left_hand": (17, 19),
    "right_shoulder": (12,), "right_elbow": (14,), "right_wrist": (16,), "right_hand": (18, 20),
    "left_hip": (23,), "left_knee": (25,), "left_ankle": (27,), "left_foot": (31,),
    "right_hip": (24,), "right_knee": (26,), "right_ankle": (28,), "right_foot": (32,),
}
POSE_JOINTS: tuple[str, ...] = tuple(POSE_LANDMARK_MAP)
_MAP = np.zeros((len(POSE_JOINTS), 33))
for _r, _idx in enumerate(POSE_LANDMARK_MAP.values()):
    _MAP[_r, list(_idx)] = 1.0 / len(_idx)
_TO_KINECT = np.array([-1.0, -1.0, 1.0])  # 180 degrees about the camera axis


def resolve_pose_model(path: str | os.PathLike[str] | None = None,
                       expected_sha256: str | None = POSE_MODEL_SHA256) -> Path:
    """Locate and verify ``pose_landmarker.task``; raises :class:`ModelNotFoundError` saying how to install it."""
    if path:
        cand, origin = Path(path).expanduser(), "explicit path"
    elif os.environ.get(POSE_MODEL_ENV_VAR, "").strip():
        cand, origin = Path(os.environ[POSE_MODEL_ENV_VAR].strip()).expanduser(), POSE_MODEL_ENV_VAR
    else:
        cand, origin = SHIPPED_POSE_MODEL_PATH, "the copy shipped with handsyn"
    if not cand.is_file():
        raise ModelNotFoundError(f"pose landmarker model not found: {cand} (from {origin}) is not a file; "
                                 f"{INSTALL_HINT}")
    if expected_sha256 is not None and file_sha256(cand) != expected_sha256:
        raise ModelNotFoundError(f"pose landmarker model {cand} (from {origin}) failed its checksum: sha256 "
                                 f"{file_sha256(cand)}, expected {expected_sha256}; {INSTALL_HINT}")
    return cand


def pose_landmarks_to_joints(world: np.ndarray) -> np.ndarray:
    """MediaPipe pose world landmarks (..., 33, 3) -> skeleton joints (..., 20, 3) in :data:`POSE_JOINTS` order."""
    w = np.asarray(world, dtype=float)
    if w.shape[-2:] != (33, 3):
        raise InputError(f"pose landmarks of shape {w.shape}, expected (..., 33, 3)")
    return np.einsum("jk,...kc->...jc", _MAP, w) * _TO_KINECT


class PoseTracker:
    """MediaPipe Pose Landmarker (VIDEO mode) returning one skeleton (20, 3) per frame, or None.

    Parameters
    ----------
    model_path : path-like, optional
        See :func:`resolve_pose_model`.
    min_confidence : float
        Detection, presence and tracking confidence (0.5).
    """

    def __init__(self, model_path: str | os.PathLike[str] | None = None, min_confidence: float = 0.5):
        from mediapipe.tasks.python import BaseOptions, vision

        opts = vision.PoseLandmarkerOptions(
            base_options=BaseOptions(model_asset_path=str(resolve_pose_model(model_path))),
            running_mode=vision.RunningMode.VIDEO, num_poses=1, min_pose_detection_confidence=min_confidence,
            min_pose_presence_confidence=min_confidence, min_tracking_confidence=min_confidence)
        with native_stderr_silenced():
            self._lm = vision.PoseLandmarker.create_from_options(opts)
        self._last_ms = -1

    def detect(self, rgb: np.ndarray, timestamp_ms: int) -> np.ndarray | None:
        """Skeleton (20, 3) in metres of the person in an RGB uint8 frame (H, W, 3), or None if nobody is seen."""
        found = self.detect_landmarks(rgb, timestamp_ms)
        return None if found is None else pose_landmarks_to_joints(found[0])

    def detect_result(self, rgb: np.ndarray, timestamp_ms: float) -> Any:
        """MediaPipe's PoseLandmarkerResult of one frame, or None if nobody is seen. Timestamps are made increasing
        (VIDEO mode needs it); a frame without one (NaN) is taken 33 ms after the last."""
        import mediapipe as mp

        t = float(timestamp_ms)
        ts = max(int(t) if math.isfinite(t) else self._last_ms + 33, self._last_ms + 1)
        self._last_ms = ts
        res = self._lm.detect_for_video(mp.Image(image_format=mp.ImageFormat.SRGB, data=np.ascontiguousarray(rgb)),
                                        ts)
        return res if res.pose_world_landmarks else None

    def detect_landmarks(self, rgb: np.ndarray, timestamp_ms: int) -> tuple[np.ndarray, np.ndarray] | None:
        """MediaPipe's 33 world landmarks (33, 3) m and image landmarks (33, 3) (x, y in 0-1), or None."""
        res = self.detect_result(rgb, timestamp_ms)
        if res is None:
            return None
        w = np.array([[p.x, p.y, p.z] for p in res.pose_world_landmarks[0]])
        im = np.array([[p.x, p.y, p.z] for p in res.pose_landmarks[0]])
        return w, im

    def close(self) -> None:
        self._lm.close()

    def __enter__(self) -> "PoseTracker":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: The two hands of :class:`PoseHandsTracker` output, in order: the subject's own left and right hand.
HAND_SIDES: tuple[str, str] = ("left", "right")


class PoseHandsTracker:
    """MediaPipe Pose and Hands on the same frames: one skeleton (20, 3) and both hands (2, 21, 3) per frame.

    Each hand goes to the side of its MediaPipe handedness label (the subject's own hand on an unmirrored image:
    consistent on both shared videos, 171 and 621 frames). Two hands claiming one side: the more confident keeps it,
    the other takes the free side. (The pose wrists are no better guide: on a video showing only an arm, Pose
    still places a body in 545 of 621 frames, and its wrists split the one hand between both sides.)

    Parameters
    ----------
    pose_model, hand_model : path-like, optional
        ``pose_landmarker.task`` (:func:`resolve_pose_model`) and ``hand_landmarker.task``
        (:func:`handsyn.capture.landmarker_models.resolve_model_path`).
    min_confidence : float
        The pose and hand landmarkers' detection, presence and tracking confidence (0.5).
    """

    def __init__(self, pose_model: str | os.PathLike[str] | None = None,
                 hand_model: str | os.PathLike[str] | None = None, min_confidence: float = 0.5):
        self._pose = PoseTracker(pose_model, min_confidence)
        try:
            self._hands = HandLandmarkDetector(hand_model, num_hands=2, mode="video",
                                               min_detection_confidence=min_confidence,
                                               min_presence_confidence=min_confidence,
                                               min_tracking_confidence=min_confidence)
        except BaseException:
            self._pose.close()
            raise

    def detect(self, rgb: np.ndarray, timestamp_ms: int) -> tuple[np.ndarray | None, np.ndarray]:
        """(skeleton (20, 3) m or None when nobody is seen, hands (2, 21, 3) world landmarks m, NaN where a hand
        is not seen; index 0 the subject's left hand, 1 the right)."""
        joints = self._pose.detect(rgb, timestamp_ms)
        hands = np.full((2, 21, 3), np.nan)
        obs = sorted(self._hands.detect(rgb, float(timestamp_ms)), key=lambda o: -o.handedness_score)
        for o in obs[:2]:
            side = HAND_SIDES.index(o.handedness.lower())
            if not np.isnan(hands[side]).all():
                side = 1 - side
            hands[side] = np.asarray(o.world_landmarks, dtype=float)
        return joints, hands

    def close(self) -> None:
        self._pose.close()
        self._hands.close()

    def __enter__(self) -> "PoseHandsTracker":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _frames(source: Source, fps: float) -> Iterator[tuple[int, np.ndarray]]:
    for f in iter_frames(source, fps=fps):
        ts = f.timestamp_ms if np.isfinite(f.timestamp_ms) else f.index * 1000.0 / fps
        yield int(ts), f.rgb


def pose_sequence(source: Source, label: str | None = None, model_path: str | os.PathLike[str] | None = None,
                  fps: float = 30.0, with_hands: bool = False, hand_model: str | os.PathLike[str] | None = None,
                  max_frames: int = 0) -> SkeletonSet:
    """One skeleton sequence (T, 20, 3) from a video, image folder or camera; frames without a person are NaN.

    ``with_hands``: MediaPipe Hands runs on the same frames too (:class:`PoseHandsTracker`) and the set's
    ``hands`` holds (T, 2, 21, 3) (left, right; NaN where unseen). ``max_frames`` > 0 stops after that many.
    """
    frames, hands = [], []
    tracker: PoseTracker | PoseHandsTracker = (PoseHandsTracker(model_path, hand_model) if with_hands
                                               else PoseTracker(model_path))
    with tracker:
        for ts, rgb in _frames(source, fps):
            if max_frames and len(frames) >= max_frames:
                break
            if isinstance(tracker, PoseHandsTracker):
                j, h = tracker.detect(rgb, ts)
                hands.append(h)
            else:
                j = tracker.detect(rgb, ts)
            frames.append(np.full((len(POSE_JOINTS), 3), np.nan) if j is None else j)
    if not frames:
        raise InputError(f"{source_name(source)}: no frame")
    return SkeletonSet([np.stack(frames)], POSE_JOINTS, None if label is None else np.array([label]), None,
                       np.array([Path(str(source)).stem if not isinstance(source, int) else f"camera{source}"]),
                       source_name(source), [np.stack(hands)] if with_hands else None)
