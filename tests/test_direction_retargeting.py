"""The fingertip-direction mapping (issue 10): compiled kernel against the NumPy reference, the joint limits, and
on real held-out frames a digit the joint mapping left behind now follows the person."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from _mimicry import command_medians
from conftest import shared_path

from handsyn.errors import InputError
from handsyn.hand import HandState
from handsyn.hand.state import HUMAN_ANGLES
from handsyn.jit import JIT_ENABLED
from handsyn.robots import MODELS_ENV, DirectionRetargeting, load_robot, make_mapping, resolve_mapping
from handsyn.robots._direction_kernels import person_directions_kernel
from handsyn.robots.mimicry import RobotFingerDirections
from handsyn.runtime import FramePipeline

FIXTURES = Path(__file__).parent / "fixtures" / "robots"
PACKAGED = ("mitra", "sr_fingers")                 # MJCF shipped in the package
MENAGERIE = ("allegro", "shadow", "leap_right")    # MJCF from ../shared/data/robot_hands

needs_jit = pytest.mark.skipif(not JIT_ENABLED, reason="HANDSYN_NO_JIT is set: no compiled kernel to compare")


@pytest.fixture(scope="module")
def calibration():
    return np.load(FIXTURES / "human_hand_video_every31.npz")["world_landmarks"].astype(float)


@pytest.fixture(scope="module")
def held_out():
    return np.load(FIXTURES / "gesture_test_video_every4.npz")["world_landmarks"].astype(float)


def _spec(name: str, monkeypatch):
    if name in MENAGERIE:
        monkeypatch.setenv(MODELS_ENV, str(shared_path("robot_hands")))
    return load_robot(name)


@needs_jit
@pytest.mark.parametrize("name", PACKAGED + MENAGERIE)
def test_the_compiled_solve_equals_the_reference_on_real_frames(name, calibration, held_out, monkeypatch):
    """Frame by frame, both solves start from the same previous command and prior; the commands agree."""
    spec = _spec(name, monkeypatch)
    fast = DirectionRetargeting(spec, jit=True)
    ref = DirectionRetargeting(spec, kinematics=fast.kin, jit=False)
    assert fast.jit and fast.fallback_reason is None and not ref.jit
    q = None
    for w in np.concatenate([calibration, held_out]):
        st = HandState.from_landmarks(w, "Right")
        prior = fast.prior.map_angles(st.angles_deg)
        q0 = prior if q is None else q
        person = fast.person_directions(w, "Right")
        a = fast.solve(person, prior, q0)
        b = ref.solve(person, prior, q0)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-8)
        assert fast.last_iterations == ref.last_iterations
        assert fast.last_cosine == pytest.approx(ref.last_cosine, abs=1e-9)
        q = a
    # the per-frame call (prior from the angles inside the kernel, warm start from the last command) likewise
    fast.reset()
    ref.reset()
    for w in held_out:
        st = HandState.from_landmarks(w, "Left")          # the other hand: mirrored on both sides
        np.testing.assert_allclose(fast.map(st), ref.map(st), rtol=0, atol=1e-8)


@needs_jit
@pytest.mark.parametrize("name", PACKAGED)
def test_the_compiled_person_directions_equal_the_measure(name, held_out):
    d = RobotFingerDirections(load_robot(name))
    out = np.empty((len(d.digits), 3))
    for w in held_out[:10]:
        for hand in ("Right", "Left"):      # a hand of the other side than the robot is mirrored
            mirror = -1.0 if d.spec.handedness and d.spec.handedness != hand.lower() else 1.0
            assert person_directions_kernel(w, mirror, d.side_landmark, np.asarray(d._tips), np.asarray(d._bases),
                                            d._avg, out)
            np.testing.assert_allclose(out, d.person(w, hand), rtol=0, atol=1e-12)
    assert not person_directions_kernel(np.zeros((21, 3)), 1.0, d.side_landmark, np.asarray(d._tips),
                                        np.asarray(d._bases), d._avg, out)


@pytest.mark.parametrize("jit", [True, False])
@pytest.mark.parametrize("name", PACKAGED)
def test_commands_stay_within_the_limits_and_held_joints_take_the_prior(name, jit, held_out):
    spec = load_robot(name)
    m = DirectionRetargeting(spec, jit=jit)
    span = spec.upper - spec.lower
    rng = np.random.default_rng(3)
    for w in held_out[:8]:
        person = m.person_directions(w, "Right")
        prior = spec.lower + rng.uniform(-1.0, 2.0, spec.n_joints) * span        # far outside the limits
        q0 = spec.lower + rng.uniform(-1.0, 2.0, spec.n_joints) * span
        q = m.solve(person, prior, q0)
        assert spec.within_limits(q), (q, spec.lower, spec.upper)
        held = ~m.free
        np.testing.assert_array_equal(q[held], np.clip(prior, spec.lower, spec.upper)[held])
    if name == "mitra":     # one joint per digit: a direction past the limit drives it to the limit, not past
        beyond = m.robot_directions(spec.upper + 0.3)
        q = m.solve(beyond, spec.neutral, spec.neutral)
        np.testing.assert_allclose(q, spec.upper, rtol=0, atol=1e-9)


def test_the_solve_moves_the_command_toward_the_person_and_the_regulariser_toward_the_prior(held_out):
    spec = load_robot("sr_fingers")
    person = RobotFingerDirections(spec).person(held_out[20], "Right")
    cos = {}
    for lam in (0.0, 0.02, 10.0):
        m = DirectionRetargeting(spec, regularization=lam, smoothness=0.0, iterations=30)
        q = m.solve(person, spec.neutral, spec.neutral)
        cos[lam] = (float(np.sum(m.robot_directions(q) * person, axis=1).mean()),
                    float(np.linalg.norm(q - spec.neutral)))
    assert cos[0.0][0] >= cos[0.02][0] - 1e-6 > cos[10.0][0]     # stronger pull to the prior: lower cosine
    assert cos[10.0][1] < cos[0.02][1]                             # ... and a command nearer the prior
    assert cos[0.02][0] > 0.95


# held-out video (another person, mostly a fist): joint mapping's median there, and what the direction mapping
# must reach; the ceilings (docs/results/mimicry_ceiling) are 0.99 (sr_fingers rf), 1.00 (leap middle, shadow pinky)
@pytest.mark.parametrize("robot, digit, joint_below, direction_at_least", [
    ("sr_fingers", "rf", 0.85, 0.93),
    ("mitra", "thumb", 0.95, 0.97),
    # 0.95 before issue 19 scaled the world depth by 0.25: it also flattens this fist seen knuckles-first, and
    # LEAP's middle finger cannot point where the flattened one points (0.70 now; the joint mapping 0.07)
    ("leap_right", "middle", 0.8, 0.65),
    ("leap_right", "index", 0.95, 0.97),
    # the joint mapping's shadow pinky (0.68) and allegro index (0.75) rows went when their spread signs were
    # fixed (0.95, 0.97 now; test_mapping.py::test_the_robot_spreads_its_fingers_when_the_person_does)
    ("shadow", "thumb", 0.85, 0.95),
    ("allegro", "ring", 0.85, 0.9),
])
def test_real_held_out_video_the_direction_mapping_follows_where_the_joint_mapping_did_not(
        robot, digit, joint_below, direction_at_least, held_out, monkeypatch):
    spec = _spec(robot, monkeypatch)
    joint, direction = command_medians(spec, "joint", held_out), command_medians(spec, "direction", held_out)
    assert joint[digit] < joint_below, joint
    assert direction[digit] >= direction_at_least, direction
    assert all(direction[d] >= joint[d] - 0.02 for d in joint), (joint, direction)   # no digit left behind


def test_real_calibration_video_the_direction_mapping_keeps_every_digit(calibration):
    for name in PACKAGED:
        spec = load_robot(name)
        joint, direction = command_medians(spec, "joint", calibration), command_medians(spec, "direction", calibration)
        assert all(direction[d] >= max(0.9, joint[d] - 0.02) for d in joint), (name, joint, direction)


def test_a_bad_direction_block_is_refused():
    spec = load_robot("mitra")
    bad = dataclasses.replace(spec, mimicry={**spec.mimicry, "direction": {"gain": 1.0}})
    with pytest.raises(InputError, match="mimicry.direction"):
        DirectionRetargeting(bad)
    bad = dataclasses.replace(spec, mimicry={**spec.mimicry, "direction": {"iterations": 0}})
    with pytest.raises(InputError, match="iterations"):
        DirectionRetargeting(bad)
    with pytest.raises(InputError, match="shape"):
        DirectionRetargeting(spec).solve(np.zeros((2, 3)), spec.neutral, spec.neutral)


def test_degenerate_landmarks_are_a_clear_error():
    m = make_mapping("direction", load_robot("mitra"))
    with pytest.raises(InputError, match="degenerate"):
        m.map(HandState(landmarks=np.zeros((21, 3)), angles_deg=np.zeros(len(HUMAN_ANGLES)), handedness="Right"))


@needs_jit
@pytest.mark.parametrize("robot", PACKAGED)
def test_the_compiled_pipeline_equals_the_numpy_path_with_the_direction_mapping(robot):
    """FramePipeline(..., "direction"): compiled stages (angles, synergy code, the direction kernel, the safety
    filter) against the NumPy reference path, on the bundled video with bad frames between good ones."""
    d = np.load(Path(__file__).parent / "fixtures" / "human_hand_video_landmarks.npz")
    world, image, hands = d["world"].astype(float), d["image"].astype(float), [str(h) for h in d["handedness"]]
    fast, ref = FramePipeline(robot, "direction", jit=True), FramePipeline(robot, "direction", jit=False)
    assert fast.jit and fast.commander.mapping.jit and not ref.jit and not ref.commander.mapping.jit
    nan = world[5].copy()
    nan[8, 2] = np.nan
    bad = {5: nan, 9: np.zeros((21, 3))}
    for i in range(120):
        w = bad.get(i, world[i])
        a = fast.process(w, image[i], 1 / 30, hands[i])
        b = ref.process(w, image[i], 1 / 30, hands[i])
        assert a.ok == b.ok == (i not in bad)
        np.testing.assert_allclose(a.command, b.command, rtol=0, atol=1e-8)
    assert fast.bad_frames == ref.bad_frames == len(bad)


@needs_jit
def test_the_compiled_pipeline_takes_a_reference_direction_mapping_as_it_is():
    """A direction mapping without its compiled solve (e.g. kinematics the kernel does not cover) in a compiled
    pipeline: every frame is mapped by the NumPy solve, as in the all-NumPy pipeline, not skipped."""
    d = np.load(Path(__file__).parent / "fixtures" / "human_hand_video_landmarks.npz")
    world, image, hands = d["world"].astype(float), d["image"].astype(float), [str(h) for h in d["handedness"]]
    fast, ref = FramePipeline("mitra", "direction", jit=True), FramePipeline("mitra", "direction", jit=False)
    fast.commander.mapping = DirectionRetargeting(fast.spec, jit=False)
    assert fast.jit and fast.commander.filter.jit and not fast.commander.mapping.jit
    for i in range(40):
        a = fast.process(world[i], image[i], 1 / 30, hands[i])
        b = ref.process(world[i], image[i], 1 / 30, hands[i])
        assert a.ok and b.ok
        np.testing.assert_allclose(a.command, b.command, rtol=0, atol=1e-8)
    assert fast.bad_frames == 0 and fast.commander.mapping_errors == 0


def test_the_shipped_hands_default_to_their_mappings_and_a_bad_default_is_refused(tmp_path):
    # sr_fingers and LEAP: the synergy mapping, chosen on the labelled calibration hands (issue 19)
    for name in PACKAGED + MENAGERIE:
        want = "synergy" if name in ("sr_fingers", "leap_right") else "direction"
        assert load_robot(name).default_mapping == want
        assert load_robot(name).to_dict()["default_mapping"] == want
    assert load_robot("dual_iiwa").default_mapping == "joint"          # no `mapping` key: joint
    assert resolve_mapping("default", load_robot("mitra")) == "direction"
    assert resolve_mapping("vector", load_robot("mitra")) == "vector"  # a named mapping is taken as named
    text = Path(load_robot("sr_fingers").source).read_text(encoding="utf-8")
    bad = tmp_path / "sr_bad.yaml"
    bad.write_text(text.replace("mapping: synergy", "mapping: vector"), encoding="utf-8")
    with pytest.raises(InputError, match=r"sr_bad.yaml: 'mapping'.*joint, synergy, direction.*'vector'"):
        load_robot(str(bad))


def test_a_default_that_needs_a_missing_mjcf_falls_back_to_the_joint_mapping(monkeypatch, caplog):
    monkeypatch.delenv(MODELS_ENV, raising=False)
    spec = load_robot("allegro")                 # its MJCF is looked up in $HANDSYN_ROBOT_MODELS, now unset
    with caplog.at_level("WARNING"):
        assert resolve_mapping("default", spec) == "joint"
    assert "default mapping 'direction' needs the MJCF" in caplog.text
    assert FramePipeline(spec, "default", gestures=False).mapping_kind == "joint"
    with pytest.raises(InputError):
        make_mapping("direction", spec)          # named explicitly, it is an error, not a fallback
