"""``handsyn say``: one utterance -> WAV, phoneme track, viseme track and a figure of the track under the waveform."""
from __future__ import annotations

import importlib
import json
import os
from pathlib import Path

import numpy as np

from handsyn.atomic import atomic_write_text
from handsyn.errors import InputError
from handsyn.social.lipsync import MAX_FPS, MIN_FPS, VISEMES, VisemeTrack, schedule_visemes
from handsyn.social.reactions import EXPRESSIONS
from handsyn.social.speech import Utterance, synthesize
from handsyn.viz import pyplot, save_figure, write_image

__all__ = ["say", "plot_lipsync"]


def plot_lipsync(utt: Utterance, track: VisemeTrack, path: str | os.PathLike[str]) -> Path:
    """The waveform with the phonemes (top; kept ones bold) and the viseme weights (bottom), one time axis."""
    plt = pyplot()
    fig, (ax_w, ax_v) = plt.subplots(2, 1, figsize=(10, 5), sharex=True, height_ratios=[1, 1.3])
    t = np.arange(len(utt.audio)) / utt.sample_rate
    ax_w.plot(t, utt.audio / 32768.0, lw=0.4, color="0.3")
    kept = set(track.kept)
    for i, p in enumerate(utt.phonemes):
        ax_w.axvline(p.start, color="0.8", lw=0.5)
        ax_w.text((p.start + p.end) / 2, 0.85, p.name, ha="center", fontsize=7,
                  weight="bold" if i in kept else "normal", color="k" if i in kept else "0.55")
    ax_w.set_ylim(-1, 1)
    ax_w.set_ylabel("waveform")
    ax_w.set_title(f"\"{utt.text}\": espeak-ng phonemes (grey: shorter than 0.1 s, dropped)")
    for i, name in enumerate(VISEMES):
        if track.weights[:, i].any():
            ax_v.plot(track.times, track.weights[:, i], label=name)
    for tk, v in track.keyframes:
        ax_v.axvline(tk, color="0.85", lw=0.5)
    ax_v.set_ylim(-0.05, 1.05)
    ax_v.set_xlabel("time (s)")
    ax_v.set_ylabel("viseme weight")
    ax_v.legend(ncol=5, fontsize=7, loc="upper right")
    fig.tight_layout()
    return save_figure(fig, path)


def say(text: str, out_dir: str | os.PathLike[str], voice: str = "en", words_per_minute: int = 160,
        fps: float = 100.0, figure: bool = True, face: bool = False, expression: str = "neutral"
        ) -> dict[str, str]:
    """Synthesise ``text`` and write ``speech.wav``, ``phonemes.csv``, ``visemes.csv``, ``lipsync.png`` and
    ``say.json`` (a summary) to ``out_dir``; returns the paths written.

    ``face``: the robot's face speaks it (:mod:`handsyn.social.face`, MuJoCo): ``face.mp4`` (30 fps, the WAV muxed
    in) with the ``expression``, ``face_visemes.png`` (one picture per viseme) and, in ``say.json``, when the face
    shows each viseme against the phonemes of the WAV (``face_timing_ms``: median, mean and p95 of the absolute
    error, n).

    ``fps`` (viseme samples per second) must lie in [:data:`~handsyn.social.lipsync.MIN_FPS`,
    :data:`~handsyn.social.lipsync.MAX_FPS`]; bad text, voice, rate or ``fps`` raise :class:`InputError` before
    anything is written.
    """
    if not MIN_FPS <= fps <= MAX_FPS:   # before synthesis (NaN fails too)
        raise InputError(f"viseme track rate must be {MIN_FPS:g}-{MAX_FPS:g} samples/s, got {fps:g}")
    if face and expression not in EXPRESSIONS:
        raise InputError(f"unknown expression {expression!r}; known: {', '.join(EXPRESSIONS)}")
    utt = synthesize(text, voice=voice, words_per_minute=words_per_minute)
    track = schedule_visemes(utt.phonemes, fps=fps)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"wav": utt.write_wav(out / "speech.wav"), "phonemes": utt.write_phonemes(out / "phonemes.csv"),
             "visemes": track.write_csv(out / "visemes.csv")}
    if figure:
        paths["figure"] = plot_lipsync(utt, track, out / "lipsync.png")
    timing = None
    if face:   # MuJoCo only for the face: `handsyn say` alone needs the speech engine, nothing more
        face_mod = importlib.import_module("handsyn.social.face")
        run = face_mod.animate_face(track, expression, video=out / "face.mp4", audio=paths["wav"])
        err = face_mod.viseme_timing(track, run.positions)
        timing = {"n": int(len(err)), "median_ms": round(float(np.median(err)) * 1000, 1) if len(err) else None,
                  "mean_abs_ms": round(float(np.abs(err).mean()) * 1000, 1) if len(err) else None,
                  "p95_abs_ms": round(float(np.percentile(np.abs(err), 95)) * 1000, 1) if len(err) else None,
                  "rate_limited": run.rate_limited, "clamped": run.clamped}
        paths["face"] = out / "face.mp4"
        paths["face_visemes"] = write_image(face_mod.render_face_postures(list(VISEMES), size=200, expression=expression),
                                           out / "face_visemes.png")
    summary = {"text": text, "voice": voice, "duration_s": utt.duration, "sample_rate": utt.sample_rate,
               "phonemes": len(utt.phonemes), "phonemes_kept": len(track.phonemes),
               "keyframes": [[round(t, 4), v] for t, v in track.keyframes],
               "files": {k: str(v) for k, v in paths.items()}}
    if timing is not None:
        summary["expression"] = expression
        summary["face_timing_ms"] = timing
    atomic_write_text(out / "say.json", json.dumps(summary, indent=2) + "\n")
    return {k: str(v) for k, v in paths.items()}
