"""The handshake (paper 004 section 5.3) on the dual_iiwa robot: plan, MuJoCo replay, the command link, the CLI."""
from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import shared_path

from handsyn.cli.main import main
from handsyn.errors import InputError
from handsyn.link import CommandServer, ServerThread, read_joint_states
from handsyn.robots import load_robot
from handsyn.sim import RobotSim, SimBackend
from handsyn.social.handshake import plan_handshake, replay_in_mujoco
from handsyn.body.recording import handshake_frame, read_kinect_joints, skeleton_in_robot_frame

PERSON = np.array([0.45, -0.2, 1.05])


@pytest.fixture(scope="module")
def plan():
    return plan_handshake(PERSON)


def test_handshake_reaches_holds_shakes_and_returns_within_limits(plan):
    spec = load_robot("dual_iiwa")
    assert plan.reached and plan.reach_time < 2.0 and plan.infeasible_steps == 0
    assert all(spec.within_limits(q) for q in plan.commands)
    steps = np.abs(np.diff(plan.commands, axis=0))
    assert np.all(steps <= spec.velocity * 0.01 + 1e-12)          # velocity limits, every control step
    ph = np.array(plan.phases)
    hold = plan.hands[ph == "hold"]
    assert np.linalg.norm(hold - PERSON, axis=1).max() < 0.005
    shake_z = plan.hands[ph == "shake", 2]
    assert 0.04 < shake_z.max() - shake_z.min() < 0.07            # +-3 cm shake
    np.testing.assert_allclose(plan.commands[-1], spec.safe, atol=1e-9)   # back to the safe posture


def test_mujoco_follows_the_plan(plan):
    rep = replay_in_mujoco(plan)
    s = rep.summary(plan)
    assert s["tracking_error_mm"]["max"] < 30 and s["tracking_error_mm"]["hold_shake_median"] < 10
    assert s["sim_hold_distance_to_person_mm"] < 5 and s["sim_reach_time_s"] is not None


def test_unreachable_hand_is_best_effort_and_reported():
    far = plan_handshake(np.array([2.0, 0.0, 1.0]))
    spec = load_robot("dual_iiwa")
    assert not far.reached and far.infeasible_steps > 0 and far.closest > 1.0
    assert all(spec.within_limits(q) for q in far.commands)
    with pytest.raises(InputError, match="3 finite numbers"):
        plan_handshake(np.array([np.nan, 0, 1]))


def test_handshake_over_the_command_link_reaches_the_simulated_robot(tmp_path, capsys):
    spec = load_robot("dual_iiwa")
    sim = RobotSim(spec)
    with ServerThread(CommandServer(spec, SimBackend(sim, realtime=1.0), stale_timeout=5.0)) as srv:
        rc = main(["arms", "handshake", "--to", "0.45,-0.2,1.05", "--link", f"tcp://127.0.0.1:{srv.port}",
                   "--record", str(tmp_path / "cmd.mcap"), "--json", str(tmp_path / "hs.json")])
        st = srv.call(srv.server.status)
    assert rc == 0
    summary = json.loads((tmp_path / "hs.json").read_text())
    assert summary["reached"] and summary["within_limits"]
    assert summary["link"]["acks"] == summary["steps"] and not summary["link"]["errors"]   # sent counts hello
    assert st["counts"].get("out_of_limits", 0) == 0
    msgs = read_joint_states(tmp_path / "cmd.mcap")
    assert len(msgs) == summary["steps"] and list(msgs[0]["name"]) == list(spec.joints)
    capsys.readouterr()
    assert main(["arms", "handshake", "--to", "1,2"]) == 2
    assert "three numbers" in capsys.readouterr().err


def test_person_hand_from_a_real_kinect_skeleton():
    path = shared_path("kinect_skeletons/UTKinect/joints/joints_s01_e01.txt")
    frames, joints = read_kinect_joints(path)
    assert joints.shape[1:] == (20, 3) and len(np.unique(frames)) == len(frames)
    robot = skeleton_in_robot_frame(joints, distance=1.0)
    k = handshake_frame(robot)
    hand = robot[k, 11]
    assert 0.0 < hand[0] < 1.0 and 0.3 < hand[2] < 2.0            # in front of the robot, at hand height
    assert np.all(robot[..., 2] > -0.05)                           # feet on the floor


def test_bad_skeleton_file_is_named(tmp_path):
    bad = tmp_path / "joints.txt"
    bad.write_text("1 2 3\n")
    with pytest.raises(InputError, match="61 columns"):
        read_kinect_joints(bad)
    with pytest.raises(InputError, match="does not exist"):
        read_kinect_joints(tmp_path / "nope.txt")
