"""The handshake of paper 004 (section 5.3, Fig. 13): reach the person's hand, hold, shake, return.

:func:`plan_handshake` runs the dual-arm QP controller (:class:`handsyn.robots.dual_arm.DualArmIK`) at a fixed
control rate: the right hand goes to the person's hand, holds, shakes it up and down, comes back to where it
started and the arms return to the safe posture; the left hand holds its place. Every command passes the robot's
:class:`SafetyFilter`. :func:`replay_in_mujoco` plays the commands on the MuJoCo model (position actuators) and
measures how closely the simulated hand follows (the tracking error reported in the README).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402  (after choosing the GL backend: the first import of mujoco fixes it)
import numpy as np

from handsyn.errors import InputError
from handsyn.robots.dual_arm import DualArmIK
from handsyn.robots.safety import SafetyFilter
from handsyn.sim.robot_sim import RobotSim

__all__ = ["HandshakePlan", "plan_handshake", "replay_in_mujoco", "HandshakeReplay", "PHASES"]

PHASES = ("reach", "hold", "shake", "release", "rest")


@dataclass(frozen=True)
class HandshakePlan:
    """Commands of one handshake at ``dt`` s per step.

    Attributes
    ----------
    times : ndarray (n,)
        s from the start.
    commands : ndarray (n, n_joints)
        Joint commands after the safety filter, rad.
    targets : ndarray (n, 3)
        The right hand's target at each step, m (robot frame: x forward, y left, z up).
    hands : ndarray (n, 3)
        The planned right-hand position (forward kinematics of the command), m.
    phases : tuple of str
        Phase of each step (:data:`PHASES`).
    person_hand : ndarray (3,)
    reached : bool
        Whether the hand came within ``reach_tolerance`` of the person's hand.
    reach_time : float
        s from the start to reaching (nan if not reached).
    infeasible_steps : int
        Control steps whose QP had no exact solution within the limits (best effort taken).
    closest : float
        Closest planned approach to the person's hand, m.
    """

    times: np.ndarray
    commands: np.ndarray
    targets: np.ndarray
    hands: np.ndarray
    phases: tuple[str, ...]
    person_hand: np.ndarray
    reached: bool
    reach_time: float
    infeasible_steps: int
    closest: float
    joints: tuple[str, ...] = field(default=())

    def summary(self) -> dict[str, object]:
        return {"person_hand_m": [round(float(v), 4) for v in self.person_hand], "reached": self.reached,
                "reach_time_s": None if np.isnan(self.reach_time) else round(self.reach_time, 3),
                "closest_approach_mm": round(self.closest * 1000, 2), "steps": len(self.times),
                "duration_s": round(float(self.times[-1]), 3), "infeasible_qp_steps": self.infeasible_steps}


def plan_handshake(person_hand: np.ndarray, ik: DualArmIK | None = None, dt: float = 0.01,
                   hold_s: float = 0.5, shake_cycles: int = 3, shake_hz: float = 2.0, shake_amplitude: float = 0.03,
                   reach_timeout_s: float = 4.0, reach_tolerance: float = 0.005,
                   on_command: Callable[[float, np.ndarray], None] | None = None,
                   start: np.ndarray | None = None) -> HandshakePlan:
    """Plan a handshake toward ``person_hand`` (3,) m in the robot frame.

    An unreachable hand (too far, outside the workspace) gives the best effort within the limits: the hand
    stops as close as the arm allows, ``reached`` is False and the plan still holds, shakes and returns there.
    ``on_command(t, command)`` is called with each safe command as it is produced (e.g. to send it on a link).
    ``start`` (n_joints,) rad is the posture the robot is in (default: its safe posture).
    """
    ik = ik if ik is not None else DualArmIK("dual_iiwa")
    ph = np.asarray(person_hand, dtype=float)
    if ph.shape != (3,) or not np.all(np.isfinite(ph)):
        raise InputError(f"person's hand position must be 3 finite numbers (m), got {person_hand!r}")
    if shake_cycles < 0 or shake_hz <= 0 or hold_s < 0 or not 0 <= shake_amplitude <= 0.2:
        raise InputError("handshake: shake_cycles >= 0, shake_hz > 0, hold_s >= 0, amplitude in [0, 0.2] m")
    spec = ik.spec
    q = spec.safe.copy() if start is None else np.clip(np.asarray(start, dtype=float), spec.lower, spec.upper)
    safety = SafetyFilter(spec, initial=q)
    start = ik.hands(q)
    left_hold, right_start = start[0].copy(), start[1].copy()
    times, cmds, targets, hands, phases = [], [], [], [], []
    infeasible = 0
    t = 0.0
    reach_time = float("nan")
    closest = np.inf

    def emit(phase: str, target: np.ndarray, velocity: np.ndarray | None = None) -> float:
        nonlocal q, t, infeasible, closest
        ff = None if velocity is None else np.stack([np.zeros(3), velocity])
        st = ik.step(q, np.stack([left_hold, target]), dt, target_velocity=ff)
        infeasible += not st.qp.feasible
        q = safety(st.posture, dt)
        t += dt
        hand = ik.hands(q)[1]
        closest = min(closest, float(np.linalg.norm(hand - ph)))
        times.append(t)
        cmds.append(q.copy())
        targets.append(np.array(target, dtype=float))
        hands.append(hand)
        phases.append(phase)
        if on_command is not None:
            on_command(t, q.copy())
        return float(np.linalg.norm(hand - target))

    # reach, then settle on the best reachable point when the hand is out of reach
    for _ in range(int(round(reach_timeout_s / dt))):
        err = emit("reach", ph)
        if err < reach_tolerance:
            reach_time = t
            break
    contact = ph if not np.isnan(reach_time) else hands[-1].copy()
    for _ in range(int(round(hold_s / dt))):
        emit("hold", contact)
    n_shake = int(round(shake_cycles / shake_hz / dt))
    w = 2 * np.pi * shake_hz
    t0 = t
    for _ in range(n_shake):
        s = t + dt - t0
        off = np.array([0.0, 0.0, shake_amplitude * np.sin(w * s)])
        vel = np.array([0.0, 0.0, shake_amplitude * w * np.cos(w * s)])
        emit("shake", contact + off, vel)
    for _ in range(int(round(reach_timeout_s / dt))):
        if emit("release", right_start) < reach_tolerance:
            break
    # back to the safe posture in joint space (the QP's minimum-norm motion leaves the redundant joints drifted)
    for _ in range(int(round(4.0 / dt))):
        q = safety(spec.safe, dt)
        t += dt
        times.append(t)
        cmds.append(q.copy())
        targets.append(right_start.copy())
        hands.append(ik.hands(q)[1])
        phases.append("rest")
        if on_command is not None:
            on_command(t, q.copy())
        if np.abs(q - spec.safe).max() < 1e-9:
            break
    return HandshakePlan(np.array(times), np.array(cmds), np.array(targets), np.array(hands), tuple(phases), ph,
                         not np.isnan(reach_time), reach_time, infeasible, closest, spec.joints)


@dataclass(frozen=True)
class HandshakeReplay:
    """The plan played on MuJoCo's model: simulated right-hand positions and the tracking errors (m)."""

    hands: np.ndarray
    error: np.ndarray
    frames: list[np.ndarray]

    def summary(self, plan: HandshakePlan, reach_tolerance: float = 0.01) -> dict[str, object]:
        ph = np.array(plan.phases)
        contact = np.isin(ph, ("hold", "shake"))
        d_person = np.linalg.norm(self.hands - plan.person_hand, axis=1)
        within = np.flatnonzero(d_person < reach_tolerance)
        return {
            "tracking_error_mm": {"median": round(float(np.median(self.error)) * 1000, 2),
                                  "max": round(float(self.error.max()) * 1000, 2),
                                  "hold_shake_median": round(float(np.median(self.error[contact])) * 1000, 2)
                                  if contact.any() else None,
                                  "hold_shake_max": round(float(self.error[contact].max()) * 1000, 2)
                                  if contact.any() else None},
            "sim_reach_time_s": round(float(plan.times[within[0]]), 3) if within.size else None,
            "sim_hold_distance_to_person_mm": round(float(np.median(d_person[ph == "hold"])) * 1000, 2)
            if (ph == "hold").any() else None,
        }


def replay_in_mujoco(plan: HandshakePlan, sim: RobotSim | None = None, render_every: int = 0,
                     width: int = 480, height: int = 480) -> HandshakeReplay:
    """Play ``plan.commands`` on the MuJoCo model; compare the simulated right hand with the planned one.

    ``render_every`` > 0 renders one frame every that many control steps.
    """
    own = sim is None
    sim = sim if sim is not None else RobotSim("dual_iiwa")
    ik = DualArmIK(sim.spec)
    sim.reset(sim.spec.safe)
    dt = float(plan.times[1] - plan.times[0]) if len(plan.times) > 1 else 0.01
    hands, frames = [], []
    site = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, "person_hand")
    if site >= 0:   # show the person's hand where the plan put it
        sim.model.site_pos[site] = plan.person_hand
    try:
        for k, cmd in enumerate(plan.commands):
            sim.set_target(cmd)
            sim.step(dt)
            hands.append(ik.hands(sim.positions())[1])
            if render_every and k % render_every == 0:
                frames.append(sim.render(width, height))
    finally:
        if own:
            sim.close()
    h = np.array(hands)
    return HandshakeReplay(h, np.linalg.norm(h - plan.hands, axis=1), frames)
