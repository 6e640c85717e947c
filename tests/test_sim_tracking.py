"""The simulated robot reaches what is commanded, or says so (issue 19 item 3): the robots' ``sim:`` blocks, the
self-contact report and the tracking meter."""
from __future__ import annotations

import dataclasses
import math
import shutil

import numpy as np
import pytest
from conftest import shared_path

from handsyn.errors import InputError
from handsyn.robots import MODELS_ENV, load_robot, resolve_mjcf
from handsyn.sim import RobotSim
from handsyn.sim.tracking import REACHED_RAD, TrackingMeter, tracking_table

PACKAGED = ("mitra", "sr_fingers", "allegro", "shadow", "leap_right")
MENAGERIE = ("allegro", "shadow", "leap_right")


@pytest.fixture
def models(monkeypatch, request):
    """The Menagerie models for the robots that need them (skips when ../shared/data is missing)."""
    if request.node.callspec.params.get("robot") in MENAGERIE:
        monkeypatch.setenv(MODELS_ENV, str(shared_path("robot_hands")))


def _hold(spec, q: np.ndarray, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """From the safe posture, command ``q`` and let ``seconds`` pass: |sim - q| (n_joints,) rad and the joints
    pressing on the robot's own body."""
    with RobotSim(spec) as sim:
        sim.set_target(q)
        sim.step(seconds)
        return np.abs(sim.positions() - q), sim.self_contacts()


def _posture(spec, fraction: float) -> np.ndarray:
    return spec.lower + fraction * (spec.upper - spec.lower)


@pytest.mark.parametrize("robot", PACKAGED)
def test_open_hand_and_half_closed_hand_are_reached_in_a_fifth_of_a_second(robot, models):
    spec = load_robot(robot)
    for q in (spec.safe, _posture(spec, 0.5)):
        err, touching = _hold(spec, q, 0.2)
        assert np.median(err) <= REACHED_RAD, (robot, err)
        # a joint that is off is one the robot's own body holds off, and reported as such
        assert np.all((err <= REACHED_RAD) | touching), (robot, spec.joints, err, touching)
    err, touching = _hold(spec, spec.safe, 0.2)
    assert err.max() <= 0.01 and not touching.any()


@pytest.mark.parametrize("robot", ("allegro", "shadow"))
def test_the_menagerie_gains_alone_do_not_reach_it(robot, models):
    """The check can fail: without the YAML's sim block (Menagerie's kp 1 N m/rad, gravity, spurious contacts)
    joints are still off after 0.2 s with nothing of the robot in the way."""
    spec = dataclasses.replace(load_robot(robot), sim={})
    err, touching = _hold(spec, _posture(spec, 0.5), 0.2)
    assert np.any((err > REACHED_RAD) & ~touching), (robot, err)


@pytest.mark.parametrize("robot", PACKAGED)
def test_a_fist_is_reached_where_the_robot_is_not_in_its_own_way(robot, models):
    """Every joint at 90 % of its range, held 1 s: the joints that are off press on the palm or a finger
    (LEAP's fingertips go into its palm: a command into the robot's own body, reported); the rest are reached."""
    spec = load_robot(robot)
    err, touching = _hold(spec, _posture(spec, 0.9), 1.0)
    assert np.all((err <= REACHED_RAD) | touching), (robot, spec.joints, err, touching)
    free = err[~touching]
    assert free.size == 0 or np.median(free) <= 0.01, (robot, err)
    if robot == "leap_right":
        assert touching.sum() >= 8 and np.median(err) > 0.1     # the fingertips in the palm: reported


def test_shadow_contacts_two_links_apart_are_excluded(monkeypatch):
    """The proximal phalanx meets the palm's collision box at 90 deg of MCP flexion, which the real hand
    reaches: the YAML excludes those pairs, and the finger gets there."""
    monkeypatch.setenv(MODELS_ENV, str(shared_path("robot_hands")))
    spec = load_robot("shadow")
    q = spec.safe.copy()
    q[spec.index("rh_A_FFJ3")] = spec.upper[spec.index("rh_A_FFJ3")]        # 1.571 rad
    before, _ = _hold(dataclasses.replace(spec, sim={}), q, 0.5)
    after, touching = _hold(spec, q, 0.5)
    assert before[spec.index("rh_A_FFJ3")] > 0.1
    assert after[spec.index("rh_A_FFJ3")] < 0.01 and not touching[spec.index("rh_A_FFJ3")]


def test_meter_numbers_on_a_known_sequence():
    m = TrackingMeter(("a", "b"))
    cmd = np.zeros(2)
    assert m.add(cmd, [0.1, 0.0]) == pytest.approx(0.1)
    assert m.add(cmd, [-0.2, 0.0]) == pytest.approx(0.2)
    assert m.add(cmd, [0.3, 0.06], touching=[False, True]) == pytest.approx(0.3)
    s = m.summary()
    assert s["frames"] == 3 and len(m) == 3
    assert s["median"] == pytest.approx(0.08)                 # of 0.1, 0, 0.2, 0, 0.3, 0.06
    assert s["frame_max_median"] == pytest.approx(0.2)
    assert s["joints"]["a"] == pytest.approx({"median": 0.2, "p95": 0.29, "max": 0.3, "self_contact": 0.0})
    assert s["joints"]["b"]["median"] == 0.0 and s["joints"]["b"]["max"] == pytest.approx(0.06)
    assert s["joints"]["b"]["self_contact"] == pytest.approx(1 / 3)     # 0.06 off, pressing on the robot
    assert s["self_contact"] == pytest.approx(1 / 6)
    assert s["free_median"] == pytest.approx(0.1)            # of 0.1, 0, 0.2, 0, 0.3
    assert s["worst"] == ["a", "b"]
    table = tracking_table(s)
    assert "worst: a, b" in table and "0.290" in table and "33.3 %" in table
    assert TrackingMeter(("a",)).summary() == {} and tracking_table({}) == ""
    with pytest.raises(ValueError, match="expected 2 joints"):
        m.add(np.zeros(3), np.zeros(3))


def test_touching_within_reach_is_not_held_off():
    """A joint that touches something but is at its command is not counted as held off."""
    m = TrackingMeter(("a",))
    m.add([1.0], [1.04], touching=[True])
    assert m.summary()["self_contact"] == 0.0


def _robot_file(tmp_path, sim_block: str):
    """sr_fingers (its MJCF is shipped) with another sim block, as a YAML beside a copy of its MJCF."""
    src = load_robot("sr_fingers")
    shutil.copy(resolve_mjcf(src), tmp_path / "sr_fingers.xml")
    text = open(src.source).read()
    text = text[:text.index("\nsim:")] + "\n" + sim_block
    p = tmp_path / "myfingers.yaml"
    p.write_text(text.replace("mjcf: {package: sr_fingers.xml}", f"mjcf: {{path: {tmp_path / 'sr_fingers.xml'}}}"))
    return p


@pytest.mark.parametrize("block, message", [
    ("sim: {gravity: true}", "sim: unknown key 'gravity'; known: gravity_compensation"),
    ("sim: {gravity_compensation: 1}", "sim.gravity_compensation must be true or false, got 1"),
    ("sim: {actuators: {'*': {kp: .inf}}}", "sim.actuators.*.kp must be a finite number > 0, got inf"),
    ("sim: {actuators: {rt_j1: {kp: .nan}}}", "sim.actuators.rt_j1.kp must be a finite number > 0, got nan"),
    ("sim: {actuators: {rt_j1: {kp: 0}}}", "sim.actuators.rt_j1.kp must be a finite number > 0, got 0"),
    ("sim: {actuators: {rt_j1: {kv: -1}}}", "sim.actuators.rt_j1.kv must be a finite number >= 0, got -1"),
    ("sim: {actuators: {rt_j1: {gain: 2}}}", "sim.actuators.rt_j1: unknown key 'gain'"),
    ("sim: {actuators: {thumb: {kp: 2}}}", "sim.actuators: unknown joint 'thumb'; joints: rt_j1"),
    ("sim: {actuators: {rt_j1: {forcerange: [1, 2]}}}", "sim.actuators.rt_j1.forcerange must be [lower < 0"),
    ("sim: {actuators: {rt_j1: {forcerange: [-1, .inf]}}}", "forcerange must be [lower < 0, upper > 0]"),
    ("sim: {exclude_contacts: [[a]]}", "sim.exclude_contacts[0] must be two different body names"),
    ("sim: {exclude_contacts: [[a, a]]}", "sim.exclude_contacts[0] must be two different body names"),
    ("sim: {timestep: 0.5}", "sim.timestep must be a number of seconds in [1e-05, 0.01], got 0.5"),
    ("sim: [1, 2]", "'sim' must be a mapping"),
])
def test_bad_sim_blocks_name_file_and_key(tmp_path, block, message):
    p = _robot_file(tmp_path, block)
    with pytest.raises(InputError) as exc:
        load_robot(str(p))
    assert str(p) in str(exc.value) and message in str(exc.value), str(exc.value)


def test_unknown_body_is_named_when_the_model_loads(tmp_path):
    p = _robot_file(tmp_path, "sim: {exclude_contacts: [[rt_link2, nowhere]]}")
    spec = load_robot(str(p))                                 # the bodies are the MJCF's: checked on loading it
    with pytest.raises(InputError, match=r"myfingers.yaml: sim.exclude_contacts\[0\]: the model sr_fingers.xml "
                                         r"has no body 'nowhere'"):
        RobotSim(spec)


def test_a_sim_block_changes_the_loaded_model_not_the_file(tmp_path):
    p = _robot_file(tmp_path, "sim:\n  gravity_compensation: true\n  timestep: 0.001\n"
                              "  actuators:\n    '*': {kp: 9.0, kv: 0.3}\n    rt_j2: {forcerange: [-2, 2]}\n")
    spec = load_robot(str(p))
    assert spec.sim["actuators"]["rt_j2"] == {"kp": 9.0, "kv": 0.3, "forcerange": [-2.0, 2.0]}
    before = (tmp_path / "sr_fingers.xml").read_bytes()
    with RobotSim(spec) as sim:
        m = sim.model
        a = sim.actuators[spec.index("rt_j2")]
        assert m.opt.timestep == 0.001 and m.ngravcomp > 0
        assert m.actuator_gainprm[a, 0] == 9.0 and m.actuator_biasprm[a, 1] == -9.0
        assert m.actuator_biasprm[a, 2] == -0.3 and list(m.actuator_forcerange[a]) == [-2.0, 2.0]
        assert m.actuator_forcelimited[a]
        a1 = sim.actuators[spec.index("rt_j1")]
        assert not m.actuator_forcelimited[a1]
    assert (tmp_path / "sr_fingers.xml").read_bytes() == before
    assert math.isclose(load_robot("sr_fingers").sim["actuators"]["rt_j1"]["kp"], 15.0)


def test_all_held_off_has_no_free_median():
    m = TrackingMeter(("a",))
    m.add([1.0], [0.5], touching=[True])
    s = m.summary()
    assert s["self_contact"] == 1.0 and s["free_median"] is None and "median of the rest -" in tracking_table(s)
