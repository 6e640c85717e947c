"""Lip-sync (paper 004, section 5.1): phonemes -> visemes with the robot's speed limit in mind.

1. Phonemes shorter than ``min_duration`` (0.1 s) are dropped and the next one is extended by the same amount
   (the test is on the extended duration, as in the paper's "I am Nadine": "ax" goes, "m" is extended and kept);
   a short last phoneme goes to the one before it. Total duration is conserved.
2. Each phoneme maps to a viseme (Preston Blair's set: AI, E, O, U, WQ, MBP, FV, L, etc, rest).
3. The viseme is reached at the end of its phoneme; between two keyframes the mouth moves by cosine
   interpolation, ``w_in = (1 - cos(pi s)) / 2``, ``w_out = 1 - w_in``.
4. A forbidden transition (a round mouth next to a spread one: the robot cannot show "O" with a "Smile") is
   closed first: a ``rest`` keyframe is put halfway through the second phoneme.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np

from handsyn.atomic import atomic_write_text
from handsyn.errors import InputError
from handsyn.social.speech import Phoneme

__all__ = ["MIN_FPS", "MAX_FPS", "VISEMES", "FORBIDDEN", "viseme_of", "drop_short_phonemes", "VisemeTrack", "schedule_visemes"]

MIN_FPS, MAX_FPS = 1.0, 1000.0   # viseme track samples per second (animation runs at 24-120)
VISEMES = ("rest", "AI", "E", "O", "U", "WQ", "MBP", "FV", "L", "etc")
_ROUND, _SPREAD = ("O", "U", "WQ"), ("E",)
FORBIDDEN = frozenset({(a, b) for a in _ROUND for b in _SPREAD} | {(b, a) for a in _ROUND for b in _SPREAD})

# espeak-ng English mnemonics (stress marks stripped) -> viseme
_PHONEME_VISEME = {
    **dict.fromkeys(["a", "a#", "A:", "A@", "aI", "aU", "V", "@", "@2", "@5", "3", "3:", "a2"], "AI"),
    **dict.fromkeys(["E", "e@", "eI", "i", "i:", "I", "I2", "I@", "i@", "y"], "E"),
    **dict.fromkeys(["0", "O", "O:", "O@", "oU", "OI", "o@", "@L"], "O"),
    **dict.fromkeys(["u:", "U", "U@", "u"], "U"),
    **dict.fromkeys(["w", "W", "r", "r-"], "WQ"),
    **dict.fromkeys(["p", "b", "m"], "MBP"),
    **dict.fromkeys(["f", "v"], "FV"),
    **dict.fromkeys(["l", "L", "T", "D"], "L"),
    **dict.fromkeys(["_", "_:", "_!", "_|", "||", "|"], "rest"),
}


def viseme_of(phoneme: str) -> str:
    """Viseme of an espeak-ng phoneme mnemonic (stress and length marks ignored; other consonants: ``etc``)."""
    p = phoneme.strip().lstrip("',%=")
    if p in _PHONEME_VISEME:
        return _PHONEME_VISEME[p]
    if p.startswith("_") or not p:
        return "rest"
    return _PHONEME_VISEME.get(p.rstrip(":;"), "etc")


def drop_short_phonemes(phonemes: Iterable[Phoneme], min_duration: float = 0.1) -> list[Phoneme]:
    """Step 1: drop phonemes shorter than ``min_duration`` s, extending the next (see the module docstring)."""
    return _drop_short(list(phonemes), min_duration)[0]


def _drop_short(src: list[Phoneme], min_duration: float) -> tuple[list[Phoneme], list[int]]:
    """The kept phonemes (extended) and their indices in ``src``."""
    out: list[Phoneme] = []
    idx: list[int] = []
    carry_start: float | None = None
    for i, p in enumerate(src):
        start = p.start if carry_start is None else carry_start
        if p.end - start < min_duration:
            carry_start = start
            continue
        out.append(Phoneme(p.name, start, p.end))
        idx.append(i)
        carry_start = None
    if carry_start is not None and src:
        end = src[-1].end
        if out:
            last = out[-1]
            out[-1] = Phoneme(last.name, last.start, end)
        else:                               # everything was short: one phoneme spans it all
            out.append(Phoneme(src[-1].name, carry_start, end))
            idx.append(len(src) - 1)
    return out, idx


@dataclass(frozen=True)
class VisemeTrack:
    """Viseme weights over time.

    Attributes
    ----------
    times : ndarray (n_samples,)
        s, from 0 to the utterance's end.
    weights : ndarray (n_samples, n_visemes)
        In [0, 1], each row sums to 1 (at most two visemes blend), columns in :data:`VISEMES` order.
    keyframes : tuple of (float, str)
        Time (s) at which each viseme is fully shown.
    phonemes : tuple of Phoneme
        The phonemes after the short-phoneme rule.
    kept : tuple of int
        Index in the input of each kept phoneme.
    """

    times: np.ndarray
    weights: np.ndarray
    keyframes: tuple[tuple[float, str], ...]
    phonemes: tuple[Phoneme, ...]
    kept: tuple[int, ...] = ()

    def dominant(self) -> list[str]:
        return [VISEMES[i] for i in np.argmax(self.weights, axis=1)]

    def write_csv(self, path: str | os.PathLike[str]) -> Path:
        """Long table ``time_s,viseme,weight``: the visemes with non-zero weight at each sample."""
        rows = ["time_s,viseme,weight"]
        for t, w in zip(self.times, self.weights):
            rows += [f"{t:.4f},{VISEMES[i]},{w[i]:.6f}" for i in np.flatnonzero(w > 0)]
        atomic_write_text(path, "\n".join(rows) + "\n")
        return Path(path)


def schedule_visemes(phonemes: Iterable[Phoneme], fps: float = 100.0, min_duration: float = 0.1,
                     forbidden: frozenset[tuple[str, str]] = FORBIDDEN) -> VisemeTrack:
    """The §5.1 scheduler: short-phoneme rule, viseme keyframes, closing of forbidden transitions, cosine blend.

    Parameters
    ----------
    phonemes : iterable of Phoneme
        Contiguous phonemes (e.g. :attr:`Utterance.phonemes`).
    fps : float
        Samples per second of the track, :data:`MIN_FPS` to :data:`MAX_FPS`.
    min_duration : float
        The paper's 0.1 s: the fastest mouth change the robot can make.
    """
    src = list(phonemes)
    if not src:
        raise InputError("no phonemes to lip-sync (an empty utterance?)")
    if not MIN_FPS <= fps <= MAX_FPS:   # NaN fails too
        raise InputError(f"viseme track rate must be {MIN_FPS:g}-{MAX_FPS:g} samples/s, got {fps:g}")
    kept, kept_idx = _drop_short(src, min_duration)
    keys: list[tuple[float, str]] = [(kept[0].start, "rest")]
    for p in kept:
        v = viseme_of(p.name)
        if v == keys[-1][1]:
            keys[-1] = (p.end, v)      # the same viseme held: reach it at the end of the last phoneme
            continue
        if (keys[-1][1], v) in forbidden:
            keys.append(((p.start + p.end) / 2, "rest"))   # close the mouth first
        keys.append((p.end, v))
    end = src[-1].end
    times = np.arange(0.0, end + 1e-12, 1.0 / fps)
    if times[-1] < end - 1e-9:
        times = np.append(times, end)
    kt = np.array([k[0] for k in keys])
    kv = np.array([VISEMES.index(k[1]) for k in keys])
    seg = np.clip(np.searchsorted(kt, times, side="right") - 1, 0, len(kt) - 1)
    nxt = np.minimum(seg + 1, len(kt) - 1)
    span = kt[nxt] - kt[seg]
    s = np.where(span > 0, (times - kt[seg]) / np.where(span > 0, span, 1.0), 1.0)
    s = np.clip(s, 0.0, 1.0)
    w_in = (1.0 - np.cos(np.pi * s)) / 2.0
    weights = np.zeros((len(times), len(VISEMES)))
    rows = np.arange(len(times))
    np.add.at(weights, (rows, kv[seg]), 1.0 - w_in)
    np.add.at(weights, (rows, kv[nxt]), w_in)
    return VisemeTrack(times, weights, tuple(keys), tuple(kept), tuple(kept_idx))
