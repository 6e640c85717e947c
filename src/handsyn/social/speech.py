"""Offline speech with phoneme timings: eSpeak NG through its C library (``espeakng-loader`` bundles it and its data).

:func:`synthesize` returns the waveform and the phoneme track (espeak-ng's own phoneme mnemonics, e.g. ``aI``,
``'i:``, ``_`` for a pause) with start and end times taken from espeak-ng's phoneme events (their sample
positions, not estimates). The library is a process-wide singleton and not thread-safe: calls are serialised.
Without the engine, :class:`SpeechEngineUnavailable` says so in one line.
"""
from __future__ import annotations

import ctypes
import operator
import os
import re
import threading
import wave
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from handsyn.atomic import atomic_path, atomic_write_text
from handsyn.errors import HandsynError, InputError, excerpt

__all__ = ["Phoneme", "Utterance", "synthesize", "check_utterance", "SpeechEngineUnavailable", "engine_available", "read_wav"]

_EVENT_END_OF_LIST, _EVENT_PHONEME = 0, 7
_AUDIO_OUTPUT_SYNCHRONOUS = 2
_INITIALIZE_PHONEME_EVENTS = 0x0001
_POS_CHARACTER = 1
_CHARS_UTF8 = 1
_MAX_CHARS = 2000
_VOICE = re.compile(r"^[A-Za-z0-9_+-]{1,64}$")   # espeak-ng voice names: en, en-us, en+f3, mb-en1


class SpeechEngineUnavailable(HandsynError):
    """eSpeak NG is not installed (``pip install 'handsyn[speech]'``) or failed to start."""


@dataclass(frozen=True)
class Phoneme:
    """One phoneme: espeak-ng mnemonic and its time span in the waveform, s."""

    name: str
    start: float
    end: float

    @property
    def duration(self) -> float:
        return self.end - self.start


@dataclass(frozen=True)
class Utterance:
    """A synthesised sentence.

    Attributes
    ----------
    text : str
    audio : ndarray of int16 (n_samples,)
        Mono waveform.
    sample_rate : int
        Hz (espeak-ng: 22 050).
    phonemes : tuple of Phoneme
        Contiguous: each starts where the previous ends; the first at 0, the last ends at the audio's end.
    """

    text: str
    audio: np.ndarray
    sample_rate: int
    phonemes: tuple[Phoneme, ...]

    @property
    def duration(self) -> float:
        return len(self.audio) / self.sample_rate

    def write_wav(self, path: str | os.PathLike[str]) -> Path:
        """16-bit mono WAV, written atomically."""
        with atomic_path(path) as tmp, wave.open(str(tmp), "wb") as w:
            w.setnchannels(1)
            w.setsampwidth(2)
            w.setframerate(self.sample_rate)
            w.writeframes(self.audio.astype("<i2").tobytes())
        return Path(path)

    def write_phonemes(self, path: str | os.PathLike[str]) -> Path:
        """CSV ``phoneme,start_s,end_s``, one row per phoneme."""
        rows = ["phoneme,start_s,end_s"] + [f"{p.name},{p.start:.6f},{p.end:.6f}" for p in self.phonemes]
        atomic_write_text(path, "\n".join(rows) + "\n")
        return Path(path)


def read_wav(path: str | os.PathLike[str]) -> tuple[np.ndarray, int]:
    """A 16-bit mono WAV as (int16 samples, sample rate)."""
    try:
        with wave.open(str(path), "rb") as w:
            if w.getsampwidth() != 2 or w.getnchannels() != 1:
                raise InputError(f"{path}: expected a 16-bit mono WAV")
            return np.frombuffer(w.readframes(w.getnframes()), dtype="<i2").copy(), w.getframerate()
    except (wave.Error, EOFError, OSError) as exc:
        raise InputError(f"{path}: not a readable WAV file: {exc}") from None


class _EventId(ctypes.Union):
    _fields_ = [("number", ctypes.c_int), ("name", ctypes.c_char_p), ("string", ctypes.c_char * 8)]


class _Event(ctypes.Structure):   # espeak_EVENT of speak_lib.h
    _fields_ = [("type", ctypes.c_int), ("unique_identifier", ctypes.c_uint), ("text_position", ctypes.c_int),
                ("length", ctypes.c_int), ("audio_position", ctypes.c_int), ("sample", ctypes.c_int),
                ("user_data", ctypes.c_void_p), ("id", _EventId)]


_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int, ctypes.POINTER(_Event))


class _Engine:
    """The loaded library, its sample rate and the synthesis callback (kept alive here)."""

    def __init__(self) -> None:
        try:
            import espeakng_loader  # the wheel that bundles libespeak-ng and espeak-ng-data
        except ImportError:
            raise SpeechEngineUnavailable(
                "no speech engine: eSpeak NG is not installed (pip install 'handsyn[speech]')") from None
        try:
            lib = ctypes.CDLL(espeakng_loader.get_library_path())
        except OSError as exc:
            raise SpeechEngineUnavailable(f"no speech engine: libespeak-ng did not load: {exc}") from None
        lib.espeak_Initialize.restype = ctypes.c_int
        lib.espeak_Initialize.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_char_p, ctypes.c_int]
        lib.espeak_Synth.argtypes = [ctypes.c_char_p, ctypes.c_size_t, ctypes.c_uint, ctypes.c_int, ctypes.c_uint,
                                     ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p]
        lib.espeak_SetVoiceByName.argtypes = [ctypes.c_char_p]
        lib.espeak_SetParameter.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
        data_parent = os.path.dirname(espeakng_loader.get_data_path())   # the folder holding espeak-ng-data
        rate = lib.espeak_Initialize(_AUDIO_OUTPUT_SYNCHRONOUS, 0, data_parent.encode(), _INITIALIZE_PHONEME_EVENTS)
        if rate <= 0:
            raise SpeechEngineUnavailable(f"no speech engine: espeak-ng failed to initialise (data {data_parent})")
        self.lib, self.sample_rate = lib, int(rate)
        self.chunks: list[np.ndarray] = []
        self.events: list[tuple[str, int]] = []
        self._cb = _CALLBACK(self._on_synth)
        lib.espeak_SetSynthCallback(self._cb)
        self.voice: str | None = None

    def _on_synth(self, wav: Any, n: int, events: Any) -> int:
        if n > 0:
            self.chunks.append(np.ctypeslib.as_array(wav, shape=(n,)).copy())
        i = 0
        while events[i].type != _EVENT_END_OF_LIST:
            e = events[i]
            if e.type == _EVENT_PHONEME:
                self.events.append((e.id.string.decode("ascii", "replace"), int(e.sample)))
            i += 1
        return 0


_LOCK = threading.Lock()
_ENGINE: _Engine | None = None


def _engine() -> _Engine:
    global _ENGINE
    if _ENGINE is None:
        _ENGINE = _Engine()
    return _ENGINE


def engine_available() -> tuple[bool, str]:
    """Whether :func:`synthesize` can run, and why not."""
    try:
        with _LOCK:
            _engine()
        return True, ""
    except SpeechEngineUnavailable as exc:
        return False, str(exc)


def check_utterance(text: object) -> None:
    """Raise :class:`InputError` unless ``text`` is something :func:`synthesize` can speak: non-empty text of at
    most 2,000 characters, without NUL or lone surrogates (the bytes of a command line that were not UTF-8)."""
    if not isinstance(text, str) or not text.strip():
        raise InputError("nothing to say: the utterance is empty")
    if len(text) > _MAX_CHARS:
        raise InputError(f"utterance too long: {len(text):,} characters (at most {_MAX_CHARS:,})")
    bad = next((i for i, ch in enumerate(text) if "\ud800" <= ch <= "\udfff" or ch == "\x00"), None)
    if bad is not None:
        raise InputError(f"the utterance is not valid text: character {bad + 1} is {excerpt(text[bad])} "
                         f"(was the text UTF-8?)")


def synthesize(text: str, voice: str = "en", words_per_minute: int = 160) -> Utterance:
    """Speak ``text`` offline; the waveform and its phoneme timings.

    Parameters
    ----------
    text : str
        One utterance (at most 2 000 characters).
    voice : str
        espeak-ng voice name (``en``, ``en-us``, ``fr``, ...).
    words_per_minute : int
        Speaking rate (espeak-ng accepts 80-450).

    Raises
    ------
    InputError
        Empty text, an unknown voice, a rate out of range.
    SpeechEngineUnavailable
        eSpeak NG is not installed.
    """
    check_utterance(text)
    if not isinstance(voice, str) or not _VOICE.match(voice):
        raise InputError(f"not an espeak-ng voice name: {excerpt(voice)} (letters, digits, - _ +; e.g. en, "
                         f"en-us, fr)")
    try:
        wpm = operator.index(words_per_minute)   # int or NumPy integer, not 160.5
    except TypeError:
        wpm = None
    if wpm is None or not 80 <= wpm <= 450:
        raise InputError(f"speaking rate {excerpt(words_per_minute)} words/min is outside espeak-ng's 80-450")
    with _LOCK:
        eng = _engine()
        if eng.voice != voice:
            if eng.lib.espeak_SetVoiceByName(voice.encode()) != 0:
                raise InputError(f"espeak-ng has no voice {voice!r}")
            eng.voice = voice
        eng.lib.espeak_SetParameter(1, wpm, 0)   # espeakRATE, absolute
        eng.chunks, eng.events = [], []
        raw = text.encode("utf-8")
        err = eng.lib.espeak_Synth(raw, len(raw) + 1, 0, _POS_CHARACTER, 0, _CHARS_UTF8, None, None)
        eng.lib.espeak_Synchronize()
        if err != 0:
            raise SpeechEngineUnavailable(f"espeak-ng failed to synthesise (error {err})")
        audio = np.concatenate(eng.chunks) if eng.chunks else np.zeros(0, dtype=np.int16)
        events, rate = list(eng.events), eng.sample_rate
    n = len(audio)
    phonemes = []
    for k, (name, sample) in enumerate(events):
        end = events[k + 1][1] if k + 1 < len(events) else n
        start = min(sample, n)
        phonemes.append(Phoneme(name, start / rate, min(max(end, start), n) / rate))
    if phonemes and phonemes[-1].end < n / rate:   # trailing audio after the last event belongs to it
        last = phonemes[-1]
        phonemes[-1] = Phoneme(last.name, last.start, n / rate)
    return Utterance(text, audio.astype(np.int16), rate, tuple(phonemes))
