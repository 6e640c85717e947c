"""A first guess at a robot hand's anatomy from its MuJoCo model: palm, fingers, fingertips, handedness, roles.

Used by ``handsyn robots add`` to write a robot YAML for the user to edit; every answer here is a guess, said so
in the YAML. The rules, on the model at its zero posture (0 clipped into each joint's range):

* **palm**: from the root body down the single chain of bodies whose subtree holds joints, the first body with
  two or more such child subtrees (each a finger); joints above it (an arm, a wrist) are not finger joints. A
  model whose joints form one chain has no palm: not a hand.
* **finger chain**: in each child subtree of the palm, the path to the leaf with the most joints; its last jointed
  body is the **distal** body; its bodies without joints below (a fixed ``tip`` link) belong to it.
* **fingertip**: the far end of the distal body's geometry (visual geoms when it has any, else all) along the
  finger's axis: the line from the distal joint to a fixed child link's origin (a URDF ``tip`` link), else the
  previous segment's line (previous joint -> distal joint), else the line to the geometry's centroid.
* **digits**: by names (thumb / index / middle / ring / pinky, or Shadow-style th / ff / mf / rf / lf prefixes)
  when every chain names a different digit; otherwise by position: the thumb is the chain whose knuckle sits
  lowest along the fingers' mean direction, the others ordered from the thumb's side (index, middle, ring, pinky).
* **roles**: a finger joint whose axis is within 60 deg of perpendicular to its distal joint's axis spreads
  (abduction), the others flex; a joint flexes towards the side of its larger range (``upper >= -lower``: +).
* **handedness**: right when (index knuckle - side knuckle) x finger direction points to the palm side (the way
  the fingers flex), else left.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402  (after choosing the GL backend)
import numpy as np  # noqa: E402

from handsyn.errors import InputError  # noqa: E402

__all__ = ["Finger", "HandGuess", "guess_hand", "zero_posture", "geom_points", "DIGITS"]

DIGITS = ("thumb", "index", "middle", "ring", "pinky")
_NAME_PATTERNS = {   # on lower-cased joint / body names of a chain
    "thumb": re.compile(r"thumb|(^|[^a-z])th([^a-z]|j|$)"),
    "index": re.compile(r"index|fore|first|(^|[^a-z])ff([^a-z]|j|$)"),
    "middle": re.compile(r"middle|(^|[^a-z])mf([^a-z]|j|$)"),
    "ring": re.compile(r"ring|(^|[^a-z])rf([^a-z]|j|$)"),
    "pinky": re.compile(r"pinky|little|(^|[^a-z])lf([^a-z]|j|$)"),
}


@dataclass
class Finger:
    """One finger chain (palm -> tip).

    Attributes
    ----------
    digit : str
        thumb / index / middle / ring / pinky, or ``finger6`` ... beyond five.
    joints : list of str
        MJCF joints of the chain, palm -> tip.
    bodies : list of str
        The body each joint moves.
    distal : str
        The last jointed body.
    tip : ndarray (3,)
        Fingertip point in the distal body's frame, m.
    roles : list of str
        Per joint: ``"flexion"``, ``"abduction"`` or ``"slide"``.
    signs : list of float
        Per joint: +1 / -1, the sign that flexes (abduction: spreads away from the middle finger).
    knuckle : ndarray (3,)
        World position of the first joint at the zero posture, m.
    """

    digit: str
    joints: list[str]
    bodies: list[str]
    distal: str
    tip: np.ndarray
    roles: list[str] = field(default_factory=list)
    signs: list[float] = field(default_factory=list)
    knuckle: np.ndarray = field(default_factory=lambda: np.zeros(3))
    anchors: list[np.ndarray] = field(default_factory=list)   # each joint's position in its body frame, m


@dataclass
class HandGuess:
    """The guess: palm body, fingers (thumb first, then from the thumb's side), handedness, wrist point.

    ``wrist`` is a point in the palm body's frame (m) in line with the middle finger, as the person's wrist
    landmark; ``length`` the wrist -> middle fingertip distance at the zero posture, m.
    """

    palm: str
    fingers: list[Finger]
    arm_joints: list[str]
    handedness: str | None
    digits_by: str          # "names" or "position"
    wrist: np.ndarray
    wrist_by: str
    length: float

    def finger(self, digit: str) -> Finger | None:
        return next((f for f in self.fingers if f.digit == digit), None)


def zero_posture(model: mujoco.MjModel) -> np.ndarray:
    """qpos with every hinge / slide at 0 clipped into its range (nq,)."""
    q = model.qpos0.copy()
    for j in range(model.njnt):
        a = model.jnt_qposadr[j]
        q[a] = np.clip(0.0, *model.jnt_range[j]) if model.jnt_limited[j] else 0.0
    return q


def geom_points(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> np.ndarray:
    """Points on geom ``g``'s surface in world coordinates (k, 3): mesh vertices, a primitive's extremes."""
    G = mujoco.mjtGeom
    t, size = int(model.geom_type[g]), model.geom_size[g]
    if t == int(G.mjGEOM_MESH):
        m = model.geom_dataid[g]
        local = model.mesh_vert[model.mesh_vertadr[m]:model.mesh_vertadr[m] + model.mesh_vertnum[m]].astype(float)
    elif t == int(G.mjGEOM_BOX):
        local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * size
    else:
        r = size[0]
        half = float(size[1]) if t in (int(G.mjGEOM_CAPSULE), int(G.mjGEOM_CYLINDER)) else 0.0
        if t == int(G.mjGEOM_ELLIPSOID):
            local = np.vstack([np.diag(size), -np.diag(size)])
        else:
            cap = r if t in (int(G.mjGEOM_CAPSULE), int(G.mjGEOM_SPHERE)) else 0.0
            ring = [[r * np.cos(a), r * np.sin(a), z] for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)
                    for z in (-half, half)]
            local = np.array([*ring, [0, 0, half + cap], [0, 0, -half - cap]])
    return data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T


def _children(model: mujoco.MjModel) -> list[list[int]]:
    kids: list[list[int]] = [[] for _ in range(model.nbody)]
    for b in range(1, model.nbody):
        kids[model.body_parentid[b]].append(b)
    return kids


def _name(model: mujoco.MjModel, kind: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(model, kind, i) or f"{kind.name[6:].lower()}{i}"


def guess_hand(model: mujoco.MjModel, joints: list[str] | None = None, source: str = "model") -> HandGuess:
    """Guess palm, fingers, fingertips and handedness of a hand model (rules: the module docstring).

    Parameters
    ----------
    model : mujoco.MjModel
    joints : list of str, optional
        The joints to command (default: all); the others (mimic joints) are followed, not assigned roles.
    source : str
        Named in errors (the URDF file).

    Raises
    ------
    InputError
        Not a hand: no body where two jointed chains branch.
    """
    m = model
    d = mujoco.MjData(m)
    d.qpos[:] = zero_posture(m)
    mujoco.mj_kinematics(m, d)
    kids = _children(m)
    njnt_sub = np.zeros(m.nbody, dtype=int)
    for b in range(m.nbody - 1, 0, -1):
        njnt_sub[b] += m.body_jntnum[b]
        njnt_sub[m.body_parentid[b]] += njnt_sub[b]
    commanded = set(joints) if joints is not None else None
    # palm: first branching into >= 2 jointed subtrees, from the root
    b, arm = 0, []
    while True:
        jk = [c for c in kids[b] if njnt_sub[c] > 0]
        if len(jk) >= 2 and b != 0:
            break
        if len(jk) >= 2:   # several jointed roots under the world
            raise InputError(f"{source}: several separate jointed bodies under the world: not one hand")
        if not jk:
            raise InputError(f"{source}: not a hand: the joints form a single chain that never branches into "
                             "fingers (a hand has two or more finger chains from one palm)")
        b = jk[0]
        arm += [_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.body_jntadr[b], m.body_jntadr[b]
                                                                            + m.body_jntnum[b])]
    palm = b
    fingers: list[Finger] = []
    for c in jk:
        def best(x: int) -> tuple[int, list[int]]:   # (joints on the path, path) to the richest leaf
            own = int(m.body_jntnum[x])
            sub = [best(k) for k in kids[x] if njnt_sub[k] > 0]
            if not sub:
                return own, [x]
            n, path = max(sub, key=lambda s: s[0])
            return own + n, [x, *path]
        _, path = best(c)
        jl, bl, anchors = [], [], []
        for body in path:
            for j in range(m.body_jntadr[body], m.body_jntadr[body] + m.body_jntnum[body]):
                jl.append(_name(m, mujoco.mjtObj.mjOBJ_JOINT, j))
                bl.append(_name(m, mujoco.mjtObj.mjOBJ_BODY, body))
                anchors.append(m.jnt_pos[j].copy())
        distal = path[-1]
        prev = d.xanchor[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, jl[-2])].copy() if len(jl) >= 2 else None
        tip = _tip(m, d, distal, kids, njnt_sub, prev)
        j0 = m.body_jntadr[path[0]]
        fingers.append(Finger(digit="", joints=jl, bodies=bl, distal=_name(m, mujoco.mjtObj.mjOBJ_BODY, distal),
                              tip=tip, knuckle=d.xanchor[j0].copy(), anchors=anchors))
    tips_w = {id(f): _world(d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f.distal), f.tip) for f in fingers}
    dirs = np.array([tips_w[id(f)] - f.knuckle for f in fingers])
    u = dirs.sum(axis=0)
    u = u / (np.linalg.norm(u) or 1.0)
    by = _digits_by_name(m, fingers)
    if by:
        for f in fingers:
            f.digit = by[id(f)]
        digits_by = "names"
    else:
        digits_by = "position"
        thumb = min(fingers, key=lambda f: float(f.knuckle @ u))
        others = [f for f in fingers if f is not thumb]
        centre = np.mean([f.knuckle for f in others], axis=0)
        lat = thumb.knuckle - centre
        lat = lat - (lat @ u) * u
        others.sort(key=lambda f: -float(f.knuckle @ lat))
        thumb.digit = "thumb"
        for i, f in enumerate(others):
            f.digit = DIGITS[i + 1] if i + 1 < len(DIGITS) else f"finger{i + 2}"
    fd = np.array([tips_w[id(f)] - f.knuckle for f in fingers if f.digit != "thumb"])
    if len(fd):
        u = fd.sum(axis=0)
        u = u / (np.linalg.norm(u) or 1.0)
    order = {dg: i for i, dg in enumerate(DIGITS)}
    fingers.sort(key=lambda f: (order.get(f.digit, 99), f.digit))
    _roles(m, d, fingers, commanded)
    hand = _handedness(m, fingers, u)
    mid = next((f for f in fingers if f.digit == "middle"), None) or next(
        (f for f in fingers if f.digit != "thumb"), fingers[0])
    wrist_w, wrist_by = _wrist(m, d, palm, kids, njnt_sub, mid, u)
    R, x = d.xmat[palm].reshape(3, 3), d.xpos[palm]
    mtip = tips_w[id(mid)]
    return HandGuess(palm=_name(m, mujoco.mjtObj.mjOBJ_BODY, palm), fingers=fingers, arm_joints=arm,
                     handedness=hand, digits_by=digits_by, wrist=R.T @ (wrist_w - x), wrist_by=wrist_by,
                     length=float(np.linalg.norm(mtip - wrist_w)))


def _world(d: mujoco.MjData, body: int, p: np.ndarray) -> np.ndarray:
    return d.xpos[body] + d.xmat[body].reshape(3, 3) @ p


def _static_below(kids: list[list[int]], njnt_sub: np.ndarray, b: int) -> list[int]:
    out = [b]
    for k in kids[b]:
        if njnt_sub[k] == 0:
            out += _static_below(kids, njnt_sub, k)
    return out


def _tip(m: mujoco.MjModel, d: mujoco.MjData, distal: int, kids: list[list[int]], njnt_sub: np.ndarray,
         previous: np.ndarray | None) -> np.ndarray:
    """The far end of the distal body's geometry, in its frame (m), along the finger's axis: from the distal joint
    towards a fixed child link's origin (a URDF ``tip`` link), else along the previous segment (previous joint
    -> distal joint, ``previous`` in world coordinates), else towards the geometry's centroid."""
    bodies = _static_below(kids, njnt_sub, distal)
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in bodies]
    visual = [g for g in geoms if m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0]
    R, x = d.xmat[distal].reshape(3, 3), d.xpos[distal]
    anchor = m.jnt_pos[m.body_jntadr[distal]] if m.body_jntnum[distal] else np.zeros(3)
    pts = np.vstack([geom_points(m, d, g) for g in (visual or geoms)]) @ R - x @ R if geoms else None
    candidates = [R.T @ (d.xpos[b] - x) - anchor for b in bodies[1:]]
    if previous is not None:
        candidates.append(anchor - R.T @ (previous - x))
    if pts is not None:
        candidates.append(pts.mean(axis=0) - anchor)
    axis = next((c / np.linalg.norm(c) for c in candidates if np.linalg.norm(c) > 1e-4), None)
    if axis is None:
        return anchor.copy()
    if pts is None:   # no geometry: the farthest fixed child link's origin, else the joint
        far = max((float(c @ axis) for c in candidates[:len(bodies) - 1]), default=0.0)
        return anchor + axis * far
    return anchor + axis * float(np.max((pts - anchor) @ axis))


def _digits_by_name(m: mujoco.MjModel, fingers: list[Finger]) -> dict[int, str] | None:
    out = {}
    for f in fingers:
        text = " ".join([*f.joints, *f.bodies]).lower()
        hits = [dg for dg, pat in _NAME_PATTERNS.items() if pat.search(text)]
        if len(hits) != 1:
            return None
        out[id(f)] = hits[0]
    return out if len(set(out.values())) == len(out) and "thumb" in out.values() else None


def _roles(m: mujoco.MjModel, d: mujoco.MjData, fingers: list[Finger], commanded: set[str] | None) -> None:
    mid = next((f for f in fingers if f.digit == "middle"), None)
    for f in fingers:
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in f.joints]
        flex_axis = d.xaxis[jids[-1]]
        for j in jids:
            lo, hi = m.jnt_range[j] if m.jnt_limited[j] else (-np.pi, np.pi)
            if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_SLIDE):
                f.roles.append("slide")
                f.signs.append(1.0 if hi >= -lo else -1.0)
                continue
            spread = f.digit != "thumb" and abs(float(d.xaxis[j] @ flex_axis)) < 0.5
            f.roles.append("abduction" if spread else "flexion")
            if spread and mid is not None and f is not mid:
                f.signs.append(_spread_sign(m, d, f, j, mid))
            else:
                f.signs.append(1.0 if hi >= -lo else -1.0)


def _spread_sign(m: mujoco.MjModel, d: mujoco.MjData, f: Finger, j: int, mid: Finger) -> float:
    """+1 when turning joint ``j`` positive moves the finger's tip away from the middle finger, the finger half
    flexed (0.5 rad at each flexion joint, towards its larger range): a spread joint whose axis runs along the
    straight finger (the Allegro's) moves the tip only once the finger bends."""
    distal = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f.distal)
    d1 = mujoco.MjData(m)
    d1.qpos[:] = d.qpos
    for jn in f.joints:
        k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, jn)
        if k != j and int(m.jnt_type[k]) == int(mujoco.mjtJoint.mjJNT_HINGE):
            lo, hi = m.jnt_range[k] if m.jnt_limited[k] else (-np.pi, np.pi)
            a = m.jnt_qposadr[k]
            d1.qpos[a] = np.clip(d1.qpos[a] + (0.5 if hi >= -lo else -0.5), lo, hi)
    mujoco.mj_kinematics(m, d1)
    before = _world(d1, distal, f.tip)
    d1.qpos[m.jnt_qposadr[j]] += 0.1
    mujoco.mj_kinematics(m, d1)
    move = _world(d1, distal, f.tip) - before
    return 1.0 if float(move @ (f.knuckle - mid.knuckle)) >= 0 else -1.0


def _handedness(m: mujoco.MjModel, fingers: list[Finger], u: np.ndarray) -> str | None:
    others = [f for f in fingers if f.digit != "thumb"]
    if len(others) < 2:
        return None
    d0 = mujoco.MjData(m)
    d0.qpos[:] = zero_posture(m)
    mujoco.mj_kinematics(m, d0)
    d1 = mujoco.MjData(m)
    d1.qpos[:] = d0.qpos
    for f in others:
        for jn, role, s in zip(f.joints, f.roles, f.signs):
            if role == "flexion":
                j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, jn)
                d1.qpos[m.jnt_qposadr[j]] = np.clip(d0.qpos[m.jnt_qposadr[j]] + 0.3 * s, *m.jnt_range[j]) \
                    if m.jnt_limited[j] else d0.qpos[m.jnt_qposadr[j]] + 0.3 * s
    mujoco.mj_kinematics(m, d1)
    normal = np.zeros(3)
    for f in others:
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f.distal)
        mv = _world(d1, b, f.tip) - _world(d0, b, f.tip)
        normal += mv - (mv @ u) * u
    across = np.cross(others[0].knuckle - others[-1].knuckle, u)
    score = float(across @ normal)
    if abs(score) < 1e-12:
        return None
    return "right" if score > 0 else "left"


def _wrist(m: mujoco.MjModel, d: mujoco.MjData, palm: int, kids: list[list[int]], njnt_sub: np.ndarray,
           mid: Finger, u: np.ndarray) -> tuple[np.ndarray, str]:
    """The wrist point (world, m): a fixed link named *wrist* on the palm, else the palm's geometry end below the
    middle knuckle along the fingers' direction, else one finger length below it."""
    for b in _static_below(kids, njnt_sub, palm):
        if "wrist" in _name(m, mujoco.mjtObj.mjOBJ_BODY, b).lower() and b != palm:
            return d.xpos[b].copy(), f"the fixed link {_name(m, mujoco.mjtObj.mjOBJ_BODY, b)!r}"
    bodies = _static_below(kids, njnt_sub, palm)
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in bodies]
    k = mid.knuckle
    if geoms:
        pts = np.vstack([geom_points(m, d, g) for g in geoms])
        below = float(np.max((k - pts) @ u))
        if below > 1e-3:
            return k - below * u, "the palm geometry's end below the middle knuckle"
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, mid.distal)
    length = float(np.linalg.norm(_world(d, b, mid.tip) - k))
    return k - length * u, "one middle-finger length below its knuckle (the palm has no geometry)"
