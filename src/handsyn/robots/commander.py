"""Mapping + safety filter: the one object a loop asks for the next safe robot command."""
from __future__ import annotations

import logging
import os

import numpy as np

from handsyn.errors import InputError
from handsyn.hand.state import HandState
from handsyn.pls.mapping import PLSMapping
from handsyn.robots import mapping as mappings  # lazy: a mapping's module (MuJoCo for vector, direction) on first use
from handsyn.robots.mapping.base import Mapping
from handsyn.robots.safety import SafetyFilter
from handsyn.robots.spec import RobotSpec, resolve_mjcf
from handsyn.synergies.user_model import UserSynergyModel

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
    ``synergy:USER_FILE`` (Eq. 8 from one person's synergies, :meth:`SynergyMapping.from_user`),
    ``direction`` (fingertip directions near the joint mapping, :class:`handsyn.robots.mapping.DirectionRetargeting`)
    or ``pls:LAW_FILE`` (a PLS control law, :class:`handsyn.pls.PLSMapping`); ``default``: the
    robot's own (:func:`resolve_mapping`).

    ``jit`` picks each mapping's compiled per-frame code (default: unless ``HANDSYN_NO_JIT``) or, False, its NumPy
    reference (the PLS mapping has only NumPy code)."""
    kind = resolve_mapping(kind, spec, mjcf)
    if kind == "pls" or kind.startswith("pls:"):
        law = kind[4:]
        if not law:
            raise InputError("the pls mapping needs a control-law file: --mapping pls --law LAW "
                             "(written by `handsyn pls fit`)")
        return PLSMapping(spec, law)
    if kind == "joint":
        return mappings.JointMapping(spec, jit=jit)
    if kind == "synergy":
        return mappings.SynergyMapping.from_gestures(spec, jit=jit)
    if kind.startswith("synergy:"):   # a user's synergies (handsyn synergies adapt)
        return mappings.SynergyMapping.from_user(spec, UserSynergyModel.load(kind[8:]), jit=jit)
    if kind == "vector":
        return mappings.VectorRetargeting(spec, mjcf=mjcf, jit=jit)
    if kind == "direction":
        return mappings.DirectionRetargeting(spec, mjcf=mjcf, jit=jit)
    raise InputError(f"unknown mapping {kind!r}; expected one of {', '.join(MAPPINGS)}")


class RobotCommander:
    """Turn hand states into safe commands; with no usable hand, hold then return to the safe posture.

    The one state machine of a robot's commands: the mapping's target goes through the :class:`SafetyFilter`
    (its counters and last command), and the hold timer :attr:`since_hand` runs while no target comes. A loop
    calls :meth:`command` with a :class:`~handsyn.hand.HandState`, or :meth:`command_arrays` with the arrays a
    frame gives (no state object per frame; the live loop's call).

    Parameters
    ----------
    mapping : Mapping
    hold_s : float
        After the last good hand, hold the last command this long before moving to the safe posture, s.
    jit : bool, optional
        The safety filter's compiled clamp and rate limit (default: the mapping's ``jit`` where it has one, else
        yes unless ``HANDSYN_NO_JIT`` is set); False: its NumPy reference (same commands).
    """

    def __init__(self, mapping: Mapping, hold_s: float = 0.5, jit: bool | None = None) -> None:
        self.mapping = mapping
        self.spec = mapping.spec
        self.filter = SafetyFilter(mapping.spec, jit=getattr(mapping, "jit", None) if jit is None else jit)
        self.hold_s = float(hold_s)
        self.since_hand = 0.0
        self.mapping_errors = 0

    def command(self, state: HandState | None, dt: float) -> np.ndarray:
        """Next safe command (n_joints,) rad, ``dt`` s after the previous one; ``state`` None = no hand."""
        if state is None:
            return self.no_hand(dt)
        return self.command_arrays(state.landmarks, state.angles_deg, state.handedness, dt)

    def command_arrays(self, landmarks: np.ndarray, angles_deg: np.ndarray, handedness: str | None,
                       dt: float) -> np.ndarray:
        """:meth:`command` of one hand given as arrays: ``landmarks`` (21, 3), ``angles_deg``
        (len(HUMAN_ANGLES),) deg (checked, as :class:`~handsyn.hand.HandAngles` gives them), ``handedness``.

        A target the mapping cannot give (degenerate landmarks, a singular solve, a non-finite value) counts in
        :attr:`mapping_errors` and is a frame without a hand.
        """
        try:
            target = self.mapping.map_arrays(landmarks, angles_deg, handedness)
        except (InputError, np.linalg.LinAlgError, FloatingPointError):
            self.mapping_errors += 1
            return self.no_hand(dt)
        q = self.filter.follow(target, dt)
        if q is None:
            self.mapping_errors += 1
            return self.no_hand(dt)
        self.since_hand = 0.0
        return q

    def no_hand(self, dt: float) -> np.ndarray:
        """Next safe command (n_joints,) rad with no usable hand: hold for :attr:`hold_s`, then step toward the
        safe posture (rate-limited)."""
        was_holding = self.since_hand < self.hold_s
        self.since_hand += max(float(dt), 0.0) if np.isfinite(dt) else 0.0
        if self.since_hand < self.hold_s:
            return self.filter(self.filter.last, dt)
        if was_holding:
            # the hand is gone: when it comes back, its first postures must not be averaged with old ones
            self.mapping.reset()
        return self.filter.toward_safe(dt)
