"""EMG sets the grip on a real contact (paper 003 Eqs. 9-10, Fig. 10): the Mitra hand closes on a free object in
MuJoCo; grip force against V(t), penetration, slip after the support lets go, time to grip, and the grip when the
EMG or the camera stream stops. Real EMG: Participant 1/2 of the 3DC dataset (shared data; skips without it)."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_path

from handsyn.emg.grasp import GRASP_POSTURES, EmgCalibration, EmgGraspController, GripSupervisor, StalePolicy
from handsyn.emg.readers import read_3dc_file
from handsyn.errors import InputError
from handsyn.hand.angles import paper_joint_angles
from handsyn.robots import SynergyMapping, load_robot
from handsyn.sim.grasp_run import causal_activation, simulate_recording, summarise
from handsyn.sim.grasp_scene import GraspScene, fit_object, force_activation_curve

FIX = Path(__file__).parent / "fixtures"
POWER = GRASP_POSTURES["power_grip"]


@pytest.fixture(scope="module")
def ctrl() -> EmgGraspController:
    return EmgGraspController(SynergyMapping.from_gestures(load_robot("mitra")), gain=60.0)


@pytest.fixture(scope="module")
def scene(ctrl) -> GraspScene:
    sc = GraspScene(ctrl.mapping.spec, ctrl.targets(POWER, 0.0), "capsule")
    yield sc
    sc.close()


def test_the_object_is_fitted_to_touch_the_grasping_digits_at_the_posture(scene):
    o = scene.object
    assert o.shape == "capsule" and set(o.digits) >= {"index", "middle", "ring", "pinky", "palm"}
    assert 15 < 1000 * o.radius < 30 and o.fit_rms_mm < 5           # a ~4 cm handle, each surface within mm
    # a fist leaves no room: the fit refuses rather than place an object inside the fingers
    spec = scene.spec
    with pytest.raises(InputError, match="no object fits|a grasp needs two surfaces"):
        fit_object(spec, spec.upper, "capsule")
    with pytest.raises(InputError, match="a grasp needs two surfaces"):
        fit_object(spec, spec.safe, "sphere")                       # the open hand grasps nothing


def test_force_grows_with_activation_the_object_is_held_and_never_crushed(scene, ctrl):
    rows = force_activation_curve(scene, ctrl, POWER, [0.0, 0.25, 0.5, 1.0])
    force = [r["force_held_n"] for r in rows]
    assert force[0] == 0 and rows[0]["slip_mm"] > 100                # no EMG, no force: the object falls (Fig. 10a)
    assert force[1] > 2 and np.all(np.diff(force[1:]) > 0.5 * np.array(force[1:-1]))   # stronger V, more force
    for r in rows[1:]:
        assert r["slip_mm"] < 1.0, r                                 # held: under 1 mm relative to the palm
    assert max(r["penetration_mm"] for r in rows) < 1.0             # the fingers never sink 1 mm into it


def test_a_camera_chosen_grasp_closes_on_its_own_object():
    # frame 254 of the bundled video's MediaPipe landmarks: a half-closed hand, mean finger flexion 58 deg
    lm = np.load(FIX / "human_hand_video_landmarks.npz")["world"][254].astype(float)
    posture = paper_joint_angles(lm)
    ctrl = EmgGraspController(SynergyMapping.from_gestures(load_robot("mitra")), gain=60.0)
    sc = GraspScene("mitra", ctrl.targets(posture, 0.0), "capsule")
    rows = force_activation_curve(sc, ctrl, posture, [0.0, 0.5])
    sc.close()
    assert 10 < 1000 * sc.object.radius < 25
    assert rows[0]["force_held_n"] == 0 and rows[1]["force_held_n"] > 5 and rows[1]["slip_mm"] < 1.0


def test_a_pinch_holds_a_ball_between_thumb_and_index_from_half_the_mvc(ctrl):
    pinch = GRASP_POSTURES["pinch_grip"]
    sc = GraspScene("mitra", ctrl.targets(pinch, 0.0), "sphere")
    rows = force_activation_curve(sc, ctrl, pinch, [0.0, 0.5])
    sc.close()
    assert sc.object.digits == ("thumb", "index")
    assert rows[0]["slip_mm"] > 100 and rows[1]["force_held_n"] > 5 and rows[1]["slip_mm"] < 1.0
    assert rows[1]["penetration_mm"] < 1.0


def _stale_run(scene, ctrl, v_level=0.6, **stops):
    v = np.full(500, v_level)                                       # 5 s at 100 Hz
    return simulate_recording(scene, ctrl, POWER, v, 100.0, release_s=1.0, **stops)


def test_stale_emg_holds_the_grip_then_relaxes_to_the_posture(scene, ctrl):
    pol = StalePolicy()
    tr = _stale_run(scene, ctrl, emg_stops_s=2.0)
    t, f = tr.time_s, tr.force_n
    before = np.median(f[(t > 1.5) & (t < 2.0)])
    hold = (t > 2.0 + pol.emg_timeout_s) & (t < 2.0 + pol.emg_timeout_s + pol.emg_hold_s)
    assert set(np.array(tr.state)[hold]) == {"emg_hold"}
    assert np.all(np.abs(f[hold] - before) < 0.1 * before)          # a drop-out of a moment keeps the grip
    relaxed = t > 2.0 + pol.emg_timeout_s + pol.emg_hold_s + pol.emg_relax_s + 0.3
    np.testing.assert_allclose(tr.activation[relaxed], 0.0)
    np.testing.assert_allclose(tr.commands[-1], ctrl.targets(POWER, 0.0), atol=1e-9)   # the posture, no force
    assert f[relaxed].max() < 0.1 * before
    spec = scene.spec
    assert np.all(tr.commands >= spec.lower - 1e-12) and np.all(tr.commands <= spec.upper + 1e-12)
    assert np.all(np.abs(np.diff(tr.commands, axis=0)) <= spec.velocity * scene.control_dt + 1e-9)


def test_stale_camera_holds_the_posture_then_opens_the_hand(scene, ctrl):
    pol = StalePolicy()
    tr = _stale_run(scene, ctrl, camera_stops_s=2.0)
    t, state = tr.time_s, np.array(tr.state)
    hold = (t > 2.0 + pol.camera_timeout_s + 0.05) & (t < 2.0 + pol.camera_timeout_s + pol.camera_hold_s)
    assert set(state[hold]) == {"camera_hold"}
    np.testing.assert_allclose(tr.commands[hold], np.tile(tr.commands[hold][0], (hold.sum(), 1)))  # held
    assert tr.force_n[hold].min() > 5
    opened = t > 2.0 + pol.camera_timeout_s + pol.camera_hold_s + 0.5        # 5 rad/s: 1.6 rad in 0.32 s
    assert set(state[opened]) == {"safe"}
    np.testing.assert_allclose(tr.commands[opened], np.tile(scene.spec.safe, (opened.sum(), 1)))
    np.testing.assert_allclose(tr.positions[-1], scene.spec.safe, atol=0.02)
    assert tr.force_n[-1] == 0


def test_a_supervisor_with_no_posture_yet_keeps_the_robot_safe(ctrl):
    sup = GripSupervisor(ctrl)
    for k in range(20):
        q = sup.tick(0.01 * k, 0.01, activation=5.0)
    assert sup.state == "safe"
    np.testing.assert_array_equal(q, ctrl.mapping.spec.safe)
    with pytest.raises(InputError, match="emg_hold_s"):
        StalePolicy(emg_hold_s=-1)


def _calibration(participant: int) -> EmgCalibration:
    root = shared_path("emg_3dc", f"Participant{participant}", "train", "EMG")
    return EmgCalibration.from_recordings(read_3dc_file(root / "3dc_EMG_gesture_0_0.txt"),
                                          [read_3dc_file(root / f"3dc_EMG_gesture_{c}_7.txt") for c in range(4)])


@pytest.mark.slow
@pytest.mark.parametrize("participant", [1, 2])
def test_real_emg_grips_and_holds_the_object_on_held_out_cycles(scene, ctrl, participant):
    # calibrated on the train cycles (rest, 4 power grips), tested on the 4 held-out test cycles: 2 s of rest,
    # then the person's power grip; V(t) causal, as live
    cal = _calibration(participant)
    test = shared_path("emg_3dc", f"Participant{participant}", "test", "EMG")
    for cycle in range(4):
        rest, grip = (read_3dc_file(test / f"3dc_EMG_gesture_{cycle}_{c}.txt") for c in (0, 7))
        rec = replace(rest, data=np.vstack([rest.data[-2000:], grip.data]))
        v = causal_activation(rec, cal.rest_threshold())
        tr = simulate_recording(scene, ctrl, POWER, v, rec.rate_hz, release_s=4.0)
        s = summarise(tr)
        assert s.held and s.slip_mm < 1.0, (cycle, s)
        assert s.max_penetration_mm < 1.0 and s.final_force_n > 3.0, (cycle, s)
        grip_part = tr.time_s > 2.5
        assert np.median(tr.activation[grip_part]) > 0.2              # normalised V, not ADC counts
