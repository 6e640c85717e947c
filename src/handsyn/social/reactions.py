"""The reaction table as data: gesture -> utterance, facial expression, arm motion (paper 004 Table 1 by default).

``load_reactions()`` reads the shipped ``data/reactions.yaml``; ``load_reactions(PATH)`` a user's table. Every
problem is an :class:`InputError` naming the file and the entry: an unknown gesture (not in the table's
``gestures`` vocabulary, or not a class of the recogniser in use), motion or expression, an empty utterance.

A recogniser's labels rarely are the table's gestures (UTKinect says ``wave_hands``, the paper ``shake_hand``):
the table's ``aliases`` section maps a recognised label to the gesture whose reaction answers it. An alias must
point at a gesture the table answers and must not shadow one of the table's own gestures.
"""
from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from handsyn.errors import InputError

__all__ = ["Reaction", "ReactionTable", "load_reactions", "MOTIONS", "EXPRESSIONS"]

MOTIONS = ("none", "handshake", "open_arms", "wave")
EXPRESSIONS = ("neutral", "happy", "moderate", "sad", "head_nod", "head_shake")


@dataclass(frozen=True)
class Reaction:
    gesture: str
    utterance: str | None
    expression: str
    motion: str


@dataclass(frozen=True)
class ReactionTable:
    """Reactions by gesture, the gesture vocabulary, and the idle behaviour's settings."""

    reactions: dict[str, Reaction]
    gestures: tuple[str, ...]
    idle_amplitude: float = 0.015
    idle_period: float = 5.0
    source: str = ""
    aliases: dict[str, str] = field(default_factory=dict)

    def get(self, gesture: str) -> Reaction | None:
        """The reaction to ``gesture`` (a table gesture or an alias of one), or None when the table has none."""
        return self.reactions.get(self.aliases.get(gesture, gesture))

    def coverage(self, classes: Iterable[str]) -> tuple[dict[str, str], list[str]]:
        """Which recogniser ``classes`` the table answers: {class: table gesture} and the unanswered classes."""
        answered, silent = {}, []
        for c in classes:
            r = self.get(str(c))
            if r is None:
                silent.append(str(c))
            else:
                answered[str(c)] = r.gesture
        return answered, silent

    def check_vocabulary(self, classes: Iterable[str]) -> None:
        """Raise if the table answers a gesture the recogniser cannot produce (``classes``: its labels)."""
        known = set(classes)
        unknown = sorted(set(self.reactions) - known)
        if unknown:
            raise InputError(f"{self.source}: reactions name gestures the recogniser does not know: "
                             f"{', '.join(unknown)}; its classes: {', '.join(sorted(known))}")


def load_reactions(path: str | os.PathLike[str] | None = None) -> ReactionTable:
    """Read and validate a reaction table (default: the shipped paper 004 Table 1)."""
    p = Path(path) if path is not None else Path(str(resources.files("handsyn.social") / "data" / "reactions.yaml"))
    if not p.is_file():
        raise InputError(f"reaction table {p} does not exist")
    try:
        raw = yaml.safe_load(p.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise InputError(f"{p}: not valid YAML: {exc}") from None
    if not isinstance(raw, dict) or not isinstance(raw.get("reactions"), dict) or not raw["reactions"]:
        raise InputError(f"{p}: a reaction table is a mapping with a non-empty 'reactions' mapping")
    vocab = raw.get("gestures")
    if vocab is not None and (not isinstance(vocab, list) or not all(isinstance(g, str) for g in vocab)):
        raise InputError(f"{p}: 'gestures' must be a list of gesture names")
    gestures = tuple(vocab) if vocab is not None else tuple(str(g) for g in raw["reactions"])
    table: dict[str, Reaction] = {}
    for g, entry in raw["reactions"].items():
        where = f"{p}: reactions.{g}"
        if str(g) not in gestures:
            raise InputError(f"{where}: unknown gesture {g!r}; the table's gestures: {', '.join(gestures)}")
        if not isinstance(entry, dict):
            raise InputError(f"{where} must be a mapping with utterance, expression, motion")
        extra = set(entry) - {"utterance", "expression", "motion"}
        if extra:
            raise InputError(f"{where}: unknown keys {', '.join(sorted(extra))} (utterance, expression, motion)")
        utt: Any = entry.get("utterance")
        if utt is not None and (not isinstance(utt, str) or not utt.strip()):
            raise InputError(f"{where}: empty utterance (omit 'utterance' for a silent reaction)")
        expr = entry.get("expression", "neutral")
        if expr not in EXPRESSIONS:
            raise InputError(f"{where}: unknown expression {expr!r}; known: {', '.join(EXPRESSIONS)}")
        motion = entry.get("motion", "none")
        if motion not in MOTIONS:
            raise InputError(f"{where}: unknown motion {motion!r}; known: {', '.join(MOTIONS)}")
        table[str(g)] = Reaction(str(g), utt, str(expr), str(motion))
    idle = raw.get("idle") or {}
    if not isinstance(idle, dict):
        raise InputError(f"{p}: 'idle' must be a mapping (amplitude_m, period_s)")
    amp, period = idle.get("amplitude_m", 0.015), idle.get("period_s", 5.0)
    for name, v, lo, hi in (("amplitude_m", amp, 0.0, 0.1), ("period_s", period, 0.5, 60.0)):
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not lo <= v <= hi:
            raise InputError(f"{p}: idle.{name} must be a number in [{lo}, {hi}], got {v!r}")
    return ReactionTable(table, gestures, float(amp), float(period), str(p), _aliases(p, raw.get("aliases"), table,
                                                                                   gestures))


def _aliases(p: Path, raw: Any, table: dict[str, Reaction], gestures: tuple[str, ...]) -> dict[str, str]:
    """The validated ``aliases`` section: recognised label -> table gesture."""
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise InputError(f"{p}: 'aliases' must be a mapping recognised label -> table gesture")
    out: dict[str, str] = {}
    for label, target in raw.items():
        where = f"{p}: aliases.{label}"
        if not isinstance(label, str) or not label.strip():
            raise InputError(f"{p}: aliases: a recognised label must be a non-empty name, got {label!r}")
        if label in gestures:
            raise InputError(f"{where}: {label!r} is one of the table's own gestures; an alias cannot shadow it")
        if not isinstance(target, str) or target not in table:
            raise InputError(f"{where}: {target!r} is not a gesture the table answers; answered: "
                             f"{', '.join(table)}")
        out[label] = target
    return out
