"""The robot's face speaks (paper 004 section 5, :mod:`handsyn.social.face`): real espeak-ng phoneme timings drive a
MuJoCo face through the safety filter; the mouth shows each viseme near its phoneme's end in the WAV; each viseme
and expression is a visibly different picture; ``handsyn say --face`` writes a video with the sound."""
from __future__ import annotations

import json
import subprocess

import imageio_ffmpeg
import numpy as np
import pytest

from handsyn.cli.main import main
from handsyn.errors import InputError
from handsyn.social.face import (EXPRESSION_POSES, MOUTH_JOINTS, VISEME_POSES, animate_face, face_targets, load_face,
                                 render_face_postures, viseme_timing)
from handsyn.social.lipsync import VISEMES, schedule_visemes
from handsyn.social.speech import engine_available, synthesize

_OK, _WHY = engine_available()
pytestmark = pytest.mark.skipif(not _OK, reason=f"espeak-ng unavailable: {_WHY}")


@pytest.fixture(scope="module")
def spoken():
    track = schedule_visemes(synthesize("How are you today? Thank you, that was very kind of you.").phonemes,
                             fps=100)
    return track, animate_face(track, "neutral")


def test_the_targets_show_each_viseme_at_its_keyframe_and_stay_within_the_limits(spoken):
    track, _ = spoken
    spec = load_face()
    q = face_targets(track, "sad", spec)
    assert q.shape == (len(track.times), spec.n_joints)
    assert np.all(q >= spec.lower) and np.all(q <= spec.upper)
    sad = EXPRESSION_POSES["sad"]
    for tk, v in track.keyframes[1:]:
        i = int(np.argmin(np.abs(track.times - tk)))
        if abs(track.times[i] - tk) < 1e-6:
            for j in ("jaw", "lips_forward", "upper_lip"):
                want = np.clip(VISEME_POSES[v].get(j, 0.0) + sad.get(j, 0.0), spec.lower[spec.index(j)],
                               spec.upper[spec.index(j)])
                assert q[i, spec.index(j)] == pytest.approx(want, abs=1e-9), (tk, v, j)
    with pytest.raises(InputError, match="unknown expression 'angry'"):
        face_targets(track, "angry", spec)


def test_the_simulated_face_keeps_its_limits_and_shows_the_visemes_on_time(spoken):
    track, run = spoken
    spec = load_face()
    dt = np.diff(run.times)[:, None]
    assert np.all(run.commands >= spec.lower - 1e-12) and np.all(run.commands <= spec.upper + 1e-12)
    assert np.all(np.abs(np.diff(run.commands, axis=0)) <= spec.velocity * dt + 1e-9)
    err = viseme_timing(track, run.positions, spec)
    assert len(err) >= 15
    # held-out sentence (the 30 ms lead was chosen on three others): within 25 ms typically, 40 ms at p95
    assert abs(np.median(err)) <= 0.025 and np.percentile(np.abs(err), 95) <= 0.04
    late = viseme_timing(track, animate_face(track, "neutral", lead_s=0.0).positions, spec)
    assert np.median(late) > np.median(err) + 0.01          # without the lead the face lags its phonemes
    jaw = spec.index("jaw")
    assert run.positions[:, jaw].max() > 0.2 and run.positions[-1, jaw] < 0.02   # it opens, and closes at the end
    assert len(run.times) > len(track.times) and run.times[-1] > track.times[-1] + 0.2


def test_every_viseme_and_expression_is_a_different_picture():
    names = list(VISEMES) + ["happy", "sad"]
    size = 120
    img = render_face_postures(names, size=size)
    assert img.shape == (size, size * len(names), 3)
    tiles = [img[:, i * size:(i + 1) * size].astype(int) for i in range(len(names))]
    mouth = (slice(int(size * 0.55), int(size * 0.85)), slice(int(size * 0.3), int(size * 0.7)))
    rest = tiles[0]
    for name, tile in zip(names[1:], tiles[1:]):
        region = mouth if name in VISEME_POSES else (slice(0, size), slice(0, size))
        assert np.abs(tile[region] - rest[region]).mean() > 1.0, name
    ai, mbp = tiles[names.index("AI")], tiles[names.index("MBP")]
    assert np.abs(ai[mouth] - mbp[mouth]).mean() > 3.0      # open vs pressed lips
    assert set(MOUTH_JOINTS) <= set(load_face().joints)


def test_say_face_writes_a_video_with_the_sound_and_the_timing(tmp_path, capsys):
    out = tmp_path / "say"
    assert main(["say", "Nice to meet you.", "--face", "--expression", "happy", "-o", str(out)]) == 0
    summary = json.loads((out / "say.json").read_text())
    assert summary["expression"] == "happy" and summary["face_timing_ms"]["n"] > 3
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(out / "face.mp4")], capture_output=True,
                           text=True).stderr
    assert "Video: h264" in probe and "Audio: aac" in probe
    assert (out / "face_visemes.png").stat().st_size > 10_000
    with pytest.raises(SystemExit) as exc:
        main(["say", "Hi", "--face", "--expression", "angry", "-o", str(tmp_path / "x")])
    assert exc.value.code == 2 and "invalid choice: 'angry'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
