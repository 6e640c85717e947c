"""The robot's behaviour over time: idle sway between reactions, a reaction (speech, expression, arm motion) per
recognised gesture, and a safe stop.

Arm motions come from the reaction table's motion library (:mod:`handsyn.social.motions`): each is a curve of hand
targets blended from wherever the hands are, tracked by the dual-arm QP, ending at the rest hands, where the idle
sway fades back in (the arms never detour to the safe posture or stop between reactions).

:class:`BehaviourEngine` is stepped at the control rate (``dt``, default 10 ms) with the stream's own time: it
never reads the wall clock, so a recording replayed at any speed gives the same commands. A gesture arriving
while a reaction plays is counted and ignored; a gesture the table does not answer is counted and ignored.
Every command passes the robot's :class:`SafetyFilter`.

The handshake follows the person's hand (:class:`~handsyn.social.follow.HandshakeFollower`): the engine is fed
every skeleton frame's hand (:meth:`BehaviourEngine.observe_hand`) and the handshake steps with it, asking the
person to come closer (spoken, with its visemes) when the hand is out of reach, holding and then going to the
safe posture when the person is lost. ``follow=False``, or an engine never fed a frame, plans it once toward the
hand at recognition time instead (:func:`~handsyn.social.handshake.plan_handshake`, as before).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handsyn.atomic import atomic_write_text
from handsyn.robots.dual_arm import DualArmIK
from handsyn.robots.safety import SafetyFilter
from handsyn.social.follow import ArmReach, HandshakeFollower, HandTracker, arm_reach
from handsyn.social.handshake import plan_handshake
from handsyn.social.lipsync import VISEMES, VisemeTrack, schedule_visemes
from handsyn.social.motions import min_jerk, motion_targets
from handsyn.social.reactions import Reaction, ReactionTable
from handsyn.social.speech import Utterance, synthesize

__all__ = ["BehaviourEngine", "SpokenLine", "DEFAULT_PERSON_HAND"]

DEFAULT_PERSON_HAND = np.array([0.45, -0.2, 1.05])   # m, robot frame: where a person offers a hand by default
MAX_UNANSWERED_NAMES = 100          # distinct unanswered labels counted by name; the rest under OTHER_UNANSWERED
OTHER_UNANSWERED = "(other labels)"
IDLE_FADE_S = 1.0                   # the idle sway fades in over this after a motion ends at rest, s


@dataclass(frozen=True)
class SpokenLine:
    """One utterance placed on the timeline at ``start`` s."""

    start: float
    utterance: Utterance
    visemes: VisemeTrack


@dataclass
class _Motion:
    commands: np.ndarray          # (n, n_joints) rad, one per control step
    gesture: str


@dataclass
class BehaviourEngine:
    """Reactions and idle behaviour of the dual-arm social robot, one control step at a time.

    Parameters
    ----------
    table : ReactionTable
    ik : DualArmIK, optional
    dt : float
        Control step, s.
    speak : bool
        Synthesise the utterances (espeak-ng); without it, reactions are silent.
    follow : bool
        The handshake follows the live hand (default) or goes to the hand at recognition time.
    """

    table: ReactionTable
    ik: DualArmIK = field(default_factory=lambda: DualArmIK("dual_iiwa"))
    dt: float = 0.01
    speak: bool = True
    follow: bool = True
    t: float = 0.0
    ignored_busy: int = 0
    ignored_unknown: int = 0
    unanswered: dict[str, int] = field(default_factory=dict)
    events: list[dict[str, object]] = field(default_factory=list)
    lines: list[SpokenLine] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    commands: list[np.ndarray] = field(default_factory=list)
    expressions: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        spec = self.ik.spec
        self.q = spec.safe.copy()
        self.safety = SafetyFilter(spec, initial=self.q)
        self.rest_hands = self.ik.hands(self.q)
        self._motion: _Motion | None = None
        self._k = 0
        self._busy_until = -1.0
        self._expression = "neutral"
        self._safe_mode = False
        rng = np.random.default_rng(0)
        self._idle_phase = rng.uniform(0, 2 * np.pi, size=(2, 3, 3))
        self._idle_since = -IDLE_FADE_S   # the sway runs at full amplitude from the start
        self.tracker = HandTracker()
        self._follower: HandshakeFollower | None = None
        self._follow_event: dict[str, object] | None = None
        self._reach: ArmReach | None = None
        self._follow_speech = 0.0

    def observe_hand(self, t: float, hand: np.ndarray | None) -> None:
        """A skeleton frame at stream time ``t``: the person's right hand (3,) m, robot frame, or None (lost)."""
        self.tracker.observe(t, hand)

    def _say(self, text: str) -> float:
        """Speak ``text`` now (when speaking); its duration, s."""
        if not self.speak:
            return 0.0
        utt = synthesize(text)
        self.lines.append(SpokenLine(self.t, utt, schedule_visemes(utt.phonemes)))
        return utt.duration

    @property
    def busy(self) -> bool:
        return self.t < self._busy_until

    def on_gesture(self, label: str, person_hand: np.ndarray | None = None,
                   score: float | None = None) -> Reaction | None:
        """A recognised gesture (a table gesture or an alias) at the current time; returns the reaction started
        (None: ignored; labels the table does not answer are counted by name in ``unanswered``, the first
        :data:`MAX_UNANSWERED_NAMES` of them, the rest together under :data:`OTHER_UNANSWERED`)."""
        reaction = self.table.get(label)
        if reaction is None:
            self.ignored_unknown += 1
            if label not in self.unanswered and len(self.unanswered) >= MAX_UNANSWERED_NAMES:
                label = OTHER_UNANSWERED   # a stream of ever new labels must not grow the counts for ever
            self.unanswered[label] = self.unanswered.get(label, 0) + 1
            return None
        if self.busy or self._safe_mode:
            self.ignored_busy += 1
            return None
        duration = self._say(reaction.utterance) if reaction.utterance else 0.0
        self._motion_info: dict[str, object] = {}
        # following needs the skeleton stream (observe_hand); without one, the plan to the given hand, as before
        following = reaction.motion == "handshake" and self.follow and self.tracker.t is not None
        if following:
            if self._reach is None:
                self._reach = arm_reach(self.ik)
            self._follower = HandshakeFollower(self.ik, self.tracker, self.q, t0=self.t, dt=self.dt,
                                               reach=self._reach)
            self._busy_until = np.inf   # until the follower is done
        else:
            motion = self._plan(reaction, person_hand)
            if motion is not None:
                self._motion, self._k = motion, 0
                duration = max(duration, len(motion.commands) * self.dt)
            self._busy_until = self.t + max(duration, 1.0)
        self._expression = reaction.expression
        recognised: dict[str, object] = {} if label == reaction.gesture else {"label": label}
        if score is not None:
            recognised["score"] = round(float(score), 4)
        event = {"t": round(self.t, 3), "gesture": reaction.gesture, **recognised, "utterance": reaction.utterance,
                 "expression": reaction.expression, "motion": reaction.motion,
                 "duration_s": round(max(duration, 1.0), 3), **self._motion_info}
        self.events.append(event)
        if following:
            self._follow_event, self._follow_speech = event, duration
        return reaction

    def _follow_step(self) -> np.ndarray:
        """One step of the following handshake; on its end, its summary goes into the reaction's event."""
        fol = self._follower
        assert fol is not None
        target = fol.step(self.q, self.t + self.dt)
        for text in fol.say:
            self._say(text)
        fol.say.clear()
        if fol.done:
            self._finish_follow()
        return target

    def _finish_follow(self) -> None:
        fol, ev = self._follower, self._follow_event
        if fol is None:
            return
        if ev is not None:
            ev["handshake"] = {"follow": True, "reached": fol.reach_time is not None,
                               "reach_time_s": None if fol.reach_time is None else round(fol.reach_time, 3),
                               "come_closer": [e["t"] for e in fol.events if e["event"] == "come_closer"],
                               "events": fol.events, "infeasible_qp_steps": fol.infeasible_steps}
            ev["duration_s"] = round(max(self.t + self.dt - float(ev["t"]), self._follow_speech, 1.0), 3)
        self._follower, self._follow_event = None, None
        self._busy_until = self.t + self.dt

    def _plan(self, reaction: Reaction, person_hand: np.ndarray | None) -> _Motion | None:
        if reaction.motion == "none":
            return None
        if reaction.motion == "handshake":
            hand = DEFAULT_PERSON_HAND if person_hand is None else np.asarray(person_hand, dtype=float)
            plan = plan_handshake(hand, ik=self.ik, dt=self.dt, start=self.q)
            self._motion_info = {"handshake": plan.summary()}
            return _Motion(plan.commands, reaction.gesture)
        motion = self.table.motions[reaction.motion]
        start = self.ik.hands(self.q)
        targets = motion_targets(motion, self.rest_hands, start, self.dt)
        self._motion_info = {"motion_s": round(motion.duration, 3)}
        return _Motion(self._track(targets), reaction.gesture)

    def _track(self, targets: np.ndarray) -> np.ndarray:
        """The QP's postures tracking hand targets (n, 2, 3) m, one per control step, through a safety filter."""
        q = self.q.copy()
        safety = SafetyFilter(self.ik.spec, initial=q)
        out = np.empty((len(targets), self.ik.spec.n_joints))
        for i, tg in enumerate(targets):
            q = safety(self.ik.step(q, tg, self.dt).posture, self.dt)
            out[i] = q
        return out

    def _idle_target(self) -> np.ndarray:
        """Rest hand positions plus a smooth sway (three incommensurate sines per axis), faded in over
        :data:`IDLE_FADE_S` after a motion ends at rest, so the hands never jump or stop."""
        a, period = self.table.idle_amplitude, self.table.idle_period
        w = 2 * np.pi / period * np.array([1.0, 1.7, 2.9])
        s = np.sin(w[None, None, :] * self.t + self._idle_phase).sum(axis=2) / 3.0
        fade = float(min_jerk(np.array((self.t - self._idle_since) / IDLE_FADE_S)))
        return self.rest_hands + fade * a * s

    def step(self) -> np.ndarray:
        """Advance one control step; returns the safe command (n_joints,) rad."""
        if self._safe_mode:
            target = self.ik.spec.safe
        elif self._follower is not None:
            target = self._follow_step()
        elif self._motion is not None:
            target = self._motion.commands[self._k]
            self._k += 1
            if self._k >= len(self._motion.commands):
                self._motion = None
                self._idle_since = self.t + self.dt
        else:
            target = self.ik.step(self.q, self._idle_target(), self.dt).posture
        if not self.busy:
            self._expression = "neutral"
        self.q = self.safety(target, self.dt)
        self.t += self.dt
        self.times.append(self.t)
        self.commands.append(self.q.copy())
        self.expressions.append(self._expression)
        return self.q

    def run_until(self, t: float) -> None:
        """Step until the engine's clock reaches ``t`` s (stream time)."""
        while self.t + self.dt <= t + 1e-9:
            self.step()

    def go_safe(self, reason: str) -> None:
        """Abort any motion and send the arms to the safe posture (rate-limited), e.g. when perception is lost."""
        self._safe_mode = True
        self._motion = None
        self._finish_follow()
        self.events.append({"t": round(self.t, 3), "safe": reason})

    def settle(self, max_s: float = 10.0) -> None:
        """Finish the running reaction (bounded by ``max_s``), then reach the safe posture."""
        end = self.t + max_s
        while (self.busy or self._motion is not None) and self.t < end:
            self.step()
        self._finish_follow()
        self._safe_mode = True
        while np.abs(self.q - self.ik.spec.safe).max() > 1e-9 and self.t < end + 5.0:
            self.step()

    # ---- outputs ---------------------------------------------------------------------------------------------
    def audio(self) -> tuple[np.ndarray, int]:
        """All utterances mixed at their start times: int16 mono samples and the sample rate."""
        rate = self.lines[0].utterance.sample_rate if self.lines else 22050
        n = int(np.ceil(max([self.t] + [ln.start + ln.utterance.duration for ln in self.lines]) * rate))
        mix = np.zeros(n, dtype=np.int32)
        for ln in self.lines:
            i = int(round(ln.start * rate))
            a = ln.utterance.audio.astype(np.int32)[: n - i]
            mix[i:i + len(a)] += a
        return np.clip(mix, -32768, 32767).astype(np.int16), rate

    def write_visemes(self, path: str | os.PathLike[str]) -> Path:
        """``time_s,viseme,weight`` over the whole run (the mouth rests between utterances)."""
        rows = ["time_s,viseme,weight"]
        for ln in self.lines:
            tr = ln.visemes
            for t, w in zip(tr.times, tr.weights):
                rows += [f"{ln.start + t:.4f},{VISEMES[i]},{w[i]:.6f}" for i in np.flatnonzero(w > 0)]
        atomic_write_text(path, "\n".join(rows) + "\n")
        return Path(path)
