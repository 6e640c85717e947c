"""The robot's face speaks (paper 004 section 5): the viseme track and the reaction's expression drive a MuJoCo face.

The face (``social/data/face.yaml`` + ``face.xml``, handsyn's own model) has a jaw, upper and lower lips, lips
pushed forward (rounding), mouth corners out / in and up / down, brows lifted and tilted, and a head that nods and
shakes. Each viseme of Preston Blair's set (:data:`~handsyn.social.lipsync.VISEMES`) is a posture of the mouth
joints (:data:`VISEME_POSES`); each expression of the reaction table (:data:`~handsyn.social.reactions.EXPRESSIONS`)
a posture of the brows and corners, or a head motion (:data:`EXPRESSION_POSES`, :data:`HEAD_MOTIONS`).

The targets of one utterance (:func:`face_targets`) are the track's blend of viseme postures,
``q_mouth(t) = sum_v w_v(t) pose_v`` (the weights of :func:`~handsyn.social.lipsync.schedule_visemes`: two visemes
at most, cosine interpolation), plus the expression's offsets, clamped to the joint limits. :func:`animate_face`
sends them through the robot safety filter (joint and velocity limits) to the simulated face's position actuators and
records what the face does; :func:`viseme_timing` measures when the simulated mouth shows each viseme against the
phoneme ends of the WAV the track came from.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handsyn.errors import InputError
from handsyn.robots import RobotSpec, SafetyFilter, load_robot
from handsyn.social.lipsync import VISEMES, VisemeTrack
from handsyn.sim import RobotSim
from handsyn.social.reactions import EXPRESSIONS
from handsyn.viz import VideoWriter, draw_caption

__all__ = ["FACE_YAML", "VISEME_POSES", "EXPRESSION_POSES", "HEAD_MOTIONS", "MOUTH_JOINTS", "load_face",
           "face_targets", "FaceRun", "animate_face", "viseme_timing", "render_face_postures"]

FACE_YAML = Path(__file__).parent / "data" / "face.yaml"

MOUTH_JOINTS = ("jaw", "upper_lip", "lower_lip", "lips_forward", "corner_l_out", "corner_r_out")
"""The joints the visemes set (the expression adds to the corners)."""

# mouth postures (jaw rad; lips and corners m: upper_lip + is down, lower_lip + is up, corner_out + is wider)
VISEME_POSES: dict[str, dict[str, float]] = {
    "rest": {},
    "AI": {"jaw": 0.30, "corner_l_out": 0.002, "corner_r_out": 0.002},
    "E": {"jaw": 0.12, "corner_l_out": 0.007, "corner_r_out": 0.007},
    "O": {"jaw": 0.20, "lips_forward": 0.006, "corner_l_out": -0.007, "corner_r_out": -0.007},
    "U": {"jaw": 0.08, "lips_forward": 0.009, "corner_l_out": -0.010, "corner_r_out": -0.010},
    "WQ": {"jaw": 0.05, "lips_forward": 0.008, "corner_l_out": -0.011, "corner_r_out": -0.011, "upper_lip": 0.002},
    "MBP": {"jaw": 0.0, "upper_lip": 0.004, "lower_lip": 0.004},
    "FV": {"jaw": 0.05, "lower_lip": 0.006},
    "L": {"jaw": 0.16, "upper_lip": -0.002},
    "etc": {"jaw": 0.10, "corner_l_out": 0.002, "corner_r_out": 0.002},
}

# brows and corners per expression (added to the mouth's corners); head_nod / head_shake move the head instead
EXPRESSION_POSES: dict[str, dict[str, float]] = {
    "neutral": {},
    "happy": {"corner_l_up": 0.006, "corner_r_up": 0.006, "corner_l_out": 0.003, "corner_r_out": 0.003,
              "brow_l_lift": 0.003, "brow_r_lift": 0.003},
    "moderate": {"corner_l_up": 0.003, "corner_r_up": 0.003, "brow_l_lift": 0.001, "brow_r_lift": 0.001},
    "sad": {"corner_l_up": -0.006, "corner_r_up": -0.006, "brow_l_tilt": 0.3, "brow_r_tilt": 0.3,
            "brow_l_lift": 0.001, "brow_r_lift": 0.001},
    "head_nod": {},
    "head_shake": {},
}
HEAD_MOTIONS: dict[str, tuple[str, float, float]] = {
    "head_nod": ("head_pitch", 0.18, 1.5),     # joint, amplitude rad, frequency Hz
    "head_shake": ("head_yaw", 0.25, 1.5),
}
DEFAULT_LEAD_S = 0.03
SETTLE_S = 0.25
"""After the utterance the face is driven to its expression's rest posture for this long, s."""
"""How far ahead of the track the face's targets are sent, s (see :func:`animate_face`)."""

assert set(EXPRESSION_POSES) == set(EXPRESSIONS) and set(VISEME_POSES) == set(VISEMES)


def load_face() -> RobotSpec:
    """The face's robot description (joints, limits, velocity limits)."""
    return load_robot(FACE_YAML)


def _pose(spec: RobotSpec, values: dict[str, float]) -> np.ndarray:
    q = np.zeros(spec.n_joints)
    for joint, v in values.items():
        q[spec.index(joint)] = v
    return q


def face_targets(track: VisemeTrack, expression: str = "neutral", spec: RobotSpec | None = None
                 ) -> np.ndarray:
    """Face joint targets at the track's samples.

    Parameters
    ----------
    track : VisemeTrack
        ``times`` (n,) s and ``weights`` (n, n_visemes).
    expression : str
        One of :data:`~handsyn.social.reactions.EXPRESSIONS`.
    spec : RobotSpec, optional
        The face (default :func:`load_face`).

    Returns
    -------
    ndarray (n, n_joints)
        Targets in the face's joint units (rad, m), within the joint limits.
    """
    if expression not in EXPRESSION_POSES:
        raise InputError(f"unknown expression {expression!r}; known: {', '.join(EXPRESSIONS)}")
    spec = spec or load_face()
    V = np.stack([_pose(spec, VISEME_POSES[v]) for v in VISEMES])      # (n_visemes, n_joints)
    q = np.asarray(track.weights, dtype=float) @ V + _pose(spec, EXPRESSION_POSES[expression])
    if expression in HEAD_MOTIONS:
        joint, amplitude, hz = HEAD_MOTIONS[expression]
        t = np.asarray(track.times, dtype=float)
        q[:, spec.index(joint)] += amplitude * np.sin(2 * np.pi * hz * t) * np.minimum(1.0, t / 0.2)
    return np.clip(q, spec.lower, spec.upper)


@dataclass(frozen=True)
class FaceRun:
    """What the simulated face did: ``times`` (n,) s (the track's samples, then :data:`SETTLE_S` of closing),
    ``targets``, ``commands`` and ``positions`` (n, n_joints) (rad, m), the safety filter's counts, and the video."""

    times: np.ndarray
    targets: np.ndarray
    commands: np.ndarray
    positions: np.ndarray
    clamped: int
    rate_limited: int
    video: Path | None = None


def animate_face(track: VisemeTrack, expression: str = "neutral", video: str | os.PathLike[str] | None = None,
                 audio: str | os.PathLike[str] | None = None, fps: float = 30.0, size: int = 360,
                 spec: RobotSpec | None = None, lead_s: float = DEFAULT_LEAD_S) -> FaceRun:
    """Play the track on the simulated face: targets -> safety filter -> position actuators, one control step per
    track sample; optionally render an MP4 at ``fps`` (with the WAV ``audio`` muxed in).

    ``lead_s``: the targets are sent this much ahead of the track (s), so that the face, which lags its position
    commands, shows each viseme at its keyframe (:data:`DEFAULT_LEAD_S`, chosen on other sentences than the ones
    measured; 0 sends the track as scheduled).

    Raises
    ------
    InputError
        Unknown expression, bad ``fps`` / ``size``; :class:`~handsyn.errors.HandsynError` when no OpenGL works.
    """
    if not (0 < fps <= 120) or not (64 <= size <= 2048):
        raise InputError(f"face video: fps must be in (0, 120] and size in [64, 2048], got {fps}, {size}")
    if not 0 <= lead_s <= 0.5:
        raise InputError(f"face lead must be 0-0.5 s, got {lead_s}")
    spec = spec or load_face()
    targets = face_targets(track, expression, spec)
    times = np.asarray(track.times, dtype=float)
    if lead_s > 0:   # the target of time t + lead, sent at t (the last one held)
        targets = np.stack([np.interp(times + lead_s, times, targets[:, j]) for j in range(spec.n_joints)], axis=1)
    # after the last phoneme the mouth closes (the track may end on a viseme whose pause was too short to keep)
    step = float(np.median(np.diff(times))) if len(times) > 1 else 0.01
    tail = times[-1] + step * np.arange(1, int(round(SETTLE_S / step)) + 1)
    rest = np.clip(_pose(spec, EXPRESSION_POSES[expression]), spec.lower, spec.upper)
    times = np.concatenate([times, tail])
    targets = np.vstack([targets, np.repeat(rest[None], len(tail), axis=0)])
    safety = SafetyFilter(spec, initial=spec.safe)
    commands = np.empty_like(targets)
    positions = np.empty_like(targets)
    dominant = track.dominant() + ["rest"] * (len(times) - len(track.times))
    with RobotSim(spec) as sim:
        writer = VideoWriter(video, fps=fps, audio=audio) if video is not None else None
        next_frame = 0.0
        try:
            if writer is not None:
                writer.__enter__()
            last = 0.0
            for i, t in enumerate(times):
                dt = max(t - last, 0.0) if i else 0.0
                last = t
                commands[i] = safety(targets[i], dt if i else 1e-3)
                sim.set_target(commands[i])
                if i:
                    sim.step(dt)
                positions[i] = sim.positions()
                while writer is not None and next_frame <= t + 1e-9:
                    img = sim.render(size, size)
                    writer.write(draw_caption(img, [f"{expression}  {dominant[i]}  t = {t:.2f} s"]))
                    next_frame += 1.0 / fps
        except BaseException as exc:
            if writer is not None:
                writer.__exit__(type(exc), exc, exc.__traceback__)
            raise
        if writer is not None:
            writer.__exit__(None, None, None)
    return FaceRun(times, targets, commands, positions, safety.clamped, safety.rate_limited,
                   Path(video) if video is not None else None)


def viseme_timing(track: VisemeTrack, positions: np.ndarray, spec: RobotSpec | None = None,
                  window_s: float = 0.1) -> np.ndarray:
    """When the simulated mouth shows each keyframe's viseme, against the keyframe's time (the end of its phoneme in
    the WAV).

    For each keyframe ``(t_k, v)`` after the first, the mouth posture (:data:`MOUTH_JOINTS`, each scaled by its
    joint range) nearest to ``v``'s posture within ``t_k ± window_s`` is found; the result is its time minus
    ``t_k``, s (positive: the face is late). Keyframes whose viseme posture is within 2 % of the one before are
    skipped (no visible change to time).

    Returns
    -------
    ndarray (n_keyframes_measured,)
        Seconds.
    """
    spec = spec or load_face()
    idx = [spec.index(j) for j in MOUTH_JOINTS]
    scale = (spec.upper - spec.lower)[idx]
    times = np.asarray(track.times, dtype=float)
    p = np.asarray(positions, dtype=float)[:len(times), idx] / scale
    out = []
    prev = None
    for tk, v in track.keyframes:
        pose = _pose(spec, VISEME_POSES[v])[idx] / scale
        if prev is not None and np.abs(pose - prev).max() > 0.02:
            m = np.flatnonzero(np.abs(times - tk) <= window_s)
            if m.size:
                best = m[np.argmin(np.linalg.norm(p[m] - pose, axis=1))]
                out.append(times[best] - tk)
        prev = pose
    return np.asarray(out)


def render_face_postures(names: list[str], size: int = 240, expression: str = "neutral",
                         spec: RobotSpec | None = None) -> np.ndarray:
    """One picture per viseme of ``names`` (or expression, where a name is one), held until still, side by side:
    RGB uint8 (size, size * len(names), 3), each captioned with its name."""
    spec = spec or load_face()
    tiles = []
    with RobotSim(spec) as sim:
        for name in names:
            if name in VISEME_POSES:
                q = _pose(spec, VISEME_POSES[name]) + _pose(spec, EXPRESSION_POSES[expression])
            elif name in EXPRESSION_POSES:
                q = _pose(spec, EXPRESSION_POSES[name])
            else:
                raise InputError(f"unknown viseme or expression {name!r}")
            sim.reset(spec.safe)
            sim.set_target(np.clip(q, spec.lower, spec.upper))
            sim.step(0.5)
            tiles.append(draw_caption(sim.render(size, size), [name]))
    return np.hstack(tiles)
