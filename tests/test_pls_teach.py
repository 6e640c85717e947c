"""A person teaches the robot's postures (``handsyn pls teach``, :mod:`handsyn.pls.teaching`): the shipped taught
session on the real landmarks of the bundled video gives the pairs its script sets, refuses a moving hand, and
``pls fit`` learns a law from the pairs; every command's errors name the problem; a scripted error writes nothing."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from handsyn.capture import HandObservation, observations_to_table
from handsyn.cli.main import main
from handsyn.datasets import write_landmark_table
from handsyn.errors import InputError
from handsyn.hand import HUMAN_ANGLES, HandState
from handsyn.pls import HandSample, TeachingSession
from handsyn.robots import load_robot

ROOT = Path(__file__).resolve().parents[1]
FIX = Path(__file__).parent / "fixtures" / "human_hand_video_landmarks.npz"
SCRIPT = ROOT / "docs" / "results" / "pls_teach" / "sr_fingers_human_hand_video.teach"
FPS = 30.0


def video_table(path: Path, frames: slice = slice(None)) -> Path:
    """The landmark table of the bundled video's recorded MediaPipe landmarks (frame i at i / 30 s)."""
    d = np.load(FIX)
    obs = [HandObservation("human_hand_video.mp4", i, i * 1000.0 / FPS, 0, str(d["handedness"][i]), 1.0,
                           d["image"][i].astype(float), d["world"][i].astype(float), 1280, 720)
           for i in range(len(d["world"]))[frames]]
    write_landmark_table(observations_to_table(obs), path)
    return path


def samples(frames: range) -> list[HandSample]:
    d = np.load(FIX)
    out = []
    for i in frames:
        st = HandState.from_landmarks(d["world"][i].astype(float), handedness=str(d["handedness"][i]))
        out.append(HandSample(i / FPS, st.angles_deg, st))
    return out


def test_the_shipped_session_gives_the_pairs_its_script_sets_and_pls_fit_learns_them(tmp_path):
    table = video_table(tmp_path / "video.csv")
    h, r = tmp_path / "h.csv", tmp_path / "r.csv"
    assert main(["pls", "teach", "--landmarks", str(table), "--robot", "sr_fingers", "--teacher", "test",
                 "--script", str(SCRIPT), "--human-out", str(h), "--robot-out", str(r)]) == 0
    H, R = pd.read_csv(h), pd.read_csv(r)
    assert len(H) == len(R) == 14
    assert list(H.columns[:3]) == ["source", "timestamp_ms", "teacher"] and set(H["teacher"]) == {"test"}
    assert list(H.columns[3:]) == list(HUMAN_ANGLES) and list(R.columns) == list(load_robot("sr_fingers").joints)
    np.testing.assert_allclose(R.iloc[:7].to_numpy(), 0.0)            # seven open hands: both fingers straight
    np.testing.assert_allclose(R.iloc[-1].to_numpy(), np.radians([30, 70, 50, 0, 75, 85]))   # the fist
    # the human side is the mean of the steady window ending at the moment the script names (1.45 s: frame 43)
    st = [HandState.from_landmarks(w.astype(float)).angles_deg for w in np.load(FIX)["world"][35:44]]
    np.testing.assert_allclose(H.iloc[0][list(HUMAN_ANGLES)].to_numpy(dtype=float), np.mean(st, 0), atol=1e-6)
    fist, open_ = H.iloc[-1], H.iloc[0]
    assert all(fist[f"{d}_pip"] > open_[f"{d}_pip"] + 20 for d in ("index", "middle", "ring", "pinky"))
    law = tmp_path / "law.hsl"
    assert main(["pls", "fit", "--human", str(h), "--robot", str(r), "--split-col", "timestamp_ms", "-k", "2",
                 "-o", str(law)]) == 0
    assert law.is_file()


def test_a_moving_hand_is_refused_and_a_scripted_error_writes_nothing(tmp_path, capsys):
    table = video_table(tmp_path / "video.csv")
    script = tmp_path / "s.teach"
    script.write_text("at 1.45\ncapture\nat 20.67\ncapture\n")      # the last fist is still closing
    h, r = tmp_path / "h.csv", tmp_path / "r.csv"
    assert main(["pls", "teach", "--landmarks", str(table), "--robot", "sr_fingers", "--teacher", "t",
                 "--script", str(script), "--human-out", str(h), "--robot-out", str(r)]) == 2
    err = capsys.readouterr().err
    assert f"{script}, line 4: teaching: the hand is moving (a joint varies by" in err
    assert not h.exists() and not r.exists()


def test_every_command_and_its_errors():
    spec = load_robot("sr_fingers")
    s = TeachingSession(spec)
    s.load_recording(samples(range(30, 60)))
    assert s.execute("set rt_j2 40 rf_j3 200").endswith("rf_j3 clamped to 100.0 deg (limits -100.0..100.0)")
    assert math.isclose(s.q[spec.index("rt_j2")], math.radians(40)) and s.q[spec.index("rf_j3")] == spec.upper[5]
    s.execute("nudge rt_j2 -5")
    assert math.isclose(s.q[spec.index("rt_j2")], math.radians(35))
    s.execute("pose safe")
    np.testing.assert_array_equal(s.q, spec.safe)
    assert s.execute("at 1.45").startswith("at 1.45 s: 9 frame(s)")
    assert s.execute("capture").startswith("pair 1: hand at 1.43 s (9 frames")
    assert "1 pair(s)" in s.execute("show")
    assert s.execute("  # a comment") == ""
    s.execute("undo")
    for line, msg in (("fly", "unknown command 'fly'"), ("set nope 3", "robot 'sr_fingers' has no joint 'nope'"),
                      ("set rt_j1", "'set' takes JOINT DEG pairs"), ("set rt_j1 x", "'set rt_j1' needs a number"),
                      ("set rt_j1 nan", "needs a finite number"), ("pose up", "'pose' takes one of neutral"),
                      ("at 99", "outside the recording's hands (1.00 to 1.97 s)"), ("undo", "no pair to undo"),
                      ("guess", "'guess' needs a mapping"), ('set "rt_j1', "cannot read")):
        with pytest.raises(InputError, match=msg.replace("(", r"\(").replace(")", r"\)").replace(".", r"\.")):
            s.execute(line)
    with pytest.raises(InputError, match="no pair captured"):
        s.arrays()


def test_a_live_hand_is_captured_at_its_newest_frames_and_guess_starts_from_a_mapping():
    from handsyn.robots import make_mapping
    spec = load_robot("sr_fingers")
    mapping = make_mapping("joint", spec)
    s = TeachingSession(spec, guess=lambda smp: mapping.map_angles(smp.angles_deg))
    with pytest.raises(InputError, match="no steady hand: 0 frame"):
        s.execute("capture")
    with pytest.raises(InputError, match="'at T' needs a recording"):
        s.execute("at 1")
    live = samples(range(240, 271))                                    # 8.0 .. 9.0 s: closing into a fist, held
    assert not s.observe(HandSample(0.0, np.full(len(HUMAN_ANGLES), np.nan)))
    for smp in live:
        assert s.observe(smp)
    s.execute("guess")
    want = mapping.map_angles(live[-1].angles_deg)
    np.testing.assert_allclose(s.q, np.clip(want, spec.lower, spec.upper))
    s.execute("capture")
    pair = s.pairs[-1]
    assert pair.t == live[-1].t and pair.frames == 10                  # the frames of the last 0.3 s
    np.testing.assert_allclose(pair.human_deg, np.mean([x.angles_deg for x in live[-10:]], 0))
