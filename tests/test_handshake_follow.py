"""The handshake that follows the person's hand (social/follow.py) on a real UTKinect recording: it reaches the moving
hand where the handshake to the start position misses it, asks a person out of reach to come closer, holds and then
goes to the safe posture when the person is lost; the engine and the CLI around it."""
from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import shared_path

from handsyn.body.recording import RIGHT_HAND, read_recording, skeleton_in_robot_frame
from handsyn.cli.main import main
from handsyn.errors import InputError
from handsyn.robots import load_robot
from handsyn.robots.dual_arm import DualArmIK
from handsyn.social.behaviour import BehaviourEngine
from handsyn.social.follow import (COME_CLOSER, HandTracker, arm_reach, follow_recording,
                                   static_handshake_on_recording)
from handsyn.social.reactions import load_reactions

S01 = "kinect_skeletons/UTKinect/joints/joints_s01_e01.txt"
PUSH_S = 49.8      # subject 1's annotated push (frames 1686-1748): the hand held out toward the robot
WAVE_S = 58.1      # inside waveHands, where the recognised wave triggers the handshake in social run


@pytest.fixture(scope="module")
def ik() -> DualArmIK:
    return DualArmIK("dual_iiwa")


def track(distance: float) -> tuple[np.ndarray, np.ndarray]:
    rec = read_recording(shared_path(S01))
    return rec.times, skeleton_in_robot_frame(rec.in_kinect_order(), distance)[:, RIGHT_HAND]


def commands_safe(res, spec) -> bool:
    c = res.commands
    return bool(all(spec.within_limits(q) for q in c)
                and np.all(np.abs(np.diff(c, axis=0)) <= spec.velocity * 0.01 + 1e-9))


def test_following_reaches_the_moving_hand_the_static_handshake_misses(ik):
    times, hands = track(0.75)
    fol = follow_recording(times, hands, PUSH_S, ik=ik)
    st = static_handshake_on_recording(times, hands, PUSH_S, ik=ik)
    touch = fol.first_contact()
    assert touch is not None and touch < 4.0                      # within 30 mm of the real hand for 0.1 s
    assert st.first_contact() is None                             # the old handshake never touches it
    hold_f, hold_s = fol.distance(("hold",)), st.distance(("hold",))
    assert np.median(hold_f) < 0.1 and np.median(hold_s) > 0.5   # measured: 47 mm vs 623 mm
    assert commands_safe(fol, ik.spec) and fol.within_limits
    np.testing.assert_allclose(fol.commands[-1], ik.spec.safe, atol=1e-9)   # ends at the safe posture
    s = fol.summary()
    assert s["reached"] and s["hold_distance_mm"]["median"] < 100 and s["within_limits"]


def test_hand_out_of_reach_asks_the_person_to_come_closer(ik):
    times, hands = track(1.0)     # social run's default distance: the raised, waving hand is out of reach
    res = follow_recording(times, hands, WAVE_S, ik=ik)
    kinds = [e["event"] for e in res.events]
    assert "come_closer" in kinds and kinds[-1] == "give_up"
    first = next(e for e in res.events if e["event"] == "come_closer")
    assert first["t"] - WAVE_S <= 0.5 and first["beyond_reach_mm"] > 0
    reach = arm_reach(ik)
    k = int(np.searchsorted(res.times, first["t"]))
    assert reach.excess(res.person_hand[k - 40]) > 0              # it was out of reach before it asked
    assert commands_safe(res, ik.spec) and res.infeasible_steps > 0   # best effort within the limits


def test_lost_person_hold_then_safe_posture_and_found_again(ik):
    times, hands = track(0.75)
    gone = hands.copy()
    gone[times > PUSH_S + 1.0] = np.nan                           # the person walks out of view
    res = follow_recording(times, gone, PUSH_S, ik=ik)
    ev = {e["event"]: e["t"] for e in res.events}
    assert "person_lost" in ev and "safe_posture" in ev
    assert 0.49 <= ev["safe_posture"] - ev["person_lost"] <= 0.52        # held 0.5 s first
    held = res.commands[(res.times > ev["person_lost"] + 0.011) & (res.times < ev["safe_posture"] - 1e-9)]
    assert len(held) > 40 and np.ptp(held, axis=0).max() == 0.0          # holding: the same command
    assert commands_safe(res, ik.spec)
    np.testing.assert_allclose(res.commands[-1], ik.spec.safe, atol=1e-9)
    # a short drop-out (0.6 s without frames < 0.35 s + the 0.5 s hold): followed on, no safe posture
    blink = hands.copy()
    blink[(times > PUSH_S + 0.5) & (times < PUSH_S + 1.1)] = np.nan
    kinds = [e["event"] for e in follow_recording(times, blink, PUSH_S, ik=ik).events]
    assert "person_lost" in kinds and "person_found" in kinds and "safe_posture" not in kinds


def test_hand_tracker_predicts_a_moving_hand_and_ignores_glitches():
    tr = HandTracker()
    assert tr.predict(0.0) is None and tr.age(0.0) == np.inf
    v = np.array([0.3, 0.0, -0.1])
    for k in range(10):
        tr.observe(k / 15, np.array([0.4, 0.0, 1.0]) + v * k / 15)
    pos, vel = tr.predict(9 / 15 + 0.05)
    np.testing.assert_allclose(vel, v, atol=1e-3)
    np.testing.assert_allclose(pos, [0.4, 0, 1.0] + v * (9 / 15 + 0.05), atol=1e-3)
    far = tr.predict(9 / 15 + 5.0)[0]                              # extrapolation stops after 0.15 s
    np.testing.assert_allclose(far, [0.4, 0, 1.0] + v * (9 / 15 + 0.15), atol=1e-3)
    tr.observe(1.0, np.array([5.0, 0, 1.0]))                       # a 7 m/s jump: position yes, speed no
    assert np.all(tr.vel == 0) and tr.pos[0] == 5.0
    tr.observe(1.1, np.array([np.nan, 0, 0]))                      # untracked: no observation
    assert tr.t == 1.0
    with pytest.raises(InputError):
        HandTracker(smoothing=0)


def test_follow_recording_rejects_bad_tracks(ik):
    with pytest.raises(InputError, match="increasing"):
        follow_recording(np.array([0.0, 0.0, 1.0]), np.zeros((3, 3)), 0.5, ik=ik)
    with pytest.raises(InputError, match="outside the recording"):
        follow_recording(np.array([0.0, 1.0]), np.zeros((2, 3)), 2.0, ik=ik)
    # a start at t = 0 and zero-length phases are valid; two frames, then nobody: hold, then safe
    res = follow_recording(np.array([0.0, 0.1]), np.array([[0.4, -0.2, 1.1]] * 2), 0.0, ik=ik, hold_s=0.0)
    assert [e["event"] for e in res.events][-2:] == ["person_lost", "safe_posture"]


def test_engine_follows_the_live_hand_and_asks_to_come_closer(ik):
    times, hands = track(1.0)
    eng = BehaviourEngine(load_reactions(), ik=ik, speak=False)
    k0 = int(np.searchsorted(times, WAVE_S - 2.0))
    eng.run_until(times[k0])
    for i in range(k0, len(times)):
        eng.run_until(times[i])
        eng.observe_hand(times[i], hands[i])
        if abs(times[i] - WAVE_S) < 0.05:
            assert eng.on_gesture("wave_hands") is not None
    eng.settle(max_s=20.0)
    hs = next(e for e in eng.events if e.get("motion") == "handshake")["handshake"]
    assert hs["follow"] and len(hs["come_closer"]) >= 1
    spec = load_robot("dual_iiwa")
    cmds = np.array(eng.commands)
    assert all(spec.within_limits(q) for q in cmds)
    assert np.all(np.abs(np.diff(cmds, axis=0)) <= spec.velocity * eng.dt + 1e-9)
    np.testing.assert_allclose(cmds[-1], spec.safe, atol=1e-9)


def test_cli_handshake_on_a_skeleton(tmp_path, capsys):
    skel = str(shared_path(S01))
    out = tmp_path / "hs.json"
    assert main(["arms", "handshake", "--skeleton", skel, "--at", str(PUSH_S), "--distance", "0.75",
                 "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    assert s["follow"]["reached"] and s["follow"]["within_limits"]
    assert s["follow"]["hold_distance_mm"]["median"] < s["static_to_start_position"]["hold_distance_mm"]["median"]
    assert COME_CLOSER in capsys.readouterr().err                   # it went out of reach during the shake
    assert main(["arms", "handshake", "--skeleton", skel, "--at", "999"]) == 2
    err = capsys.readouterr().err
    assert err.count("handsyn: error:") == 1 and "outside the recording" in err
    with pytest.raises(SystemExit):
        main(["arms", "handshake", "--skeleton", skel, "--to", "0.4,0,1"])   # one or the other
