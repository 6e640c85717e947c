"""Speech (espeak-ng, real phoneme timings) and the section 5.1 lip-sync scheduler of paper 004."""
from __future__ import annotations

import sys

import numpy as np
import pytest

from handsyn.cli.main import main
from handsyn.errors import InputError
from handsyn.social import speech
from handsyn.social.lipsync import FORBIDDEN, VISEMES, drop_short_phonemes, schedule_visemes, viseme_of
from handsyn.social.speech import Phoneme, engine_available, read_wav, synthesize

_OK, _WHY = engine_available()
needs_engine = pytest.mark.skipif(not _OK, reason=f"espeak-ng unavailable: {_WHY}")


@pytest.fixture(scope="module")
def nadine():
    if not _OK:
        pytest.skip(f"espeak-ng unavailable: {_WHY}")
    return synthesize("I am Nadine")


@needs_engine
def test_espeak_phonemes_of_i_am_nadine_are_contiguous_and_cover_the_audio(nadine):
    names = [p.name.lstrip("'") for p in nadine.phonemes]
    assert names[:3] == ["aI", "a#", "m"] and "n" in names and "i:" in names   # I am Na-dine
    assert nadine.phonemes[0].start == 0.0
    assert nadine.phonemes[-1].end == pytest.approx(nadine.duration)
    for a, b in zip(nadine.phonemes, nadine.phonemes[1:]):
        assert a.end == pytest.approx(b.start) and a.duration >= 0
    assert 0.5 < nadine.duration < 1.5 and np.abs(nadine.audio).max() > 1000   # real speech, not silence


@needs_engine
def test_short_phonemes_dropped_next_extended_total_conserved(nadine):
    kept = drop_short_phonemes(nadine.phonemes)
    assert all(p.duration >= 0.1 for p in kept)
    assert sum(p.duration for p in kept) == pytest.approx(sum(p.duration for p in nadine.phonemes))
    assert kept[0].start == 0.0 and kept[-1].end == pytest.approx(nadine.duration)
    # the paper's rule on the real timings: a phoneme shorter than 0.1 s hands its time to the next one
    src = list(nadine.phonemes)
    first_short = next(i for i, p in enumerate(src) if p.duration < 0.1)
    nxt = next(k for k in kept if k.end > src[first_short].end - 1e-12)
    assert nxt.start == pytest.approx(src[first_short].start)
    assert len(kept) < len(src)


def test_short_phoneme_rule_on_the_papers_example():
    """Figure 9: sil ay ax m n ey d iy n -> ax removed and m extended, n removed and ey extended, d removed and
    iy extended (durations here are made up to follow the paper's description)."""
    d = [("sil", 0.15), ("ay", 0.15), ("ax", 0.05), ("m", 0.08), ("n", 0.05), ("ey", 0.12), ("d", 0.04),
         ("iy", 0.2), ("n", 0.12)]
    t, ph = 0.0, []
    for name, dur in d:
        ph.append(Phoneme(name, t, t + dur))
        t += dur
    kept = drop_short_phonemes(ph)
    assert [p.name for p in kept] == ["sil", "ay", "m", "ey", "iy", "n"]
    assert kept[2].duration == pytest.approx(0.13) and kept[3].duration == pytest.approx(0.17)
    assert kept[4].duration == pytest.approx(0.24)


@needs_engine
def test_viseme_weights_are_continuous_sum_to_one_and_reach_each_viseme_at_its_phonemes_end(nadine):
    track = schedule_visemes(nadine.phonemes, fps=200)
    w = track.weights
    assert np.allclose(w.sum(axis=1), 1.0) and w.min() >= 0 and w.max() <= 1
    assert (w > 0).sum(axis=1).max() <= 2
    # cosine blend: the steepest slope is pi / 2 per keyframe interval; one sample never jumps more than that
    gaps = np.diff([k[0] for k in track.keyframes])
    max_step = np.pi / 2 / gaps[gaps > 0].min() / 200
    assert np.abs(np.diff(w, axis=0)).max() <= max_step + 1e-9
    for t, v in track.keyframes:
        i = int(np.argmin(np.abs(track.times - t)))
        if abs(track.times[i] - t) < 1e-9:
            assert w[i, VISEMES.index(v)] == pytest.approx(1.0)
    assert track.times[-1] == pytest.approx(nadine.duration)


@needs_engine
def test_forbidden_transitions_close_the_mouth_first():
    utt = synthesize("Well, we go to see you so easily.")   # round (w, o, u) next to spread (e, i) mouths
    track = schedule_visemes(utt.phonemes, fps=200)
    keys = [v for _, v in track.keyframes]
    assert any(a in ("O", "U", "WQ") for a in keys) and "E" in keys
    for a, b in zip(keys, keys[1:]):
        assert (a, b) not in FORBIDDEN
    w = track.weights
    round_ = w[:, [VISEMES.index(v) for v in ("O", "U", "WQ")]].sum(axis=1)
    spread = w[:, VISEMES.index("E")]
    assert not np.any((round_ > 0) & (spread > 0))   # never an "O" blended with a smile
    n_closings = sum(1 for a, b, c in zip(keys, keys[1:], keys[2:]) if b == "rest" and (a, c) in FORBIDDEN)
    assert n_closings >= 1


def test_viseme_map_and_bad_input():
    assert viseme_of("'i:") == "E" and viseme_of("m") == "MBP" and viseme_of("_:") == "rest"
    assert viseme_of("oU") == "O" and viseme_of("k") == "etc"
    with pytest.raises(InputError, match="no phonemes"):
        schedule_visemes([])
    with pytest.raises(InputError, match="utterance is empty"):
        synthesize("   ")


@needs_engine
def test_say_command_writes_wav_phonemes_visemes_and_figure(tmp_path, capsys):
    assert main(["say", "I am Nadine", "-o", str(tmp_path)]) == 0
    audio, rate = read_wav(tmp_path / "speech.wav")
    assert rate == 22050 and len(audio) > 0.5 * rate
    rows = (tmp_path / "phonemes.csv").read_text().splitlines()
    assert rows[0] == "phoneme,start_s,end_s" and len(rows) > 5
    vis = (tmp_path / "visemes.csv").read_text().splitlines()
    assert vis[0] == "time_s,viseme,weight" and len(vis) > 50
    assert (tmp_path / "lipsync.png").stat().st_size > 10_000
    assert main(["say", "", "-o", str(tmp_path / "x")]) == 2
    assert "utterance is empty" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_without_the_engine_say_prints_one_line(tmp_path, capsys, monkeypatch):
    """An environment without espeak-ng (the wheel missing): one clear line, exit 2, nothing written."""
    monkeypatch.setitem(sys.modules, "espeakng_loader", None)   # import fails as if not installed
    monkeypatch.setattr(speech, "_ENGINE", None)
    assert main(["say", "I am Nadine", "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.strip() == ("handsyn: error: handsyn say needs the 'speech' extra (espeakng-loader is not installed): "
                           "pip install 'handsyn[speech]'")
    assert not (tmp_path / "out").exists()
