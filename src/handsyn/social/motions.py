"""The social robot's arm motions as data, blended into one another and into the idle sway (paper 004 section 5).

A motion is a list of waypoints, each the two hands' targets in the robot frame (m; ``rest``: the idle posture's
hand) reached and held for ``seconds``, optionally with a sine on one hand's coordinate (``oscillate``: a wave).
The shipped library is ``social/data/motions.yaml``; a reaction table may add or replace motions in its own
``motions:`` section (:func:`handsyn.social.reactions.load_reactions`).

The hand targets of a motion (:func:`motion_targets`) are blended: each waypoint is approached along a minimum-jerk
curve from wherever the previous one left the hands, ``p(s) = p0 + (p1 - p0) (10 s^3 - 15 s^4 + 6 s^5)`` over the
first :data:`BLEND_S` (at most the waypoint's time), and an oscillation fades in and out over a quarter of its
waypoint; a motion always ends at ``rest``, where the idle sway takes over without a stop.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from handsyn.errors import InputError, excerpt

__all__ = ["Waypoint", "ArmMotion", "BUILTIN_MOTIONS", "BLEND_S", "parse_motions", "shipped_motions",
           "motion_targets", "min_jerk"]

BUILTIN_MOTIONS = ("none", "handshake")
"""Motions that are not waypoints: no motion, and the handshake (it follows the person's hand)."""
BLEND_S = 0.8
"""Longest minimum-jerk approach to a waypoint, s."""
MAX_WAYPOINTS = 50
MAX_SECONDS = 30.0
MAX_REACH_M = 3.0
_HANDS = ("left", "right")
_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Waypoint:
    """Targets of the two hands (left, right): ``(3,)`` m in the robot frame, or None for the rest hand; held for
    ``seconds``; ``oscillate``: (hand index, axis index, amplitude m, frequency Hz) or None."""

    hands: tuple[np.ndarray | None, np.ndarray | None]
    seconds: float
    oscillate: tuple[int, int, float, float] | None = None


@dataclass(frozen=True)
class ArmMotion:
    name: str
    waypoints: tuple[Waypoint, ...]

    @property
    def at_rest(self) -> bool:
        """The motion ends with both hands at rest and still."""
        last = self.waypoints[-1]
        return all(h is None for h in last.hands) and last.oscillate is None

    @property
    def duration(self) -> float:
        """Total time of the waypoints, s."""
        return float(sum(w.seconds for w in self.waypoints))


def min_jerk(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile ``10 s^3 - 15 s^4 + 6 s^5`` of ``s`` in [0, 1] (clipped): 0 -> 0, 1 -> 1, zero
    velocity and acceleration at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


def _number(v: Any, where: str, lo: float, hi: float) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)) \
            or not lo <= float(v) <= hi:
        raise InputError(f"{where} must be a number in [{lo:g}, {hi:g}], got {excerpt(v)}")
    return float(v)


def _hand(v: Any, where: str) -> np.ndarray | None:
    if v == "rest":
        return None
    if not isinstance(v, list) or len(v) != 3:
        raise InputError(f"{where} must be 'rest' or [x, y, z] in metres, got {excerpt(v)}")
    return np.array([_number(c, f"{where}[{i}]", -MAX_REACH_M, MAX_REACH_M) for i, c in enumerate(v)])


def _waypoint(raw: Any, where: str) -> Waypoint:
    if not isinstance(raw, dict):
        raise InputError(f"{where} must be a mapping with hands, seconds (and oscillate), got {excerpt(raw)}")
    extra = sorted(str(k)[:40] for k in raw if k not in ("hands", "seconds", "oscillate"))
    if extra:
        raise InputError(f"{where}: unknown keys {', '.join(extra[:10])} (hands, seconds, oscillate)")
    if "hands" not in raw or "seconds" not in raw:
        raise InputError(f"{where} needs hands and seconds")
    h = raw["hands"]
    if h == "rest":
        hands: tuple[np.ndarray | None, np.ndarray | None] = (None, None)
    elif isinstance(h, list) and len(h) == 2:
        hands = (_hand(h[0], f"{where}.hands[0] (left)"), _hand(h[1], f"{where}.hands[1] (right)"))
    else:
        raise InputError(f"{where}.hands must be 'rest' or [left, right], each 'rest' or [x, y, z], got {excerpt(h)}")
    seconds = _number(raw["seconds"], f"{where}.seconds", 0.05, MAX_SECONDS)
    osc = raw.get("oscillate")
    oscillate = None
    if osc is not None:
        if not isinstance(osc, dict) or set(osc) != {"hand", "axis", "amplitude_m", "hz"}:
            raise InputError(f"{where}.oscillate must be a mapping of hand, axis, amplitude_m, hz, got {excerpt(osc)}")
        if osc["hand"] not in _HANDS or osc["axis"] not in _AXES:
            raise InputError(f"{where}.oscillate: hand must be left or right and axis x, y or z, got "
                             f"{excerpt(osc['hand'])}, {excerpt(osc['axis'])}")
        oscillate = (_HANDS.index(osc["hand"]), _AXES.index(osc["axis"]),
                     _number(osc["amplitude_m"], f"{where}.oscillate.amplitude_m", 0.0, 0.3),
                     _number(osc["hz"], f"{where}.oscillate.hz", 0.05, 5.0))
    return Waypoint(hands, seconds, oscillate)


def parse_motions(raw: Any, where: str) -> dict[str, ArmMotion]:
    """Validate a ``motions`` mapping (name -> list of waypoints); every problem is an :class:`InputError` naming
    ``where``, the motion and the waypoint. A motion that does not end at ``rest`` gets a 1.5 s return to it."""
    if not isinstance(raw, dict) or not raw:
        raise InputError(f"{where}: 'motions' must be a non-empty mapping of name -> waypoints")
    out: dict[str, ArmMotion] = {}
    for name, wps in raw.items():
        if not isinstance(name, str) or not name.isidentifier() or len(name) > 40:
            raise InputError(f"{where}: motions: a motion name must be an identifier of at most 40 characters, "
                             f"got {excerpt(name)}")
        if name in BUILTIN_MOTIONS:
            raise InputError(f"{where}: motions.{name}: {name!r} is built in and cannot be redefined")
        if not isinstance(wps, list) or not 1 <= len(wps) <= MAX_WAYPOINTS:
            raise InputError(f"{where}: motions.{name} must be a list of 1-{MAX_WAYPOINTS} waypoints")
        points = [_waypoint(w, f"{where}: motions.{name}[{i}]") for i, w in enumerate(wps)]
        last = points[-1]
        if any(h is not None for h in last.hands) or last.oscillate is not None:
            points.append(Waypoint((None, None), 1.5))
        out[name] = ArmMotion(name, tuple(points))
    return out


def shipped_motions() -> dict[str, ArmMotion]:
    """The shipped library, ``social/data/motions.yaml``."""
    p = Path(str(resources.files("handsyn.social") / "data" / "motions.yaml"))
    with p.open(encoding="utf-8") as f:
        raw = yaml.safe_load(f)
    return parse_motions(raw.get("motions") if isinstance(raw, dict) else None, str(p))


def motion_targets(motion: ArmMotion, rest: np.ndarray, start: np.ndarray, dt: float) -> np.ndarray:
    """The two hands' targets at each control step of ``motion``.

    Parameters
    ----------
    motion : ArmMotion
    rest : ndarray (2, 3)
        The rest hands (left, right), m.
    start : ndarray (2, 3)
        Where the hands are when the motion starts, m.
    dt : float
        Control step, s.

    Returns
    -------
    ndarray (n_steps, 2, 3)
        m; continuous (each waypoint approached along a minimum-jerk curve), ending at ``rest``.
    """
    rest = np.asarray(rest, dtype=float).reshape(2, 3)
    prev = np.asarray(start, dtype=float).reshape(2, 3).copy()
    out = []
    for w in motion.waypoints:
        goal = np.stack([rest[i] if h is None else h for i, h in enumerate(w.hands)])
        n = max(1, int(round(w.seconds / dt)))
        t = (np.arange(1, n + 1) * dt)
        s = min_jerk(t / min(BLEND_S, w.seconds))
        seg = prev[None] + (goal - prev)[None] * s[:, None, None]
        if w.oscillate is not None:
            hand, axis, amp, hz = w.oscillate
            fade = min_jerk(np.minimum(t, w.seconds - t + dt) / max(w.seconds / 4, dt))
            seg[:, hand, axis] += amp * fade * np.sin(2 * np.pi * hz * t)
        out.append(seg)
        prev = goal
    return np.concatenate(out)
