"""Mapping + safety filter: the one object a loop asks for the next safe robot command."""
from __future__ import annotations

import logging
import os

import numpy as np

from handsyn.errors import InputError
from handsyn.hand.state import HandState
from handsyn.robots.mapping import DirectionRetargeting, JointMapping, PLSMapping, SynergyMapping, VectorRetargeting
from handsyn.robots.mapping.base import Mapping
from handsyn.robots.safety import SafetyFilter
from handsyn.robots.spec import RobotSpec, resolve_mjcf

__all__ = ["RobotCommander", "make_mapping", "resolve_mapping", "MAPPINGS"]

log = logging.getLogger(__name__)

MAPPINGS: tuple[str, ...] = ("joint", "synergy", "vector", "direction", "pls")


def resolve_mapping(kind: str, spec: RobotSpec, mjcf: str | os.PathLike[str] | None = None) -> str:
    """The mapping ``kind`` names: itself, or for ``default`` the robot's (YAML ``mapping``), unless that needs the
    robot's MJCF (``vector``, ``direction``) and it cannot be found: then ``joint``, with a warning saying why."""
    if kind != "default":
        return kind
    kind = spec.default_mapping
    if kind in ("vector", "direction"):
        try:
            resolve_mjcf(spec, mjcf)
        except InputError as exc:
            log.warning("robot %r: its default mapping %r needs the MJCF (%s); using the joint mapping",
                        spec.name, kind, exc)
            return "joint"
    return kind


def make_mapping(kind: str, spec: RobotSpec, mjcf: str | os.PathLike[str] | None = None,
                 jit: bool | None = None) -> Mapping:
    """Build a mapping by name: ``joint``, ``synergy`` (Eq. 8 on the synthetic gestures), ``vector``,
    ``direction`` (fingertip directions near the joint mapping, :class:`handsyn.robots.mapping.DirectionRetargeting`)
    or ``pls:LAW_FILE`` (a PLS control law, :class:`handsyn.robots.mapping.pls.PLSMapping`); ``default``: the
    robot's own (:func:`resolve_mapping`).

    ``jit`` picks the vector and direction mappings' compiled solve (default: unless ``HANDSYN_NO_JIT``) or, False,
    their NumPy reference; the other mappings ignore it."""
    kind = resolve_mapping(kind, spec, mjcf)
    if kind == "pls" or kind.startswith("pls:"):
        law = kind[4:]
        if not law:
            raise InputError("the pls mapping needs a control-law file: --mapping pls --law LAW "
                             "(written by `handsyn pls fit`)")
        return PLSMapping(spec, law)
    if kind == "joint":
        return JointMapping(spec)
    if kind == "synergy":
        return SynergyMapping.from_gestures(spec)
    if kind == "vector":
        return VectorRetargeting(spec, mjcf=mjcf, jit=jit)
    if kind == "direction":
        return DirectionRetargeting(spec, mjcf=mjcf, jit=jit)
    raise InputError(f"unknown mapping {kind!r}; expected one of {', '.join(MAPPINGS)}")


class RobotCommander:
    """Turn hand states into safe commands; with no usable hand, hold then return to the safe posture.

    Parameters
    ----------
    mapping : Mapping
    hold_s : float
        After the last good hand, hold the last command this long before moving to the safe posture, s.
    """

    def __init__(self, mapping: Mapping, hold_s: float = 0.5) -> None:
        self.mapping = mapping
        self.spec = mapping.spec
        self.filter = SafetyFilter(mapping.spec)
        self.hold_s = float(hold_s)
        self.since_hand = 0.0
        self.mapping_errors = 0

    def command(self, state: HandState | None, dt: float) -> np.ndarray:
        """Next safe command (n_joints,) rad, ``dt`` s after the previous one; ``state`` None = no hand."""
        if state is not None:
            try:
                target = self.mapping.map(state)
            except (InputError, np.linalg.LinAlgError, FloatingPointError):
                self.mapping_errors += 1
                target = None
            if target is not None and np.all(np.isfinite(target)):
                self.since_hand = 0.0
                return self.filter(target, dt)
            self.mapping_errors += target is not None
        was_holding = self.since_hand < self.hold_s
        self.since_hand += max(float(dt), 0.0) if np.isfinite(dt) else 0.0
        if self.since_hand < self.hold_s:
            return self.filter(self.filter.last, dt)
        if was_holding:
            # the hand is gone: when it comes back, its first postures must not be averaged with old ones
            self.mapping.reset()
        return self.filter.toward_safe(dt)
