"""Contact from actuator effort, and a hold (:class:`handsyn.robots.ContactHold`, paper 001): in MuJoCo, a Mitra
hand closing on a real contact (the grasp scene's handle) stops pushing once its servos' effort reaches the limit,
grips with a fraction of the force and still holds the object; closing on nothing never triggers; opening releases."""
from __future__ import annotations

import numpy as np
import pytest

from handsyn.errors import InputError
from handsyn.robots import ContactHold, SafetyFilter, load_robot

pytest.importorskip("mujoco", reason="MuJoCo (the 'sim' extra) is not installed")
from handsyn.sim import RobotSim  # noqa: E402
from handsyn.sim.grasp_scene import GraspScene  # noqa: E402

EFFORT_LIMIT = 1.0     # N m: a hobby servo's stall torque


def close_on_handle(hold: bool, seconds: float = 2.0):
    spec = load_robot("mitra")
    pre = spec.lower + 0.35 * (spec.upper - spec.lower)
    scene = GraspScene(spec, pre, shape="capsule")
    scene.reset(pre)
    ch = ContactHold(np.full(spec.n_joints, EFFORT_LIMIT))
    safety = SafetyFilter(spec, initial=pre)
    force = []
    for k in range(int(seconds / scene.control_dt)):
        t = k * scene.control_dt
        q, e = scene.positions(), scene.data.actuator_force[scene.actuators]
        cmd = ch(spec.upper, q, e, t) if hold else spec.upper      # the person closes the hand fully
        scene.step(safety(cmd, scene.control_dt))
        if k == int(1.0 / scene.control_dt):
            scene.release()                                         # from 1 s only the grip holds the object
        force.append(scene.measure())
    scene.close()
    return ch, np.array(force), spec


def test_a_hand_closing_on_an_object_detects_the_contact_and_holds_with_less_force():
    free_ch, free, spec = close_on_handle(hold=False)
    ch, held, _ = close_on_handle(hold=True)
    contacts = [e for e in ch.events if e.kind == "contact"]
    assert sorted(e.joint for e in contacts) == list(range(spec.n_joints))      # every digit met the handle
    assert all(e.t < 0.3 and abs(e.effort) >= 0.8 * EFFORT_LIMIT for e in contacts)
    assert ch.held.all()
    f_free, f_held = free[-20:, 0].mean(), held[-20:, 0].mean()
    assert f_held < 0.3 * f_free and f_held > 5.0      # a grip, not the servos' full torque (28 vs 197 N here)
    assert held[-1, 2] < 2.0                           # and the object is still held: slip below 2 mm after release
    assert held[:, 1].max() < 1.0                      # penetration below 1 mm


def test_closing_on_nothing_never_triggers_and_opening_releases():
    spec = load_robot("mitra")
    ch = ContactHold(np.full(spec.n_joints, EFFORT_LIMIT))
    safety = SafetyFilter(spec)
    with RobotSim(spec) as sim:
        for k in range(100):
            q, e = sim.positions(), sim.data.actuator_force[sim.actuators]
            sim.set_target(safety(ch(spec.upper, q, e, k * 0.01), 0.01))
            sim.step(0.01)
        assert ch.events == [] and np.abs(sim.positions() - spec.upper).max() < 0.05
    # a held joint is released the moment the command opens past the hold point
    ch = ContactHold(np.ones(2), confirm_s=0.0)
    out = ch(np.array([1.0, 0.2]), np.array([0.5, 0.2]), np.array([0.9, 0.0]), 0.0)
    assert ch.held.tolist() == [True, False] and out[0] == pytest.approx(0.55) and out[1] == 0.2
    assert ch(np.array([1.2, 0.3]), np.array([0.5, 0.3]), np.array([0.9, 0.0]), 0.01)[0] == pytest.approx(0.55)
    out = ch(np.array([0.3, 0.3]), np.array([0.5, 0.3]), np.array([0.2, 0.0]), 0.02)
    assert not ch.held[0] and out[0] == 0.3 and [e.kind for e in ch.events] == ["contact", "release"]
    for bad in ([0.0, 1.0], [np.nan, 1.0], [[1.0]]):
        with pytest.raises(InputError, match="effort_limit must be positive"):
            ContactHold(np.array(bad))
    with pytest.raises(InputError, match="must have shape"):
        ch(np.zeros(3), np.zeros(2), np.zeros(2), 0.0)
