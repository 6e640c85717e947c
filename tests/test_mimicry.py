"""The mimicry measure (issue 10): person vs robot fingertip direction in the palm frame, as a cosine."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from _mimicry import command_medians
from conftest import shared_path
from scipy.spatial.transform import Rotation

from handsyn.errors import InputError
from handsyn.hand import finger_directions
from handsyn.robots import MODELS_ENV, load_robot
from handsyn.robots.mimicry import RobotFingerDirections, mimicry_cosines, mimicry_table
from handsyn.runtime import LoopConfig, run_loop

FIXTURE = Path(__file__).parent / "fixtures" / "robots" / "human_hand_video_every31.npz"
VIDEO = Path(__file__).resolve().parents[1] / "src" / "handsyn" / "data" / "media" / "human_hand_video.mp4"


@pytest.fixture(scope="module")
def world():
    return np.load(FIXTURE)["world_landmarks"].astype(float)


def _flat_right_hand() -> np.ndarray:
    """A flat open right hand, palm facing +z, fingers straight along +y (m)."""
    lm = np.zeros((21, 3))
    lm[0] = (-0.01, 0.0, 0.0)                                     # the wrist, below the middle knuckle
    for k, x in zip((5, 9, 13, 17), (-0.03, -0.01, 0.01, 0.03)):    # index ... pinky knuckles
        for j in range(4):
            lm[k + j] = (x, 0.09 + 0.025 * j, 0.0)
    lm[1:5] = [(-0.03, 0.02, 0), (-0.05, 0.04, 0), (-0.06, 0.06, 0), (-0.07, 0.08, 0)]
    return lm


def _menagerie(monkeypatch, name: str):
    monkeypatch.setenv(MODELS_ENV, str(shared_path("robot_hands")))
    return load_robot(name)


def test_person_directions_ignore_where_the_hand_is_and_how_big(world):
    rng = np.random.default_rng(3)
    d0 = finger_directions(world)
    for _ in range(3):
        R = Rotation.random(random_state=rng).as_matrix()
        moved = 1.7 * world @ R.T + rng.normal(size=3)
        assert finger_directions(moved) == pytest.approx(d0, abs=1e-9)
    assert np.allclose(np.linalg.norm(d0, axis=-1), 1.0)


def test_one_frame_and_a_batch_give_the_same_person_directions(world):
    rd = RobotFingerDirections(load_robot("sr_fingers"))      # RF follows the mean of the four fingers
    batch = rd.person(world, "Right")
    assert batch == pytest.approx(np.array([rd.person(w, "Right") for w in world]), abs=1e-12)
    thumb = finger_directions(world, fingers=("thumb",))[:, 0]
    assert batch[:, 0] == pytest.approx(thumb, abs=1e-12)
    mean4 = finger_directions(world)[:, 1:].sum(axis=1)
    assert batch[:, 1] == pytest.approx(mean4 / np.linalg.norm(mean4, axis=1, keepdims=True), abs=1e-12)


def test_a_flat_open_hand_points_its_fingers_along_the_palm_axis():
    d = finger_directions(_flat_right_hand())
    assert d[1:] == pytest.approx(np.tile([0.0, 1.0, 0.0], (4, 1)), abs=1e-9)
    assert d[0, 0] > 0.3 and d[0, 1] > 0.3     # the open thumb points up and out, to the index side


def test_a_mirrored_left_hand_reads_like_the_right_one(world):
    spec = load_robot("mitra")
    rd = RobotFingerDirections(spec)
    left = world * np.array([-1.0, 1.0, 1.0])
    assert rd.person(left, "Left") == pytest.approx(rd.person(world, "Right"), abs=1e-12)
    assert not np.allclose(rd.person(left, "Right"), rd.person(world, "Right"))


@pytest.mark.parametrize("robot", ["mitra", "shadow", "allegro", "leap_right"])
def test_a_robot_at_its_open_posture_matches_a_flat_open_hand(robot, monkeypatch):
    spec = load_robot(robot) if robot == "mitra" else _menagerie(monkeypatch, robot)
    rd = RobotFingerDirections(spec)
    cos = mimicry_cosines(rd.person(_flat_right_hand(), "Right"), rd.from_command(spec.neutral))
    fingers = [i for i, d in enumerate(rd.digits) if d != "thumb"]
    assert np.all(cos[fingers] > 0.97), dict(zip(rd.digits, cos))


def test_the_mitra_thumb_flexes_across_the_palm_not_in_its_plane():
    """The bug of issue 10: Mitra's thumb joints turned about the palm normal (a sweep in the palm plane)."""
    spec = load_robot("mitra")
    rd = RobotFingerDirections(spec)
    q = spec.neutral.copy()
    q[spec.index("thumb")] = spec.upper[spec.index("thumb")]
    thumb = rd.from_command(q)[rd.digits.index("thumb")]
    assert thumb[2] > 0.5        # towards the palm side (z: out of the palm)
    assert thumb[0] < 0.0        # across, towards the little finger (x points to the index side)
    # flexing every digit turns every fingertip towards the palm side
    assert np.all(rd.from_command(spec.reference)[:, 2] > 0.2)


def test_the_measure_reads_the_simulated_posture_like_the_command():
    spec = load_robot("mitra")
    rd = RobotFingerDirections(spec)
    q = spec.reference
    assert rd.from_qpos(rd.kin.qpos(q)) == pytest.approx(rd.from_command(q), abs=1e-12)


def test_a_yaml_without_the_block_or_with_a_bad_body_is_refused():
    spec = load_robot("mitra")
    with pytest.raises(InputError, match="no 'mimicry' block"):
        RobotFingerDirections(dataclasses.replace(spec, mimicry={}))
    bad = {**spec.mimicry, "fingers": {"thumb": {"base": {"body": "nope"}, "tip": {"body": "palm"}}}}
    with pytest.raises(InputError, match="no body 'nope'"):
        RobotFingerDirections(dataclasses.replace(spec, mimicry=bad))
    bad = {**spec.mimicry, "fingers": {"rt": {"follows": "toe", "base": {"body": "palm"}, "tip": {"body": "palm"}}}}
    with pytest.raises(InputError, match="follows names no human digit"):
        RobotFingerDirections(dataclasses.replace(spec, mimicry=bad))


# per-digit medians measured on the fixture (21 frames of the bundled video) after the issue-10 fixes, less a margin
@pytest.mark.parametrize("robot, mapping, floor", [
    ("mitra", "joint", {"thumb": 0.85, "index": 0.9, "middle": 0.88, "ring": 0.93, "pinky": 0.9}),
    ("sr_fingers", "joint", {"rt": 0.92, "rf": 0.9}),
])
def test_real_video_the_shipped_robots_follow_every_digit(robot, mapping, floor, world):
    med = command_medians(load_robot(robot), mapping, world)
    assert all(med[d] >= floor[d] for d in floor), med


@pytest.mark.parametrize("robot, mapping, floor", [
    ("allegro", "vector", {"thumb": 0.9, "index": 0.95, "middle": 0.95, "ring": 0.93}),
    ("allegro", "joint", {"thumb": 0.9, "index": 0.93, "middle": 0.93, "ring": 0.93}),   # thumb was 0.57 before
    # pinky 0.93 / 0.88 and LEAP's ring 0.9 before issue 19 scaled the world depth (now 0.863, 0.879, 0.900)
    ("shadow", "vector", {"thumb": 0.95, "index": 0.95, "middle": 0.95, "ring": 0.95, "pinky": 0.84}),
    ("shadow", "joint", {"thumb": 0.85, "index": 0.9, "middle": 0.93, "ring": 0.9, "pinky": 0.86}),
    ("leap_right", "vector", {"thumb": 0.9, "index": 0.93, "middle": 0.95, "ring": 0.88}),
    ("leap_right", "joint", {"thumb": 0.92, "index": 0.9, "middle": 0.9, "ring": 0.9}),   # thumb was 0.61 before
])
def test_real_video_the_menagerie_robots_follow_every_digit(robot, mapping, floor, world, monkeypatch):
    med = command_medians(_menagerie(monkeypatch, robot), mapping, world)
    assert all(med[d] >= floor[d] for d in floor), med


def test_handsyn_run_reports_the_mimicry_table():
    report = run_loop(LoopConfig(source=str(VIDEO), robot="mitra", max_frames=8, gestures=False))
    mim = report["mimicry"]["command"]
    assert list(mim) == ["thumb", "index", "middle", "ring", "pinky"]
    assert all(s["n"] == report["frames_with_hand"] == 8 for s in mim.values())
    assert all(-1.0 <= s["p10"] <= s["median"] <= 1.0 for s in mim.values())
    assert report["mimicry"]["sim"] == {}                      # nothing simulated without --render
    assert "thumb" in report["mimicry_table"] and "command" in report["mimicry_table"]
    assert mimicry_table({"command": {}, "sim": {}}) == ""
