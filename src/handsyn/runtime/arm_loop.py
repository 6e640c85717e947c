"""The arm loop: a person's arm and hand drive an arm + hand robot (``handsyn run --robot iiwa_mitra``).

Per frame: the person's skeleton (MediaPipe Pose on a video or camera, or a skeleton recording: UTKinect,
MSRAction3D, skeleton-npz) and hand (MediaPipe Hands, the hand nearest the driving arm's wrist) -> the palm target
(:class:`handsyn.robots.arm_teleop.ArmTargets`: relative to the shoulder, scaled to the robot's reach, filtered)
-> the arm's velocity QP (:class:`handsyn.robots.arm_qp.ArmPoseIK`: palm position and orientation, joint and
velocity limits, a posture term) for the arm's joints; the hand's own mapping (the hand loop's: angles, synergy
reconstruction, the robot hand's default mapping) for the hand's joints; both through ONE
:class:`~handsyn.robots.SafetyFilter` of the composed robot. A person not seen: the arm holds ``hold_s``, then goes
to the safe posture (rate-limited); a hand not seen: the same for the hand's joints alone. Every command is checked
again here against the joint and velocity limits (``report["violations"]``, 0 expected).

Out of the loop, as the hand loop's: the live outputs of ``ArmLoopConfig.sinks`` (the browser view, Foxglove,
ROS 2; each frame one :class:`ArmFrameEvent`, handed over without waiting), the command link (``link``: every
frame's command, arm and hand joints, to a ``handsyn robots serve`` robot server), and the MCAP of every command with
the Foxglove channels of the whole robot. They all read the composed model as one MJCF file written for the run
(:func:`handsyn.robots.arm_hand.write_composed`): one robot description, the arm's joints and the hand's.
"""
from __future__ import annotations

import math
import os
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

from handsyn.mujoco_gl import configure_gl

configure_gl()
import cv2  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from handsyn.body.pose import POSE_JOINTS, PoseTracker, pose_landmarks_to_joints  # noqa: E402
from handsyn.body.recording import draw_skeleton, read_recording, skeleton_in_robot_frame  # noqa: E402
from handsyn.body.skeletons import KINECT_V1_JOINTS  # noqa: E402
from handsyn.capture import (Frame, HandLandmarkDetector, HandObservation, frame_count, iter_frames,  # noqa: E402
                             source_fps)
from handsyn.errors import InputError  # noqa: E402
from handsyn.hand import HandAngles  # noqa: E402
from handsyn.link import JointStateRecorder  # noqa: E402
from handsyn.robots import SafetyFilter, make_mapping, resolve_mapping  # noqa: E402
from handsyn.robots.arm_hand import ArmHandModel, composed_robot, side_models, write_composed  # noqa: E402
from handsyn.robots.arm_hand_spec import ArmHandSpec, DualArmHandSpec, load_arm_hand  # noqa: E402
from handsyn.robots.arm_qp import ArmPoseIK, rotation_error  # noqa: E402
from handsyn.robots.arm_teleop import (ArmTarget, ArmTargets, arm_joint_names, hand_palm_frame,  # noqa: E402
                                       torso_frame)
from handsyn.runtime.pipeline import FrameResult  # noqa: E402
from handsyn.runtime.robot_link import RobotLink  # noqa: E402
from handsyn.runtime.sinks import FrameEvent  # noqa: E402
from handsyn.synergies import PostureCoder, default_reconstructor  # noqa: E402
from handsyn.viz import VideoWriter, compose_side_by_side, draw_caption, draw_hand  # noqa: E402

__all__ = ["ArmLoopConfig", "ArmHandController", "ArmFrame", "SideFrame", "ArmMeter", "ArmPoseDetector", "ArmRenderer",
           "ArmFrameEvent", "person_arm_segments", "run_arm_loop", "SKELETON_SUFFIXES", "is_skeleton_file",
           "body_fits_hands"]

SKELETON_SUFFIXES = (".txt", ".npz")
MIN_VISIBILITY = 0.3          # MediaPipe Pose visibility below which a shoulder or wrist is not seen (an arm held
                              # toward the camera scores 0.4-0.5 on samples_gesture_test_video; 0.1-0.2 when down)
HAND_MATCH = 3.0              # a hand is the arm's when its wrist is within this many hand lengths of the Pose
                              # wrist (samples_gesture_test_video: 0.3-2.2, 5th-95th percentile)
MIN_SHOULDERS_PER_HAND = 1.5  # see body_fits_hands
_POSE_ARM = {"right": (12, 14, 16), "left": (11, 13, 15)}   # MediaPipe Pose: shoulder, elbow, wrist


def is_skeleton_file(source: str | int) -> bool:
    """A skeleton recording (UTKinect ``joints_*.txt``, MSRAction3D ``*_skeleton3D.txt``, skeleton-npz)."""
    return isinstance(source, str) and Path(source).suffix.lower() in SKELETON_SUFFIXES


@dataclass
class ArmLoopConfig:
    """Settings of :func:`run_arm_loop`."""

    source: str | int
    robot: str = "iiwa_mitra"
    mapping: str = "default"        # the hand's mapping: its own (YAML ``mapping``) or a name
    side: str | None = None         # the person's arm that drives the robot (default: the robot hand's side)
    record: Path | None = None      # MCAP of every arm and hand joint command
    render: Path | None = None      # side-by-side MP4 (person | robot)
    snapshot: Path | None = None    # PNG of the middle rendered frame
    render_height: int = 480
    max_frames: int | None = None
    hold_s: float = 0.5
    synergies: bool = True
    arm_mjcf: str | None = None
    hand_mjcf: str | None = None
    model_path: str | None = None   # MediaPipe hand landmarker
    pose_model: str | None = None   # MediaPipe pose landmarker
    skeleton_fps: float = 30.0      # skeleton-npz frame rate
    settle_s: float = 1.0           # tracking errors are also reported from this long after the person is found
    keep_errors: bool = False       # report["errors"]: the per-frame errors (to pool them over recordings)
    stop: threading.Event | None = None  # set it (e.g. from a signal handler) to end the loop cleanly: files kept
    sinks: list[Any] = field(default_factory=list)   # live outputs (view, Foxglove, ROS 2): each frame, never waited on
    link: str | None = None         # tcp://HOST:PORT of a robot server (handsyn robots serve ARM_HAND_ROBOT)
    token: str | None = None        # the link's shared token
    reconnect_s: float = 1.0        # a lost link is retried this often, s
    realtime: bool | None = None    # pace a file at its frame rate; None: when commanding a robot (link)
    notify: Callable[[str], None] | None = None   # link lost / re-made, said at once (default: a logged warning)


@dataclass(frozen=True)
class ArmFrameEvent(FrameEvent):
    """A :class:`~handsyn.runtime.sinks.FrameEvent` of the arm loop: ``hands`` are the hands driving the robot's
    hands; ``result.ok`` is whether the person's arm was followed. Also, for a drawing beside the robot:

    Attributes
    ----------
    person_arm : ndarray (n, 2, 3) or None
        The person's arm(s) and shoulders as line segments in the robot's frame (m), placed and scaled as the palm
        target is (:func:`person_arm_segments`); None when no arm is seen.
    palm_targets : ndarray (k, 3) or None
        Each followed arm's palm target, robot frame, m.
    """

    person_arm: np.ndarray | None = None
    palm_targets: np.ndarray | None = None


@dataclass(frozen=True)
class SideFrame:
    """One arm's part of a frame: its palm ``target`` (or None), the palm position / orientation errors of the
    command (m, deg; NaN without a target), limit flags, whether the arm and its hand were followed."""

    side: str
    target: ArmTarget | None
    position_error: float
    orientation_error_deg: float
    at_position_limit: bool
    at_velocity_limit: bool
    person: bool
    hand: bool
    tracked_s: float


@dataclass(frozen=True)
class ArmFrame:
    """What one frame produced: the safe ``command`` (n_joints,) rad and each arm's :class:`SideFrame`; the
    attributes of the first arm are repeated here (a one-armed robot's)."""

    command: np.ndarray
    sides: tuple[SideFrame, ...]

    @property
    def target(self) -> ArmTarget | None:
        return self.sides[0].target

    @property
    def position_error(self) -> float:
        return self.sides[0].position_error

    @property
    def orientation_error_deg(self) -> float:
        return self.sides[0].orientation_error_deg

    @property
    def person(self) -> bool:
        return any(s.person for s in self.sides)

    @property
    def hand(self) -> bool:
        return any(s.hand for s in self.sides)

    @property
    def at_position_limit(self) -> bool:
        return any(s.at_position_limit for s in self.sides)

    @property
    def at_velocity_limit(self) -> bool:
        return any(s.at_velocity_limit for s in self.sides)


class _ArmChannel:
    """One arm and its hand: the person's arm -> palm target -> QP; the person's hand -> the hand's mapping."""

    def __init__(self, model: ArmHandModel, joint_names: tuple[str, ...], side: str | None, mapping: str,
                 synergies: bool, hand_mjcf: str | None, jit: bool | None) -> None:
        spec = model.spec
        self.model = model
        self.spec = spec
        self.joint_names = tuple(joint_names)
        self.targets = ArmTargets(model, joint_names, side=side)
        self.side = self.targets.side
        self.ik = ArmPoseIK(model, jit=jit)
        self.mapping_kind = resolve_mapping(mapping, spec.hand, hand_mjcf)
        self.mapping = make_mapping(self.mapping_kind, spec.hand, mjcf=hand_mjcf, jit=jit)
        self.hand_angles = HandAngles(jit=jit)
        self.coder = PostureCoder(default_reconstructor(), jit=jit) \
            if synergies and self.mapping_kind != "vector" else None
        self._code: np.ndarray | None = None
        self.since_person = math.inf
        self.since_hand = math.inf
        self.tracked_s = 0.0           # time since the person's arm was (re)found
        self.hand_errors = 0
        self.seen_run = 0

    def hand_target(self, hand: HandObservation | None) -> np.ndarray | None:
        if hand is None:
            return None
        lm = hand.world_landmarks if hand.world_landmarks is not None else hand.landmarks
        try:
            lm, angles = self.hand_angles.angles(lm)
            if self.coder is not None:
                angles, _, self._code = self.coder.code_angles(angles, warm_start=self._code)
            t = self.mapping.map_arrays(lm, angles, hand.handedness)
        except (InputError, ArithmeticError, ValueError, np.linalg.LinAlgError):
            self.hand_errors += 1
            self._code = None
            return None
        return t if np.all(np.isfinite(t)) else None

    def plan(self, last: np.ndarray, target: np.ndarray, joints: np.ndarray | None, hand: HandObservation | None,
             dt: float, hold_s: float, acquire: int) -> tuple[ArmTarget | None, bool, bool]:
        """Write this arm's and hand's joint targets into ``target``; returns (palm target, velocity bound
        active, hand followed)."""
        spec = self.spec
        palm = None
        if hand is not None and hand.world_landmarks is not None:
            palm = hand_palm_frame(hand.world_landmarks, self.model.side_landmark)
        seen = joints is not None and self.targets.person_arm(joints) is not None
        self.seen_run = self.seen_run + 1 if seen else 0
        arm_target = self.targets.update(joints, dt, palm) if self.seen_run >= acquire else None
        at_vel = False
        if arm_target is not None:
            if self.since_person > hold_s:
                self.tracked_s = 0.0
            self.since_person = 0.0
            self.tracked_s += dt
            st = self.ik.step(last, arm_target.position, min(dt, 0.1), frame=arm_target.frame, axis=arm_target.axis)
            target[spec.arm_slice] = st.posture
            at_vel = st.at_velocity_limit
        else:
            self.since_person += dt
            if self.since_person > hold_s:
                target[spec.arm_slice] = spec.arm.safe
                self.targets.reset()
        ht = self.hand_target(hand) if arm_target is not None else None
        if ht is not None:
            self.since_hand = 0.0
            target[spec.hand_slice] = ht
        else:
            self.since_hand += dt
            if self.since_hand > hold_s:
                if self.since_hand - dt <= hold_s:
                    self.mapping.reset()
                    self._code = None
                target[spec.hand_slice] = spec.hand.safe
        return arm_target, at_vel, ht is not None

    def measure(self, cmd: np.ndarray, arm_target: ArmTarget | None, at_vel: bool, hand: bool) -> SideFrame:
        qa = cmd[self.spec.arm_slice]
        at_pos = bool(np.any((qa - self.ik.lower < 0.01) | (self.ik.upper - qa < 0.01)))
        pos_err = ori_err = math.nan
        if arm_target is not None:
            p, R = self.model.palm_pose(cmd)
            pos_err = float(np.linalg.norm(arm_target.position - p))
            if arm_target.frame is not None:
                ori_err = float(np.degrees(np.linalg.norm(rotation_error(arm_target.frame, R))))
            elif arm_target.axis is not None:
                ori_err = float(np.degrees(np.arccos(np.clip(R[:, 1] @ arm_target.axis, -1.0, 1.0))))
        return SideFrame(self.side, arm_target, pos_err, ori_err, at_pos, at_vel, arm_target is not None, hand,
                         self.tracked_s)


class ArmHandController:
    """Per-frame control of an arm + hand robot, or of both arms and hands of a dual-arm robot (no I/O):
    skeleton + hand landmarks -> one safe command through one :class:`~handsyn.robots.SafetyFilter`.

    Parameters
    ----------
    spec : ArmHandSpec, DualArmHandSpec or str
    joint_names : sequence of str
        The skeleton's joint names.
    mapping : str
        The hands' mapping (``default``: each hand's own).
    synergies : bool
        The hand loop's synergy reconstruction of the posture before the mapping.
    hold_s : float
        Hold time after the person's arm (or hand) is lost, s, before the safe posture.
    side : {"right", "left"}, optional
        A one-armed robot's driving arm (default: its hand's side); a dual-arm robot's arms follow the person's
        arms of their own side.
    acquire_frames : int
        Frames in a row an arm must be seen before the robot follows it (a person appearing for a frame or two
        is a detector's ghost more often than a person: MediaPipe Pose on human_hand_video.mp4, a hand filling
        the picture, finds 'shoulders' in 10 scattered frames).
    """

    def __init__(self, spec: ArmHandSpec | DualArmHandSpec | str, joint_names: tuple[str, ...] = KINECT_V1_JOINTS,
                 mapping: str = "default", synergies: bool = True, hold_s: float = 0.5, side: str | None = None,
                 arm_mjcf: str | None = None, hand_mjcf: str | None = None, jit: bool | None = None,
                 acquire_frames: int = 5) -> None:
        self.spec = load_arm_hand(spec) if isinstance(spec, str) else spec
        models = side_models(self.spec, arm_mjcf, hand_mjcf)
        dual = isinstance(self.spec, DualArmHandSpec)
        self.channels = [_ArmChannel(m, joint_names, m.spec.side if dual else side, mapping, synergies,
                                     None if dual else hand_mjcf, jit) for m in models]
        self.model, self.targets, self.ik = models[0], self.channels[0].targets, self.channels[0].ik
        self.mapping_kind = self.channels[0].mapping_kind
        self.filter = SafetyFilter(self.spec.robot, jit=jit)
        self.hold_s = float(hold_s)
        self.acquire_frames = int(acquire_frames)

    @property
    def sides(self) -> tuple[str, ...]:
        return tuple(c.side for c in self.channels)

    @property
    def command(self) -> np.ndarray:
        return self.filter.last.copy()

    @property
    def since_person(self) -> float:
        return min(c.since_person for c in self.channels)

    @property
    def tracked_s(self) -> float:
        return self.channels[0].tracked_s

    @property
    def hand_errors(self) -> int:
        return sum(c.hand_errors for c in self.channels)

    def step(self, joints: np.ndarray | None, hands: HandObservation | dict[str, HandObservation | None] | None,
             dt: float) -> ArmFrame:
        """One frame: ``joints`` (J, 3) m or None (no person); ``hands``: the driving hand (one arm) or a hand
        per side (``{"left": ..., "right": ...}``), None where not seen; ``dt`` s."""
        last = self.filter.last
        target = last.copy()
        dt_ok = float(dt) if np.isfinite(dt) and dt > 0 else 1 / 30
        if not isinstance(hands, dict):
            hands = {self.channels[0].side: hands}
        plans = [c.plan(last, target, joints, hands.get(c.side), dt_ok, self.hold_s, self.acquire_frames)
                 for c in self.channels]
        cmd = self.filter(target, dt_ok)
        return ArmFrame(cmd, tuple(c.measure(cmd, *p) for c, p in zip(self.channels, plans)))


class ArmMeter:
    """The run's numbers: palm tracking error against the scaled target (pooled over the arms), limits,
    violations, unreachable targets."""

    def __init__(self, controller: ArmHandController, settle_s: float = 1.0) -> None:
        self.c = controller
        self.settle_s = float(settle_s)
        self.frames = self.person = self.hand = self.arm_frames = 0
        self.pos: list[float] = []
        self.ori: list[float] = []
        self.pos_settled: list[float] = []
        self.ori_settled: list[float] = []
        self.at_pos = self.at_vel = self.clamped = self.beyond = 0
        self.violations = {"position": 0, "velocity": 0}
        self._prev = controller.filter.last.copy()

    def add(self, f: ArmFrame, dt: float) -> None:
        spec = self.c.spec.robot
        self.frames += 1
        cmd = f.command
        if np.any(cmd < spec.lower - 1e-9) or np.any(cmd > spec.upper + 1e-9) or not np.all(np.isfinite(cmd)):
            self.violations["position"] += 1
        step = spec.velocity * min(max(dt, 0.0), self.c.filter.max_dt) + 1e-9
        if np.any(np.abs(cmd - self._prev) > step):
            self.violations["velocity"] += 1
        self._prev = cmd.copy()
        self.at_pos += f.at_position_limit
        self.at_vel += f.at_velocity_limit
        self.person += f.person
        self.hand += f.hand
        for sf in f.sides:
            if not sf.person:
                continue
            self.arm_frames += 1
            self.clamped += sf.target.clamped
            self.beyond += sf.target.beyond_reach
            self.pos.append(sf.position_error)
            settled = sf.tracked_s >= self.settle_s
            if settled:
                self.pos_settled.append(sf.position_error)
            if np.isfinite(sf.orientation_error_deg):
                self.ori.append(sf.orientation_error_deg)
                if settled:
                    self.ori_settled.append(sf.orientation_error_deg)

    @staticmethod
    def _stats(x: list[float], scale: float = 1.0) -> dict[str, float] | None:
        if not x:
            return None
        a = np.asarray(x) * scale
        return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "n": int(len(a))}

    def summary(self) -> dict[str, Any]:
        n = max(self.frames, 1)
        return {
            "frames": self.frames, "frames_with_person": self.person, "frames_with_hand": self.hand,
            "arm_frames": self.arm_frames,
            "palm_error_mm": self._stats(self.pos, 1000.0), "orientation_error_deg": self._stats(self.ori),
            "palm_error_mm_settled": self._stats(self.pos_settled, 1000.0),
            "orientation_error_deg_settled": self._stats(self.ori_settled),
            "at_position_limit": self.at_pos / n, "at_velocity_limit": self.at_vel / n,
            "target_lifted_to_min_height": self.clamped / max(self.arm_frames, 1),
            "target_beyond_reach": self.beyond / max(self.arm_frames, 1), "violations": dict(self.violations),
            "safety": {"clamped": self.c.filter.clamped, "rate_limited": self.c.filter.rate_limited,
                       "rejected_values": self.c.filter.rejected_values},
        }


class ArmPoseDetector:
    """MediaPipe Pose Landmarker (VIDEO mode) keeping what :class:`handsyn.body.pose.PoseTracker` drops: per
    landmark visibility and the image position. An arm whose shoulder or wrist is less visible than
    :data:`MIN_VISIBILITY` is not seen (its joints NaN): MediaPipe still guesses landmarks outside the frame (the
    elbow of an arm pointing at the camera is hidden behind the hand, so it is not asked for)."""

    def __init__(self, model_path: str | os.PathLike[str] | None = None, min_confidence: float = 0.5) -> None:
        self._pose = PoseTracker(model_path, min_confidence)

    def detect(self, rgb: np.ndarray, timestamp_ms: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Skeleton (20, 3) m (:data:`POSE_JOINTS`; arms not seen are NaN) and image landmarks (33, 4: x, y
        normalised, z, visibility), or None when nobody is seen."""
        res = self._pose.detect_result(rgb, timestamp_ms)
        if res is None:
            return None
        w = np.array([[p.x, p.y, p.z] for p in res.pose_world_landmarks[0]])
        img = np.array([[p.x, p.y, p.z, p.visibility if p.visibility is not None else 1.0]
                        for p in res.pose_landmarks[0]])
        joints = pose_landmarks_to_joints(w)
        for side, idx in _POSE_ARM.items():
            if np.any(img[[idx[0], idx[2]], 3] < MIN_VISIBILITY):
                for name in arm_joint_names(side)[1:]:
                    joints[POSE_JOINTS.index(name)] = np.nan
        return joints, img

    def close(self) -> None:
        self._pose.close()


def _image_xy(points: np.ndarray, aspect: float) -> np.ndarray:
    """Normalised image points (..., >=2) -> (..., 2) in units of the image height (x scaled by width / height)."""
    return np.asarray(points)[..., :2] * np.array([aspect, 1.0])


def _hand_size(h: HandObservation, aspect: float) -> float:
    """Wrist -> middle knuckle in the image, image heights."""
    xy = _image_xy(h.landmarks[[0, 9]], aspect)
    return float(np.linalg.norm(xy[1] - xy[0]))


def _nearest_hand(hands: list[HandObservation], img: np.ndarray | None, side: str,
                  aspect: float = 1.0) -> HandObservation | None:
    """The detected hand at the arm's wrist in the image: within :data:`HAND_MATCH` of its own size, the nearest
    one whose MediaPipe handedness is the arm's side, else the nearest (its handedness alone when there is no
    pose)."""
    if not hands:
        return None
    if img is None:
        own = [h for h in hands if h.handedness.lower() == side]
        return own[0] if own else None
    wrist = _image_xy(img[_POSE_ARM[side][2]], aspect)
    d = [float(np.linalg.norm(_image_xy(h.landmarks[0], aspect) - wrist)) / max(_hand_size(h, aspect), 1e-6)
         for h in hands]
    near = [k for k in np.argsort(d) if d[k] < HAND_MATCH]
    own = [k for k in near if hands[k].handedness.lower() == side]   # MediaPipe's handedness breaks a tie
    return hands[(own or near)[0]] if near else None


def body_fits_hands(hands: list[HandObservation], img: np.ndarray, aspect: float = 1.0) -> bool:
    """Whether a pose is a person's: False when its shoulders are closer together in the picture than
    :data:`MIN_SHOULDERS_PER_HAND` times the length of the largest hand found (MediaPipe Pose then took a hand
    filling the picture for a whole body: on human_hand_video.mp4, no shoulder in view, the 'shoulders' are
    0.1-0.7 hand lengths apart; on samples_gesture_test_video.mp4 a real person's are 3-10, 5th-95th percentile)."""
    if not hands:
        return True
    xy = _image_xy(img[[11, 12]], aspect)
    width = float(np.linalg.norm(xy[0] - xy[1]))
    return width >= MIN_SHOULDERS_PER_HAND * max(_hand_size(h, aspect) for h in hands)


class ArmRenderer:
    """The robot arm and hand drawn by MuJoCo at the commanded posture (kinematic), with the palm target marked."""

    def __init__(self, controller: ArmHandController, height: int = 480) -> None:
        self.c = controller
        m = controller.model.model
        m.vis.global_.offwidth = max(m.vis.global_.offwidth, height)
        m.vis.global_.offheight = max(m.vis.global_.offheight, height)
        m.vis.headlight.ambient[:] = 0.45
        m.vis.headlight.diffuse[:] = 0.6
        self.data = mujoco.MjData(m)
        self.renderer = mujoco.Renderer(m, height, height)
        self.cam = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(m, self.cam)
        v = controller.spec.robot.view
        for key, attr in (("azimuth", "azimuth"), ("elevation", "elevation"), ("distance", "distance")):
            if key in v:
                setattr(self.cam, attr, float(v[key]))
        if "lookat" in v:
            self.cam.lookat[:] = v["lookat"]
        self.opt = mujoco.MjvOption()
        self.opt.sitegroup[:] = 0      # the models' marker sites (the palm target is drawn here instead)
        self.floor = not np.any(m.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)

    def render(self, command: np.ndarray, targets: list[ArmTarget | None], caption: list[str]) -> np.ndarray:
        m, d = self.c.model.model, self.data
        d.qpos[:] = self.c.model.kin.qpos(command)
        mujoco.mj_forward(m, d)
        self.renderer.update_scene(d, self.cam, self.opt)
        scn = self.renderer.scene
        for target in targets:
            if target is not None and scn.ngeom < scn.maxgeom:
                g = scn.geoms[scn.ngeom]
                mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.025, 0, 0]), target.position,
                                    np.eye(3).ravel(), np.array([0.1, 0.9, 0.2, 0.8], dtype=np.float32))
                scn.ngeom += 1
        if self.floor:
            self._floor(scn)
        return draw_caption(self.renderer.render(), caption)

    @staticmethod
    def _floor(scn: mujoco.MjvScene) -> None:
        if scn.ngeom < scn.maxgeom:
            g = scn.geoms[scn.ngeom]
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_PLANE, np.array([1.5, 1.5, 0.01]), np.zeros(3),
                                np.eye(3).ravel(), np.array([0.32, 0.34, 0.38, 1], dtype=np.float32))
            scn.ngeom += 1

    def close(self) -> None:
        self.renderer.close()


def _draw_pose_arm(rgb: np.ndarray, img: np.ndarray | None, sides: tuple[str, ...]) -> np.ndarray:
    out = rgb.copy()
    if img is None:
        return out
    h, w = out.shape[:2]
    pts = [(int(img[i, 0] * w), int(img[i, 1] * h)) for i in (11, 12)]
    cv2.line(out, pts[0], pts[1], (90, 200, 255), 3, cv2.LINE_AA)
    for s, idx in _POSE_ARM.items():
        if np.any(img[[idx[0], idx[2]], 3] < MIN_VISIBILITY):
            continue
        p = [(int(img[i, 0] * w), int(img[i, 1] * h)) for i in idx]
        col = (60, 220, 80) if s in sides else (90, 200, 255)
        cv2.line(out, p[0], p[1], col, 4, cv2.LINE_AA)
        cv2.line(out, p[1], p[2], col, 4, cv2.LINE_AA)
        for q in p:
            cv2.circle(out, q, 6, (255, 255, 255), -1, cv2.LINE_AA)
    return out


@dataclass
class _Input:
    """One frame of input: time (s), skeleton (J, 3) or None, hands, the person's picture (for the video), the
    camera frame (None for a skeleton) and the detectors' durations (ms)."""

    t: float
    joints: np.ndarray | None
    hands: dict[str, HandObservation | None]
    picture: Any   # callable () -> RGB, built only when rendering
    rgb: np.ndarray | None = None
    latency_ms: dict[str, float] = field(default_factory=dict)


def _video_inputs(cfg: ArmLoopConfig, sides: tuple[str, ...], counts: dict[str, int]) -> Iterator[_Input]:
    pose = ArmPoseDetector(cfg.pose_model)
    try:
        with HandLandmarkDetector(model_path=cfg.model_path, num_hands=2, mode="video") as det:
            for k, f in enumerate(iter_frames(cfg.source)):
                if cfg.max_frames is not None and k >= cfg.max_frames:
                    break
                t0 = time.perf_counter()
                got = pose.detect(f.rgb, f.timestamp_ms)
                t1 = time.perf_counter()
                hands = det.detect(f.rgb, timestamp_ms=f.timestamp_ms, frame=f.index, source=f.source)
                lat = {"pose": (t1 - t0) * 1e3, "hands": (time.perf_counter() - t1) * 1e3}
                joints, img = got if got is not None else (None, None)
                counts["pose_found"] += got is not None
                aspect = f.rgb.shape[1] / f.rgb.shape[0]
                if img is not None and not body_fits_hands(hands, img, aspect):
                    counts["pose_rejected"] += 1
                    joints = img = None
                mine = {sd: _nearest_hand(hands, img, sd, aspect) if joints is not None else None for sd in sides}
                t = f.timestamp_ms / 1000.0 if np.isfinite(f.timestamp_ms) else k / 30.0

                def picture(rgb: np.ndarray = f.rgb, img: np.ndarray | None = img,
                            mine: dict = mine) -> np.ndarray:
                    out = _draw_pose_arm(rgb, img, sides)
                    for h in mine.values():
                        if h is not None:
                            out = draw_hand(out, h.landmarks, label=h.handedness)
                    return out

                yield _Input(t, joints, mine, picture, f.rgb, lat)
    finally:
        pose.close()


def _skeleton_inputs(cfg: ArmLoopConfig) -> tuple[tuple[str, ...], Iterator[_Input]]:
    rec = read_recording(str(cfg.source), fps=cfg.skeleton_fps)
    try:
        placed = skeleton_in_robot_frame(rec.in_kinect_order(), distance=1.5)
    except InputError:
        placed = None

    def gen() -> Iterator[_Input]:
        for k in range(len(rec.times)):
            if cfg.max_frames is not None and k >= cfg.max_frames:
                break
            j = rec.joints[k]
            seen = j if np.isfinite(j).any() else None

            def picture(k: int = k) -> np.ndarray:
                if placed is None:
                    return np.full((cfg.render_height, cfg.render_height, 3), 30, np.uint8)
                return draw_skeleton(placed[k], size=cfg.render_height, highlight=None,
                                     caption=f"{Path(str(cfg.source)).name} t = {rec.times[k]:.2f} s")

            yield _Input(float(rec.times[k]), seen, {}, picture)
    return rec.joint_names, gen()


def person_arm_segments(ctrl: ArmHandController, joints: np.ndarray | None) -> np.ndarray | None:
    """The person's driving arm(s) (shoulder - elbow - wrist - hand) and shoulder line as line segments (n, 2, 3)
    in the robot's frame, m: each point placed as the palm target is (relative to the person's shoulder in their
    torso frame, mirrored where the robot's arm is the other side's, scaled to the robot's reach, at the robot's
    shoulder), unfiltered; None when no followed arm is seen or no scale is known yet."""
    if joints is None:
        return None
    j = np.asarray(joints, dtype=float)
    segs = []
    for c in ctrl.channels:
        t = c.targets
        if t.scale is None or t.person_arm(j) is None:
            continue
        names = c.joint_names
        idx = [names.index(n) if n in names else -1 for n in arm_joint_names(c.side)]
        ls, rs = names.index("left_shoulder"), names.index("right_shoulder")
        up = names.index(next(n for n in ("hip_center", "spine") if n in names))
        B = torso_frame(j[ls], j[rs], j[up], j[names.index("shoulder_center")])
        s0 = j[idx[0]]
        other = j[rs if c.side == "left" else ls]
        pts = [j[i] for i in idx if i >= 0 and np.all(np.isfinite(j[i]))]
        rel = (np.array([other] + pts) - s0) @ B
        if t.mirror:
            rel[:, 1] *= -1.0
        p = c.model.shoulder + t.scale * rel
        segs += [(p[0], p[1])] + [(p[k], p[k + 1]) for k in range(1, len(p) - 1)]
    out = np.array(segs, dtype=float).reshape(-1, 2, 3)
    return out if len(out) and np.all(np.isfinite(out)) else None


_NO_PICTURE = np.zeros((1, 1, 3), np.uint8)


def run_arm_loop(cfg: ArmLoopConfig) -> dict[str, Any]:
    """Run the arm loop over the whole source (or until ``cfg.stop`` is set: the recording and the video are then
    complete up to that frame); returns the report (see :meth:`ArmMeter.summary`, plus ``fps``, ``seconds``,
    ``robot``, ``mapping``, ``side``, ``source_kind``, ``recorded``, ``interrupted``, the files written, with a link
    ``commands_sent``, ``link_errors``, ``link_losses``, ``reconnects``, ``link_replies``, and with live outputs
    ``sinks``: per sink, published, handled, dropped, errors, ...).

    Raises
    ------
    InputError
        A bad source or robot; a skeleton without the driving arm; no person in any frame of the source.
    HandsynError, LinkError
        The robot server cannot be reached at the start, or serves another robot.
    """
    with tempfile.TemporaryDirectory(prefix="handsyn-arm-") as tmp:
        return _run_arm_loop(cfg, Path(tmp))


def _run_arm_loop(cfg: ArmLoopConfig, tmp: Path) -> dict[str, Any]:
    spec = load_arm_hand(cfg.robot)
    skeleton = is_skeleton_file(cfg.source)
    dual = isinstance(spec, DualArmHandSpec)
    side = "both" if dual else (cfg.side or spec.hand.handedness or "right")
    sides = ("left", "right") if dual else (side,)
    counts = {"pose_found": 0, "pose_rejected": 0}
    if skeleton:
        names, inputs = _skeleton_inputs(cfg)
    else:
        names, inputs = POSE_JOINTS, _video_inputs(cfg, sides, counts)
    ctrl = ArmHandController(spec, tuple(names), mapping=cfg.mapping, synergies=cfg.synergies, hold_s=cfg.hold_s,
                             side=None if dual else side, arm_mjcf=cfg.arm_mjcf, hand_mjcf=cfg.hand_mjcf)
    meter = ArmMeter(ctrl, cfg.settle_s)
    robot = spec.robot
    model_file: Path | None = None
    if cfg.sinks or cfg.record:      # the composed model as one MJCF file: what the sinks and the MCAP read
        model_file = write_composed(spec, tmp, cfg.arm_mjcf, cfg.hand_mjcf)
        robot = composed_robot(spec, model_file)
    recorder = renderer = writer = link = None
    fps = (30.0 if skeleton else source_fps(cfg.source)) or 30.0
    pace = (cfg.link is not None and not isinstance(cfg.source, int)) if cfg.realtime is None else cfg.realtime
    frames_rendered: list[int] = []
    step_s: list[float] = []
    frame_ends: list[float] = []
    opened: list[Any] = []
    sink_reports: dict[str, Any] = {}
    t_start = time.perf_counter()
    t0_ns = time.time_ns()
    last_t: float | None = None
    first_t: float | None = None
    snapshot_at = _middle(cfg, skeleton) if cfg.snapshot is not None else -1
    try:
        for sink in cfg.sinks:
            sink.open(robot, str(model_file))
            opened.append(sink)
        if cfg.link:
            link = RobotLink(cfg.link, robot.name, token=cfg.token, reconnect_s=cfg.reconnect_s, notify=cfg.notify)
        if cfg.record:
            recorder = JointStateRecorder(cfg.record, frame_id=spec.name, robot=robot, mjcf=model_file)
        if cfg.render:
            renderer = ArmRenderer(ctrl, cfg.render_height)
            writer = VideoWriter(cfg.render, fps=fps)
            writer.__enter__()
        k = -1
        interrupted = False
        t_wall0 = time.perf_counter()
        for k, inp in enumerate(inputs):
            if cfg.stop is not None and cfg.stop.is_set():
                interrupted, k = True, k - 1
                break
            dt = 1 / fps if last_t is None else max(inp.t - last_t, 0.0)
            last_t = inp.t
            if first_t is None:
                first_t = inp.t
            if pace:       # a real robot lives in wall time: a file is played no faster than it was filmed
                wait = t_wall0 + (inp.t - first_t) - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
            t1 = time.perf_counter()
            f = ctrl.step(inp.joints, inp.hands, dt)
            control_s = time.perf_counter() - t1
            step_s.append(control_s)
            meter.add(f, dt)
            stamp_ns = t0_ns + round(inp.t * 1e9)
            if link is not None:
                link.send_joint_command(f.command, t=stamp_ns / 1e9)
            seen = [h for h in inp.hands.values() if h is not None]
            if recorder is not None:
                recorder.write_ns(robot.joints, f.command, stamp_ns)
                if seen:
                    recorder.write_hand(seen[0].world_landmarks, None, seen[0].handedness, frame=k)
            if opened:
                targets = [sf.target.position for sf in f.sides if sf.target is not None]
                event = ArmFrameEvent(
                    k, Frame(k, inp.t * 1000.0, inp.rgb if inp.rgb is not None else _NO_PICTURE, str(cfg.source)),
                    seen, FrameResult(f.command, None, None, f.person), stamp_ns,
                    {"control": control_s * 1e3, **inp.latency_ms},
                    person_arm=person_arm_segments(ctrl, inp.joints),
                    palm_targets=np.array(targets) if targets else None)
                for sink in opened:
                    sink.publish(event)
            if renderer is not None and writer is not None:
                state = "tracking" if f.person else ("holding" if ctrl.since_person <= ctrl.hold_s else "safe posture")
                cap = [f"{spec.name}: {state}"]
                if f.person:
                    cap.append(f"palm error {f.position_error * 1000:.0f} mm"
                               + (f", {f.orientation_error_deg:.0f} deg" if np.isfinite(f.orientation_error_deg)
                                  else ""))
                out = compose_side_by_side(inp.picture(), renderer.render(f.command, [sf.target for sf in f.sides], cap),
                                           cfg.render_height)
                writer.write(out)
                frames_rendered.append(k)
                if cfg.snapshot is not None and k == snapshot_at:
                    cv2.imwrite(str(cfg.snapshot), cv2.cvtColor(out, cv2.COLOR_RGB2BGR))
            frame_ends.append(time.perf_counter())
        if k < 0:
            raise InputError(f"{cfg.source}: no frame")
        if writer is not None:
            writer.__exit__(None, None, None)
            writer = None
        if recorder is not None:
            recorder.close()
    except BaseException as exc:
        if writer is not None:
            writer.__exit__(type(exc), exc, exc.__traceback__)
        if recorder is not None:
            recorder.abort()
        raise
    finally:
        if renderer is not None:
            renderer.close()
        if link is not None:
            link.close()
        for sink in opened:
            key = sink.name if sink.name not in sink_reports else f"{sink.name}-{len(sink_reports) + 1}"
            sink_reports[key] = sink.close()
    seconds = time.perf_counter() - t_start
    report = meter.summary()
    if not meter.person:
        what = "skeleton" if skeleton else "person (MediaPipe Pose) with a visible " + (
            "arm" if dual else side + " arm")
        raise InputError(f"{cfg.source}: no {what} in any of the {meter.frames} frame(s); the robot held its safe "
                         f"posture")
    report.update({
        "robot": spec.name, "arm": spec.arm.name,
        "hand": "+".join(s.hand.name for s in spec.sides.values()) if dual else spec.hand.name,
        "mapping": ctrl.mapping_kind,
        "side": side, "source": str(cfg.source), "source_kind": "skeleton" if skeleton else "video",
        "seconds": seconds, "fps": meter.frames / seconds if seconds > 0 else math.inf,
        # frames/s once running: the frames after the first over their time (no model loading, no sink start-up)
        "loop_fps": ((len(frame_ends) - 1) / (frame_ends[-1] - frame_ends[0])
                     if len(frame_ends) > 1 and frame_ends[-1] > frame_ends[0] else math.nan),
        "control_ms": {"median": float(np.median(step_s) * 1e3), "p99": float(np.percentile(step_s, 99) * 1e3)},
        "scale": ctrl.targets.scale, "robot_reach_m": ctrl.model.reach, "hand_errors": ctrl.hand_errors,
        "recorded": recorder.count if recorder is not None else 0, "joints": list(spec.robot.joints),
        "settle_s": cfg.settle_s, "interrupted": interrupted, "realtime": bool(pace),
    })
    if recorder is not None and recorder.robot_channels_note:
        report["record_note"] = recorder.robot_channels_note
    if link is not None:
        report.update({"link": cfg.link, "commands_sent": link.sent, "link_errors": link.lost,
                       "link_losses": link.losses, "reconnects": link.reconnects, "link_replies": link.replies()})
    if sink_reports:
        report["sinks"] = sink_reports
    if cfg.keep_errors:
        report["errors"] = {"palm_m": meter.pos, "orientation_deg": meter.ori, "palm_m_settled": meter.pos_settled,
                            "orientation_deg_settled": meter.ori_settled}
    if not skeleton:
        report["pose_found"] = counts["pose_found"]
        report["pose_rejected"] = counts["pose_rejected"]
    for what in ("record", "render", "snapshot"):
        if getattr(cfg, what):
            report[what] = str(getattr(cfg, what))
    return report


def _middle(cfg: ArmLoopConfig, skeleton: bool) -> int:
    if skeleton:
        n = len(read_recording(str(cfg.source), fps=cfg.skeleton_fps).times)
    else:
        n = frame_count(cfg.source) or 1
    if cfg.max_frames:
        n = min(n, cfg.max_frames)
    return n // 2
