"""``handsyn demo``: bundled real media in, annotated pictures, video and a summary out."""
from __future__ import annotations

import json

import imageio_ffmpeg
import numpy as np
import pytest

from handsyn.capture import read_image
from handsyn.cli.main import main
from handsyn.datasets import landmarks_array, read_landmark_table
from handsyn.demo import DEMO_PHOTOS, media_path, run_demo
from handsyn.errors import InputError
from handsyn.hand import CLOSED, OPEN


def test_bundled_media_and_licences_are_installed():
    for name in (*DEMO_PHOTOS, "human_hand_video.mp4", "LICENSES.md"):
        assert media_path(name).stat().st_size > 0
    notice = media_path("LICENSES.md").read_text()
    assert "Copyright (c) 2023 Yuzhe Qin" in notice and "Apache License, Version 2.0" in notice
    with pytest.raises(InputError, match="reinstall handsyn"):
        media_path("nope.jpg")


def test_run_demo_writes_annotated_outputs_with_side_panel(tmp_path):
    seen = []

    def panel(frame, hands):
        seen.append((frame.index, len(hands)))
        return np.full((frame.rgb.shape[0], 200, 3), 40, np.uint8)

    res = run_demo(tmp_path / "out", max_video_frames=12, side_panel=panel)
    by_name = {im["name"]: im for im in res["images"]}
    assert set(by_name) == set(DEMO_PHOTOS)
    for name, im in by_name.items():
        assert im["hands"] == 1, name
        annotated = read_image(im["output"])
        original = read_image(media_path(name))
        assert annotated.shape == original.shape
        assert np.abs(annotated.astype(int) - original).mean() > 1  # something was drawn
    assert by_name["victory.jpg"]["handedness"] == ["Right"]
    assert by_name["pointing_up.jpg"]["handedness"] == ["Left"]
    # what each photo shows (by eye): a thumbs-up (thumb out, fingers curled), the victory sign (ASL V: index and
    # middle up), a raised index (ASL 1)
    assert by_name["thumbs_up.jpg"]["finger_states"] == [[OPEN, CLOSED, CLOSED, CLOSED, CLOSED]]
    assert by_name["victory.jpg"]["finger_states"][0][1:] == [OPEN, OPEN, CLOSED, CLOSED]
    assert by_name["victory.jpg"]["gestures"] == ["victory"]  # the shipped common model names them
    assert by_name["thumbs_up.jpg"]["gestures"] == ["thumb_up"]
    assert by_name["pointing_up.jpg"]["finger_states"][0][1:] == [OPEN, CLOSED, CLOSED, CLOSED]
    assert by_name["pointing_up.jpg"]["gestures"] == ["pointing_up"]

    v = res["video"]
    assert v["frames"] == 12 and v["frames_with_hand"] == 12 and seen == [(i, 1) for i in range(12)]
    reader = imageio_ffmpeg.read_frames(v["output"])
    meta = next(reader)
    assert meta["codec"] == "h264" and meta["size"] == (1280 + 200, 720) and sum(1 for _ in reader) == 12

    # frames 0-9 of the video show an open hand, five fingers spread (looked at frame by frame); the thumb
    # starts to fold in frames 10-11
    assert sum(v["gestures"].values()) == 12 and v["gestures"].get("open_palm", 0) >= 10
    table = read_landmark_table(v["landmarks"])
    assert len(table) == 12 and table["frame"].tolist() == list(range(12))
    assert landmarks_array(table).shape == (12, 21, 3)
    assert json.loads((tmp_path / "out" / "demo_summary.json").read_text())["video"]["frames"] == 12


def test_demo_cli_prints_summary_table(capsys, tmp_path):
    rc = main(["demo", "-o", str(tmp_path), "--max-frames", "3", "--no-progress"])
    out = capsys.readouterr().out
    assert rc == 0
    for name in (*DEMO_PHOTOS, "human_hand_video.mp4", "3/3 frames"):
        assert name in out
    assert (tmp_path / "victory_annotated.jpg").is_file()
    assert (tmp_path / "human_hand_video_annotated.mp4").is_file()
    # the robot hand mimics the video in MuJoCo, side by side with the person
    assert "robot: mitra (direction mapping) mimicked 3/3 frames" in out   # the robot's default mapping
    assert (tmp_path / "robot_side_by_side.mp4").stat().st_size > 1000
    assert (tmp_path / "robot_side_by_side.png").read_bytes()[:4] == b"\x89PNG"


def test_demo_rejects_a_file_as_outdir(capsys, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["demo", "-o", str(f)]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err


def test_demo_rules_asl_names_letters(tmp_path):
    res = run_demo(tmp_path / "out", max_video_frames=2, rules="asl")
    by_name = {im["name"]: im for im in res["images"]}
    # the paper's rules: the victory sign is ASL V, a raised index ASL 1
    assert by_name["victory.jpg"]["gestures"] == ["V"] and by_name["pointing_up.jpg"]["gestures"] == ["1"]
    assert res["recognizer"] == "asl-rules"
    with pytest.raises(InputError, match="unknown rule set"):
        run_demo(tmp_path / "out2", max_video_frames=1, rules="bsl")
