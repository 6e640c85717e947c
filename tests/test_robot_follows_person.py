"""The robot does what the person does (issue 19), checked on hands labelled by eye.

``tests/fixtures/robots/labelled_hands.csv`` says, per digit, whether each of 82 hands (both shared videos and five photos:
open palms, edge-on open hands, fists, pinches, thumbs-up/down, pointing and victory) is straight, half or
curled; ``labelled_hands.npz`` holds their MediaPipe landmarks as ``handsyn run`` detects them
(``scripts/record_labelled_hands.py``). The closure measure (:mod:`handsyn.hand.flexion`,
:class:`handsyn.robots.mimicry.RobotDigitFlexion`) reads distances only, which no mapping optimises.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from handsyn.hand import FINGERS, HandState
from handsyn.hand.depth import DEPTH_GAIN, scale_depth
from handsyn.hand.flexion import digit_flexion, flexion_class, label_agrees
from handsyn.robots import RobotCommander, load_robot, make_mapping, resolve_mjcf
from handsyn.robots.mimicry import MimicryMeter, RobotDigitFlexion, RobotFingerDirections, mimicry_table
from handsyn.runtime.pipeline import FramePipeline
from handsyn.synergies import default_reconstructor, posture_to_velocity_profile, velocity_profile_to_posture

DATA = Path(__file__).parent / "fixtures" / "robots"
ROBOTS = ("mitra", "sr_fingers", "allegro", "shadow", "leap_right")
CALIBRATION = "human_hand_video.mp4"


def _labels() -> tuple[pd.DataFrame, np.ndarray, dict[str, np.ndarray]]:
    lab = pd.read_csv(DATA / "labelled_hands.csv", comment="#", keep_default_na=False)
    with np.load(DATA / "labelled_hands.npz") as z:
        arrays = {k: z[k] for k in z.files}
    return lab, lab[list(FINGERS)].to_numpy(), arrays


def _spec_or_skip(name: str):
    spec = load_robot(name)
    if "search" in spec.mjcf:
        try:
            resolve_mjcf(spec)
        except Exception as exc:  # noqa: BLE001 - the skip says why
            pytest.skip(f"{name}: its MuJoCo Menagerie model is not available ({exc})")
    return spec


def test_the_labelled_set_matches_its_landmarks():
    lab, labels, z = _labels()
    assert len(lab) == len(z["world"]) == 82
    assert list(z["source"]) == list(lab["source"]) and list(z["frame"]) == list(lab["frame"])
    assert set(np.unique(labels)) <= {"S", "H", "C", "B", "-"}
    assert set(lab["kind"]) == {"open_palm", "open_edge_on", "fist", "pinch", "thumbs_up", "point"}


def test_the_person_closure_agrees_with_the_labels_once_depth_is_scaled():
    """The measure itself, tested: on the depth-scaled world landmarks the person's closures agree with the
    labels; on MediaPipe's raw depth an open palm reads half-curled (the cause of issue 19)."""
    lab, labels, z = _labels()
    judged = labels != "-"
    cal = (lab["source"] == CALIBRATION).to_numpy()[:, None]
    ok = label_agrees(labels, digit_flexion(scale_depth(z["world"], DEPTH_GAIN)))
    assert ok[judged].mean() >= 0.95
    assert ok[judged & cal].mean() >= 0.98
    assert ok[judged & ~cal].mean() >= 0.85        # other people, cameras and photos
    raw = label_agrees(labels, digit_flexion(z["world"]))
    palm = (lab["kind"] == "open_palm").to_numpy()[:, None] & judged
    assert raw[palm].mean() < 0.7 < ok[palm].mean()


def test_flexion_classes_and_bands():
    assert list(flexion_class(np.array([0.0, 0.34, 0.5, 0.66, 1.0]))) == ["S", "S", "H", "C", "C"]
    f = np.array([0.1, 0.5, 0.9, 0.3, np.nan])
    assert list(label_agrees(np.array(["S", "H", "C", "B", "S"]), f)) == [True, True, True, True, False]
    assert list(label_agrees(np.array(["C", "S", "S", "-", "-"]), f)) == [False, False, False, True, True]
    # a hand with every digit straight reads 0; an index folded back to the wrist's height reads 1
    lm = np.zeros((21, 3))
    for d, chain in enumerate([(1, 2, 3, 4), (5, 6, 7, 8), (9, 10, 11, 12), (13, 14, 15, 16), (17, 18, 19, 20)]):
        ray = np.array([0.25 * (d - 2), 1.0, 0.0]) / np.hypot(0.25 * (d - 2), 1.0)   # each digit along a ray
        for j, i in enumerate(chain):
            lm[i] = (0.08 + 0.03 * j) * ray
    assert np.allclose(digit_flexion(lm), 0.0, atol=1e-6)
    u = lm[5] / np.linalg.norm(lm[5])
    side = np.array([u[1], -u[0], 0.0])
    lm[6], lm[7], lm[8] = lm[5] + 0.04 * u, lm[5] + 0.04 * u + 0.02 * side, lm[5] + 0.02 * side
    f = digit_flexion(lm)
    assert f[1] == pytest.approx(1.0, abs=0.02) and np.allclose(f[[0, 2, 3, 4]], 0.0, atol=1e-6)


def _held_command(pipe: FramePipeline, world: np.ndarray, image: np.ndarray, hand: str, frames: int = 30) -> np.ndarray:
    """The live loop's command once a posture has been held (smoothing and rate limits settled)."""
    for _ in range(frames):
        res = pipe.process(world, image, 1 / 30, handedness=hand)
    assert res.ok
    return res.command


def test_a_robot_digit_takes_the_label_its_person_digits_agree_on():
    """sr_fingers' second digit follows the four fingers: judged only where their labels agree."""
    directions = RobotFingerDirections(_spec_or_skip("sr_fingers"))
    labels = np.array([["S", "C", "C", "C", "C"], ["H", "S", "S", "H", "S"], ["-", "B", "B", "B", "B"]])
    assert directions.person_labels(labels).tolist() == [["S", "C"], ["H", "-"], ["-", "B"]]


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_robot_commands_what_the_person_shows(robot):
    """Done means of issue 19: each shipped robot's default command puts each digit straight / half / curled as
    the labels say in >= 95 % of (hand, digit) cases and >= 90 % of each kind of posture."""
    spec = _spec_or_skip(robot)
    lab, labels, z = _labels()
    directions = RobotFingerDirections(spec)
    flex = RobotDigitFlexion(directions)
    # a robot digit following several of the person's is judged where their labels agree
    robot_labels = directions.person_labels(labels)
    pipe = FramePipeline(spec, "default", gestures=False)
    closures = []
    for i in range(len(lab)):
        pipe.commander.mapping.reset()
        closures.append(flex.from_command(_held_command(pipe, z["world"][i].astype(float),
                                                        z["image"][i].astype(float), str(z["handedness"][i]))))
    ok = label_agrees(robot_labels, np.array(closures))
    judged = robot_labels != "-"
    assert ok[judged].mean() >= 0.95, f"{robot}: {ok[judged].mean():.3f}"
    for kind in lab["kind"].unique():
        m = (lab["kind"] == kind).to_numpy()[:, None] & judged
        if m.any():
            assert ok[m].mean() >= 0.90, f"{robot} {kind}: {ok[m].mean():.3f}"


def _recorded_sequence() -> dict[str, np.ndarray]:
    with np.load(DATA / "human_hand_video_200-349.npz") as z:
        return {k: z[k] for k in z.files}


def _public_chain(spec, seq: dict[str, np.ndarray], synergies: bool) -> np.ndarray:
    """The documented chain a user would write: depth-scaled world landmarks -> HandState -> sparse synergy
    reconstruction (Olikkal et al.) -> the robot's default mapping (NumPy reference) -> RobotCommander (the safety
    filter, hold then safe posture without a hand)."""
    rec = default_reconstructor()
    commander = RobotCommander(make_mapping("default", spec, jit=False))
    dts = np.r_[1 / 30, np.diff(seq["t"]) / 1000.0]
    code, out = None, []
    for k in range(len(dts)):
        hand = str(seq["handedness"][k])
        if not hand:
            out.append(commander.command(None, dts[k]))
            continue
        state = HandState.from_landmarks(scale_depth(seq["world"][k].astype(float)), handedness=hand)
        if synergies:
            code = rec.encode(posture_to_velocity_profile(state.paper_posture(), rec.n_samples_), warm_start=code)
            state = state.with_posture(velocity_profile_to_posture(rec.decode(code)))
        out.append(commander.command(state, dts[k]))
    return np.array(out)


@pytest.mark.parametrize("robot", ["mitra", "allegro", "leap_right"])
@pytest.mark.parametrize("jit", [True, False])
def test_the_live_loop_commands_what_the_public_mapping_commands(robot, jit):
    """Issue 19 item 1: on 150 recorded frames of the bundled video (open palm, pinches, a fist and back) the live
    loop's command (compiled or NumPy) equals the public chain's, frame by frame."""
    spec = _spec_or_skip(robot)
    seq = _recorded_sequence()
    dts = np.r_[1 / 30, np.diff(seq["t"]) / 1000.0]
    for synergies in (True, False):
        pipe = FramePipeline(spec, "default", gestures=False, synergies=synergies, jit=jit)
        live = []
        for k in range(len(dts)):
            hand = str(seq["handedness"][k])
            res = (pipe.process(seq["world"][k].astype(float), seq["image"][k].astype(float), dts[k],
                                handedness=hand) if hand else pipe.no_hand(dts[k]))
            live.append(res.command)
        public = _public_chain(spec, seq, synergies)
        assert np.abs(np.array(live) - public).max() < 1e-6, (robot, jit, synergies)


def test_the_depth_gain_is_what_opens_mitras_palm():
    """Frame 10 of the bundled video (palm flat to the camera) was commanded [0, 0.58, 0.52, 0.47, 0.26] rad;
    with the depth scaled the fingers are straight."""
    lab, _, z = _labels()
    i = int(np.where((lab["source"] == CALIBRATION) & (lab["frame"] == 10))[0][0])
    spec = load_robot("mitra")
    w, img = z["world"][i].astype(float), z["image"][i].astype(float)
    raw = _held_command(FramePipeline(spec, "default", gestures=False, depth_gain=1.0), w, img, "Right")
    fixed = _held_command(FramePipeline(spec, "default", gestures=False), w, img, "Right")
    assert raw[1:4].min() > 0.3                       # half-curled on MediaPipe's raw depth
    assert fixed[1:].max() < 0.2                      # straight
    with pytest.raises(Exception, match="depth_gain"):
        FramePipeline(spec, "default", depth_gain=0.0)


def test_the_meter_reports_closure_and_fingertips_beside_the_cosine():
    spec = load_robot("mitra")
    lab, labels, z = _labels()
    meter = MimicryMeter(RobotFingerDirections(spec))
    pipe = FramePipeline(spec, "default", gestures=False)
    for i in np.where(lab["kind"].isin(["open_palm", "fist"]))[0]:
        w = z["world"][i].astype(float)
        meter.add(w, str(z["handedness"][i]), _held_command(pipe, w, z["image"][i].astype(float),
                                                            str(z["handedness"][i]), frames=10))
    s = meter.summary()
    assert set(s) == {"command", "sim", "closure", "tips"}
    for digit in meter.directions.digits:
        assert s["closure"]["command"][digit]["agree"] >= 0.8
        assert s["closure"]["command"][digit]["error"] < 0.2
        assert 0.0 <= s["tips"]["command"][digit]["median"] < 1.0
    table = mimicry_table(s)
    assert "closure (no mapping optimises it)" in table and "fingertip position" in table
