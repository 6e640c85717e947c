"""The social robot answers a recognised gesture (paper 004, sections 5-6): speech with lip-sync, arm motions.

``synthesize("I am Nadine")`` speaks offline with espeak-ng and returns the waveform and its phoneme timings;
``schedule_visemes(utt.phonemes)`` is the section 5.1 lip-sync scheduler; ``load_reactions()`` the reaction table
(Table 1); ``BehaviourEngine`` reacts over time; ``plan_handshake`` / ``replay_in_mujoco`` the dual-arm handshake;
``AssemblyBackend`` executes task commands on the assembly cell. Submodules load on first use.
"""
from __future__ import annotations

import importlib
from typing import Any

__all__ = ["synthesize", "Utterance", "Phoneme", "SpeechEngineUnavailable", "schedule_visemes", "VisemeTrack",
           "VISEMES", "say", "load_reactions", "ReactionTable", "Reaction", "BehaviourEngine", "plan_handshake",
           "replay_in_mujoco", "HandshakePlan", "AssemblyBackend", "run_social"]

_WHERE = {
    "synthesize": "speech", "Utterance": "speech", "Phoneme": "speech", "SpeechEngineUnavailable": "speech",
    "schedule_visemes": "lipsync", "VisemeTrack": "lipsync", "VISEMES": "lipsync", "say": "say",
    "load_reactions": "reactions", "ReactionTable": "reactions", "Reaction": "reactions",
    "BehaviourEngine": "behaviour", "plan_handshake": "handshake", "replay_in_mujoco": "handshake",
    "HandshakePlan": "handshake", "AssemblyBackend": "assembly", "run_social": "run",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f"handsyn.social.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'handsyn.social' has no attribute {name!r}")
