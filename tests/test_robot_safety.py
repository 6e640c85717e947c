"""Property tests: no command ever leaves the joint or velocity limits, whatever comes in."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from handsyn.errors import InputError
from handsyn.robots import RobotCommander, SafetyFilter, load_robot, make_mapping
from handsyn.runtime import FramePipeline

ROBOTS = ("mitra", "sr_fingers", "allegro", "shadow", "leap_right")
SPECS = {n: load_robot(n) for n in ROBOTS}

nasty = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([np.nan, np.inf, -np.inf, 1e308, -1e308, 0.0, 5e-324]),
    st.floats(-10, 10),
)
dts = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(0, 0.2))


def _ok(spec, prev, q, dt, max_dt):
    step = spec.velocity * (min(dt, max_dt) if np.isfinite(dt) and dt > 0 else 0.0)
    assert np.all(np.isfinite(q))
    assert np.all(q >= spec.lower) and np.all(q <= spec.upper)
    assert np.all(np.abs(q - prev) <= step + 1e-12)


@settings(max_examples=150, deadline=None)
@given(name=st.sampled_from(ROBOTS), data=st.data())
def test_safety_filter_never_leaves_the_limits(name, data):
    spec = SPECS[name]
    f = SafetyFilter(spec)
    for _ in range(data.draw(st.integers(1, 8))):
        target = data.draw(arrays(np.float64, spec.n_joints, elements=nasty))
        dt = data.draw(dts)
        prev = f.last.copy()
        q = f(target, dt)
        _ok(spec, prev, q, dt, f.max_dt)


def test_safety_filter_rejects_a_wrong_shape_clearly():
    with pytest.raises(InputError, match="robot 'mitra' takes 5 joint targets, got shape \\(3,\\)"):
        SafetyFilter(SPECS["mitra"])(np.zeros(3), 0.01)


landmark_values = st.one_of(st.floats(-1e6, 1e6), st.sampled_from([np.nan, np.inf, -np.inf, 1e300, 0.0]))


@pytest.fixture(scope="module")
def pipelines():
    """Full pipelines (synergy reconstruction included) for the robots with a packaged MJCF."""
    return {n: FramePipeline(n, "joint", gestures=True, synergies=True) for n in ("mitra", "sr_fingers")}


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(["mitra", "sr_fingers"]), data=st.data())
def test_pipeline_commands_stay_safe_for_adversarial_landmarks(pipelines, name, data):
    pipe = pipelines[name]
    spec = pipe.spec
    for _ in range(data.draw(st.integers(1, 4))):
        kind = data.draw(st.sampled_from(["random", "degenerate", "real-ish", "none"]))
        if kind == "random":
            world = data.draw(arrays(np.float64, (21, 3), elements=landmark_values))
        elif kind == "degenerate":
            world = np.full((21, 3), data.draw(st.floats(-1, 1)))          # all landmarks on one point
        elif kind == "real-ish":
            world = np.random.default_rng(data.draw(st.integers(0, 99))).normal(0, 0.05, (21, 3))
        else:
            world = None
        dt = data.draw(dts)
        prev = pipe.commander.filter.last.copy()
        res = pipe.process(world, world, dt) if world is not None else pipe.no_hand(dt)
        _ok(spec, prev, res.command, dt, pipe.commander.filter.max_dt)


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_synergy_and_joint_mappings_stay_safe_for_any_angles(data):
    from handsyn.hand import HUMAN_ANGLES, HandState
    spec = SPECS[data.draw(st.sampled_from(ROBOTS))]
    commander = RobotCommander(make_mapping(data.draw(st.sampled_from(["joint", "synergy"])), spec))
    for _ in range(5):
        ang = data.draw(arrays(np.float64, len(HUMAN_ANGLES), elements=st.floats(-1e9, 1e9)))
        prev = commander.filter.last.copy()
        dt = data.draw(dts)
        q = commander.command(HandState(np.zeros((21, 3)), ang), dt)
        _ok(spec, prev, q, dt, commander.filter.max_dt)


def test_lost_hand_holds_then_returns_to_safe():
    spec = SPECS["mitra"]
    c = RobotCommander(make_mapping("joint", spec), hold_s=0.2)
    c.filter.reset(spec.upper)                          # the robot is holding a fist
    held = [c.command(None, 0.05) for _ in range(3)]    # 0.15 s < hold_s: hold
    assert all(np.allclose(h, spec.upper) for h in held)
    out = [c.command(None, 0.05) for _ in range(40)]    # then go to the safe (open) posture, rate-limited
    assert np.allclose(out[-1], spec.safe)
    steps = np.abs(np.diff(np.array([spec.upper, *out]), axis=0))
    assert np.all(steps <= spec.velocity * 0.05 + 1e-12)


def test_vector_retargeting_commands_stay_safe(monkeypatch):
    from conftest import shared_path

    from handsyn.hand import HandState
    from handsyn.robots import MODELS_ENV
    monkeypatch.setenv(MODELS_ENV, str(shared_path("robot_hands")))
    rng = np.random.default_rng(7)
    for name in ("allegro", "shadow"):
        spec = SPECS[name]
        c = RobotCommander(make_mapping("vector", spec))
        for k in range(40):
            lm = rng.normal(0, 0.08, (21, 3)) * (10.0 ** rng.integers(-6, 6))
            prev = c.filter.last.copy()
            try:
                state = HandState.from_landmarks(lm, handedness=["Left", "Right"][k % 2])
            except InputError:
                state = None
            q = c.command(state, 1 / 30)
            _ok(spec, prev, q, 1 / 30, c.filter.max_dt)


def test_a_stage_failing_on_one_frame_skips_that_frame_only(pipelines, monkeypatch):
    """A live loop never dies on one bad frame, whatever stage fails on it: the frame is counted as bad, the
    command stays safe, and the next frame is processed normally (the synergy warm start is not poisoned)."""
    from pathlib import Path
    fixture = Path(__file__).parent / "fixtures" / "robots" / "human_hand_video_every31.npz"
    frames = np.load(fixture)
    world, image = frames["world_landmarks"].astype(float), frames["landmarks"].astype(float)
    pipe = pipelines["mitra"]
    spec = pipe.spec
    assert pipe.process(world[0], image[0], 1 / 30).ok
    real_predict = pipe._recognizer.predict_one

    def broken(*args, **kwargs):
        raise IndexError("recogniser bug")               # not one of the 'bad value' errors

    monkeypatch.setattr(pipe._recognizer, "predict_one", broken)
    before, prev = pipe.bad_frames, pipe.commander.filter.last.copy()
    res = pipe.process(world[1], image[1], 1 / 30)
    assert not res.ok and pipe.bad_frames == before + 1
    _ok(spec, prev, res.command, 1 / 30, pipe.commander.filter.max_dt)
    monkeypatch.setattr(pipe._recognizer, "predict_one", real_predict)
    res = pipe.process(world[2], image[2], 1 / 30)
    assert res.ok and pipe.bad_frames == before + 1 and spec.within_limits(res.command)


def test_a_returning_hand_is_not_averaged_with_the_posture_from_before_it_was_lost():
    from handsyn.hand import HUMAN_ANGLES, HandState
    spec = SPECS["mitra"]
    c = RobotCommander(make_mapping("joint", spec), hold_s=0.2)   # mitra smooths over 3 frames
    fist = np.zeros(len(HUMAN_ANGLES))
    fist[[HUMAN_ANGLES.index(f"{d}_{j}") for d in ("index", "middle", "ring", "pinky") for j in ("mcp", "pip")]] = 90
    open_hand = HandState(np.zeros((21, 3)), np.zeros(len(HUMAN_ANGLES)))
    for _ in range(3):
        c.command(HandState(np.zeros((21, 3)), fist), 1 / 30)
    for _ in range(10):                                          # 0.33 s without a hand > hold_s
        c.command(None, 1 / 30)
    assert c.mapping.map(open_hand) == pytest.approx(c.mapping.map_angles(open_hand.angles_deg))
