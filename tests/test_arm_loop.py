"""The arm loop: a person's arm (a skeleton recording, or MediaPipe Pose + Hands on a video) drives an arm + hand
robot; every command within the joint and velocity limits; a lost person -> hold, then the safe posture; bad input
is one ``handsyn: error:`` line."""
from __future__ import annotations

import os
import threading

import numpy as np
import pytest
from conftest import FIXTURES, one_error_line, shared_path

from handsyn.body.skeletons import KINECT_V1_JOINTS, SkeletonSet, write_skeleton_npz
from handsyn.cli.main import main
from handsyn.link import read_joint_states
from handsyn.robots import MODELS_ENV
from handsyn.runtime.arm_loop import ArmHandController, ArmLoopConfig, ArmMeter, run_arm_loop
from handsyn.viz import VideoWriter

ARM6_MITRA = FIXTURES / "robots" / "arm6" / "arm6_mitra.yaml"
MSR = ("kinect_skeletons", "MSRAction3D", "real_world_coordinates")


def _standing(n: int, raise_arm: bool = True) -> np.ndarray:
    """n Kinect frames of a person (x to their right, y up, z away) raising the right arm from down to forward."""
    j = np.zeros((n, 20, 3))
    base = {"hip_center": (0, 0.9, 2.5), "spine": (0, 1.1, 2.5), "shoulder_center": (0, 1.4, 2.5),
            "head": (0, 1.6, 2.5), "left_shoulder": (-0.2, 1.4, 2.5), "right_shoulder": (0.2, 1.4, 2.5),
            "left_elbow": (-0.2, 1.1, 2.5), "left_wrist": (-0.2, 0.85, 2.5), "left_hand": (-0.2, 0.8, 2.5),
            "left_hip": (-0.1, 0.9, 2.5), "right_hip": (0.1, 0.9, 2.5), "left_foot": (-0.1, 0, 2.5),
            "right_foot": (0.1, 0, 2.5)}
    for k, v in base.items():
        j[:, KINECT_V1_JOINTS.index(k)] = v
    s = np.array(base["right_shoulder"])
    for t in range(n):
        a = (np.pi / 2) * min(1.0, t / max(n // 2, 1)) if raise_arm else 0.0   # 0: down, pi/2: toward the camera
        d = np.array([0, -np.cos(a), -np.sin(a)])
        j[t, KINECT_V1_JOINTS.index("right_elbow")] = s + 0.3 * d
        j[t, KINECT_V1_JOINTS.index("right_wrist")] = s + 0.55 * d
        j[t, KINECT_V1_JOINTS.index("right_hand")] = s + 0.62 * d
    return j


def test_lost_person_holds_then_goes_to_the_safe_posture_without_a_jump():
    c = ArmHandController(str(ARM6_MITRA), KINECT_V1_JOINTS, hold_s=0.5)
    m = ArmMeter(c)
    dt = 1 / 30
    for j in _standing(60):
        f = c.step(j, None, dt)
        m.add(f, dt)
    tracked = f.command.copy()
    assert f.person and f.position_error < 0.02        # the arm held out forward is reached
    held = [c.step(None, None, dt).command for _ in range(10)]   # 0.33 s: holds
    assert all(np.allclose(h[:6], tracked[:6]) for h in held)
    spec = c.spec.robot
    prev = held[-1]
    for _ in range(150):                                 # then to the safe posture, within the velocity limits
        f = c.step(None, None, dt)
        m.add(f, dt)
        assert np.all(np.abs(f.command - prev) <= spec.velocity * dt + 1e-9)
        prev = f.command
    assert np.allclose(f.command, spec.safe, atol=1e-6)
    assert m.violations == {"position": 0, "velocity": 0}
    # found again: the arm moves back from the safe posture, still within the velocity limits
    for j in _standing(40)[-10:]:
        f = c.step(j, None, dt)
        assert np.all(np.abs(f.command - prev) <= spec.velocity * dt + 1e-9)
        prev = f.command


def test_a_ghost_of_a_frame_or_two_is_not_followed():
    c = ArmHandController(str(ARM6_MITRA), KINECT_V1_JOINTS)
    j = _standing(1)[0]
    for _ in range(4):
        assert not c.step(j, None, 1 / 30).person
        assert not c.step(None, None, 1 / 30).person
    assert np.allclose(c.command, c.spec.robot.safe)


def _run_cli(capsys, *args: str) -> int:
    return main(["run", *args])


def test_a_skeleton_without_arms_is_one_error_line(tmp_path, capsys):
    keep = [n for n in KINECT_V1_JOINTS if not n.startswith(("right_elbow", "right_wrist", "right_hand"))]
    seq = _standing(20)[:, [KINECT_V1_JOINTS.index(n) for n in keep]]
    p = write_skeleton_npz(tmp_path / "noarms.npz", SkeletonSet([seq], tuple(keep), ids=np.array(["a"])))
    assert _run_cli(capsys, "--source", str(p), "--robot", str(ARM6_MITRA)) == 2
    assert "no right arm to follow" in one_error_line(capsys)


def test_a_skeleton_recording_drives_the_arm_with_every_command_in_limits(tmp_path):
    seq = _standing(90)
    p = write_skeleton_npz(tmp_path / "raise.npz", SkeletonSet([seq], KINECT_V1_JOINTS, ids=np.array(["a"])))
    r = run_arm_loop(ArmLoopConfig(source=str(p), robot=str(ARM6_MITRA), record=tmp_path / "arm.mcap"))
    assert r["frames"] == r["frames_with_person"] + 4 == 90      # the first 4 frames acquire the person
    assert r["violations"] == {"position": 0, "velocity": 0}
    assert r["palm_error_mm_settled"]["median"] < 20
    assert r["orientation_error_deg_settled"]["median"] < 10  # the finger axis follows the forearm
    msgs = read_joint_states(tmp_path / "arm.mcap")
    assert len(msgs) == 90 and msgs[0]["name"] == list(r["joints"]) and len(r["joints"]) == 11


def test_a_video_with_no_person_is_one_error_line(tmp_path, capsys):
    video = tmp_path / "empty.mp4"
    with VideoWriter(video, fps=10) as w:
        for k in range(8):
            w.write(np.full((240, 320, 3), 40 + k, np.uint8))
    assert _run_cli(capsys, "--source", str(video), "--robot", str(ARM6_MITRA)) == 2
    assert "no person (MediaPipe Pose) with a visible right arm in any of the 8 frame(s)" in one_error_line(capsys)


@pytest.mark.slow
def test_msr_high_arm_wave_on_the_iiwa_with_mitra(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(MODELS_ENV, os.pathsep.join([str(shared_path("robot_hands")), str(shared_path("robot_arms"))]))
    src = shared_path(*MSR, "a01_s01_e01_skeleton3D.txt")
    out = tmp_path / "arm.mcap"
    assert main(["run", "--source", str(src), "--robot", "iiwa_mitra", "--record", str(out),
                 "--render", str(tmp_path / "arm.mp4"), "--max-frames", "12"]) == 0
    text = capsys.readouterr().out
    assert "commands outside the joint limits 0, over a velocity limit 0" in text
    msgs = read_joint_states(out)
    assert len(msgs) == 12 and len(msgs[0]["name"]) == 12 and msgs[0]["name"][:2] == ["joint1", "joint2"]
    assert (tmp_path / "arm.mp4").stat().st_size > 10_000


@pytest.mark.slow
def test_a_hand_filling_the_picture_is_no_person(capsys):
    """human_hand_video.mp4 shows a hand and forearm, no shoulder: MediaPipe Pose still finds a 'body' in the hand
    (shoulders 0.1-0.7 hand lengths apart); the loop refuses it and says so."""
    src = shared_path("hand_media", "human_hand_video.mp4")
    assert main(["run", "--source", str(src), "--robot", str(ARM6_MITRA), "--max-frames", "25"]) == 2
    assert "no person (MediaPipe Pose) with a visible right arm in any of the 25 frame(s)" in one_error_line(capsys)


@pytest.mark.slow
def test_a_person_on_video_drives_arm_and_hand(tmp_path):
    src = shared_path("hand_media", "samples_gesture_test_video.mp4")
    r = run_arm_loop(ArmLoopConfig(source=str(src), robot=str(ARM6_MITRA), max_frames=70,
                                   record=tmp_path / "arm.mcap"))
    assert r["frames_with_person"] >= 25 and r["frames_with_hand"] >= 25   # the thumb-up arm from about frame 30
    assert r["violations"] == {"position": 0, "velocity": 0}
    assert r["pose_rejected"] == 0
    msgs = read_joint_states(tmp_path / "arm.mcap")
    fingers = np.array([m["position"][6:] for m in msgs])
    assert np.ptp(fingers, axis=0).max() > 0.3      # the hand's joints were retargeted, not held open


def _both_arms(n: int) -> np.ndarray:
    """n Kinect frames: the right arm raised forward as in _standing, the left arm raised out to the side."""
    j = _standing(n)
    s = j[0, KINECT_V1_JOINTS.index("left_shoulder")]
    for t in range(n):
        a = (np.pi / 2) * min(1.0, t / max(n // 2, 1))
        d = np.array([-np.sin(a), -np.cos(a), 0])     # the person's left is -x in the Kinect frame
        j[t, KINECT_V1_JOINTS.index("left_elbow")] = s + 0.3 * d
        j[t, KINECT_V1_JOINTS.index("left_wrist")] = s + 0.55 * d
        j[t, KINECT_V1_JOINTS.index("left_hand")] = s + 0.62 * d
    return j


def test_both_arms_drive_the_dual_arm_robot_with_two_hands(tmp_path):
    c = ArmHandController("dual_iiwa_mitra", KINECT_V1_JOINTS)
    assert c.sides == ("left", "right")
    spec = c.spec.robot
    assert spec.n_joints == 24 and spec.joints[14] == "left/thumb" and spec.joints[19] == "right/thumb"
    m = ArmMeter(c)
    for j in _both_arms(90):
        f = c.step(j, None, 1 / 30)
        m.add(f, 1 / 30)
    left, right = f.sides
    assert left.person and right.person
    assert left.position_error < 0.02 and right.position_error < 0.02
    # each robot arm went its own person's arm's way: the left out to the left (+y), the right forward (+x)
    lm, rm = c.channels[0].model, c.channels[1].model
    pl, _ = lm.palm_pose(f.command)
    pr, _ = rm.palm_pose(f.command)
    assert pl[1] - lm.shoulder[1] > 0.35 and abs(pl[0] - lm.shoulder[0]) < 0.15
    assert pr[0] - rm.shoulder[0] > 0.35 and abs(pr[1] - rm.shoulder[1]) < 0.15
    assert m.violations == {"position": 0, "velocity": 0}
    # the person's left arm lost: the left robot arm holds then goes to its safe posture, the right one follows on
    arm = spec.safe[:7]
    for _ in range(60):
        j = _both_arms(90)[-1].copy()
        j[KINECT_V1_JOINTS.index("left_wrist")] = np.nan
        f = c.step(j, None, 1 / 30)
    assert np.allclose(f.command[:7], arm, atol=1e-6) and f.sides[1].person and not f.sides[0].person


def test_the_mirrored_hand_is_the_right_hand_mirrored():
    from handsyn.robots import RobotKinematics, load_robot

    right, left = load_robot("mitra"), load_robot("mitra_left")
    assert left.handedness == "left" and left.joints == right.joints
    kr, kl = RobotKinematics(right), RobotKinematics(left)
    for cmd in (right.neutral, right.upper, (right.lower + right.upper) / 2):
        kr.set_command(cmd)
        kl.set_command(cmd)
        # every body of the left hand is its right twin reflected across x = 0
        np.testing.assert_allclose(kl.data.xpos * np.array([-1, 1, 1]), kr.data.xpos, atol=1e-9)


class _StopAfter(threading.Event):
    """A stop event that reads as set from the (n + 1)-th look on: a Ctrl-C after n frames, deterministically."""

    def __init__(self, n: int) -> None:
        super().__init__()
        self.n = n

    def is_set(self) -> bool:
        self.n -= 1
        return self.n < 0


def test_a_stopped_run_keeps_its_recording_whole(tmp_path):
    seq = _standing(90)
    p = write_skeleton_npz(tmp_path / "raise.npz", SkeletonSet([seq], KINECT_V1_JOINTS, ids=np.array(["a"])))
    r = run_arm_loop(ArmLoopConfig(source=str(p), robot=str(ARM6_MITRA), record=tmp_path / "arm.mcap",
                                   stop=_StopAfter(50)))
    assert r["interrupted"] and r["frames"] == 50
    msgs = read_joint_states(tmp_path / "arm.mcap")            # a complete file, one message per frame run
    assert len(msgs) == 50 and r["violations"] == {"position": 0, "velocity": 0}
