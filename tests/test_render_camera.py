"""Renders a person can read (issue 19 item 5): every hand lit on a light backdrop, shown by the palm camera as the
person's camera shows the person's hand (palm or back to the viewer, fingers where the video has them), steady
under landmark noise. Real MuJoCo renders (MUJOCO_GL=egl) of the shipped robots; the menagerie hands skip without
their models. Landmarks: the bundled video's recorded MediaPipe landmarks (tests/fixtures)."""
from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from conftest import shared_path
from handsyn.robots import load_robot
from handsyn.robots.spec import MODELS_ENV
from handsyn.sim import PalmCamera, RobotSim, person_palm_axes
from handsyn.sim.camera import PALM_TO_VIEWER

ROBOTS = ("mitra", "sr_fingers", "allegro", "shadow", "leap_right")
MENAGERIE = {"allegro", "shadow", "leap_right"}
HANDS = ("mitra", "allegro", "shadow", "leap_right")          # a thumb and a side knuckle: chirality shows
FIXTURE = Path(__file__).parent / "fixtures" / "human_hand_video_landmarks.npz"
ROOT_VIDEO = Path(__file__).resolve().parents[1] / "src" / "handsyn" / "data" / "media" / "human_hand_video.mp4"
OPEN_PALM = 10          # frame of the bundled video: right hand, palm to the camera, fingers up and a little left


@pytest.fixture(scope="module")
def video() -> tuple[np.ndarray, np.ndarray]:
    """The bundled video's image landmarks in camera-aligned pixels (621, 21, 3) and the handedness labels."""
    d = np.load(FIXTURE)
    w, h = d["image_size"]
    return d["image"].astype(float) * np.array([w, h, w], dtype=float), d["handedness"]


def _sim(name: str, monkeypatch) -> RobotSim:
    if name in MENAGERIE:
        monkeypatch.setenv(MODELS_ENV, str(shared_path("robot_hands")))
    return RobotSim(load_robot(name))


def _point(sim: RobotSim, raw: dict) -> np.ndarray:
    b = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, raw["body"])
    off = np.asarray(raw.get("offset", (0.0, 0.0, 0.0)), dtype=float)
    return sim.data.xpos[b] + sim.data.xmat[b].reshape(3, 3) @ off


def _in_camera(sim: RobotSim, world_vec: np.ndarray) -> np.ndarray:
    """A world vector in the render camera's axes (x right, y down, z forward)."""
    return sim.camera.camera_axes(sim.data).T @ world_vec


def _chirality(sim: RobotSim) -> float:
    """Image x of the thumb base minus the side knuckle, m: > 0 shows a right hand's palm (fingers up)."""
    m = sim.spec.mimicry
    thumb = _point(sim, m["fingers"]["thumb"]["base"])
    side = _point(sim, m["palm"]["side"])
    return float(_in_camera(sim, thumb - side)[0])


def _image_angle(v: np.ndarray) -> float:
    """Angle of a camera-axes vector in the image, deg: 0 = straight up, positive = towards the right."""
    return float(np.degrees(np.arctan2(v[0], -v[1])))


def _rotation_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(a.T @ b) - 1) / 2, -1.0, 1.0))))


@pytest.mark.parametrize("name", ROBOTS)
def test_a_render_is_lit_and_the_robot_stands_out_on_the_backdrop(name, monkeypatch):
    with _sim(name, monkeypatch) as sim:
        img = sim.render(240, 240).astype(float)
    lum = img @ np.array([0.299, 0.587, 0.114])
    backdrop = img[1, 1]
    robot = np.abs(img - backdrop).max(axis=2) > 30
    rows = np.flatnonzero(robot.any(axis=1))
    # before: dark grey on black (allegro mean luminance 8.6, leap 9.9, shadow 11.7 of 255)
    assert lum.mean() > 120
    assert float(backdrop @ [0.299, 0.587, 0.114]) > 180
    assert 0.04 < robot.mean() < 0.5
    # lit links, not silhouettes; and the same framing for every hand: it spans most of the picture's height
    assert np.median(lum[robot]) > 60
    assert abs(np.median(lum[robot]) - lum[1, 1]) > 30
    assert 0.5 < (rows[-1] - rows[0] + 1) / img.shape[0] <= 1.0


@pytest.mark.parametrize("name", ROBOTS)
def test_without_a_hand_the_palm_faces_the_viewer_fingers_up(name, monkeypatch):
    with _sim(name, monkeypatch) as sim:
        sim.render(64, 64)
        _, R = sim.camera.robot_palm(sim.data)
        normal, fingers = _in_camera(sim, R[:, 2]), _in_camera(sim, R[:, 1])
        assert normal[2] < -0.99 and fingers[1] < -0.99
        if name in HANDS:
            assert _chirality(sim) > 0.01
        else:   # the worn fingers: their palm side (where flexion turns) is the mount's -y (sr_fingers.yaml)
            b = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "mount")
            assert _in_camera(sim, -sim.data.xmat[b].reshape(3, 3)[:, 1])[2] < -0.9


@pytest.mark.parametrize("name", ROBOTS)
def test_an_open_palm_frame_shows_the_palm_with_the_fingers_as_in_the_video(name, monkeypatch, video):
    px, hand = video
    lm = px[OPEN_PALM]
    with _sim(name, monkeypatch) as sim:
        sim.render(64, 64, hand=lm, handedness=str(hand[OPEN_PALM]), dt=5.0)
        _, R = sim.camera.robot_palm(sim.data)
        assert _in_camera(sim, R[:, 2])[2] < -0.9          # the palm normal points at the camera
        person = _image_angle(lm[9] - lm[0])                # wrist -> middle knuckle in the video: about -25 deg
        assert -35 < person < -15
        assert abs(_image_angle(_in_camera(sim, R[:, 1])) - person) < 3
        if name in HANDS:
            assert _chirality(sim) > 0.01
            tips = np.mean([_point(sim, f["tip"]) for f in sim.spec.mimicry["fingers"].values()], axis=0)
            wrist = _point(sim, sim.spec.mimicry["palm"]["wrist"])
            assert _in_camera(sim, tips - wrist)[1] < 0     # the fingertips above the wrist in the picture


@pytest.mark.parametrize("name", ROBOTS)
def test_the_hand_turned_round_shows_the_back(name, monkeypatch, video):
    px, _ = video
    back = px[OPEN_PALM] * np.array([-1.0, 1.0, -1.0])      # the same hand turned 180 deg about the image vertical
    with _sim(name, monkeypatch) as sim:
        sim.render(64, 64, hand=back, handedness="Right", dt=5.0)
        _, R = sim.camera.robot_palm(sim.data)
        assert _in_camera(sim, R[:, 2])[2] > 0.9            # the palm faces away: the back is seen
        if name in HANDS:
            assert _chirality(sim) < -0.01


def test_a_left_hand_is_shown_by_the_right_robot_as_its_mirror_image(monkeypatch, video):
    """A right hand cannot show its palm with the thumb on the left, fingers up: the robot shows the palm, as the
    person does, in the mirror image of the video (thumb on the right, the fingers' tilt mirrored)."""
    px, _ = video
    left = px[OPEN_PALM] * np.array([-1.0, 1.0, 1.0])       # the mirror image: a left hand, palm to the camera
    with _sim("mitra", monkeypatch) as sim:
        sim.render(64, 64, hand=left, handedness="Left", dt=5.0)
        _, R = sim.camera.robot_palm(sim.data)
        assert _in_camera(sim, R[:, 2])[2] < -0.9           # its palm, as the person's
        assert _chirality(sim) > 0.01
        person = _image_angle(left[9] - left[0])
        assert person > 15
        assert abs(_image_angle(_in_camera(sim, R[:, 1])) + person) < 3


def test_the_camera_is_steady_under_noisy_landmarks(video):
    """3 px of noise on every landmark (the hand about 300 px across) turns the raw palm axes by about 4 deg from
    frame to frame; the camera moves well under 1 deg per frame and stays within 3 deg of the noise-free view."""
    px, _ = video
    spec = load_robot("mitra")
    with RobotSim(spec) as sim:
        cam: PalmCamera = sim.camera
        base = px[OPEN_PALM]
        truth = person_palm_axes(base, "Right", "right")
        rng = np.random.default_rng(19)
        noisy = base + rng.normal(0.0, 3.0, (150, 21, 3))
        raw = [person_palm_axes(lm, "Right", "right") for lm in noisy]
        seen = [cam.update(lm, "Right", 1 / 30).copy() for lm in noisy][60:]   # after 2 s
        raw_steps = [_rotation_deg(a, b) for a, b in zip(raw[1:], raw[:-1])]
        steps = [_rotation_deg(a, b) for a, b in zip(seen[1:], seen[:-1])]
        assert np.median(raw_steps) > 2.0
        assert np.median(steps) < np.median(raw_steps) / 4 and max(steps) < 3.0
        assert max(_rotation_deg(s, truth) for s in seen) < 3.0


def test_on_the_video_the_camera_moves_less_than_the_raw_palm(video):
    px, hand = video
    with RobotSim("mitra") as sim:
        cam: PalmCamera = sim.camera
        raw = [person_palm_axes(lm, str(h), "right") for lm, h in zip(px, hand)]
        seen = [cam.update(lm, str(h), 1 / 30).copy() for lm, h in zip(px, hand)]
    raw_steps = np.array([_rotation_deg(a, b) for a, b in zip(raw[1:], raw[:-1])])
    steps = np.array([_rotation_deg(a, b) for a, b in zip(seen[1:], seen[:-1])])
    # measured: raw p95 6.2 deg, max 28.5; camera p95 3.6, max 10.0
    assert np.percentile(steps, 95) < 0.7 * np.percentile(raw_steps, 95)
    assert steps.max() < 0.5 * raw_steps.max()


def test_a_lost_hand_holds_the_view_then_turns_back_to_the_default(video):
    px, _ = video
    with RobotSim("mitra") as sim:
        cam: PalmCamera = sim.camera
        for _ in range(30):
            cam.update(px[OPEN_PALM], "Right", 1 / 30)
        held = cam.axes.copy()
        assert _rotation_deg(held, PALM_TO_VIEWER) > 15
        for _ in range(int(cam.hold * 30) - 1):                 # within the hold: unchanged
            sim.render(32, 32, hand=None, dt=1 / 30)
        assert _rotation_deg(cam.axes, held) < 1e-6
        for _ in range(60):                                     # then back to palm to the viewer, fingers up
            sim.render(32, 32, hand=None, dt=1 / 30)
        assert _rotation_deg(cam.axes, PALM_TO_VIEWER) < 1.0
        nan = np.full((21, 3), np.nan)                          # a degenerate hand counts as none
        assert person_palm_axes(nan) is None


def test_a_robot_with_a_view_keeps_its_fixed_camera():
    with RobotSim("assembly_arm") as sim:
        assert isinstance(sim.camera, mujoco.MjvCamera)
        img = sim.render(64, 48, hand=np.zeros((21, 3)), dt=1 / 30)   # the hand is not used
        assert img.shape == (48, 64, 3)


def test_the_run_loop_turns_the_camera_to_the_persons_hand(tmp_path, video):
    """``handsyn run --render``'s outputs (LoopOutputs.show) pass each frame's hand: after 20 frames of the bundled
    video the camera shows the person's palm axes (lagging less than 5 deg), not the default view."""
    from handsyn.capture import HandObservation, iter_frames
    from handsyn.runtime.latency import StageTimer
    from handsyn.runtime.loop import LoopConfig, LoopOutputs
    from handsyn.runtime.pipeline import FrameResult

    px, hand = video
    d = np.load(FIXTURE)
    spec = load_robot("mitra")
    cfg = LoopConfig(source=str(ROOT_VIDEO), robot="mitra", render=tmp_path / "out.mp4", render_height=96)
    out = LoopOutputs(cfg, spec).open()
    try:
        for frame in iter_frames(str(ROOT_VIDEO)):
            if frame.index >= 20:
                break
            i = frame.index
            obs = HandObservation(source=str(ROOT_VIDEO), frame=i, timestamp_ms=frame.timestamp_ms, hand=0,
                                  handedness=str(hand[i]), handedness_score=1.0, landmarks=d["image"][i],
                                  world_landmarks=d["world"][i], image_width=int(d["image_size"][0]),
                                  image_height=int(d["image_size"][1]))
            out.show(frame, [obs], FrameResult(spec.safe, None, None, True), 1 / 30, i, StageTimer())
        axes = out.sim.camera.axes
        assert _rotation_deg(axes, person_palm_axes(px[19], "Right", "right")) < 5
        assert _rotation_deg(axes, PALM_TO_VIEWER) > 15
        out.finish()
    finally:
        out.close()
    assert (tmp_path / "out.mp4").stat().st_size > 0
