"""Capture: model resolution, frame sources, real MediaPipe detection on real photos and video, offline use."""
from __future__ import annotations

import hashlib
import shutil
import subprocess
import sys
import textwrap
from itertools import islice
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
from conftest import ROOT, shared_path

import handsyn.capture.landmarker_models as model_mod
from handsyn.capture import (
    MODEL_ENV_VAR,
    MODEL_SHA256,
    HandLandmarkDetector,
    HandObservation,
    detect_landmarks,
    frame_count,
    installed_model_path,
    iter_frames,
    observations_to_table,
    read_image,
    resolve_model_path,
    source_fps,
    source_kind,
)
from handsyn.datasets import landmarks_array, read_landmark_table, world_landmarks_array, write_landmark_table
from handsyn.demo import media_path
from handsyn.errors import InputError, ModelNotFoundError, NoHandError

SINGLE_HAND_PHOTOS = ("pointing_up.jpg", "samples_hand_landmarker_test_image.jpg", "samples_hand_thumb_up.jpg",
                      "thumbs_down.jpg", "thumbs_up.jpg", "victory.jpg")
# handedness checked by eye on each photo (which arm the hand belongs to, where the thumb is): the Tasks API
# names the subject's own hand in these unmirrored pictures
EXPECTED_HANDEDNESS = {"pointing_up.jpg": "Left", "thumbs_up.jpg": "Right", "victory.jpg": "Right",
                       "samples_hand_thumb_up.jpg": "Left", "samples_hand_landmarker_test_image.jpg": "Right"}


@pytest.fixture(scope="module")
def photo_hands() -> dict[str, list[HandObservation]]:
    """Hands found in every photo of ../shared/data/hand_media (IMAGE mode, up to 2 hands)."""
    folder = shared_path("hand_media")
    out = {}
    with HandLandmarkDetector(num_hands=2, mode="image") as det:
        for f in sorted(folder.glob("*.jpg")):
            out[f.name] = det.detect(read_image(f), frame=0, source=f.name)
    return out


# -- model resolution ---------------------------------------------------------------------------------------

def test_model_resolves_to_verified_shipped_copy(monkeypatch):
    monkeypatch.delenv(MODEL_ENV_VAR, raising=False)
    p = resolve_model_path()
    assert p == installed_model_path() == ROOT / "src" / "handsyn" / "capture" / "models" / "hand_landmarker.task"
    # checked independently of file_sha256: hashlib over the whole file, and the size Google publishes
    assert hashlib.sha256(p.read_bytes()).hexdigest() == MODEL_SHA256 and p.stat().st_size == 7_819_105
    assert (p.parent / "LICENSE-Apache-2.0.txt").read_text().lstrip().startswith("Apache License")
    assert MODEL_SHA256 in (p.parent / "NOTICE.md").read_text()


def test_explicit_path_wins_over_env_var(monkeypatch, tmp_path):
    model = installed_model_path()
    copy = tmp_path / "mine" / "hand_landmarker.task"
    copy.parent.mkdir()
    shutil.copyfile(model, copy)
    monkeypatch.setenv(MODEL_ENV_VAR, str(tmp_path / "missing.task"))
    assert resolve_model_path(copy) == copy
    assert resolve_model_path(copy.parent) == copy  # a folder holding the model works too
    with pytest.raises(ModelNotFoundError, match=rf"{MODEL_ENV_VAR}.*does not exist"):
        resolve_model_path()  # a wrong env var is an error, not silently skipped
    monkeypatch.setenv(MODEL_ENV_VAR, str(copy))
    assert resolve_model_path() == copy


def test_bad_checksum_is_a_clear_error(tmp_path):
    bad = tmp_path / "hand_landmarker.task"
    data = bytearray(installed_model_path().read_bytes())
    data[1000] ^= 0xFF  # one flipped byte
    bad.write_bytes(bytes(data))
    with pytest.raises(ModelNotFoundError) as err:
        resolve_model_path(bad)
    msg = str(err.value)
    assert "failed its checksum" in msg and MODEL_SHA256 in msg and str(bad) in msg
    assert "reinstall handsyn" in msg
    assert resolve_model_path(bad, expected_sha256=None) == bad  # deliberate opt-out


def test_missing_everywhere_says_what_to_do(monkeypatch, tmp_path):
    monkeypatch.delenv(MODEL_ENV_VAR, raising=False)
    monkeypatch.setattr(model_mod, "SHIPPED_MODEL_PATH", tmp_path / "stripped" / "hand_landmarker.task")
    assert installed_model_path() is None
    with pytest.raises(ModelNotFoundError) as err:
        resolve_model_path()
    msg = str(err.value)
    assert "reinstall handsyn" in msg and MODEL_ENV_VAR in msg and "stripped" in msg
    with pytest.raises(ModelNotFoundError, match="does not exist"):
        HandLandmarkDetector(model_path=tmp_path / "nope.task")


# -- frame sources -------------------------------------------------------------------------------------------

def test_frames_from_image_folder_video(tmp_path):
    photo = media_path("thumbs_up.jpg")
    (f0,) = list(iter_frames(photo))
    assert f0.rgb.shape == (420, 420, 3) and f0.rgb.dtype == np.uint8 and np.isnan(f0.timestamp_ms)
    # RGB, not OpenCV's BGR
    assert np.array_equal(f0.rgb, cv2.cvtColor(cv2.imread(str(photo)), cv2.COLOR_BGR2RGB))

    folder = tmp_path / "imgs"
    folder.mkdir()
    for name in ("b.png", "a.jpg", "c.PNG"):
        cv2.imwrite(str(folder / name), np.full((8, 10, 3), 100, np.uint8))
    (folder / "notes.txt").write_text("not an image")
    frames = list(iter_frames(folder, fps=10))
    assert [Path(f.source).name for f in frames] == ["a.jpg", "b.png", "c.PNG"]
    assert [f.timestamp_ms for f in frames] == [0.0, 100.0, 200.0]
    assert frame_count(folder) == 3 and source_kind(folder) == "folder"

    video = media_path("human_hand_video.mp4")
    assert frame_count(video) == 621 and source_fps(video) == pytest.approx(30.0)
    first = list(islice(iter_frames(video), 5))
    assert [f.index for f in first] == [0, 1, 2, 3, 4]
    assert np.allclose(np.diff([f.timestamp_ms for f in first]), 1000 / 30)
    assert first[0].rgb.shape == (720, 1280, 3)
    assert source_kind("0") == "camera" and source_kind(1) == "camera"


def test_images_of_any_storage_become_rgb_uint8(tmp_path):
    grey = np.tile(np.arange(0, 250, 10, dtype=np.uint8), (6, 1))  # (6, 25)
    cv2.imwrite(str(tmp_path / "grey.png"), grey)
    cv2.imwrite(str(tmp_path / "deep.png"), grey.astype(np.uint16) * 257)  # 16-bit
    bgra = np.zeros((6, 25, 4), np.uint8)
    bgra[..., 0] = 255  # blue in OpenCV's BGRA order
    bgra[..., 3] = 128
    cv2.imwrite(str(tmp_path / "alpha.png"), bgra)
    for name in ("grey.png", "deep.png"):
        rgb = read_image(tmp_path / name)
        assert rgb.shape == (6, 25, 3) and rgb.dtype == np.uint8
        assert np.array_equal(rgb[..., 0], grey) and np.array_equal(rgb[..., 1], grey), name
    alpha = read_image(tmp_path / "alpha.png")
    assert alpha.shape == (6, 25, 3) and (alpha[..., 2] == 255).all() and (alpha[..., 0] == 0).all()


def test_observation_validates_and_is_read_only():
    lm = np.random.default_rng(0).random((21, 3))
    kw = dict(source="s", frame=0, timestamp_ms=0.0, hand=0, handedness="Left", handedness_score=0.9,
              landmarks=lm, world_landmarks=lm, image_width=640, image_height=480)
    obs = HandObservation(**kw)
    lm[0, 0] = 99.0
    assert obs.landmarks[0, 0] != 99.0  # a private copy
    with pytest.raises(ValueError):
        obs.landmarks[0, 0] = 1.0
    assert np.allclose(obs.pixel_landmarks[:, 0], obs.landmarks[:, 0] * 640)
    with pytest.raises(InputError, match="'Left' or 'Right'"):
        HandObservation(**{**kw, "handedness": "left"})
    with pytest.raises(InputError, match=r"shape \(21, 3\), got \(20, 3\)"):
        HandObservation(**{**kw, "landmarks": np.zeros((20, 3))})


def test_bad_sources_raise_input_errors(tmp_path):
    with pytest.raises(InputError, match="no such file or folder"):
        list(iter_frames(tmp_path / "missing.mp4"))
    fake = tmp_path / "clip.mp4"
    fake.write_text("this is text, not a video\n")
    with pytest.raises(InputError, match=r"clip\.mp4: cannot open as a video"):
        list(iter_frames(fake))
    broken = tmp_path / "broken.jpg"
    broken.write_bytes(b"\xff\xd8 definitely not a jpeg")
    with pytest.raises(InputError, match=r"broken\.jpg: cannot read image"):
        read_image(broken)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="folder has no image files"):
        list(iter_frames(empty))
    if not Path("/dev/video7").exists():
        with pytest.raises(InputError, match="camera 7: cannot open"):
            list(iter_frames("7"))


# -- detection on real media ---------------------------------------------------------------------------------

@pytest.mark.shared_data
def test_one_hand_in_each_single_hand_photo_two_in_woman_hands(photo_hands):
    for name in SINGLE_HAND_PHOTOS:
        assert len(photo_hands[name]) == 1, name
    two = photo_hands["woman_hands.jpg"]
    assert len(two) == 2 and sorted(h.handedness for h in two) == ["Left", "Right"]


@pytest.mark.shared_data
def test_handedness_is_the_subjects_hand(photo_hands):
    for name, expected in EXPECTED_HANDEDNESS.items():
        (hand,) = photo_hands[name]
        assert hand.handedness == expected, name
        assert hand.handedness_score > 0.6
    # woman_hands.jpg: her right arm crosses her forehead (upper hand), her left arm reaches out (lower hand)
    upper, lower = sorted(photo_hands["woman_hands.jpg"], key=lambda h: h.landmarks[0, 1])
    assert (upper.handedness, lower.handedness) == ("Right", "Left")


@pytest.mark.shared_data
def test_observation_fields(photo_hands):
    (h,) = photo_hands["victory.jpg"]
    assert (h.source, h.frame, h.hand, h.image_width, h.image_height) == ("victory.jpg", 0, 0, 418, 418)
    assert h.landmarks.shape == h.world_landmarks.shape == (21, 3)
    assert not h.landmarks.flags.writeable
    assert ((h.landmarks[:, :2] > 0) & (h.landmarks[:, :2] < 1)).all()
    assert abs(h.landmarks[0, 2]) < 1e-4 < np.abs(h.landmarks[1:, 2]).max()  # z is relative to the wrist
    # world landmarks in metres: wrist to the tip of the (straight) middle finger of a V sign is 8-25 cm
    span = np.linalg.norm(h.world_landmarks[12] - h.world_landmarks[0])
    assert 0.08 < span < 0.25
    assert np.abs(h.world_landmarks.mean(axis=0)).max() < 0.05  # origin near the hand's centre


@pytest.mark.slow
def test_hand_in_at_least_95_percent_of_video_frames():
    # bundled copy of ../shared/data/hand_media/human_hand_video.mp4 (same file, see data/media/LICENSES.md)
    table, summary = detect_landmarks(media_path("human_hand_video.mp4"), num_hands=1)
    assert summary.frames == 621 and summary.mode == "video"
    assert summary.frames_with_hand / summary.frames >= 0.95
    assert len(table) == summary.hands and (table["handedness"] == "Right").mean() > 0.95  # a right hand
    ts = table["timestamp_ms"].to_numpy()
    assert (np.diff(ts) > 0).all() and ts[-1] == pytest.approx(620 * 1000 / 30)


def test_detector_input_checks_and_video_timestamps():
    rgb = read_image(media_path("victory.jpg"))
    with HandLandmarkDetector(mode="video", num_hands=1) as det:
        with pytest.raises(InputError, match="uint8"):
            det.detect(rgb.astype(np.float32))
        with pytest.raises(InputError, match=r"shape \(H, W, 3\)"):
            det.detect(rgb[:, :, 0])
        # repeated and backwards timestamps must not kill a live stream
        for ts in (100.0, 100.0, 50.0, None):
            (hand,) = det.detect(rgb, timestamp_ms=ts)
            assert hand.handedness == "Right"
    assert det.closed
    with pytest.raises(InputError, match="closed"):
        det.detect(rgb)
    with pytest.raises(InputError, match="mode must be one of"):
        HandLandmarkDetector(mode="live")
    with pytest.raises(InputError, match="num_hands"):
        HandLandmarkDetector(num_hands=0)


def test_photo_without_hand(tmp_path):
    blank = tmp_path / "wall.png"
    cv2.imwrite(str(blank), np.full((240, 320, 3), 180, np.uint8))
    table, summary = detect_landmarks(blank)
    assert len(table) == 0 and summary.frames == 1 and summary.frames_with_hand == 0
    assert "x20" in table.columns and "wz20" in table.columns
    with pytest.raises(NoHandError, match=f"no hand found in {blank}"):
        detect_landmarks(blank, require_hand=True)


@pytest.mark.shared_data
def test_table_round_trip(photo_hands, tmp_path):
    obs = [h for name in sorted(photo_hands) for h in photo_hands[name]]
    table = observations_to_table(obs)
    assert list(table.columns[:8]) == ["source", "frame", "timestamp_ms", "hand", "handedness",
                                       "handedness_score", "image_width", "image_height"]
    for suffix in (".csv", ".parquet"):
        back = read_landmark_table(write_landmark_table(table, tmp_path / f"t{suffix}"))
        pd.testing.assert_frame_equal(back, table, check_dtype=False)
        assert np.array_equal(landmarks_array(back), np.stack([o.landmarks for o in obs]))
        assert np.array_equal(world_landmarks_array(back), np.stack([o.world_landmarks for o in obs]))


@pytest.mark.shared_data
def test_fixture_matches_fresh_detection(photo_hands):
    fixture = pd.read_csv(ROOT / "tests" / "fixtures" / "hand_media_landmarks.csv")
    fresh = observations_to_table([h for name in sorted(photo_hands) for h in photo_hands[name]])
    assert list(fixture["source"]) == [f"hand_media/{s}" for s in fresh["source"]]
    assert list(fixture["handedness"]) == list(fresh["handedness"])
    assert np.allclose(landmarks_array(fixture), landmarks_array(fresh), atol=2e-3)
    assert np.allclose(world_landmarks_array(fixture), world_landmarks_array(fresh), atol=2e-3)


# -- offline -------------------------------------------------------------------------------------------------

def _unshare_available() -> str | None:
    exe = shutil.which("unshare")
    if exe is None:
        return "unshare is not installed"
    r = subprocess.run([exe, "-n", "true"], capture_output=True, text=True)
    if r.returncode != 0:
        return f"unshare -n is not permitted here ({r.stderr.strip() or r.returncode})"
    return None


def test_detection_with_network_switched_off():
    why = _unshare_available()
    if why:
        pytest.skip(why)
    script = textwrap.dedent(f"""
        import socket
        s = socket.socket()
        s.settimeout(2)
        try:
            s.connect(("1.1.1.1", 443))
            raise SystemExit("network is still reachable")
        except OSError:
            pass
        from handsyn.capture import detect_landmarks
        table, summary = detect_landmarks({str(media_path("victory.jpg"))!r})
        print("hands", len(table), table["handedness"].iloc[0])
    """)
    r = subprocess.run(["unshare", "-n", sys.executable, "-c", script], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "hands 1 Right"
