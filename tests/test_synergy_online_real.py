"""Paper 000 joined up: the live loop leaves the recognised gesture out of the synergies (the online model), a
library learned from real recordings is scored on held-out ones, and `synergies play` puts a gesture on a robot."""
from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ROOT, shared_path

from handsyn.cli.main import main
from handsyn.datasets import read_landmark_table, world_landmarks_array
from handsyn.hand.depth import scale_depth
from handsyn.hand.state import PAPER_ANGLE_INDEX
from handsyn.synergies import PostureCoder, default_reconstructor, load_gesture_table
from handsyn.synergies.online import RECOGNISED_TO_TABLE, LeaveOneOutCoders
from handsyn.synergies.real_movements import compare_libraries, recording_profiles, resample_angles

FIXTURE = ROOT / "tests" / "fixtures" / "hand_media_landmarks.csv"
VIDEO_LANDMARKS = ROOT / "tests" / "fixtures" / "human_hand_video_landmarks.npz"


def test_online_coder_leaves_the_recognised_gesture_out():
    coders = LeaveOneOutCoders(["closed_fist", "victory"], jit=False)
    table = load_gesture_table()
    assert set(RECOGNISED_TO_TABLE.values()) <= set(table)
    fist = table["S"].end_posture_deg
    full = coders.coder(None)
    loo = coders.coder("closed_fist")
    assert loo is coders.coder("S") and loo is not full and coders.coder("i_love_you") is full
    # the reconstructor of all 28 has seen S, the online one has not: its reconstruction of S is worse
    ref = PostureCoder(default_reconstructor(exclude="S"), jit=False)
    np.testing.assert_allclose(loo.reference(fist)[0], ref.reference(fist)[0], atol=1e-9)
    err_full = np.abs(full.reference(fist)[0] - fist).mean()
    err_loo = np.abs(loo.reference(fist)[0] - fist).mean()
    assert err_loo > err_full + 0.1


def test_pipeline_codes_each_frame_without_its_gesture():
    """The live pipeline's synergy stage for a frame recognised as G equals the coder of the 27 other gestures."""
    from handsyn.runtime import FramePipeline
    df = read_landmark_table(FIXTURE)
    image = df[[c for c in df.columns if c[:1] in "xyz" and c[1:].isdigit()]].to_numpy(float).reshape(-1, 21, 3)
    pipe = FramePipeline("mitra", "joint", gestures="common", synergies=True, jit=False)
    seen = set()
    for w, im, h in zip(world_landmarks_array(df), image, df["handedness"]):
        pipe._code = None                          # compare each frame from a cold start
        res = pipe.process(w, im, 1.0, h)
        assert res.ok
        g = pipe._coders.table_gesture(res.gesture)
        coder = PostureCoder(default_reconstructor(exclude=g), jit=False) if g else pipe._coders.full
        angles = pipe.hand_angles.angles(scale_depth(w, pipe.depth_gain))[1]
        np.testing.assert_allclose(res.posture_deg, coder.reference(angles[PAPER_ANGLE_INDEX])[0], atol=1e-6)
        seen.add(g)
    assert len(seen - {None}) >= 1, seen


def test_resample_splits_nothing_and_keeps_rate():
    t = np.array([0.0, 0.1, 0.1, 0.2, 0.3])
    a = np.arange(5.0)[:, None] * np.ones((1, 2))
    r = resample_angles(a, t, fps=20.0)
    assert r.shape == (6, 2)
    np.testing.assert_allclose(r[:, 0], [0, 0.5, 1, 2, 3, 3.5])   # the repeated stamp keeps its first sample


def test_real_library_beats_the_synthetic_one_on_held_out_glove_subjects():
    """Learned from other subjects' real grasps, the library rebuilds a held-out subject's movements better than
    the 28 synthetic gestures do (real CyberGlove data; whole subjects held out)."""
    shared_path("cyberglove_grasps", "reach_to_grasp_raw.npz")
    from handsyn.cli.synergies_real import _glove_recordings
    recs = _glove_recordings(shared_path("cyberglove_grasps"))
    P = {k: np.concatenate([recording_profiles(a) for a in v[:12]]) for k, v in list(recs.items())[:3]}
    res = compare_libraries(P)
    for name, r in res.items():
        assert r["learned"] > r["synthetic"] + 0.1, (name, r)
        assert 0.3 < r["learned"] < 0.8


@pytest.mark.slow
def test_real_movements_cli_on_a_video_by_the_detector(tmp_path, capsys):
    """Two camera recordings: the fixture of MediaPipe landmarks and the shared gesture video through the real
    detector; each is scored by the library of the other."""
    video = shared_path("hand_media", "samples_gesture_test_video.mp4")
    out = tmp_path / "real.hsyn"
    assert main(["synergies", "real-movements", "--landmarks", str(VIDEO_LANDMARKS), str(video), "-o", str(out)]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    rec = res["recordings"]
    assert set(rec) == {"human_hand_video_landmarks", "samples_gesture_test_video"}
    assert rec["human_hand_video_landmarks"]["n_windows"] >= 25
    assert all(0.0 < r["learned"] < 1.0 and 0.0 < r["synthetic"] < 1.0 for r in rec.values())
    from handsyn.synergies import GestureLibrary
    assert GestureLibrary.load(out).reconstructor.n_synergies_ == 6


def test_play_ends_in_the_gesture_posture(tmp_path, capsys):
    lib = tmp_path / "synth.hsyn"
    assert main(["synergies", "fit", "-o", str(lib)]) == 0
    capsys.readouterr()
    assert main(["synergies", "play", str(lib), "--gesture", "A", "--robot", "mitra"]) == 0
    line = capsys.readouterr().out
    end = {kv.split("=")[0]: float(kv.split("=")[1]) for kv in line.split("end posture (deg) ")[1].split(", ")}
    want = load_gesture_table()["A"].end_posture_deg
    assert end["index_mcp"] == pytest.approx(want[2], abs=12) and end["index_pip"] == pytest.approx(want[3], abs=12)
    assert end["thumb_mcp"] < 20                      # A keeps the thumb straight
    assert main(["synergies", "play", str(lib), "--synergy", "9", "--robot", "mitra"]) == 2


@pytest.mark.slow
def test_play_renders_a_video(tmp_path, capsys):
    pytest.importorskip("mujoco")
    pytest.importorskip("imageio_ffmpeg")
    lib = tmp_path / "synth.hsyn"
    assert main(["synergies", "fit", "-o", str(lib)]) == 0
    out = tmp_path / "s1.mp4"
    assert main(["synergies", "play", str(lib), "--synergy", "1", "--robot", "mitra", "--render", str(out),
                 "--seconds", "0.5"]) == 0
    assert out.stat().st_size > 10_000


def test_time_blocks_are_consecutive_and_cover_each_recording():
    from handsyn.synergies.real_movements import time_blocks
    P = {"a": np.arange(7)[:, None, None] * np.ones((1, 11, 4)), "b": np.ones((2, 11, 4))}
    B = time_blocks(P, 3)
    assert list(B) == ["a [1/3]", "a [2/3]", "a [3/3]", "b [1/3]", "b [2/3]", "b [3/3]"]
    assert [B[f"a [{i}/3]"][:, 0, 0].tolist() for i in (1, 2, 3)] == [[0, 1, 2], [3, 4], [5, 6]]
    assert B["b [3/3]"].shape[0] == 0            # an empty block is skipped by compare_libraries


@pytest.mark.slow
def test_play_all_gestures_is_the_fig8_grid(tmp_path, capsys):
    """Every table gesture coded by synergies fitted without it, on Mitra: close to the table on average."""
    pytest.importorskip("mujoco")
    out = tmp_path / "grid.png"
    assert main(["synergies", "play", "synthetic", "--leave-out", "--gesture", "all", "--robot", "mitra",
                 "--snapshot", str(out)]) == 0
    line = capsys.readouterr().out
    assert float(line.split("mean |error| ")[1].split(" deg")[0]) < 8.0
    import cv2
    img = cv2.imread(str(out))
    assert img.shape == (4 * 240, 7 * 240, 3)


def test_play_refuses_leave_out_on_a_stored_library(tmp_path, capsys):
    lib = tmp_path / "synth.hsyn"
    assert main(["synergies", "fit", "-o", str(lib)]) == 0
    assert main(["synergies", "play", str(lib), "--leave-out", "--gesture", "A"]) == 2
    assert main(["synergies", "play", "synthetic", "--gesture", "all"]) == 2     # the grid needs --snapshot
