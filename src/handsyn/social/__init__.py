"""The social robot answers a recognised gesture (paper 004, sections 5-6): speech with lip-sync, arm motions.

``synthesize("I am Nadine")`` speaks offline with espeak-ng and returns the waveform and its phoneme timings;
``schedule_visemes(utt.phonemes)`` is the section 5.1 lip-sync scheduler. Submodules load on first use.
"""
from __future__ import annotations

import importlib
from typing import Any

__all__ = ["synthesize", "Utterance", "Phoneme", "SpeechEngineUnavailable", "schedule_visemes", "VisemeTrack",
           "VISEMES", "say"]

_WHERE = {
    "synthesize": "speech", "Utterance": "speech", "Phoneme": "speech", "SpeechEngineUnavailable": "speech",
    "schedule_visemes": "lipsync", "VisemeTrack": "lipsync", "VISEMES": "lipsync", "say": "say",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f"handsyn.social.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'handsyn.social' has no attribute {name!r}")
