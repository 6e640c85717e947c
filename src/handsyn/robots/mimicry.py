"""Does the robot follow the person? Per digit, where the fingertip points in the palm frame, person vs robot.

For each digit the person's direction is the unit vector from its MCP to its tip in the palm frame
(:func:`handsyn.hand.finger_directions`); the robot's is the same vector between two points of its model (the
digit's base and tip, named in the YAML ``mimicry`` block), in a palm frame built the same way from four points
of the robot's palm (wrist, index, middle and side knuckles). The mimicry of a frame is the cosine between the
two (1: same direction, 0: at right angles, -1: opposite). The robot side is read by forward kinematics of the
command (:meth:`RobotFingerDirections.from_command`) or of a simulated posture (:meth:`~RobotFingerDirections.from_qpos`).

YAML block (units m, offsets in the body frame)::

    mimicry:
      palm:                                   # points fixed in the palm, as the human landmarks 0, 5, 9 and side
        wrist: {body: palm, offset: [0, 0, -0.095]}
        index: {body: ff_base}
        middle: {body: mf_base}
        side: {body: rf_base, landmark: 13}   # 17 (pinky MCP) unless the robot has no little finger
      fingers:                                # robot digit -> its base and tip points; ``follows`` the person's
        thumb: {base: {body: th_base}, tip: {body: th_tip, offset: [0, 0, 0.02]}}
        rf: {follows: [index, middle, ring, pinky], base: {...}, tip: {...}}   # the mean of several digits
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402  (after choosing the GL backend)
import numpy as np  # noqa: E402

from handsyn.errors import InputError  # noqa: E402
from handsyn.hand.directions import DIGIT_BASES, finger_directions  # noqa: E402
from handsyn.hand.depth import DEPTH_GAIN, scale_depth  # noqa: E402
from handsyn.hand.flexion import digit_flexion, flexion_class  # noqa: E402
from handsyn.hand_topology import FINGERS, FINGERTIPS, N_LANDMARKS  # noqa: E402
from handsyn.robots.kinematics import RobotKinematics, palm_frame  # noqa: E402
from handsyn.robots.spec import RobotSpec  # noqa: E402

__all__ = ["RobotFingerDirections", "RobotDigitFlexion", "MimicryMeter", "mimicry_cosines", "summarise_cosines",
           "summarise_closures", "summarise_tips", "mimicry_table"]

_PALM_POINTS = ("wrist", "index", "middle", "side")


def _point(raw: Any, where: str, kin: RobotKinematics) -> tuple[int, np.ndarray]:
    if not isinstance(raw, dict) or "body" not in raw:
        raise InputError(f"{kin.spec.source}: mimicry.{where} must be {{body: NAME, offset: [x, y, z]}}")
    off = np.asarray(raw.get("offset", [0.0, 0.0, 0.0]), dtype=float)
    if off.shape != (3,) or not np.all(np.isfinite(off)):
        raise InputError(f"{kin.spec.source}: mimicry.{where}.offset must be 3 finite numbers (m), got {raw.get('offset')!r}")
    return kin.body_id(str(raw["body"])), off


class RobotFingerDirections:
    """The robot's side of the measure: each digit's base->tip unit vector in its palm frame.

    Parameters
    ----------
    spec : RobotSpec
        A robot whose YAML has a ``mimicry`` block.
    kinematics : RobotKinematics, optional
        Its own kinematics (else built from the MJCF); its ``data`` is overwritten by every call.
    mjcf : path, optional

    Attributes
    ----------
    digits : tuple of str
        Robot digit names (the YAML's ``fingers`` keys), in order.
    follows : list of tuple of str
        Per digit, the person's digits whose mean direction it is compared with.
    side_landmark : int
        Human landmark of the palm frame's side knuckle.
    """

    def __init__(self, spec: RobotSpec, kinematics: RobotKinematics | None = None,
                 mjcf: str | os.PathLike[str] | None = None) -> None:
        block = spec.mimicry
        if not block:
            raise InputError(f"robot {spec.name!r} has no 'mimicry' block in {spec.source} (see docs/robots.md)")
        self.spec = spec
        self.kin = kinematics if kinematics is not None else RobotKinematics(spec, mjcf=mjcf)
        palm, fingers = block.get("palm"), block.get("fingers")
        if not isinstance(palm, dict) or set(palm) != set(_PALM_POINTS):
            raise InputError(f"{spec.source}: mimicry.palm needs exactly {', '.join(_PALM_POINTS)}")
        if not isinstance(fingers, dict) or not fingers:
            raise InputError(f"{spec.source}: mimicry.fingers must map robot digits to {{base, tip}}")
        self.side_landmark = int(palm["side"].get("landmark", 17)) if isinstance(palm["side"], dict) else 17
        if self.side_landmark not in (13, 17):
            raise InputError(f"{spec.source}: mimicry.palm.side.landmark must be 13 (ring MCP) or 17 (pinky MCP)")
        pts = [_point(palm[k], f"palm.{k}", self.kin) for k in _PALM_POINTS]
        self.digits = tuple(str(k) for k in fingers)
        self.follows: list[tuple[str, ...]] = []
        for name, f in fingers.items():
            if not isinstance(f, dict):
                raise InputError(f"{spec.source}: mimicry.fingers.{name} must be {{base, tip}}")
            fol = f.get("follows", name)
            fol = (fol,) if isinstance(fol, str) else tuple(fol)
            bad = [x for x in fol if x not in FINGERS]
            if bad or not fol:
                raise InputError(f"{spec.source}: mimicry.fingers.{name}: follows names no human digit "
                                 f"({', '.join(map(str, bad)) or 'empty'}); known: {', '.join(FINGERS)}")
            self.follows.append(fol)
            pts.append(_point(f.get("base"), f"fingers.{name}.base", self.kin))
            pts.append(_point(f.get("tip"), f"fingers.{name}.tip", self.kin))
        self._bodies = np.array([b for b, _ in pts])
        self._offsets = np.array([o for _, o in pts])[:, :, None]
        # the person's digits the measure needs, and how to average them per robot digit
        self.human_digits = tuple(dict.fromkeys(x for fol in self.follows for x in fol))
        self._avg = np.zeros((len(self.digits), len(self.human_digits)))
        for i, fol in enumerate(self.follows):
            for x in fol:
                self._avg[i, self.human_digits.index(x)] = 1.0
        self._tips = np.array([FINGERTIPS[x] for x in self.human_digits])
        self._bases = np.array([DIGIT_BASES[x] for x in self.human_digits])
        self._identity = self._avg.shape[0] == self._avg.shape[1] and bool(np.all(self._avg == np.eye(len(self._avg))))

    def _points(self) -> np.ndarray:
        """The palm's four points, then each digit's base and tip (4 + 2 n_digits, 3), at the current state."""
        d = self.kin.data
        return d.xpos[self._bodies] + (d.xmat[self._bodies].reshape(-1, 3, 3) @ self._offsets)[:, :, 0]

    def points_at(self, cmd: np.ndarray | None = None, qpos: np.ndarray | None = None) -> np.ndarray:
        """The points of :meth:`_points` after one forward kinematics pass of a command ``cmd`` (n_joints,) rad or of
        MJCF joint positions ``qpos`` (nq,) (e.g. a simulated posture)."""
        if qpos is None:
            self.kin.set_command(np.asarray(cmd, dtype=float))
        else:
            self.kin.data.qpos[:] = np.asarray(qpos, dtype=float)
            mujoco.mj_kinematics(self.kin.model, self.kin.data)
        return self._points()

    @staticmethod
    def directions_of(p: np.ndarray) -> np.ndarray:
        """Directions (n_digits, 3) in the palm frame from points ``p`` of :meth:`points_at`."""
        R = palm_frame(p[0], p[1], p[2], p[3])
        v = p[5::2] - p[4::2]
        return (v / np.sqrt((v * v).sum(axis=1, keepdims=True))) @ R

    def from_command(self, cmd: np.ndarray) -> np.ndarray:
        """Directions (n_digits, 3) at command ``cmd`` (n_joints,) rad: forward kinematics of the command."""
        return self.directions_of(self.points_at(cmd))

    def from_qpos(self, qpos: np.ndarray) -> np.ndarray:
        """Directions (n_digits, 3) at MJCF joint positions ``qpos`` (nq,), e.g. a simulated posture."""
        return self.directions_of(self.points_at(qpos=qpos))

    def mirrored(self, landmarks: np.ndarray, handedness: str | None) -> np.ndarray:
        """Landmarks (..., 21, 3) as floats, mirrored (x -> -x) when the hand is of the other side than the robot."""
        lm = np.asarray(landmarks, dtype=float)
        if handedness and self.spec.handedness and handedness.lower() != self.spec.handedness:
            lm = lm * np.array([-1.0, 1.0, 1.0])
        return lm

    def person_labels(self, labels: np.ndarray) -> np.ndarray:
        """Per robot digit, the by-eye label of the person's digits it follows where they agree, else ``"-"``.

        Parameters
        ----------
        labels : array of str (n, 5)
            Per hand, the person's digit labels in :data:`~handsyn.hand_topology.FINGERS` order (``S``, ``H``,
            ``C``, ``B`` or ``-``, as :func:`handsyn.hand.flexion.label_agrees` reads them).

        Returns
        -------
        array of str (n, n_digits)
        """
        lab = np.asarray(labels)
        cols = [[FINGERS.index(x) for x in fol] for fol in self.follows]
        return np.stack([np.array([r[0] if len(set(r)) == 1 else "-" for r in lab[:, c]]) for c in cols], axis=1)

    def person(self, landmarks: np.ndarray, handedness: str | None = None) -> np.ndarray:
        """The person's directions (..., n_digits, 3) matching :attr:`digits`, from landmarks (..., 21, 3).

        A hand of the other side than the robot is mirrored (x -> -x) first; a robot digit that follows several
        of the person's takes their normalised mean direction.
        """
        lm = self.mirrored(landmarks, handedness)
        if lm.shape == (N_LANDMARKS, 3):   # one hand, the per-frame case: the robots' own palm_frame, no broadcasting
            d = lm[self._tips] - lm[self._bases]
            h = (d / np.sqrt((d * d).sum(axis=1, keepdims=True))) @ palm_frame(lm[0], lm[5], lm[9],
                                                                                lm[self.side_landmark])
        else:
            h = finger_directions(lm, side=self.side_landmark, fingers=self.human_digits)
        v = h if self._identity else self._avg @ h
        return v / np.sqrt((v * v).sum(axis=-1, keepdims=True))


class RobotDigitFlexion:
    """The robot's side of the posture check no mapping optimises: each digit's closure, 0 straight .. 1 curled.

    As for the person (:func:`handsyn.hand.flexion.digit_flexion`) a closure reads distances only: a finger's tip
    distance to the palm's wrist point, the thumb's to its own base point (the YAML ``mimicry`` block names both),
    as ``arccos(reach / open reach) / arccos(closed reach / open reach)`` between the digit's most open (0) and
    most closed (1) reach within the joint limits. The two ends are found once, from :data:`N_SAMPLES` postures drawn uniformly within the limits plus
    the lower and upper corners, so every robot is judged on its own range; the person's hand on human ratios.
    Also gives each fingertip's position in the palm frame over the palm length (wrist to middle knuckle), to
    compare with the person's (:meth:`person_tips`).

    Parameters
    ----------
    directions : RobotFingerDirections
        The robot's palm and digit points (its kinematics is shared).
    """

    N_SAMPLES = 2048

    def __init__(self, directions: RobotFingerDirections) -> None:
        self.points = directions
        spec = directions.spec
        self.digits = directions.digits
        self._thumb = np.array([d == "thumb" or "thumb" in f for d, f in zip(self.digits, directions.follows)])
        rng = np.random.default_rng(0)
        lo, hi = spec.lower, spec.upper
        samples = np.vstack([lo, hi, lo + rng.random((self.N_SAMPLES, len(lo))) * (hi - lo)])
        reach = np.array([self.reach_of(directions.points_at(q)) for q in samples])
        self.open_reach_ = reach.max(axis=0)
        self.closed_reach_ = reach.min(axis=0)
        self._closed_angle = np.maximum(np.arccos(np.clip(self.closed_reach_ / self.open_reach_, -1.0, 1.0)), 1e-9)
        # the person's digits averaged per robot digit (a robot digit may follow several)
        self._avg = directions._avg / directions._avg.sum(axis=1, keepdims=True)
        self._human = [FINGERS.index(x) for x in directions.human_digits]

    def reach_of(self, p: np.ndarray) -> np.ndarray:
        """Each digit's tip distance (n_digits,) m to its anchor (the wrist point; the thumb's base), points ``p``
        of :meth:`RobotFingerDirections.points_at`."""
        anchor = np.where(self._thumb[:, None], p[4::2], p[0])
        return np.sqrt(((p[5::2] - anchor) ** 2).sum(axis=1))

    def closure_of(self, p: np.ndarray) -> np.ndarray:
        """Closures (n_digits,) from points ``p`` of :meth:`RobotFingerDirections.points_at`."""
        r = np.clip(self.reach_of(p) / self.open_reach_, -1.0, 1.0)
        return np.clip(np.arccos(r) / self._closed_angle, 0.0, 1.0)

    def from_command(self, cmd: np.ndarray) -> np.ndarray:
        """Closures (n_digits,) at command ``cmd`` (n_joints,) rad."""
        return self.closure_of(self.points.points_at(cmd))

    def from_qpos(self, qpos: np.ndarray) -> np.ndarray:
        """Closures (n_digits,) at MJCF joint positions ``qpos`` (nq,), e.g. a simulated posture."""
        return self.closure_of(self.points.points_at(qpos=qpos))

    def person(self, landmarks: np.ndarray) -> np.ndarray:
        """The person's closures (..., n_digits) matching :attr:`digits`, from landmarks (..., 21, 3)."""
        f = digit_flexion(landmarks)[..., self._human]
        return f @ self._avg.T

    @staticmethod
    def tips_of(p: np.ndarray) -> np.ndarray:
        """Robot fingertips (n_digits, 3) in its palm frame over its palm length, points ``p`` of
        :meth:`RobotFingerDirections.points_at`."""
        R = palm_frame(p[0], p[1], p[2], p[3])
        return (p[5::2] - p[0]) @ R / np.sqrt(((p[2] - p[0]) ** 2).sum())

    def person_tips(self, landmarks: np.ndarray, handedness: str | None = None) -> np.ndarray:
        """The person's fingertips (n_digits, 3) in the palm frame over the palm length (wrist to middle MCP),
        mirrored for the other side as :meth:`RobotFingerDirections.person`; a robot digit following several of
        the person's takes their mean."""
        d = self.points
        lm = d.mirrored(landmarks, handedness)
        R = palm_frame(lm[0], lm[5], lm[9], lm[d.side_landmark])
        tips = (lm[d._tips] - lm[0]) @ R / np.sqrt(((lm[9] - lm[0]) ** 2).sum())
        return self._avg @ tips


def mimicry_cosines(person: np.ndarray, robot: np.ndarray) -> np.ndarray:
    """Cosine (...,) between unit directions (..., 3) of the person and the robot."""
    return np.clip(np.sum(np.asarray(person) * np.asarray(robot), axis=-1), -1.0, 1.0)


def summarise_cosines(cos: np.ndarray, digits: tuple[str, ...]) -> dict[str, dict[str, float]]:
    """Per digit: ``median``, ``p10`` (10th percentile) and ``n`` frames of a (n_frames, n_digits) cosine array."""
    c = np.asarray(cos, dtype=float).reshape(-1, len(digits))
    out = {}
    for j, name in enumerate(digits):
        col = c[np.isfinite(c[:, j]), j]
        out[name] = ({"median": float(np.median(col)), "p10": float(np.percentile(col, 10)), "n": int(col.size)}
                     if col.size else {"median": float("nan"), "p10": float("nan"), "n": 0})
    return out


def summarise_closures(person: np.ndarray, robot: np.ndarray, digits: tuple[str, ...]) -> dict[str, dict[str, float]]:
    """Per digit: how the robot's closure follows the person's over a run.

    ``agree``: share of frames whose strict classes (straight / half / curled,
    :func:`handsyn.hand.flexion.flexion_class`) are the same; ``error``: median and ``error_p90`` 90th percentile
    of |robot - person| closure; ``n`` frames. Inputs (n_frames, n_digits).
    """
    p = np.asarray(person, dtype=float).reshape(-1, len(digits))
    r = np.asarray(robot, dtype=float).reshape(-1, len(digits))
    out = {}
    for j, name in enumerate(digits):
        ok = np.isfinite(p[:, j]) & np.isfinite(r[:, j])
        if not ok.any():
            out[name] = {"agree": float("nan"), "error": float("nan"), "error_p90": float("nan"), "n": 0}
            continue
        e = np.abs(r[ok, j] - p[ok, j])
        out[name] = {"agree": float(np.mean(flexion_class(r[ok, j]) == flexion_class(p[ok, j]))),
                     "error": float(np.median(e)), "error_p90": float(np.percentile(e, 90)), "n": int(ok.sum())}
    return out


def summarise_tips(err: np.ndarray, digits: tuple[str, ...]) -> dict[str, dict[str, float]]:
    """Per digit: median and 90th percentile of the fingertip position error (palm lengths), n frames."""
    e = np.asarray(err, dtype=float).reshape(-1, len(digits))
    out = {}
    for j, name in enumerate(digits):
        col = e[np.isfinite(e[:, j]), j]
        out[name] = ({"median": float(np.median(col)), "p90": float(np.percentile(col, 90)), "n": int(col.size)}
                     if col.size else {"median": float("nan"), "p90": float("nan"), "n": 0})
    return out


def mimicry_table(summary: dict[str, Any]) -> str:
    """A plain-text table per measure: rows per source (``command``, ``sim``), one column per digit.

    ``summary`` is :meth:`MimicryMeter.summary` (the direction cosines under ``command`` / ``sim``; the closure
    and fingertip measures, when present, under ``closure`` / ``tips``).
    """
    rows = {src: summary.get(src) for src in ("command", "sim") if summary.get(src)}
    if not rows:
        return ""
    digits = list(next(iter(rows.values())))
    head = f"{'':<9}" + "".join(f"{d:>14}" for d in digits)
    lines = ["mimicry: cosine of the person's and the robot's fingertip direction in the palm frame (1 = same; the "
             "direction mapping maximises it)", head,
             f"{'':<9}" + "".join(f"{'median   p10':>14}" for _ in digits)]
    for src, s in rows.items():
        lines.append(f"{src:<9}" + "".join(f"{s[d]['median']:>8.2f}{s[d]['p10']:>6.2f}" for d in digits))
    closure = {src: s for src, s in (summary.get("closure") or {}).items() if s}
    if closure:
        lines += ["closure (no mapping optimises it): share of frames where the robot's digit is straight / half / "
                  "curled as the person's, and the median |closure difference| (0 straight .. 1 curled)", head,
                  f"{'':<9}" + "".join(f"{'agree  err':>14}" for _ in digits)]
        for src, s in closure.items():
            lines.append(f"{src:<9}" + "".join(f"{100 * s[d]['agree']:>8.0f}%{s[d]['error']:>5.2f}" for d in digits))
    tips = {src: s for src, s in (summary.get("tips") or {}).items() if s}
    if tips:
        lines += ["fingertip position in the palm frame, person vs robot, in palm lengths (wrist to middle knuckle)",
                  head, f"{'':<9}" + "".join(f"{'median   p90':>14}" for _ in digits)]
        for src, s in tips.items():
            lines.append(f"{src:<9}" + "".join(f"{s[d]['median']:>8.2f}{s[d]['p90']:>6.2f}" for d in digits))
    return "\n".join(lines)


@dataclass
class MimicryMeter:
    """Collects, per frame of a run, how the robot follows the person: the direction cosines (what the direction
    mapping maximises), and the digit closures and fingertip positions (what no mapping optimises), for the
    command and, when simulated, the simulated posture.

    ``add`` costs a few forward kinematics passes per posture (tens of microseconds each); only the per-digit
    numbers are kept. The person's landmarks are read as the pipeline reads them (``depth_gain``,
    :func:`handsyn.hand.depth.scale_depth`).
    """

    directions: RobotFingerDirections
    depth_gain: float = DEPTH_GAIN
    command_cos: list[np.ndarray] = field(default_factory=list)
    sim_cos: list[np.ndarray] = field(default_factory=list)
    person_closure: list[np.ndarray] = field(default_factory=list)
    command_closure: list[np.ndarray] = field(default_factory=list)
    sim_person_closure: list[np.ndarray] = field(default_factory=list)
    sim_closure: list[np.ndarray] = field(default_factory=list)
    command_tips: list[np.ndarray] = field(default_factory=list)
    sim_tips: list[np.ndarray] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.flexion = RobotDigitFlexion(self.directions)

    def add(self, landmarks: np.ndarray, handedness: str | None, command: np.ndarray,
            qpos: np.ndarray | None = None) -> None:
        d, f = self.directions, self.flexion
        lm = scale_depth(landmarks, self.depth_gain)
        person = d.person(lm, handedness)
        closure = f.person(lm)
        tips = f.person_tips(lm, handedness)
        p = d.points_at(command)      # one forward kinematics pass per posture serves the three measures
        self.command_cos.append(mimicry_cosines(person, d.directions_of(p)))
        self.person_closure.append(closure)
        self.command_closure.append(f.closure_of(p))
        self.command_tips.append(np.linalg.norm(f.tips_of(p) - tips, axis=1))
        if qpos is not None:
            p = d.points_at(qpos=qpos)
            self.sim_cos.append(mimicry_cosines(person, d.directions_of(p)))
            self.sim_person_closure.append(closure)
            self.sim_closure.append(f.closure_of(p))
            self.sim_tips.append(np.linalg.norm(f.tips_of(p) - tips, axis=1))

    def summary(self) -> dict[str, Any]:
        """``{"command": {digit: {median, p10, n}}, "sim": {...}, "closure": {"command": {digit: {agree, error,
        error_p90, n}}, "sim": {...}}, "tips": {"command": {digit: {median, p90, n}}, "sim": {...}}}`` (a ``sim``
        entry is empty when nothing was simulated)."""
        digits = self.directions.digits
        return {"command": summarise_cosines(np.array(self.command_cos), digits) if self.command_cos else {},
                "sim": summarise_cosines(np.array(self.sim_cos), digits) if self.sim_cos else {},
                "closure": {
                    "command": summarise_closures(np.array(self.person_closure), np.array(self.command_closure),
                                                  digits) if self.command_closure else {},
                    "sim": summarise_closures(np.array(self.sim_person_closure), np.array(self.sim_closure),
                                              digits) if self.sim_closure else {}},
                "tips": {"command": summarise_tips(np.array(self.command_tips), digits) if self.command_tips else {},
                         "sim": summarise_tips(np.array(self.sim_tips), digits) if self.sim_tips else {}}}
