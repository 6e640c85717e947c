"""The social robot's arm motions as data (:mod:`handsyn.social.motions`): the shipped library and a table's own
motions load and are checked; a motion's hand targets are continuous (minimum-jerk blends) and end at rest; the
engine plays them through the dual-arm QP and the safety filter, and the idle sway takes over without a stop."""
from __future__ import annotations

import numpy as np
import pytest

from handsyn.errors import InputError
from handsyn.social.behaviour import BehaviourEngine
from handsyn.social.motions import (BLEND_S, min_jerk, motion_targets, parse_motions, shipped_motions)
from handsyn.social.reactions import MOTIONS, load_reactions


def test_the_shipped_library_and_its_names():
    lib = shipped_motions()
    assert set(lib) == {"open_arms", "wave", "point", "present"} and set(MOTIONS) == {"none", "handshake", *lib}
    for m in lib.values():
        assert m.at_rest and m.duration > 2.0
    s = np.linspace(0, 1, 101)
    p = min_jerk(s)
    assert p[0] == 0 and p[-1] == 1 and np.all(np.diff(p) >= 0)
    assert abs((p[1] - p[0]) / 0.01) < 1e-3 and abs((p[-1] - p[-2]) / 0.01) < 1e-3   # no velocity at the ends


def test_targets_are_continuous_blends_that_end_at_rest():
    lib, dt = shipped_motions(), 0.01
    rest = np.array([[0.3, 0.3, 0.9], [0.3, -0.3, 0.9]])
    start = rest + np.array([[0.05, 0.0, 0.1], [0.0, -0.05, 0.0]])    # a motion starting away from rest
    for m in lib.values():
        T = motion_targets(m, rest, start, dt)
        assert T.shape == (int(round(m.duration / dt)), 2, 3)
        np.testing.assert_allclose(T[-1], rest, atol=1e-12)
        first = np.abs(T[0] - start).max()
        assert first < 1e-3                                           # blended from where the hands are
        assert np.abs(np.diff(T, axis=0)).max() < 0.02               # no jump: < 2 m/s at any step
    wave = motion_targets(lib["wave"], rest, rest, dt)
    y = wave[:, 1, 1]
    k0, k1 = int(1.2 / dt), int(2.7 / dt)
    assert np.ptp(y[k0:k1]) > 0.08 and np.ptp(y[:k0]) < np.ptp(y[k0:k1])   # the wave is in its waypoint only
    assert BLEND_S <= 1.0


@pytest.mark.parametrize("raw, msg", [
    ({"bow": []}, "motions.bow must be a list of 1-50 waypoints"),
    ({"bow": [{"hands": "rest"}]}, r"motions.bow\[0\] needs hands and seconds"),
    ({"bow": [{"hands": [[0, 0, 9], "rest"], "seconds": 1}]}, r"motions.bow\[0\].hands\[0\] \(left\)\[2\] must be a number in \[-3, 3\]"),
    ({"bow": [{"hands": "rest", "seconds": -1}]}, r"seconds must be a number in \[0.05, 30\]"),
    ({"bow": [{"hands": "rest", "seconds": 1, "speed": 2}]}, "unknown keys speed"),
    ({"bow": [{"hands": "rest", "seconds": 1, "oscillate": {"hand": "middle", "axis": "y", "amplitude_m": 0.1,
                                                             "hz": 1}}]}, "hand must be left or right"),
    ({"handshake": [{"hands": "rest", "seconds": 1}]}, "'handshake' is built in"),
    ({"1bow": [{"hands": "rest", "seconds": 1}]}, "a motion name must be an identifier"),
])
def test_bad_motions_name_the_motion_and_waypoint(raw, msg):
    with pytest.raises(InputError, match=msg):
        parse_motions(raw, "table.yaml")


def test_a_table_adds_its_own_motion_and_the_engine_plays_it_then_sways(tmp_path):
    p = tmp_path / "r.yaml"
    p.write_text("gestures: [hello, bravo]\n"
                 "reactions:\n  hello: {motion: salute}\n  bravo: {motion: open_arms}\n"
                 "motions:\n  salute:\n    - {hands: [rest, [0.25, -0.2, 1.35]], seconds: 1.0}\n"
                 "    - {hands: [rest, [0.25, -0.2, 1.35]], seconds: 0.6, oscillate: {hand: right, axis: z, "
                 "amplitude_m: 0.03, hz: 1.5}}\n")
    table = load_reactions(p)
    assert table.motions["salute"].at_rest and len(table.motions["salute"].waypoints) == 3   # return to rest added
    eng = BehaviourEngine(table, speak=False)
    spec = eng.ik.spec
    eng.run_until(1.0)
    assert eng.on_gesture("hello").motion == "salute"
    eng.run_until(6.0)
    assert eng.on_gesture("bravo").motion == "open_arms"
    eng.run_until(13.0)
    Q = np.array(eng.commands)
    assert np.all(Q >= spec.lower - 1e-9) and np.all(Q <= spec.upper + 1e-9)
    assert np.all(np.abs(np.diff(Q, axis=0)) <= spec.velocity * eng.dt + 1e-9)
    hands = np.array([eng.ik.hands(q) for q in Q[::10]])               # every 0.1 s
    right = hands[:, 1]
    assert right[int(1.0 / 0.1):int(3.0 / 0.1), 2].max() > right[0, 2] + 0.25   # the salute raised the right hand
    # never a stop: over every 0.5 s window, the hands move at least 1 mm (motions and idle sway alike)
    for i in range(0, len(hands) - 5):
        assert np.abs(hands[i + 5] - hands[i]).max() > 1e-3, i * 0.1


def test_an_unknown_motion_lists_the_tables_own(tmp_path):
    p = tmp_path / "r.yaml"
    p.write_text("reactions:\n  hello: {motion: salut}\nmotions:\n  salute:\n    - {hands: rest, seconds: 1}\n")
    with pytest.raises(InputError, match="unknown motion 'salut'; known: none, handshake, open_arms, wave, point, "
                                         "present, salute"):
        load_reactions(p)
