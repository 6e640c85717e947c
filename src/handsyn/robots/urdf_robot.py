"""``handsyn robots add hand.urdf``: a robot YAML + MJCF pair written from a URDF, validated as a shipped hand.

The URDF gives the joints (names, limits, velocity limits, ``<mimic>`` couplings) and the geometry; MuJoCo's
model of it (:mod:`handsyn.robots.urdf_import`) gets one position actuator per commanded joint (named as the
joint, ``ctrlrange`` = its limits) and a site at each guessed fingertip (``<digit>_tip``). The YAML's postures are
0 clipped into the limits; its digit assignment, handedness, fingertip / wrist points, joint map and mimicry /
retarget points are guesses (:mod:`handsyn.robots.hand_guess`), marked ``GUESS`` in its comments for the user to
check (``handsyn robots show NAME``, ``handsyn run --render``) and edit.
"""
from __future__ import annotations

import json
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

from handsyn.mujoco_gl import configure_gl

configure_gl()

import mujoco  # noqa: E402  (after choosing the GL backend)
import numpy as np  # noqa: E402

from handsyn.atomic import atomic_write_text  # noqa: E402
from handsyn.errors import InputError, excerpt  # noqa: E402
from handsyn.robots.commander import make_mapping  # noqa: E402
from handsyn.robots.hand_guess import HandGuess, guess_hand, zero_posture  # noqa: E402
from handsyn.robots.kinematics import RobotKinematics  # noqa: E402
from handsyn.robots.mimicry import RobotFingerDirections  # noqa: E402
from handsyn.robots.spec import RobotSpec, available_mappings, list_robots, load_robot, robot_search_dirs  # noqa: E402
from handsyn.robots.urdf_import import DEFAULT_VELOCITY, UrdfRobot, compile_urdf, read_urdf  # noqa: E402

__all__ = ["AddedRobot", "add_urdf_robot", "urdf_robot_texts", "urdf_robot_name", "robot_name_from", "ACTUATOR_KP",
           "HUMAN_HAND_LENGTH_M"]

ACTUATOR_KP = 5.0            # N m/rad: the shipped Allegro's position gain (its sim block), critically damped
HUMAN_HAND_LENGTH_M = 0.18   # wrist -> middle fingertip of an adult hand: the retarget scaling's denominator
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
_DEG = 0.017453   # rad per degree, as the shipped YAMLs write it
_FLEX = {"thumb": ("thumb_cmc", "thumb_mcp", "thumb_ip"), "index": ("index_mcp", "index_pip", "index_dip"),
         "middle": ("middle_mcp", "middle_pip", "middle_dip"), "ring": ("ring_mcp", "ring_pip", "ring_dip"),
         "pinky": ("pinky_mcp", "pinky_pip", "pinky_dip")}
_SPREAD = {"index": "abd_index_middle", "ring": "abd_middle_ring", "pinky": "abd_ring_pinky"}
_TIP_LANDMARK = {"thumb": 4, "index": 8, "middle": 12, "ring": 16, "pinky": 20}


@dataclass(frozen=True)
class AddedRobot:
    """What ``robots add`` wrote: the two files and the robot as loaded from them."""

    yaml: Path
    mjcf: Path
    spec: RobotSpec
    guess: HandGuess


def robot_name_from(text: str) -> str:
    """A robot name (a file stem) from a URDF robot name or file name: lower case, [a-z0-9_-]."""
    name = re.sub(r"[^a-z0-9_-]+", "_", text.lower()).strip("_-")
    return name[:64] or "robot"


def urdf_robot_name(urdf: str | os.PathLike[str], avoid_shipped: bool = False) -> str:
    """The default robot name of a URDF: its ``<robot name>`` (:func:`robot_name_from`); with ``avoid_shipped``, a
    name handsyn already knows gets ``_urdf``."""
    name = robot_name_from(read_urdf(urdf).name)
    return name + "_urdf" if avoid_shipped and name in list_robots() else name


def _q(s: str) -> str:
    return json.dumps(s)   # JSON strings are YAML strings: any joint / body name is safe


def _num(v: float) -> str:
    return f"{float(v):.6g}" if abs(v) >= 1e-12 else "0.0"


def _vec(v: np.ndarray) -> str:
    return "[" + ", ".join(_num(round(float(x), 6)) for x in v) + "]"


def _point(body: str, offset: np.ndarray | None = None, landmark: int | None = None) -> str:
    parts = [f"body: {_q(body)}"]
    if offset is not None and np.any(np.abs(offset) > 1e-9):
        parts.append(f"offset: {_vec(offset)}")
    if landmark is not None:
        parts.append(f"landmark: {landmark}")
    return "{" + ", ".join(parts) + "}"


def _mjcf(robot: UrdfRobot, guess: HandGuess, commanded: list, out_dir: Path | None) -> str:
    """The MJCF text: MuJoCo's model of the URDF + position actuators + fingertip sites; mesh paths relative to
    ``out_dir`` (absolute when None)."""
    spec, model = compile_urdf(robot)
    for a, b in _excluded_contacts(model):
        e = spec.add_exclude()
        e.bodyname1, e.bodyname2 = a, b
    visual = [g.contype == 0 and g.conaffinity == 0 for g in spec.geoms]
    if any(visual):   # Menagerie's groups: visual 2 (drawn), collision 3 (hidden); else the boxes hide the meshes
        for g, v in zip(spec.geoms, visual):
            g.group = 2 if v else 3
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST   # actuator damping implicit: stable
    for j in commanded:
        a = spec.add_actuator()
        a.name, a.target, a.trntype = j.name, j.name, mujoco.mjtTrn.mjTRN_JOINT
        a.set_to_position(kp=ACTUATOR_KP, dampratio=1.0)
        a.ctrlrange = [j.lower, j.upper]
        a.ctrllimited = True
        if j.effort:
            a.forcerange = [-j.effort, j.effort]
            a.forcelimited = True
    for f in guess.fingers:
        s = spec.body(f.distal).add_site()
        s.name, s.pos, s.size = f"{f.digit}_tip", f.tip, [0.003, 0.003, 0.003]
        s.group = 4
    spec.compile()
    xml = spec.to_xml()
    for found in sorted({p.resolve() for p in robot.meshes.values()}, key=lambda p: -len(str(p))):
        # relative when the model and the meshes share a folder below the root (they move together), else absolute
        shared = out_dir is not None and os.path.commonpath([found, out_dir.resolve()]) != found.anchor
        rel = os.path.relpath(found, out_dir.resolve()) if shared else str(found)
        xml = xml.replace(f'file="{found}"', f'file="{Path(rel).as_posix()}"')
    head = (f"<!-- {robot.name}: MuJoCo's model of {robot.path.name} (handsyn robots add). Position actuators "
            f"(kp {ACTUATOR_KP} N m/rad, critically damped, ctrlrange = the URDF limits), fingertip sites "
            "(<digit>_tip, guessed) and contact exclusions (a finger's first link and the palm; links touching at "
            "the zero posture) added. -->\n")
    return head + xml


def _excluded_contacts(m: mujoco.MjModel) -> list[tuple[str, str]]:
    """Body pairs whose contacts are modelling artefacts: a jointed body and its parent when the parent is welded to
    the world (MuJoCo filters parent-child contacts except there: a finger's first link against the palm), and the
    pairs already touching at the zero posture (collision shapes of neighbouring links that overlap)."""
    pairs = set()
    for b in range(1, m.nbody):
        p = m.body_parentid[b]
        if m.body_jntnum[b] and p and m.body_weldid[p] == 0:
            pairs.add((p, b))
    d = mujoco.MjData(m)
    d.qpos[:] = zero_posture(m)
    mujoco.mj_forward(m, d)
    for c in d.contact[:d.ncon]:
        b1, b2 = sorted((int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])))
        if c.dist < 0:
            pairs.add((b1, b2))
    name = lambda i: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i)  # noqa: E731
    return sorted((name(a), name(b)) for a, b in pairs)


def urdf_robot_texts(urdf: str | os.PathLike[str], name: str, out_dir: Path | None = None
                     ) -> tuple[str, str, HandGuess]:
    """The YAML and MJCF texts for a URDF hand (nothing written).

    Parameters
    ----------
    urdf : path
    name : str
        Robot name; the YAML names its MJCF ``NAME.xml`` (beside it).
    out_dir : Path, optional
        Where the MJCF will be: its mesh paths are written relative to it (absolute when None).

    Returns
    -------
    yaml_text, mjcf_text : str
    guess : HandGuess

    Raises
    ------
    InputError
        A broken URDF (see :func:`handsyn.robots.urdf_import.read_urdf`) or not a hand (no branching chains).
    """
    robot = read_urdf(urdf)
    _, model = compile_urdf(robot)
    commanded = [j for j in robot.joints if j.mimic is None]
    guess = guess_hand(model, [j.name for j in commanded], source=str(robot.path))
    mjcf = _mjcf(robot, guess, commanded, out_dir)
    return _yaml(robot, guess, commanded, name), mjcf, guess


def _yaml(robot: UrdfRobot, g: HandGuess, commanded: list, name: str) -> str:
    roles: dict[str, str] = {}
    human: dict[str, str] = {}     # joint -> joint_map entry
    for f in g.fingers:
        flex = [(jn, s) for jn, r, s in zip(f.joints, f.roles, f.signs) if r == "flexion"]
        cmd = {j.name for j in commanded}
        if f.digit == "thumb":
            # chain order: the last three joints are CMC, MCP, IP; a fourth before them spreads from the index
            srcs = ["abd_thumb_index", *_FLEX["thumb"]][-len(flex):] if len(flex) <= 4 else \
                [None] * (len(flex) - 4) + ["abd_thumb_index", *_FLEX["thumb"]]
        else:
            fl = _FLEX.get(f.digit, ())
            srcs = ([None] * max(0, len(flex) - 3) + list(fl[:len(flex)])) if fl else [None] * len(flex)
        for (jn, s), src in zip(flex, srcs):
            if jn not in cmd:
                continue
            roles[jn] = f"{f.digit} {'spread' if src == 'abd_thumb_index' else 'flexion'}"
            if src:
                gain = _DEG * s
                human[jn] = "{" + f"sources: {{{src}: 1.0}}, gain: {_num(gain)}" + "}" if s < 0 else \
                    "{" + f"{src}: 1.0" + "}"
        for jn, r, s in zip(f.joints, f.roles, f.signs):
            if r == "abduction" and jn in cmd:
                src = _SPREAD.get(f.digit)
                roles[jn] = f"{f.digit} spread"
                if src:
                    human[jn] = ("{" + f"sources: {{{src}: 1.0}}, human_reference_deg: 12.0, gain: {_num(_DEG * s)}"
                                 + "}")
            elif r == "slide" and jn in cmd:
                roles[jn] = f"{f.digit} slide (not mapped)"
    for jn in g.arm_joints:
        roles.setdefault(jn, "above the palm (wrist / arm; not mapped)")
    lo = np.array([j.lower for j in commanded])
    hi = np.array([j.upper for j in commanded])
    zero = np.clip(0.0, lo, hi)
    nonzero = {j.name: z for j, z in zip(commanded, zero) if z != 0.0}
    posture = "{" + ", ".join(['"*": 0.0', *[f"{_q(k)}: {_num(v)}" for k, v in nonzero.items()]]) + "}"
    src = robot.path.name
    L: list[str] = [
        f"# {name}: written by `handsyn robots add {src}` from the URDF robot {robot.name!r}.",
        "# From the URDF: joint names, position limits (<limit lower upper>; continuous joints +-pi), velocity",
        f"# limits (<limit velocity>; {DEFAULT_VELOCITY['revolute']} rad/s / {DEFAULT_VELOCITY['prismatic']} m/s "
        "where it gives none), <mimic> couplings.",
        "# GUESS (check with `handsyn robots show` and `handsyn run --render`, then edit): handedness, which digit",
        "# each finger chain is, the fingertip and wrist points, the joint map (which human angle each joint",
        "# follows, and its sign) and the mimicry / retarget points. docs/robots.md describes every field.",
        f"name: {_q(name)}",
        f"description: {_q(f'{robot.name} from {src} ({len(commanded)} joints, {len(g.fingers)} digits)')}",
    ]
    if g.handedness:
        L.append(f"handedness: {g.handedness}   # GUESS: (index knuckle - side knuckle) x finger direction "
                 "vs the side the fingers flex to")
    else:
        L.append("# handedness: GUESS impossible (fewer than two fingers besides the thumb); set right or left")
    L.append(f"mjcf: {{path: {_q(name + '.xml')}}}")
    L.append("joints:   # the URDF's movable joints (not <mimic> ones), in file order; actuator = joint name")
    for j in commanded:
        vel = _num(j.velocity)
        note = roles.get(j.name, "not in a finger chain (not mapped)")
        extra = "" if j.velocity_from_urdf else "; velocity: default, the URDF gives none"
        if j.type == "continuous":
            extra += "; continuous in the URDF: limits set to +-pi"
        L.append(f"  - {{name: {_q(j.name)}, lower: {_num(j.lower)}, upper: {_num(j.upper)}, velocity: {vel}}}"
                 f"   # GUESS {note}{extra}")
    mim = [j for j in robot.joints if j.mimic is not None]
    if mim:
        L.append("coupling:   # the URDF's <mimic> joints: q = ratio x q(follows)")
        for j in mim:
            tgt, mult, off = j.mimic  # type: ignore[misc]
            L.append(f"  - {{joint: {_q(j.name)}, follows: {_q(tgt)}, ratio: {_num(mult)}}}"
                     + (f"   # the URDF's offset {_num(off)} rad is not modelled here" if off else ""))
    L += [f"neutral: {posture}   # 0 clipped into the limits: the URDF's zero posture (usually the open hand)",
          f"reference: {posture}",
          f"safe: {posture}   # where the robot goes when the commands stop: check that it is open and clear",
          "mapping: joint   # the joint map below; try --mapping direction once the mimicry points look right",
          "joint_map:",
          "  # target = reference + gain * (human - human_reference_deg): 1 deg of human joint -> 1 deg of robot",
          "  # joint. GUESS: each finger's joints follow the person's by chain order (thumb: CMC, MCP, IP, a fourth",
          "  # joint before them the thumb-index spread); the sign flexes towards the joint's larger range",
          "  human_reference_deg: 0.0",
          f"  gain: {_DEG}",
          "  smoothing: 3",
          "  joints:" + ("" if human else " {}")]
    L += [f"    {_q(jn)}: {entry}" for jn, entry in human.items()]
    L += _points(g)
    L += ["sim:   # physics of the simulated robot (docs/robots.md, Simulation)",
          "  gravity_compensation: true"]
    return "\n".join(L) + "\n"


def _points(g: HandGuess) -> list[str]:
    """The retarget and mimicry blocks (empty with fewer than three fingers besides the thumb)."""
    by = {f.digit: f for f in g.fingers}
    others = [f for f in g.fingers if f.digit != "thumb"]
    if "index" not in by or "middle" not in by or len(others) < 3:
        return ["# no retarget / mimicry blocks: the palm frame needs index, middle and a third finger"]
    side = by.get("pinky") or by.get("ring") or others[-1]
    side_lm = 17 if side.digit == "pinky" else 13
    knuckle = {f.digit: (f.bodies[0], f.anchors[0]) for f in others}
    wrist = _point(g.palm, g.wrist)
    out = ["retarget:   # GUESS: fingertip-vector retargeting (--mapping vector); points in body frames, m",
           f"  scaling: {_num(round(g.length / HUMAN_HAND_LENGTH_M, 2))}   # robot wrist -> middle tip "
           f"{g.length:.3f} m / a person's {HUMAN_HAND_LENGTH_M} m",
           f"  origin: {wrist}   # the wrist point: {g.wrist_by}",
           "  frame:",
           f"    index: {_point(*knuckle['index'], landmark=5)}",
           f"    middle: {_point(*knuckle['middle'], landmark=9)}",
           f"    side: {_point(*knuckle[side.digit], landmark=side_lm)}",
           "  tips:   # each finger chain's far end of its last link's geometry (the MJCF's <digit>_tip sites)"]
    out += [f"    - {_point(f.distal, f.tip, landmark=_TIP_LANDMARK[f.digit])}" for f in g.fingers
            if f.digit in _TIP_LANDMARK]
    arm = ", ".join(_q(j) for j in g.arm_joints)
    out += [f"  fixed: [{arm}]", "  regularization: 0.0002", "  iterations: 8",
            "mimicry:   # GUESS: palm points as the person's landmarks 0, 5, 9 and the side knuckle; digit base -> tip",
            "  palm:",
            f"    wrist: {wrist}",
            f"    index: {_point(*knuckle['index'])}",
            f"    middle: {_point(*knuckle['middle'])}",
            f"    side: {_point(*knuckle[side.digit], landmark=side_lm)}",
            "  fingers:"]
    for f in g.fingers:
        if f.digit not in _TIP_LANDMARK:
            continue
        idx = [i for i, r in enumerate(f.roles) if r == "flexion"] or [0]
        k = idx[-2] if f.digit == "thumb" and len(idx) >= 2 else idx[0]   # thumb: MCP; finger: first flexion
        out.append(f"    {f.digit}: {{base: {_point(f.bodies[k], f.anchors[k])}, tip: {_point(f.distal, f.tip)}}}")
    return out


def _validate(spec: RobotSpec) -> None:
    """Load the robot as ``handsyn run`` does: the MJCF against the YAML limits, every mapping it offers."""
    kin = RobotKinematics(spec)
    if spec.mimicry:
        RobotFingerDirections(spec, kinematics=kin)
    for kind in available_mappings(spec):
        if kind != "synergy":   # synergy = the joint map + the synthetic gestures: nothing more to check
            make_mapping(kind, spec, jit=False)


def add_urdf_robot(urdf: str | os.PathLike[str], out_dir: str | os.PathLike[str] | None = None,
                   name: str | None = None, force: bool = False) -> AddedRobot:
    """Write ``NAME.yaml`` + ``NAME.xml`` for a URDF hand into ``out_dir`` and load them back.

    Parameters
    ----------
    urdf : path
    out_dir : path, optional
        Default: the first folder of ``$HANDSYN_ROBOTS`` when set, else the current folder.
    name : str, optional
        Default: the URDF's robot name (lower case, ``[a-z0-9_-]``).
    force : bool
        Replace existing files of that name.

    Raises
    ------
    InputError
        A broken URDF, not a hand, a bad name, a shipped robot's name, files that exist (without ``force``).
    """
    dirs = robot_search_dirs()
    out = Path(out_dir) if out_dir is not None else (dirs[0] if len(dirs) > 1 else Path("."))
    robot_name = name if name is not None else urdf_robot_name(urdf)
    if not _NAME.fullmatch(robot_name):
        raise InputError(f"robot name {excerpt(robot_name)}: use 1-64 letters, digits, '_', '-' or '.', starting "
                         "with a letter or digit")
    packaged = dirs[-1]
    if (packaged / f"{robot_name}.yaml").is_file():
        raise InputError(f"robot name {robot_name!r} is a shipped robot's; choose another with --name")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: not a folder")
    ypath, mpath = out / f"{robot_name}.yaml", out / f"{robot_name}.xml"
    existing = [p for p in (ypath, mpath) if p.exists()]
    if existing and not force:
        raise InputError(f"{' and '.join(map(str, existing))} already exist; pass --force to replace them")
    # validate from a scratch copy (absolute mesh paths) before anything is written
    ytext, mtext, guess = urdf_robot_texts(urdf, robot_name, None)
    with tempfile.TemporaryDirectory(prefix="handsyn-robot-") as tmp:
        ty, tm = Path(tmp) / f"{robot_name}.yaml", Path(tmp) / f"{robot_name}.xml"
        tm.write_text(mtext, encoding="utf-8")
        ty.write_text(ytext, encoding="utf-8")
        _validate(load_robot(ty))
    out.mkdir(parents=True, exist_ok=True)
    ytext, mtext, guess = urdf_robot_texts(urdf, robot_name, out)
    atomic_write_text(mpath, mtext)
    atomic_write_text(ypath, ytext)
    spec = load_robot(ypath)
    RobotKinematics(spec)   # the written MJCF finds its meshes (relative paths)
    return AddedRobot(yaml=ypath, mjcf=mpath, spec=spec, guess=guess)
