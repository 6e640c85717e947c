"""A handshake that follows the person's hand (paper 004, Fig. 13): reach it, hold it, shake it, wherever it moves.

:func:`handsyn.social.handshake.plan_handshake` plans the whole motion toward one point, the hand where it was when
the gesture was recognised; a real hand keeps moving (and is often out of the arm's reach). Here the handshake is
a controller stepped at the control rate with the live skeleton:

* :class:`HandTracker` keeps the person's hand from the skeleton frames (15-30 frames/s, some dropped): the last
  position, a smoothed velocity, and a bounded constant-velocity prediction between frames;
* :class:`HandshakeFollower` runs the phases reach -> hold -> shake -> release -> rest, each step asking the dual-arm
  QP (:class:`~handsyn.robots.dual_arm.DualArmIK`) for the right hand at the predicted person's hand with the
  hand's velocity as feed-forward (so the arm does not lag a moving hand by ``velocity / gain``). The left hand
  holds its place. The caller passes every posture it returns through the robot's
  :class:`~handsyn.robots.safety.SafetyFilter`.
* Out of reach (the hand further from the arm's shoulder than the arm reaches, :func:`arm_reach`): the arm goes as
  far as it can (the QP's best effort inside the limits) and the follower asks the person to come closer
  (:attr:`HandshakeFollower.say`, spoken by the caller), again every ``closer_repeat_s`` while it lasts; it gives
  up after ``reach_timeout_s`` without contact.
* A held hand pulled away (``release_gap`` for ``release_after_s``) is reached for again, up to ``max_reaches``.
* A lost person (no skeleton frame for ``lost_after_s``): hold the posture for ``lost_hold_s``, then go to the
  safe posture (the same rule as the hand loop); a person found again during the hold is followed on.

:func:`follow_recording` runs it against a recorded hand track and measures it (distance to the person's real
hand while holding, time to reach, the come-closer requests); ``handsyn arms handshake --skeleton`` prints that.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402  (after choosing the GL backend)
import numpy as np  # noqa: E402

from handsyn.errors import InputError, finite_float
from handsyn.robots.dual_arm import DualArmIK
from handsyn.robots.safety import SafetyFilter
from handsyn.social.handshake import plan_handshake

__all__ = ["HandTracker", "ArmReach", "arm_reach", "HandshakeFollower", "FollowResult", "follow_recording",
           "static_handshake_on_recording", "COME_CLOSER", "FOLLOW_PHASES"]

COME_CLOSER = "Please come a little closer. I cannot reach your hand."
FOLLOW_PHASES = ("reach", "hold", "shake", "release", "rest", "lost", "safe")
_MAX_HAND_SPEED = 2.0     # m/s: a faster step between two frames is a tracker glitch, not a hand


class HandTracker:
    """The person's hand from skeleton frames: last position, smoothed velocity, bounded prediction.

    Parameters
    ----------
    smoothing : float
        Weight of the newest finite-difference velocity (0-1]; the rest is the previous estimate.
    max_extrapolate_s : float
        The prediction runs on at the estimated velocity at most this long after the last frame, then stops.
    """

    def __init__(self, smoothing: float = 0.5, max_extrapolate_s: float = 0.15) -> None:
        if not (0 < smoothing <= 1 and 0 <= max_extrapolate_s <= 1):
            raise InputError(f"hand tracker: smoothing in (0, 1], extrapolation 0-1 s; got {smoothing}, "
                             f"{max_extrapolate_s}")
        self.smoothing, self.max_extrapolate_s = float(smoothing), float(max_extrapolate_s)
        self.t: float | None = None
        self.pos: np.ndarray | None = None
        self.vel = np.zeros(3)

    def observe(self, t: float, hand: np.ndarray | None) -> None:
        """A skeleton frame at stream time ``t`` s: the hand (3,) m in the robot frame, or None (not tracked)."""
        if hand is None:
            return
        p = np.asarray(hand, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            return   # an untracked hand is no observation
        if self.pos is not None and self.t is not None and t > self.t:
            v = (p - self.pos) / (t - self.t)
            if np.linalg.norm(v) <= _MAX_HAND_SPEED:
                self.vel = self.smoothing * v + (1 - self.smoothing) * self.vel
            else:             # a jump: trust the new position, not the speed
                self.vel = np.zeros(3)
        self.t, self.pos = float(t), p

    def age(self, t: float) -> float:
        """Seconds since the last observed hand (inf before the first)."""
        return np.inf if self.t is None else t - self.t

    def predict(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Predicted hand position (3,) m and velocity (3,) m/s at ``t`` (None before the first frame)."""
        if self.pos is None or self.t is None:
            return None
        ahead = min(max(t - self.t, 0.0), self.max_extrapolate_s)
        moving = t - self.t < self.max_extrapolate_s
        return self.pos + self.vel * ahead, (self.vel.copy() if moving else np.zeros(3))


@dataclass(frozen=True)
class ArmReach:
    """The arm's reach as a sphere: its shoulder (3,) m and the largest palm distance from it, m."""

    shoulder: np.ndarray
    radius: float

    def excess(self, point: np.ndarray) -> float:
        """How far ``point`` lies beyond the reach, m (negative inside)."""
        return float(np.linalg.norm(np.asarray(point) - self.shoulder)) - self.radius


def arm_reach(ik: DualArmIK, arm: int = 1, samples: int = 3000, seed: int = 0) -> ArmReach:
    """The reach of hand ``arm`` of ``ik``: the shoulder is the anchor of the arm's second joint (where the iiwa's
    first two axes cross), the radius the largest palm distance from it over ``samples`` random postures within
    the joint limits (an under-estimate by at most a few mm: the farthest postures are straight arms)."""
    s, m, d = ik.spec, ik.kin.model, ik.kin.data
    cmd = ik.qp_joints[arm * ik.arm_joints + 1]
    jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, s.joints[int(cmd)])
    d.qpos[:] = ik.kin.qpos(s.safe)
    mujoco.mj_kinematics(m, d)
    shoulder = d.xanchor[jid].copy()
    rng = np.random.default_rng(seed)
    q = rng.uniform(s.lower, s.upper, size=(samples, s.n_joints))
    r = max(float(np.linalg.norm(ik.hands(x)[arm] - shoulder)) for x in q)
    return ArmReach(shoulder, r)


class HandshakeFollower:
    """The following handshake of the right hand (``arm``), one control step at a time (see the module).

    Parameters
    ----------
    ik : DualArmIK
    tracker : HandTracker
        Fed by the caller with every skeleton frame (before and during the handshake).
    start : ndarray (n_joints,)
        The posture the robot is in, rad.
    t0 : float
        Stream time of the start, s.
    dt : float
        Control step, s.
    contact_tolerance : float
        The robot's hand holds the person's when within this, m.
    hold_s, shake_cycles, shake_hz, shake_amplitude :
        Hold (s) then shake (up and down, ``shake_amplitude`` m at ``shake_hz``), following the hand throughout.
    reach_timeout_s : float
        Give up reaching (release) after this long without contact, s.
    closer_after_s, closer_repeat_s : float
        Ask the person to come closer once the hand has been out of reach this long, and again every
        ``closer_repeat_s`` while it stays out.
    lost_after_s, lost_hold_s : float
        No skeleton frame for ``lost_after_s``: the person is lost; hold ``lost_hold_s``, then the safe posture.
    release_gap, release_after_s, max_reaches :
        A held hand pulled further away than ``release_gap`` m for ``release_after_s`` is lost contact: reach for
        it again, at most ``max_reaches`` reaches in all, then release.
    reach : ArmReach, optional
        Default :func:`arm_reach` of ``ik`` (computed once per controller).
    """

    def __init__(self, ik: DualArmIK, tracker: HandTracker, start: np.ndarray, t0: float = 0.0, dt: float = 0.01,
                 contact_tolerance: float = 0.03, hold_s: float = 1.0, shake_cycles: int = 3,
                 shake_hz: float = 2.0, shake_amplitude: float = 0.03, reach_timeout_s: float = 8.0,
                 closer_after_s: float = 0.3, closer_repeat_s: float = 4.0, lost_after_s: float = 0.35,
                 lost_hold_s: float = 0.5, release_gap: float = 0.10, release_after_s: float = 0.3,
                 max_reaches: int = 3, arm: int = 1, reach: ArmReach | None = None) -> None:
        nums = {"dt": dt, "contact_tolerance": contact_tolerance, "hold_s": hold_s, "shake_hz": shake_hz,
                "reach_timeout_s": reach_timeout_s, "closer_after_s": closer_after_s,
                "closer_repeat_s": closer_repeat_s, "lost_after_s": lost_after_s, "lost_hold_s": lost_hold_s}
        bad = [k for k, v in nums.items() if not (finite_float(v) is not None and v >= 0)]
        if bad or dt <= 0 or shake_hz <= 0 or contact_tolerance <= 0 or not 0 <= shake_amplitude <= 0.2 \
                or shake_cycles < 0:
            raise InputError(f"handshake: {', '.join(bad) or 'dt, shake_hz, contact_tolerance'} must be finite "
                             f"and > 0 (amplitude 0-0.2 m, cycles >= 0)")
        self.ik, self.tracker, self.dt = ik, tracker, float(dt)
        self.arm = int(arm)
        self.reach = reach if reach is not None else arm_reach(ik, self.arm)
        self.contact_tolerance, self.hold_s = float(contact_tolerance), float(hold_s)
        self.shake_s = shake_cycles / shake_hz
        self.shake_w, self.shake_amplitude = 2 * np.pi * shake_hz, float(shake_amplitude)
        self.reach_timeout_s, self.closer_after_s, self.closer_repeat_s = reach_timeout_s, closer_after_s, \
            closer_repeat_s
        self.lost_after_s, self.lost_hold_s = lost_after_s, lost_hold_s
        q = np.clip(np.asarray(start, dtype=float), ik.spec.lower, ik.spec.upper)
        hands = ik.hands(q)
        self.hold_hands = hands.copy()       # the other hand stays; the right one comes back here
        self.t0 = float(t0)
        self.phase = "reach"
        self._phase_t = self.t0
        self._resume = "reach"
        self._lost_since: float | None = None
        self._out_since: float | None = None
        self._last_closer: float | None = None
        self._contact_since: float | None = None
        self.reach_time: float | None = None
        self.say: list[str] = []
        """Lines to speak now (the caller pops them)."""
        self.events: list[dict[str, object]] = []
        self.infeasible_steps = 0
        self.contact_losses = 0
        self.release_gap, self.release_after_s, self.max_reaches = float(release_gap), float(release_after_s), \
            int(max_reaches)
        self._away_since: float | None = None
        self.done = False

    def _event(self, t: float, kind: str, **info: object) -> None:
        self.events.append({"t": round(t, 3), "event": kind, **info})

    def _enter(self, phase: str, t: float) -> None:
        self.phase, self._phase_t = phase, t

    def step(self, q: np.ndarray, t: float) -> np.ndarray:
        """The posture (n_joints,) rad to command at stream time ``t`` from the current posture ``q``."""
        spec = self.ik.spec
        if self.phase in ("rest", "safe"):
            if np.abs(q - spec.safe).max() < 1e-9:
                self.done = True
            return spec.safe.copy()
        following = self.phase in ("reach", "hold", "shake", "lost")
        if following and self.tracker.age(t) > self.lost_after_s:
            if self.phase != "lost":
                self._resume, self._lost_since = self.phase, t
                self._enter("lost", t)
                self._event(t, "person_lost")
            if t - (self._lost_since or t) >= self.lost_hold_s:
                self._enter("safe", t)
                self._event(t, "safe_posture", reason="person lost")
                return spec.safe.copy()
            return np.asarray(q, dtype=float).copy()   # hold
        if self.phase == "lost":                         # found again during the hold
            self._event(t, "person_found")
            self._enter(self._resume, t)
        pred = self.tracker.predict(t) if following else None
        targets = self.hold_hands.copy()
        ff = np.zeros_like(targets)
        if self.phase == "release":
            pass
        else:
            assert pred is not None
            targets[self.arm], ff[self.arm] = pred
            if self.phase == "shake":
                s = t - self._phase_t
                targets[self.arm, 2] += self.shake_amplitude * np.sin(self.shake_w * s)
                ff[self.arm, 2] += self.shake_amplitude * self.shake_w * np.cos(self.shake_w * s)
        st = self.ik.step(q, targets, self.dt, target_velocity=ff)
        self.infeasible_steps += not st.qp.feasible
        gap = float(st.error[self.arm])
        if self.phase == "release":
            if gap < 0.005 or t - self._phase_t > 4.0:
                self._enter("rest", t)
            return st.posture
        self._watch_reach(t, pred[0] if pred is not None else targets[self.arm])
        if self.phase == "reach":
            if gap < self.contact_tolerance:
                self._contact_since = t if self._contact_since is None else self._contact_since
                if t - self._contact_since >= 0.1 - 1e-9:
                    self.reach_time = t - self.t0 if self.reach_time is None else self.reach_time
                    self._event(t, "contact", distance_mm=round(gap * 1000, 1))
                    self._enter("hold", t)
            else:
                self._contact_since = None
                if t - self._phase_t > self.reach_timeout_s:
                    self._event(t, "give_up", distance_mm=round(gap * 1000, 1))
                    self._enter("release", t)
        elif self._lost_contact(t, gap):
            return st.posture
        elif self.phase == "hold" and t - self._phase_t >= self.hold_s - 1e-9:
            self._enter("shake", t)
        elif self.phase == "shake" and t - self._phase_t >= self.shake_s - 1e-9:
            self._event(t, "release")
            self._enter("release", t)
        return st.posture

    def _lost_contact(self, t: float, gap: float) -> bool:
        """The person pulled the hand away while held (further than ``release_gap`` for ``release_after_s``):
        reach for it again (at most ``max_reaches`` reaches in all), else release."""
        if gap <= self.release_gap:
            self._away_since = None
            return False
        self._away_since = t if self._away_since is None else self._away_since
        if t - self._away_since < self.release_after_s - 1e-9:
            return False
        self._away_since = None
        self._contact_since = None
        self.contact_losses += 1
        self._event(t, "contact_lost", distance_mm=round(gap * 1000, 1))
        if self.contact_losses < self.max_reaches:
            self._enter("reach", t)
        else:
            self._enter("release", t)
        return True

    def _watch_reach(self, t: float, hand: np.ndarray) -> None:
        if self.reach.excess(hand) <= 0:
            self._out_since = None
            return
        self._out_since = t if self._out_since is None else self._out_since
        if t - self._out_since >= self.closer_after_s - 1e-9 and (
                self._last_closer is None or t - self._last_closer >= self.closer_repeat_s - 1e-9):
            self._last_closer = t
            self.say.append(COME_CLOSER)
            self._event(t, "come_closer", beyond_reach_mm=round(self.reach.excess(hand) * 1000, 1))


@dataclass
class FollowResult:
    """A handshake on a recorded hand track: per control step the stream time, the safe command, the phase, the
    robot's right hand (forward kinematics of the command) and the person's real hand then (interpolated between
    frames; NaN where untracked), and the follower's events."""

    times: np.ndarray
    commands: np.ndarray
    phases: tuple[str, ...]
    robot_hand: np.ndarray
    person_hand: np.ndarray
    events: list[dict[str, object]] = field(default_factory=list)
    reach_time: float | None = None
    infeasible_steps: int = 0
    within_limits: bool = True

    def distance(self, phases: tuple[str, ...]) -> np.ndarray:
        """Distance (m) from the robot's hand to the person's real hand at the steps in ``phases``."""
        sel = np.isin(np.array(self.phases), phases)
        d = np.linalg.norm(self.robot_hand[sel] - self.person_hand[sel], axis=1)
        return d[np.isfinite(d)]

    def first_contact(self, tolerance: float = 0.03, for_s: float = 0.1) -> float | None:
        """Seconds from the start until the robot's hand had been within ``tolerance`` m of the person's real
        hand for ``for_s`` s (None: never) — the same test for any handshake, following or not."""
        if not len(self.times):
            return None
        d = np.linalg.norm(self.robot_hand - self.person_hand, axis=1)
        near = np.isfinite(d) & (d < tolerance)
        since = None
        for i in range(len(d)):
            if not near[i]:
                since = None
                continue
            since = self.times[i] if since is None else since
            if self.times[i] - since >= for_s - 1e-9:
                dt = self.times[1] - self.times[0] if len(self.times) > 1 else 0.0
                return float(self.times[i] - self.times[0] + dt)
        return None

    def summary(self) -> dict[str, object]:
        def stats(d: np.ndarray) -> dict[str, float] | None:
            if not d.size:
                return None
            return {"median": round(float(np.median(d)) * 1000, 1), "p95": round(float(np.percentile(d, 95)) * 1000, 1),
                    "max": round(float(d.max()) * 1000, 1), "steps": int(d.size)}

        closer = [e for e in self.events if e["event"] == "come_closer"]
        lost = sum(e["event"] == "contact_lost" for e in self.events)
        contact = self.first_contact()
        return {"reached": self.reach_time is not None,
                "reach_time_s": None if self.reach_time is None else round(self.reach_time, 3),
                "touched_person_hand_s": None if contact is None else round(contact, 3),
                "hold_distance_mm": stats(self.distance(("hold",))),
                "hold_and_shake_distance_mm": stats(self.distance(("hold", "shake"))),
                "reach_distance_mm": stats(self.distance(("reach",))),
                "come_closer": [e["t"] for e in closer], "contact_lost": lost, "events": self.events,
                "steps": len(self.times), "duration_s": round(float(self.times[-1] - self.times[0]), 3)
                if len(self.times) else 0.0,
                "infeasible_qp_steps": self.infeasible_steps, "within_limits": self.within_limits}


def _interp_track(times: np.ndarray, hands: np.ndarray, t: float) -> np.ndarray:
    """The recorded hand at ``t`` (linear between the two frames around it; NaN if either is untracked or ``t`` is
    outside the recording)."""
    k = int(np.searchsorted(times, t))
    if k == 0:
        return hands[0] if t == times[0] else np.full(3, np.nan)
    if k >= len(times):
        return np.full(3, np.nan)
    a = (t - times[k - 1]) / (times[k] - times[k - 1])
    return (1 - a) * hands[k - 1] + a * hands[k]


def _check_track(times: np.ndarray, hands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    times = np.asarray(times, dtype=float)
    hands = np.asarray(hands, dtype=float)
    if times.ndim != 1 or hands.shape != (times.size, 3) or times.size < 2:
        raise InputError(f"hand track: times (n,) and hands (n, 3) with n >= 2, got {times.shape} and {hands.shape}")
    if not (np.all(np.isfinite(times)) and np.all(np.diff(times) > 0)):
        raise InputError("hand track: frame times must be finite and increasing")
    return times, hands


def follow_recording(times: np.ndarray, hands: np.ndarray, start_t: float, ik: DualArmIK | None = None,
                     dt: float = 0.01, max_s: float = 30.0,
                     on_command: Callable[[float, np.ndarray], None] | None = None,
                     **follower_kw: object) -> FollowResult:
    """Run :class:`HandshakeFollower` from stream time ``start_t`` s on a recorded hand track.

    ``times`` (n,) s and ``hands`` (n, 3) m (robot frame; NaN rows: untracked frames) are the skeleton frames;
    the tracker sees each frame once its time has come (all frames before ``start_t`` too). The robot starts at its
    safe posture; every command goes through a :class:`SafetyFilter` (and then to ``on_command(t, command)``).
    Ends when the follower is done or after ``max_s``.
    """
    times, hands = _check_track(times, hands)
    if not (finite_float(start_t) is not None and times[0] <= start_t <= times[-1]):
        raise InputError(f"handshake start {start_t} s lies outside the recording ({times[0]:g}-{times[-1]:g} s)")
    ik = ik if ik is not None else DualArmIK("dual_iiwa")
    spec = ik.spec
    q = spec.safe.copy()
    safety = SafetyFilter(spec, initial=q)
    tracker = HandTracker()
    k = 0
    while k < len(times) and times[k] <= start_t + 1e-9:
        tracker.observe(float(times[k]), hands[k] if np.all(np.isfinite(hands[k])) else None)
        k += 1
    fol = HandshakeFollower(ik, tracker, q, t0=start_t, dt=dt, **follower_kw)  # type: ignore[arg-type]
    out_t, cmds, phases, robot, person = [], [], [], [], []
    t = start_t
    limits_ok = True
    for _ in range(int(round(max_s / dt))):
        t += dt
        while k < len(times) and times[k] <= t + 1e-9:
            tracker.observe(float(times[k]), hands[k] if np.all(np.isfinite(hands[k])) else None)
            k += 1
        phase = fol.phase
        q = safety(fol.step(q, t), dt)
        limits_ok &= bool(spec.within_limits(q))
        if on_command is not None:
            on_command(t, q.copy())
        out_t.append(t)
        cmds.append(q.copy())
        phases.append(phase)
        robot.append(ik.hands(q)[fol.arm])
        person.append(_interp_track(times, hands, t))
        if fol.done:
            break
    return FollowResult(np.array(out_t), np.array(cmds), tuple(phases), np.array(robot), np.array(person),
                        fol.events, fol.reach_time, fol.infeasible_steps, limits_ok)


def static_handshake_on_recording(times: np.ndarray, hands: np.ndarray, start_t: float,
                                  ik: DualArmIK | None = None, dt: float = 0.01) -> FollowResult:
    """The handshake as it was (:func:`~handsyn.social.handshake.plan_handshake` to the hand at ``start_t``),
    measured against the same recorded hand: the baseline of :func:`follow_recording`."""
    times, hands = _check_track(times, hands)
    ik = ik if ik is not None else DualArmIK("dual_iiwa")
    k = int(np.searchsorted(times, start_t + 1e-9)) - 1
    ok = np.flatnonzero(np.all(np.isfinite(hands[:k + 1]), axis=1))
    if not ok.size:
        raise InputError(f"no tracked hand before {start_t} s")
    plan = plan_handshake(hands[ok[-1]], ik=ik, dt=dt)
    t = start_t + plan.times
    person = np.array([_interp_track(times, hands, x) for x in t])
    return FollowResult(t, plan.commands, plan.phases, plan.hands, person, [],
                        plan.reach_time if plan.reached else None, plan.infeasible_steps,
                        bool(all(ik.spec.within_limits(c) for c in plan.commands)))
