"""The reaction table as data: gesture -> utterance, facial expression, arm motion (paper 004 Table 1 by default).

``load_reactions()`` reads the shipped ``data/reactions.yaml``; ``load_reactions(PATH)`` a user's table, whose
optional ``motions:`` section adds arm motions to the shipped library (:mod:`handsyn.social.motions`). Every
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

from handsyn.errors import InputError, decode_utf8, excerpt, finite_float, shorten
from handsyn.social.motions import BUILTIN_MOTIONS, ArmMotion, parse_motions, shipped_motions
from handsyn.social.speech import check_utterance
from handsyn.yaml_keys import check_duplicate_keys

__all__ = ["Reaction", "ReactionTable", "load_reactions", "MOTIONS", "EXPRESSIONS", "MAX_TABLE_BYTES", "MAX_NAME_CHARS",
           "MAX_ALIASES"]

MAX_TABLE_BYTES = 256 * 1024   # the shipped table is 3 KB
MAX_NAME_CHARS = 200           # a gesture name or recognised label
MAX_ALIASES = 1000
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)   # libyaml when installed: tens of times faster

MOTIONS = BUILTIN_MOTIONS + tuple(shipped_motions())
"""The motions a reaction may name without a ``motions:`` section of its own: none, handshake and the shipped
library's (``social/data/motions.yaml``)."""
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
    motions: dict[str, ArmMotion] = field(default_factory=shipped_motions)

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


def _name_problem(name: Any) -> str | None:
    """Why ``name`` is not a gesture name or recognised label (None when it is one)."""
    if not isinstance(name, str):
        return f"must be text, got {type(name).__name__} {excerpt(name)}"
    if not name.strip() or len(name) > MAX_NAME_CHARS or not name.isprintable():
        return f"must be a printable name of 1-{MAX_NAME_CHARS} characters, got {excerpt(name)}"
    return None


def _read_yaml(p: Path) -> Any:
    """The YAML tree of a table: bounded in size, UTF-8, not nested too deeply (libyaml's parser when there)."""
    size = p.stat().st_size
    if size > MAX_TABLE_BYTES:
        raise InputError(f"{p}: {size:,} bytes is too large for a reaction table (at most {MAX_TABLE_BYTES:,})")
    text = decode_utf8(p.read_bytes(), p, "a reaction table")
    try:
        check_duplicate_keys(p, yaml.compose(text, Loader=_LOADER))
        return yaml.load(text, Loader=_LOADER)  # noqa: S506 - a safe loader (CSafeLoader or SafeLoader)
    except yaml.YAMLError as exc:
        raise InputError(f"{p}: not valid YAML: {shorten(str(exc), 300)}") from None
    except RecursionError:
        raise InputError(f"{p}: not a reaction table: YAML nested too deeply") from None
    except InputError:
        raise
    except ValueError as exc:   # a scalar YAML cannot build, e.g. an integer of more than 4,300 digits
        raise InputError(f"{p}: not a reaction table: a value YAML cannot read ({shorten(str(exc), 120)})") from None


def load_reactions(path: str | os.PathLike[str] | None = None) -> ReactionTable:
    """Read and validate a reaction table (default: the shipped paper 004 Table 1).

    The file is at most :data:`MAX_TABLE_BYTES` of UTF-8 YAML; gesture names and aliases are printable names of
    at most :data:`MAX_NAME_CHARS` characters, at most :data:`MAX_ALIASES` aliases; an utterance is text
    :func:`~handsyn.social.speech.synthesize` can speak. Every problem is an :class:`InputError` naming the entry.
    """
    p = Path(path) if path is not None else Path(str(resources.files("handsyn.social") / "data" / "reactions.yaml"))
    if not p.is_file():
        raise InputError(f"reaction table {p} does not exist")
    raw = _read_yaml(p)
    if not isinstance(raw, dict) or not isinstance(raw.get("reactions"), dict) or not raw["reactions"]:
        raise InputError(f"{p}: a reaction table is a mapping with a non-empty 'reactions' mapping")
    vocab = raw.get("gestures")
    if vocab is not None and (not isinstance(vocab, list) or not vocab
                              or any(_name_problem(g) for g in vocab)):
        bad = next((g for g in vocab if _name_problem(g)), None) if isinstance(vocab, list) else vocab
        raise InputError(f"{p}: 'gestures' must be a list of gesture names (printable, 1-{MAX_NAME_CHARS} "
                         f"characters), got {excerpt(bad)}")
    for g in raw["reactions"]:
        why = _name_problem(g)
        if why:
            raise InputError(f"{p}: reactions: a gesture name {why}")
    gestures = tuple(vocab) if vocab is not None else tuple(raw["reactions"])
    motions = shipped_motions()
    if raw.get("motions") is not None:   # the table's own motions, added to (or replacing) the shipped ones
        motions.update(parse_motions(raw["motions"], str(p)))
    known_motions = BUILTIN_MOTIONS + tuple(motions)
    table: dict[str, Reaction] = {}
    for g, entry in raw["reactions"].items():
        where = f"{p}: reactions.{g}"
        if g not in gestures:
            raise InputError(f"{where}: unknown gesture {g!r}; the table's gestures: "
                             f"{shorten(', '.join(gestures), 300)}")
        if not isinstance(entry, dict):
            raise InputError(f"{where} must be a mapping with utterance, expression, motion")
        extra = sorted(k if isinstance(k, str) and len(k) <= 40 and k.isprintable() else excerpt(k, 40)
                       for k in entry if k not in ("utterance", "expression", "motion"))
        if extra:
            raise InputError(f"{where}: unknown keys {', '.join(extra[:10])} (utterance, expression, motion)")
        utt: Any = entry.get("utterance")
        if utt is not None and not isinstance(utt, str):
            raise InputError(f"{where}: the utterance must be text, got {excerpt(utt)}")
        if utt is not None and not utt.strip():
            raise InputError(f"{where}: empty utterance (omit 'utterance' for a silent reaction)")
        if utt is not None:
            try:
                check_utterance(utt)
            except InputError as exc:
                raise InputError(f"{where}: {exc}") from None
        expr = entry.get("expression", "neutral")
        if not isinstance(expr, str) or expr not in EXPRESSIONS:
            raise InputError(f"{where}: unknown expression {excerpt(expr)}; known: {', '.join(EXPRESSIONS)}")
        motion = entry.get("motion", "none")
        if not isinstance(motion, str) or motion not in known_motions:
            raise InputError(f"{where}: unknown motion {excerpt(motion)}; known: {', '.join(known_motions)}")
        table[g] = Reaction(g, utt, expr, motion)
    idle = raw.get("idle") or {}
    if not isinstance(idle, dict):
        raise InputError(f"{p}: 'idle' must be a mapping (amplitude_m, period_s)")
    amp, period = idle.get("amplitude_m", 0.015), idle.get("period_s", 5.0)
    for name, v, lo, hi in (("amplitude_m", amp, 0.0, 0.1), ("period_s", period, 0.5, 60.0)):
        f = finite_float(v)
        if f is None or not lo <= f <= hi:
            raise InputError(f"{p}: idle.{name} must be a number in [{lo}, {hi}], got {excerpt(v)}")
    return ReactionTable(table, gestures, float(amp), float(period), str(p),
                         _aliases(p, raw.get("aliases"), table, gestures), motions)


def _aliases(p: Path, raw: Any, table: dict[str, Reaction], gestures: tuple[str, ...]) -> dict[str, str]:
    """The validated ``aliases`` section: recognised label -> table gesture."""
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise InputError(f"{p}: 'aliases' must be a mapping recognised label -> table gesture")
    if len(raw) > MAX_ALIASES:
        raise InputError(f"{p}: {len(raw):,} aliases (at most {MAX_ALIASES:,})")
    out: dict[str, str] = {}
    for label, target in raw.items():
        why = _name_problem(label)
        if why:
            raise InputError(f"{p}: aliases: a recognised label {why}")
        where = f"{p}: aliases.{label}"
        if label in gestures:
            raise InputError(f"{where}: {label!r} is one of the table's own gestures; an alias cannot shadow it")
        if not isinstance(target, str) or target not in table:
            raise InputError(f"{where}: {excerpt(target)} is not a gesture the table answers; answered: "
                             f"{shorten(', '.join(table), 300)}")
        out[label] = target
    return out
