"""Run the contact grasp from an EMG recording or a live LSL stream: V(t) -> Eqs. 9-10 -> the safe grip -> MuJoCo.

Both paths compute V(t) causally, as a live loop does (:class:`handsyn.emg.LiveEnvelope` over the samples in
order, the calibrated rest threshold and MVC), so the time to grip is the one a person would feel. A recording is
played at its own time base; a live stream is read every control tick, and a stream that stops is the
:class:`~handsyn.emg.grasp.GripSupervisor`'s to handle (hold, then relax / go safe).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from handsyn.emg.envelope import PAPER_ENVELOPE, EnvelopeSpec, LiveEnvelope, RestThreshold
from handsyn.emg.grasp import EmgGraspController, GripSupervisor, StalePolicy
from handsyn.emg.readers import EmgRecording
from handsyn.errors import InputError
from handsyn.sim.grasp_scene import GraspScene, GraspTrace, time_to_grip

__all__ = ["causal_activation", "GraspSummary", "summarise", "simulate_recording", "simulate_live"]


def causal_activation(rec: EmgRecording, threshold: RestThreshold,
                      envelope: EnvelopeSpec = PAPER_ENVELOPE) -> np.ndarray:
    """V(t) (n_samples,) of a recording as a live loop computes it: the causal envelope, then the threshold."""
    env = LiveEnvelope(rec.rate_hz, rec.n_channels, envelope, rec.source)(rec.data.astype(float))
    return threshold.activation(env)


@dataclass(frozen=True)
class GraspSummary:
    """The numbers of one simulated grasp.

    Attributes
    ----------
    peak_force_n, final_force_n : float
        Largest grip force, and its median over the last second, N.
    max_penetration_mm : float
    slip_mm : float
        Largest object displacement relative to the palm after the support let go (inf-like when dropped).
    onset_s, time_to_grip_s : float
        EMG onset (V >= 0.05) and the time from it to 90 % of the final force (NaN when none).
    held : bool
        Slip below ``slip_limit_mm`` and the object still touched at the end.
    """

    peak_force_n: float
    final_force_n: float
    max_penetration_mm: float
    slip_mm: float
    onset_s: float
    time_to_grip_s: float
    held: bool

    def line(self) -> str:
        ttg = f"{self.time_to_grip_s:.2f} s" if np.isfinite(self.time_to_grip_s) else "none"
        return (f"grip force peak {self.peak_force_n:.1f} N, final {self.final_force_n:.1f} N; penetration max "
                f"{self.max_penetration_mm:.2f} mm; slip after release {self.slip_mm:.2f} mm "
                f"({'held' if self.held else 'NOT held'}); time to grip {ttg}")


def summarise(trace: GraspTrace, slip_limit_mm: float = 2.0) -> GraspSummary:
    """:class:`GraspSummary` of a trace."""
    onset, ttg = time_to_grip(trace)
    last = trace.time_s >= trace.time_s[-1] - 1.0
    slip = trace.held()
    return GraspSummary(float(trace.force_n.max(initial=0.0)), float(np.median(trace.force_n[last])),
                        float(trace.penetration_mm.max(initial=0.0)), slip, onset, ttg,
                        bool(slip < slip_limit_mm and trace.contacts[-1] > 0))


def simulate_recording(scene: GraspScene, controller: EmgGraspController, posture_deg: np.ndarray,
                       activation: np.ndarray, rate_hz: float, release_s: float = 1.0,
                       policy: StalePolicy | None = None, emg_stops_s: float = np.inf,
                       camera_stops_s: float = np.inf, on_tick=None) -> GraspTrace:  # noqa: ANN001
    """The grasp of a recorded V(t) under the stale-stream supervisor (streams stop at the given times)."""
    sup = GripSupervisor(controller, policy)
    return scene.run(sup, posture_deg, activation, rate_hz, release_s=release_s, emg_stops_s=emg_stops_s,
                     camera_stops_s=camera_stops_s, on_tick=on_tick)


def simulate_live(scene: GraspScene, controller: EmgGraspController, posture_deg: np.ndarray, source,  # noqa: ANN001
                  threshold: RestThreshold, seconds: float, release_s: float = 1.0,
                  policy: StalePolicy | None = None, envelope: EnvelopeSpec = PAPER_ENVELOPE,
                  approach_s: float = 0.5) -> GraspTrace:
    """The grasp driven live by an open :class:`handsyn.emg.LslEmgSource`, in real time, for ``seconds``.

    Every control tick reads what arrived, updates the causal envelope and hands the newest V to the supervisor
    (None when nothing arrived, so a stream that stops goes stale). The posture is the held one (a recorded or
    camera-chosen grasp).
    """
    if not (np.isfinite(seconds) and seconds > 0):
        raise InputError(f"--seconds must be a positive number, got {seconds}")
    sup = GripSupervisor(controller, policy)
    env = LiveEnvelope(source.rate_hz, source.n_channels, envelope, source.description)
    scene.reset()
    sup.reset()
    dt = scene.control_dt
    rows, cmds, pos, states = [], [], [], []
    for _ in range(int(round(approach_s / dt))):              # the hand reaches the posture first
        scene.step(sup.tick(0.0, dt, 0.0, posture_deg))
    t0 = time.monotonic()
    k, released = 0, False
    while k * dt < seconds:
        t = k * dt
        chunk = source.read(timeout_s=0.0)
        v = None
        if len(chunk):
            try:
                v = float(threshold.activation(env(chunk.samples))[-1])
            except InputError:
                v = None                                       # a bad chunk counts as no data
        if not released and t >= release_s:
            scene.release()
            released = True
        cmd = sup.tick(t, dt, v, posture_deg)
        scene.step(cmd)
        rows.append((t + dt, sup.commanded_v, *scene.measure()))
        cmds.append(cmd)
        pos.append(scene.positions())
        states.append(sup.state)
        k += 1
        lag = t0 + k * dt - time.monotonic()
        if lag > 0:
            time.sleep(lag)
    a = np.array(rows, dtype=float).reshape(-1, 6)
    return GraspTrace(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4], a[:, 5].astype(int), np.array(cmds),
                      np.array(pos), states, release_s if released else np.inf)
