"""Arm + hand robots: composed with MjSpec from two robot descriptions, one command, the palm-pose QP, the targets.

Runs without ../shared/data on the test arm of tests/fixtures/robots/arm6 (capsules) with the packaged Mitra hand;
the shipped iiwa robots (their arm MJCF is MuJoCo Menagerie's, in ../shared/data/robot_arms) are checked when the
shared data is there.
"""
from __future__ import annotations

import shutil

import numpy as np
import pytest
from conftest import FIXTURES, one_error_line, shared_path

from handsyn.cli.main import main
from handsyn.errors import InputError
from handsyn.robots import MODELS_ENV, SafetyFilter, load_robot
from handsyn.robots.arm_hand import ArmHandModel, compose_model
from handsyn.robots.arm_hand_spec import HAND_PREFIX, is_arm_robot, list_arm_hands, load_arm_hand
from handsyn.robots.arm_qp import ArmPoseIK, rotation_error
from handsyn.robots.arm_teleop import ArmTargets, OneEuro, torso_frame
from handsyn.body.skeletons import KINECT_V1_JOINTS

ARM6 = FIXTURES / "robots" / "arm6"


@pytest.fixture(scope="module")
def arm6():
    spec = load_arm_hand(ARM6 / "arm6_mitra.yaml")
    return spec, ArmHandModel(spec)


def _copy(tmp_path, text: str):
    for f in ("arm6.xml", "arm6.yaml"):
        shutil.copy(ARM6 / f, tmp_path / f)
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    return p


def test_composed_robot_is_the_arm_then_the_hand(arm6):
    spec, model = arm6
    arm, hand = load_robot(ARM6 / "arm6.yaml"), load_robot("mitra")
    assert spec.robot.joints == arm.joints + hand.joints
    assert spec.robot.n_joints == 11 and spec.arm_slice == slice(0, 6) and spec.hand_slice == slice(6, 11)
    np.testing.assert_array_equal(spec.robot.lower, np.r_[arm.lower, hand.lower])
    np.testing.assert_array_equal(spec.robot.velocity, np.r_[arm.velocity, hand.velocity])
    np.testing.assert_array_equal(spec.robot.safe, np.r_[arm.safe, hand.safe])
    m = model.model
    # the hand's actuators, joints and coupling (equality constraints) came along, prefixed
    assert m.nu == 11 and m.neq == 9
    assert all(a.startswith(HAND_PREFIX) for a in spec.robot.actuators[6:])
    assert all(c["joint"].startswith(HAND_PREFIX) for c in spec.robot.coupling)
    # a hand joint moves only hand joints; an arm joint moves the whole hand with it
    T = model.kin.transmission
    assert np.count_nonzero(T[:, 6:].any(axis=1)) == 14       # 5 MCPs + 9 coupled PIP/DIP joints
    assert np.count_nonzero(T[:, :6].any(axis=1)) == 6
    assert model.reach == pytest.approx(0.4 + 0.35 + 0.02 + 0.05 + 0.03 + model.palm_offset[2], abs=0.005)
    assert model.shoulder == pytest.approx([0, 0, 0.75])     # base 0.6 + shoulder 0.1 + upper 0.05
    assert model.palm_in_site[:, 1] @ np.array([0, 0, 1.0]) > 0.95   # the fingers point along the flange axis


def test_hand_mapping_and_arm_read_their_own_joints(arm6):
    spec, model = arm6
    cmd = spec.robot.neutral.copy()
    p0, _ = model.palm_pose(cmd)
    cmd2 = cmd.copy()
    cmd2[spec.hand_slice] = spec.hand.upper          # a fist does not move the palm
    assert model.palm_pose(cmd2)[0] == pytest.approx(p0, abs=1e-9)
    cmd2[0] += 0.3                                   # the arm does
    assert np.linalg.norm(model.palm_pose(cmd2)[0] - p0) > 0.05


def test_palm_qp_reaches_a_pose_within_limits_and_never_jumps(arm6):
    spec, model = arm6
    ik = ArmPoseIK(model)
    cmd = spec.robot.neutral.copy()
    target = model.shoulder + np.array([0.45, 0.2, 0.1])
    frame = np.column_stack([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])   # fingers forward, palm to the left
    dt = 1 / 30
    vmax = spec.robot.velocity[spec.arm_slice]
    for _ in range(90):
        st = ik.step(cmd, target, dt, frame=frame)
        assert np.all(np.abs(st.posture - cmd[spec.arm_slice]) <= vmax * dt + 1e-9)
        assert spec.arm.within_limits(st.posture)
        cmd[spec.arm_slice] = st.posture
    assert st.position_error < 0.002 and st.orientation_error_deg < 1.0
    p, R = model.palm_pose(cmd)
    assert np.linalg.norm(rotation_error(frame, R)) < np.radians(1.0)


def test_unreachable_target_best_effort_within_limits(arm6):
    spec, model = arm6
    ik = ArmPoseIK(model)
    cmd = spec.robot.neutral.copy()
    far = model.shoulder + np.array([3.0, 0.0, 0.0])
    for _ in range(120):
        st = ik.step(cmd, far, 1 / 30)
        assert spec.arm.within_limits(st.posture)
        assert np.all(np.abs(st.velocity) <= spec.robot.velocity[spec.arm_slice] + 1e-9)
        cmd[spec.arm_slice] = st.posture
    p, _ = model.palm_pose(cmd)
    # stretched toward it: as close as the arm reaches
    assert st.position_error == pytest.approx(3.0 - model.reach, abs=0.03)
    assert p[0] > model.reach - 0.03


def test_one_safety_filter_takes_the_composed_command(arm6):
    spec, _ = arm6
    f = SafetyFilter(spec.robot)
    q = f(spec.robot.upper + 1.0, 1.0)
    assert spec.robot.within_limits(q)


def _skeleton(wrist_offset: np.ndarray) -> np.ndarray:
    """A Kinect-frame skeleton (x to the person's right, y up, z away from the camera), facing the camera."""
    j = np.zeros((20, 3))
    pos = {"hip_center": (0, 0.9, 2.5), "spine": (0, 1.1, 2.5), "shoulder_center": (0, 1.4, 2.5),
           "head": (0, 1.6, 2.5), "left_shoulder": (-0.2, 1.4, 2.5), "right_shoulder": (0.2, 1.4, 2.5),
           "left_elbow": (-0.2, 1.1, 2.5), "left_wrist": (-0.2, 0.85, 2.5), "left_hand": (-0.2, 0.8, 2.5)}
    for k, v in pos.items():
        j[KINECT_V1_JOINTS.index(k)] = v
    s = np.array(pos["right_shoulder"])
    w = s + wrist_offset
    j[KINECT_V1_JOINTS.index("right_elbow")] = (s + w) / 2 + np.array([0.05, 0, 0])
    j[KINECT_V1_JOINTS.index("right_wrist")] = w
    j[KINECT_V1_JOINTS.index("right_hand")] = w + 0.06 * wrist_offset / np.linalg.norm(wrist_offset)
    return j


def test_targets_follow_the_arm_in_the_torso_frame(arm6):
    spec, model = arm6
    tg = ArmTargets(model, KINECT_V1_JOINTS)
    assert tg.side == "right" and not tg.mirror
    forward = tg.update(_skeleton(np.array([0, 0, -0.5])), 1 / 30)   # the arm held out toward the camera
    tg.reset()
    up = tg.update(_skeleton(np.array([0, 0.5, 0])), 1 / 30)          # straight up
    tg.reset()
    side = tg.update(_skeleton(np.array([0.5, 0, 0])), 1 / 30)        # out to the person's right
    for t, axis in ((forward, 0), (up, 2)):
        d = t.position - model.shoulder
        assert np.argmax(np.abs(d)) == axis and d[axis] > 0
    assert side.position[1] < model.shoulder[1] - 0.3                 # the robot's right is -y
    # the palm point of a straight arm lands at reach_fraction of the robot's reach
    assert np.linalg.norm(up.position - model.shoulder) == pytest.approx(
        0.8 * model.reach * np.linalg.norm(np.array([0, 0.5, 0]) + 0.03 * np.array([0, 1, 0])) / np.median(tg._lengths),
        rel=1e-6)
    assert up.axis @ np.array([0, 0, 1.0]) > 0.99                   # fingers up
    # the torso frame is a rotation
    B = torso_frame(np.array([-0.2, 1.4, 2.5]), np.array([0.2, 1.4, 2.5]), np.zeros(3), np.array([0, 1.4, 2.5]))
    assert B.T @ B == pytest.approx(np.eye(3)) and np.linalg.det(B) == pytest.approx(1.0)


def test_low_target_is_lifted_and_counted(arm6):
    spec, model = arm6
    tg = ArmTargets(model, KINECT_V1_JOINTS)
    t = tg.update(_skeleton(np.array([0, -0.55, 0])), 1 / 30)       # a hanging arm
    assert t.clamped and t.position[2] == pytest.approx(spec.teleop["min_height"])


def test_one_euro_smooths_rest_and_follows_motion():
    rng = np.random.default_rng(0)
    f = OneEuro()
    rest = [f(np.array([1.0, 0, 0]) + 0.01 * rng.standard_normal(3), 1 / 30) for _ in range(60)]
    assert np.std(np.array(rest)[30:, 0]) < 0.004              # jitter 0.01 -> under 0.004
    f.reset()
    moving = [f(np.array([t / 30, 0, 0]), 1 / 30)[0] for t in range(60)]
    assert 60 / 30 - moving[-1] < 0.1                            # a 1 m/s ramp followed within 0.1 m


def test_a_skeleton_without_arms_is_one_clear_error(arm6):
    _, model = arm6
    names = [n for n in KINECT_V1_JOINTS if "elbow" not in n and "wrist" not in n]
    with pytest.raises(InputError, match="no right arm to follow.*right_elbow, right_wrist"):
        ArmTargets(model, names)


@pytest.mark.parametrize("text, match", [
    ("name: x\narm: {robot: arm6.yaml, end_effector: tool0}\nhand: mitra\n",
     "does not fit the arm 'arm6'.*no mount site 'tool0'.*its sites: flange"),
    ("name: x\narm: {robot: arm6.yaml, end_effector: flange}\nhand: mitra\nmount: {body: wrist_link}\n",
     "does not fit the arm's mount.*no body 'wrist_link'.*top-level bodies: palm"),
    ("name: x\narm: {robot: arm6.yaml, end_effector: flange, shoulder: torso}\nhand: mitra\n",
     "no shoulder body 'torso'"),
])
def test_a_hand_that_does_not_fit_the_mount(tmp_path, text, match):
    p = _copy(tmp_path, text)
    spec = load_arm_hand(p)
    with pytest.raises(InputError, match=match):
        compose_model(spec)


@pytest.mark.parametrize("text, match", [
    ("name: x\narm: {robot: arm6.yaml}\nhand: mitra\n", "'arm' must be a mapping with 'robot' and 'end_effector'"),
    ("name: x\narm: {robot: arm6.yaml, end_effector: flange}\nhand: nohand\n", "unknown robot 'nohand'"),
    ("name: x\narm: {robot: arm6.yaml, end_effector: flange}\nhand: mitra\nmount: {pos: [0, 0]}\n",
     "mount.pos must be \\[x, y, z\\]"),
    ("name: x\narm: {robot: arm6.yaml, end_effector: flange}\nhand: mitra\nteleop: {reach_fraction: 7}\n",
     "teleop.reach_fraction out of range"),
    ("name: x\narm: {robot: arm6.yaml, end_effector: flange}\nhand: mitra\nwheels: 4\n", "unknown field"),
])
def test_bad_arm_hand_files_name_the_field(tmp_path, text, match):
    with pytest.raises(InputError, match=match):
        load_arm_hand(_copy(tmp_path, text))


def test_cli_hand_that_does_not_fit_is_one_error_line(tmp_path, capsys):
    p = _copy(tmp_path, "name: x\narm: {robot: arm6.yaml, end_effector: tool0}\nhand: mitra\n")
    skel = shared_path("kinect_skeletons", "MSRAction3D", "real_world_coordinates", "a01_s01_e01_skeleton3D.txt")
    assert main(["run", "--source", str(skel), "--robot", str(p)]) == 2
    assert "no mount site 'tool0'" in one_error_line(capsys)


def test_shipped_arm_hands_are_found_and_load():
    assert {"iiwa_mitra", "iiwa_leap"} <= set(list_arm_hands())
    assert is_arm_robot("iiwa_mitra") and not is_arm_robot("mitra") and not is_arm_robot("iiwa14")
    spec = load_arm_hand("iiwa_mitra")
    assert spec.arm.name == "iiwa14" and spec.hand.name == "mitra" and spec.robot.n_joints == 12
    for p in ("neutral", "reference", "safe"):
        assert spec.robot.within_limits(spec.robot.posture(p))


@pytest.mark.parametrize("name, n_hand", [("iiwa_mitra", 5), ("iiwa_leap", 16)])
def test_shipped_arm_hands_compose_with_the_menagerie_arm(monkeypatch, name, n_hand):
    import os

    monkeypatch.setenv(MODELS_ENV, os.pathsep.join([str(shared_path("robot_hands")), str(shared_path("robot_arms"))]))
    spec = load_arm_hand(name)
    model = ArmHandModel(spec)
    assert model.model.nu == 7 + n_hand
    assert 0.9 < model.reach < 1.1                            # iiwa 14: 0.42 + 0.4 + 0.126 m + the palm
    assert model.palm_in_site[:, 1] @ np.array([0, 0, 1.0]) > 0.95   # fingers along the flange


def test_robots_list_shows_the_arm_and_hand_robots(capsys):
    from handsyn.cli.main import main
    assert main(["robots", "list"]) == 0
    out = capsys.readouterr().out
    assert "arm + hand robots" in out
    assert any(ln.startswith("iiwa_mitra") and "12 joints  arm iiwa14, hand mitra" in ln for ln in out.splitlines())
    assert any(ln.startswith("dual_iiwa_mitra") and "hand mitra_left + mitra" in ln for ln in out.splitlines())
