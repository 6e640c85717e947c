"""A URDF robot read for MuJoCo: checked element by element, meshes found, compiled into an ``MjSpec``.

MuJoCo reads URDF itself (``mujoco.MjSpec.from_string``); this module checks the file first so that a broken one
is one :class:`InputError` naming the file, the element and the value (not a MuJoCo message, nor a crash), finds
each mesh (relative to the URDF, ``package://NAME/...`` under the URDF's folder or its parents, ``file://``) and
hands MuJoCo a cleaned copy with absolute mesh paths and the compiler options a hand needs
(``<mujoco><compiler strippath="false" discardvisual="false" fusestatic="false" balanceinertia="true"/>``):
visual meshes kept (the renders, the fingertip guess), links joined by fixed joints kept as bodies (their names
survive), inertias that break the triangle inequality balanced (Allegro's ``link_1.0``). The root link is fixed
to the world: MuJoCo gives a URDF robot no free joint.
"""
from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402  (after choosing the GL backend)

from handsyn.errors import InputError, decode_utf8, excerpt, shorten  # noqa: E402

__all__ = ["UrdfJoint", "UrdfRobot", "read_urdf", "compile_urdf", "MAX_URDF_BYTES", "MESH_SUFFIXES",
           "DEFAULT_VELOCITY", "MOVABLE_TYPES"]

MAX_URDF_BYTES = 8 * 1024 * 1024    # a hand's URDF is 10-100 KB (meshes are separate files)
_MAX_LINKS = 1024
MESH_SUFFIXES = (".stl", ".obj", ".msh")   # the mesh formats MuJoCo reads
MOVABLE_TYPES = ("revolute", "continuous", "prismatic")
DEFAULT_VELOCITY = {"revolute": 3.0, "continuous": 3.0, "prismatic": 0.1}
"""Velocity limit (rad/s, m/s) when the URDF gives none (or 0): 3 rad/s, the shipped Allegro's, a hand's finger
servo's order of magnitude; 0.1 m/s for a slide."""
_TYPES = (*MOVABLE_TYPES, "fixed", "floating", "planar")


@dataclass(frozen=True)
class UrdfJoint:
    """A movable URDF joint (revolute, continuous or prismatic).

    Attributes
    ----------
    name, type, parent, child : str
    lower, upper : float
        Position limits, rad (m for prismatic); a continuous joint gets [-pi, pi].
    velocity : float
        Velocity limit, rad/s (m/s), > 0; :data:`DEFAULT_VELOCITY` when the URDF gives none.
    velocity_from_urdf : bool
    effort : float or None
        The URDF's effort limit (N m, N), None when absent or 0.
    mimic : tuple (joint, multiplier, offset) or None
        ``<mimic>``: this joint follows another, ``q = multiplier * q_joint + offset``.
    """

    name: str
    type: str
    parent: str
    child: str
    lower: float
    upper: float
    velocity: float
    velocity_from_urdf: bool
    effort: float | None
    mimic: tuple[str, float, float] | None = None


@dataclass(frozen=True)
class UrdfRobot:
    """A checked URDF: its movable joints in file order, its meshes and the text MuJoCo reads.

    Attributes
    ----------
    path : Path
    name : str
        ``<robot name>``.
    joints : tuple of UrdfJoint
        Movable joints, in file order.
    meshes : dict
        Mesh file as written in the URDF -> the file found.
    mujoco_xml : str
        The cleaned URDF (absolute mesh paths, the ``<mujoco><compiler>`` options above).
    """

    path: Path
    name: str
    joints: tuple[UrdfJoint, ...]
    meshes: dict[str, Path] = field(default_factory=dict)
    mujoco_xml: str = ""


def _floats(text: str | None, n: int, where: str, default: tuple[float, ...] | None = None) -> tuple[float, ...]:
    if text is None:
        if default is None:
            raise InputError(f"{where}: missing")
        return default
    what = "a number" if n == 1 else f"{n} numbers"
    parts = text.split()
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        raise InputError(f"{where}: expected {what}, got {excerpt(text)}") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise InputError(f"{where}: expected {what.replace('number', 'finite number')}, got {excerpt(text)}")
    return vals


def _float(el: ET.Element, attr: str, where: str, default: float | None = None) -> float | None:
    text = el.get(attr)
    if text is None:
        return default
    return _floats(text, 1, f"{where} {attr}=")[0]


def _read_text(path: Path) -> str:
    if not path.is_file():
        raise InputError(f"URDF file {path} does not exist" if not path.exists() else f"{path}: not a file")
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_URDF_BYTES + 1)
    except OSError as exc:
        raise InputError(f"{path}: cannot read URDF ({exc.strerror or exc})") from None
    if len(data) > MAX_URDF_BYTES:
        raise InputError(f"{path}: URDF larger than {MAX_URDF_BYTES // 2**20} MB (a hand's URDF is ~100 KB)")
    text = decode_utf8(data, path, "URDF")
    head = text[:4096].upper()
    if "<!DOCTYPE" in head or "<!ENTITY" in text.upper():
        raise InputError(f"{path}: URDF with a DOCTYPE / ENTITY declaration; a URDF needs none (refused: entity "
                         "expansion)")
    return text


def _mesh_candidates(filename: str, base: Path, meshdir: str | None) -> list[Path]:
    """Where a URDF mesh reference may point (first existing wins)."""
    if filename.startswith("file://"):
        return [Path(filename[len("file://"):])]
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        pkg, _, rel = rest.partition("/")
        out = []
        for d in (base, *list(base.parents)[:4]):
            out += [d / rel, d / pkg / rel]
        return out
    p = Path(filename)
    if p.is_absolute():
        return [p]
    out = []
    if meshdir:
        out += [base / meshdir / filename, base / meshdir / p.name]
    return [*out, base / filename]


def read_urdf(path: str | os.PathLike[str]) -> UrdfRobot:
    """Read and check a URDF (structure, joints, limits, meshes) before MuJoCo sees it.

    Raises
    ------
    InputError
        Missing file, not XML, not a ``<robot>``, a joint or link element that breaks the format (the message
        names the element and the value), no movable joint, a mesh not found or in a format MuJoCo cannot read.
    """
    path = Path(path)
    text = _read_text(path)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        line, col = exc.position
        raise InputError(f"{path}: not valid XML at line {line}, column {col}: "
                         f"{shorten(str(exc).split(':')[0], 120)}") from None
    if root.tag != "robot":
        raise InputError(f"{path}: the root element is <{shorten(str(root.tag), 60)}>, a URDF's is <robot>")
    base = path.resolve().parent
    links = root.findall("link")
    if len(links) > _MAX_LINKS:
        raise InputError(f"{path}: {len(links)} links; a hand has tens")
    names: set[str] = set()
    for i, ln in enumerate(links):
        nm = ln.get("name")
        if not nm:
            raise InputError(f"{path}: <link> number {i + 1} has no name")
        if nm in names:
            raise InputError(f"{path}: two links named {excerpt(nm)}")
        names.add(nm)
    if not links:
        raise InputError(f"{path}: no <link> elements: not a URDF robot")
    # the <mujoco><compiler> extension: keep a user's meshdir, set the options a hand needs
    meshdir = None
    for mj in root.findall("mujoco"):
        for comp in mj.findall("compiler"):
            meshdir = comp.get("meshdir", meshdir)
        root.remove(mj)
    meshes: dict[str, Path] = {}
    for ln in links:
        for kind in ("visual", "collision"):
            for el in ln.findall(kind):
                where = f"{path}: link {excerpt(ln.get('name'))} <{kind}>"
                org = el.find("origin")
                if org is not None:
                    _floats(org.get("xyz"), 3, f"{where} <origin xyz>", (0.0, 0.0, 0.0))
                    _floats(org.get("rpy"), 3, f"{where} <origin rpy>", (0.0, 0.0, 0.0))
                geo = el.find("geometry")
                if geo is None or len(geo) == 0:
                    raise InputError(f"{where}: no <geometry>")
                g = geo[0]
                if g.tag == "mesh":
                    fn = g.get("filename")
                    if not fn:
                        raise InputError(f"{where} <mesh>: no filename")
                    if g.get("scale") is not None:
                        _floats(g.get("scale"), 3, f"{where} <mesh scale>")
                    found = meshes.get(fn) or next(
                        (c for c in _mesh_candidates(fn, base, meshdir) if c.is_file()), None)
                    if found is None:
                        raise InputError(f"{where}: mesh {excerpt(fn)} not found (looked relative to {base}"
                                         f"{' and ' + meshdir if meshdir else ''}; package:// under it and its "
                                         "parents)")
                    if found.suffix.lower() not in MESH_SUFFIXES:
                        raise InputError(f"{where}: mesh {excerpt(fn)}: MuJoCo reads STL, OBJ and MSH meshes, "
                                         f"not {excerpt(found.suffix or 'a file without a suffix')}; convert it (or "
                                         "use the URDF variant with STL/OBJ meshes)")
                    meshes[fn] = found
                    g.set("filename", str(found.resolve()))
                elif g.tag == "box":
                    size = _floats(g.get("size"), 3, f"{where} <box size>")
                    if min(size) <= 0:
                        raise InputError(f"{where} <box size>: sizes must be > 0, got {excerpt(g.get('size'))}")
                elif g.tag in ("cylinder", "capsule", "sphere"):
                    for attr in ("radius", *(("length",) if g.tag != "sphere" else ())):
                        v = _float(g, attr, f"{where} <{g.tag}>")
                        if v is None or v <= 0:
                            raise InputError(f"{where} <{g.tag}>: {attr} must be a number > 0, "
                                             f"got {excerpt(g.get(attr))}")
                else:
                    raise InputError(f"{where}: unknown geometry <{shorten(str(g.tag), 40)}> "
                                     "(box, cylinder, sphere or mesh)")
        inert = ln.find("inertial")
        if inert is not None:
            where = f"{path}: link {excerpt(ln.get('name'))} <inertial>"
            m = inert.find("mass")
            if m is None or inert.find("inertia") is None:   # MuJoCo's URDF reader needs both
                raise InputError(f"{where}: needs <mass value=...> and <inertia .../>")
            if m is not None:
                mv = _float(m, "value", f"{where} <mass>")
                if mv is None or mv < 0:
                    raise InputError(f"{where} <mass value>: must be >= 0, got {excerpt(m.get('value'))}")
            ine = inert.find("inertia")
            if ine is not None:
                for attr in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"):   # URDF (and MuJoCo) need all six
                    if _float(ine, attr, f"{where} <inertia>") is None:
                        raise InputError(f"{where} <inertia>: no {attr}= (a URDF inertia gives all six)")
    joints: list[UrdfJoint] = []
    children: dict[str, str] = {}
    jnames: set[str] = set()
    raw_mimic: dict[str, tuple[str, float, float]] = {}
    for i, jt in enumerate(root.findall("joint")):
        jn = jt.get("name")
        if not jn:
            raise InputError(f"{path}: <joint> number {i + 1} has no name")
        where = f"{path}: joint {excerpt(jn)}"
        if jn in jnames:
            raise InputError(f"{path}: two joints named {excerpt(jn)}")
        jnames.add(jn)
        typ = jt.get("type")
        if typ not in _TYPES:
            raise InputError(f"{where}: type {excerpt(typ)}; a URDF joint is one of {', '.join(_TYPES)}")
        if typ in ("floating", "planar"):
            raise InputError(f"{where}: a {typ} joint; a hand's joints are revolute, continuous, prismatic or "
                             "fixed (a hand model is fixed at its root: make that joint fixed)")
        ends = {}
        for end in ("parent", "child"):
            el = jt.find(end)
            ln = el.get("link") if el is not None else None
            if not ln:
                raise InputError(f"{where}: no <{end} link=...>")
            if ln not in names:
                raise InputError(f"{where}: <{end} link={excerpt(ln)}> names no link of this URDF")
            ends[end] = ln
        if ends["child"] in children:
            raise InputError(f"{where}: link {excerpt(ends['child'])} is already the child of joint "
                             f"{excerpt(children[ends['child']])}: a URDF is a tree")
        if ends["child"] == ends["parent"]:
            raise InputError(f"{where}: link {excerpt(ends['child'])} is its own parent")
        children[ends["child"]] = jn
        org = jt.find("origin")
        if org is not None:
            _floats(org.get("xyz"), 3, f"{where} <origin xyz>", (0.0, 0.0, 0.0))
            _floats(org.get("rpy"), 3, f"{where} <origin rpy>", (0.0, 0.0, 0.0))
        if typ == "fixed":
            continue
        ax = jt.find("axis")
        if ax is not None:
            axis = _floats(ax.get("xyz"), 3, f"{where} <axis xyz>", (1.0, 0.0, 0.0))
            if math.hypot(*axis) < 1e-9:
                raise InputError(f"{where} <axis xyz>: a zero axis, got {excerpt(ax.get('xyz'))}")
        lim = jt.find("limit")
        if typ == "continuous":
            lower, upper = -math.pi, math.pi
        else:
            if lim is None:
                raise InputError(f"{where}: a {typ} joint needs <limit lower=... upper=...> (URDF requires it)")
            lower = _float(lim, "lower", f"{where} <limit>", 0.0)
            upper = _float(lim, "upper", f"{where} <limit>", 0.0)
            assert lower is not None and upper is not None
            if not lower < upper:
                raise InputError(f"{where} <limit>: lower {excerpt(lim.get('lower'))} must be below upper "
                                 f"{excerpt(lim.get('upper'))}")
        vel = _float(lim, "velocity", f"{where} <limit>") if lim is not None else None
        eff = _float(lim, "effort", f"{where} <limit>") if lim is not None else None
        if vel is not None and vel < 0:
            raise InputError(f"{where} <limit velocity>: must be >= 0, got {excerpt(lim.get('velocity'))}")
        if eff is not None and eff < 0:
            raise InputError(f"{where} <limit effort>: must be >= 0, got {excerpt(lim.get('effort'))}")
        mim = jt.find("mimic")
        if mim is not None:
            target = mim.get("joint")
            if not target:
                raise InputError(f"{where} <mimic>: no joint=")
            mult = _float(mim, "multiplier", f"{where} <mimic>", 1.0)
            off = _float(mim, "offset", f"{where} <mimic>", 0.0)
            assert mult is not None and off is not None
            raw_mimic[jn] = (target, mult, off)
        joints.append(UrdfJoint(
            name=jn, type=typ, parent=ends["parent"], child=ends["child"], lower=float(lower), upper=float(upper),
            velocity=float(vel) if vel else DEFAULT_VELOCITY[typ], velocity_from_urdf=bool(vel),
            effort=float(eff) if eff else None))
    roots = [n for n in names if n not in children]
    if len(roots) != 1:
        raise InputError(f"{path}: {len(roots)} root links ({', '.join(sorted(roots)[:6])}"
                         f"{', ...' if len(roots) > 6 else ''}); a URDF is one tree: every link but the root is "
                         "the child of one joint" if roots else
                         f"{path}: no root link: the joints form a loop")
    if not joints:
        raise InputError(f"{path}: no movable joints (revolute, continuous or prismatic): nothing to command")
    movable = {j.name for j in joints}
    out = []
    for j in joints:
        if j.name in raw_mimic:
            target, mult, off = raw_mimic[j.name]
            if target not in movable or target in raw_mimic:
                raise InputError(f"{path}: joint {excerpt(j.name)} <mimic joint={excerpt(target)}>: not a movable "
                                 "joint that is itself commanded")
            j = UrdfJoint(**{**j.__dict__, "mimic": (target, mult, off)})
        out.append(j)
    ET.SubElement(root, "mujoco").append(ET.Element("compiler", {
        "strippath": "false", "discardvisual": "false", "fusestatic": "false", "balanceinertia": "true",
        "angle": "radian"}))
    return UrdfRobot(path=path, name=str(root.get("name") or path.stem), joints=tuple(out), meshes=meshes,
                     mujoco_xml=ET.tostring(root, encoding="unicode"))


def compile_urdf(robot: UrdfRobot) -> tuple[mujoco.MjSpec, mujoco.MjModel]:
    """MuJoCo's model of a checked URDF: its editable spec and the compiled model.

    Raises
    ------
    InputError
        MuJoCo refuses the model (its message, naming the element), or the model has a joint other than hinge /
        slide (a free joint: the hand is not fixed at its root).
    """
    try:
        spec = mujoco.MjSpec.from_string(robot.mujoco_xml)
        model = spec.compile()
    except ValueError as exc:
        raise InputError(f"{robot.path}: MuJoCo cannot load this URDF: {shorten(str(exc), 240)}") from None
    ok = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    bad = [i for i in range(model.njnt) if int(model.jnt_type[i]) not in ok]
    if bad:
        raise InputError(f"{robot.path}: joint {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, bad[0])!r} "
                         "became a free or ball joint in MuJoCo; a hand model is fixed at its root")
    return spec, model
