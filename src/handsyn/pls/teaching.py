"""A person teaches the robot's postures: paired human / robot postures chosen by a person (Wu & Asada, paper 001).

In paper 001 the pairs that train the PLS control law were picked by the person wearing the device: for each posture
of their own hand they chose the posture the robot fingers should take. :class:`TeachingSession` is that procedure
as a small command language, so it runs at a terminal beside a camera, from a script, or from a live view:

==================================  ===================================================================================
``at T``                            (a recording) look at the person's hand at time T, s
``set JOINT DEG [JOINT DEG ...]``   put robot joints at DEG degrees (clamped to the joint's limits, said so)
``nudge JOINT DEG``                 move a robot joint by DEG degrees
``pose NAME``                       the robot's ``neutral``, ``reference`` or ``safe`` posture
``guess``                           the posture an existing mapping gives for the person's hand now (then correct it)
``capture``                         pair the person's steady hand now with the robot posture now
``undo``                            drop the last pair
``show``                            print the robot posture and the pairs so far
==================================  ===================================================================================

Angles are typed in degrees; robot postures are stored in radians and the human joint angles in degrees, the columns
``handsyn pls pair`` writes, so ``handsyn pls fit`` reads a taught session as it reads computed pairs.

A capture needs a steady hand: at least :attr:`TeachingSession.min_frames` frames with a hand within
:attr:`TeachingSession.window_s` of the moment, and no human joint moving more than :attr:`TeachingSession.max_std_deg`
(standard deviation, degrees) over them; otherwise it is refused with the reason, and nothing is paired.
"""
from __future__ import annotations

import math
import shlex
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from handsyn.errors import InputError, excerpt
from handsyn.robots.spec import RobotSpec

__all__ = ["TeachingSession", "TaughtPair", "HandSample"]

_POSTURE_NAMES = ("neutral", "reference", "safe")


@dataclass(frozen=True)
class HandSample:
    """The person's hand in one frame: time (s), the human joint angles (deg, ``handsyn.hand.HUMAN_ANGLES`` order)
    and, for the ``guess`` command, whatever the mapping reads (e.g. the hand's state)."""

    t: float
    angles_deg: np.ndarray
    hand: object = None


@dataclass(frozen=True)
class TaughtPair:
    """One taught pair: the person's mean hand angles (deg) over ``frames`` steady frames ending at ``t`` (s), their
    largest standard deviation (deg), and the robot posture (rad) the person set."""

    t: float
    human_deg: np.ndarray
    robot_rad: np.ndarray
    frames: int
    spread_deg: float


class TeachingSession:
    """The state of a teaching session: the robot posture being set, the person's recent hand, the pairs so far.

    Parameters
    ----------
    spec : RobotSpec
        The robot being taught; postures start at its ``neutral`` one.
    guess : callable, optional
        ``guess(sample: HandSample) -> robot posture (n_joints,) rad``: the ``guess`` command's starting point (e.g.
        an existing mapping on the newest steady frame's hand); without it ``guess`` is refused.
    window_s : float
        A capture averages the frames with a hand in the last ``window_s`` seconds (default 0.3).
    min_frames : int
        Fewest frames with a hand in that window (default 3).
    max_std_deg : float
        Largest standard deviation of any human joint over the window, deg (default 6): a moving hand is no posture.
    history_s : float
        How much of the person's hand is kept (a live source), s.
    """

    def __init__(self, spec: RobotSpec, guess: Callable[[HandSample], np.ndarray] | None = None,
                 window_s: float = 0.3, min_frames: int = 3, max_std_deg: float = 6.0,
                 history_s: float = 5.0) -> None:
        if not (window_s > 0 and min_frames >= 1 and max_std_deg > 0 and history_s >= window_s):
            raise InputError(f"teaching: window_s {window_s}, min_frames {min_frames}, max_std_deg {max_std_deg} and "
                             f"history_s {history_s} must be positive (history at least the window)")
        self.spec = spec
        self.guess_fn = guess
        self.window_s, self.min_frames, self.max_std_deg, self.history_s = window_s, min_frames, max_std_deg, history_s
        self.q = np.array(spec.neutral, dtype=float)
        self.pairs: list[TaughtPair] = []
        self._hand: deque[HandSample] = deque()
        self._recording: list[HandSample] | None = None   # a whole recording: ``at T`` looks into it
        self.now: float | None = None                     # the moment ``capture`` reads (None: the newest frame)

    # ---- the person's hand ----------------------------------------------------------------------------------
    def observe(self, sample: HandSample) -> bool:
        """A live frame with a hand (times increasing); frames older than ``history_s`` are forgotten. Returns
        False (and keeps nothing) for a frame with non-finite values."""
        a = np.asarray(sample.angles_deg, dtype=float)
        if a.ndim != 1 or not np.all(np.isfinite(a)) or not math.isfinite(sample.t):
            return False   # a bad frame is no posture; the live source counts it
        t = float(sample.t)
        self._hand.append(HandSample(t, a, sample.hand))
        while self._hand and self._hand[0].t < t - self.history_s:
            self._hand.popleft()
        return True

    def load_recording(self, samples: list[HandSample]) -> None:
        """A whole recording of the person's hand (sorted by time): ``at T`` picks the moment."""
        if not samples:
            raise InputError("teaching: the recording has no frame with a usable hand")
        self._recording = sorted(samples, key=lambda s: s.t)
        self.now = self._recording[-1].t

    def _window(self) -> list[HandSample]:
        src = self._recording if self._recording is not None else list(self._hand)
        if not src:
            return []
        end = src[-1].t if self.now is None else self.now
        return [s for s in src if end - self.window_s - 1e-9 <= s.t <= end + 1e-9]

    # ---- commands -------------------------------------------------------------------------------------------
    def execute(self, line: str) -> str:
        """Run one command line; returns what to tell the person.

        Raises
        ------
        InputError
            An unknown command, joint or posture, a bad number, a capture without a steady hand (naming why).
        """
        try:
            words = shlex.split(line, comments=True)
        except ValueError as exc:
            raise InputError(f"teaching: cannot read {excerpt(line)}: {exc}") from None
        if not words:
            return ""
        cmd, args = words[0].lower(), words[1:]
        handler = {"at": self._at, "set": self._set, "nudge": self._nudge, "pose": self._pose,
                   "guess": self._guess, "capture": self._capture, "undo": self._undo, "show": self._show}.get(cmd)
        if handler is None:
            raise InputError(f"teaching: unknown command {excerpt(cmd)}; commands: at, set, nudge, pose, guess, "
                             f"capture, undo, show")
        return handler(args)

    def _at(self, args: list[str]) -> str:
        if self._recording is None:
            raise InputError("teaching: 'at T' needs a recording (--landmarks or a video --source); a camera is now")
        if len(args) != 1:
            raise InputError("teaching: 'at' takes one time in seconds, e.g. 'at 2.5'")
        t = _number(args[0], "at")
        first, last = self._recording[0].t, self._recording[-1].t
        if not first - self.window_s <= t <= last + self.window_s:
            raise InputError(f"teaching: 'at {args[0]}' is outside the recording's hands ({first:.2f} to {last:.2f} s)")
        self.now = t
        return f"at {t:.2f} s: {len(self._window())} frame(s) with a hand in the last {self.window_s:g} s"

    def _set(self, args: list[str]) -> str:
        if not args or len(args) % 2:
            raise InputError("teaching: 'set' takes JOINT DEG pairs, e.g. 'set rt_j2 40 rf_j2 60'")
        q = self.q.copy()
        for name, value in zip(args[::2], args[1::2]):
            q[self._joint(name)] = math.radians(_number(value, f"set {name}"))
        return self._move_to(q)

    def _nudge(self, args: list[str]) -> str:
        if len(args) != 2:
            raise InputError("teaching: 'nudge' takes JOINT DEG, e.g. 'nudge rf_j3 -5'")
        q = self.q.copy()
        q[self._joint(args[0])] += math.radians(_number(args[1], f"nudge {args[0]}"))
        return self._move_to(q)

    def _pose(self, args: list[str]) -> str:
        if len(args) != 1 or args[0] not in _POSTURE_NAMES:
            raise InputError(f"teaching: 'pose' takes one of {', '.join(_POSTURE_NAMES)}")
        return self._move_to(self.spec.posture(args[0]))

    def _guess(self, args: list[str]) -> str:
        if self.guess_fn is None:
            raise InputError("teaching: 'guess' needs a mapping (--guess MAPPING)")
        _, last = self._steady()
        q = np.asarray(self.guess_fn(last), dtype=float)
        if q.shape != self.q.shape or not np.all(np.isfinite(q)):
            raise InputError("teaching: the mapping gave no usable posture for this hand")
        return self._move_to(q)

    def _joint(self, name: str) -> int:
        if name not in self.spec.joints:
            raise InputError(f"teaching: robot {self.spec.name!r} has no joint {excerpt(name)}; joints: "
                             f"{', '.join(self.spec.joints)}")
        return self.spec.joints.index(name)

    def _move_to(self, q: np.ndarray) -> str:
        clipped = np.clip(q, self.spec.lower, self.spec.upper)
        notes = [f"{j} clamped to {math.degrees(c):.1f} deg (limits {math.degrees(lo):.1f}..{math.degrees(hi):.1f})"
                 for j, v, c, lo, hi in zip(self.spec.joints, q, clipped, self.spec.lower, self.spec.upper)
                 if abs(v - c) > 1e-9]
        self.q = clipped
        return "; ".join(["robot " + self.posture_text()] + notes)

    def _steady(self) -> tuple[np.ndarray, HandSample]:
        w = self._window()
        if len(w) < self.min_frames:
            raise InputError(f"teaching: no steady hand: {len(w)} frame(s) with a hand in the last "
                             f"{self.window_s:g} s, need {self.min_frames}")
        A = np.stack([s.angles_deg for s in w])
        spread = A.std(axis=0)
        if spread.max() > self.max_std_deg:
            raise InputError(f"teaching: the hand is moving (a joint varies by {spread.max():.1f} deg, at most "
                             f"{self.max_std_deg:g}): hold the posture and capture again")
        return A.mean(axis=0), w[-1]

    def _capture(self, args: list[str]) -> str:
        human, last = self._steady()
        w = self._window()
        spread = float(np.stack([s.angles_deg for s in w]).std(axis=0).max())
        self.pairs.append(TaughtPair(last.t, human, self.q.copy(), len(w), spread))
        return f"pair {len(self.pairs)}: hand at {last.t:.2f} s ({len(w)} frames, spread {spread:.1f} deg) -> " \
               f"robot {self.posture_text()}"

    def _undo(self, args: list[str]) -> str:
        if not self.pairs:
            raise InputError("teaching: no pair to undo")
        self.pairs.pop()
        return f"dropped the last pair; {len(self.pairs)} left"

    def _show(self, args: list[str]) -> str:
        return f"robot {self.posture_text()}; {len(self.pairs)} pair(s)"

    def posture_text(self) -> str:
        """The robot posture now, ``joint deg`` pairs."""
        return " ".join(f"{j} {math.degrees(v):.1f}" for j, v in zip(self.spec.joints, self.q))

    # ---- the pairs ------------------------------------------------------------------------------------------
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Human angles (n, n_angles) deg, robot postures (n, n_joints) rad, capture times (n,) s."""
        if not self.pairs:
            raise InputError("teaching: no pair captured")
        return (np.stack([p.human_deg for p in self.pairs]), np.stack([p.robot_rad for p in self.pairs]),
                np.array([p.t for p in self.pairs]))


def _number(text: str, where: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"teaching: {excerpt(where)} needs a number, got {excerpt(text)}") from None
    if not math.isfinite(v) or abs(v) > 1e6:
        raise InputError(f"teaching: {excerpt(where)} needs a finite number (at most 1e6), got {excerpt(text)}")
    return v
