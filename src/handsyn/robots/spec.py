"""Robot descriptions as data: one YAML file per robot (joints, limits, postures, coupling, mapping, MJCF).

A robot is a file, not code: drop ``NAME.yaml`` in ``src/handsyn/robots/data/`` or in a folder listed in the
environment variable ``HANDSYN_ROBOTS`` and it appears in ``handsyn robots list``. The format is described in
``docs/robots.md``. Joint units are radians, velocities rad/s.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from handsyn.errors import InputError, decode_utf8, excerpt, finite_float, shorten
from handsyn.hand.state import HUMAN_ANGLES
from handsyn.robots.sim_block import parse_sim_block
from handsyn.yaml_keys import check_duplicate_keys

__all__ = [
    "RobotSpec", "load_robot", "list_robots", "robot_search_dirs", "resolve_mjcf", "MODELS_ENV", "ROBOTS_ENV",
    "MAX_ROBOT_FILE_BYTES", "MAX_ROBOT_JOINTS",
]

MODELS_ENV = "HANDSYN_ROBOT_MODELS"   # folders holding third-party robot models (e.g. a mujoco_menagerie copy)
ROBOTS_ENV = "HANDSYN_ROBOTS"         # extra folders holding robot YAML files
_POSTURES = ("neutral", "reference", "safe")
# A robot file is a few KB; these limits refuse what no robot needs before it costs time or memory.
MAX_ROBOT_FILE_BYTES = 256 * 1024  # 60x the largest packaged robot; bounds a load to well under a second
MAX_ROBOT_JOINTS = 256
_MAX_YAML_DEPTH = 32        # nesting of mappings / lists
_MAX_YAML_ALIASES = 100     # uses of *alias
_MAX_YAML_NODES = 200_000   # nodes after expanding aliases (an "alias bomb" expands to billions)


@dataclass(frozen=True)
class RobotSpec:
    """A robot's command interface.

    Attributes
    ----------
    name : str
    joints : tuple of str
        Command joint names, in command order (n_joints,).
    lower, upper : ndarray (n_joints,)
        Position limits, rad.
    velocity : ndarray (n_joints,)
        Velocity limits, rad/s (> 0).
    neutral, reference, safe : ndarray (n_joints,)
        Postures, rad: ``neutral`` (relaxed), ``reference`` (zero of the mapping, the paper's 50 % flexed hand for
        Mitra), ``safe`` (where the robot goes when the command stream stops).
    actuators : tuple of str
        MJCF actuator driving each command joint.
    coupling : tuple of dict
        Passive joints following a command joint: ``{"joint": mjcf joint, "follows": command joint, "ratio": r}``.
    mjcf : dict
        Where the MJCF is: ``{"package": file}`` (shipped with handsyn) or ``{"search": relative path}``
        (looked up in ``$HANDSYN_ROBOT_MODELS``).
    joint_map : dict
        Joint-to-joint mapping table (see :class:`handsyn.robots.JointMapping`).
    retarget : dict
        Vector retargeting settings (see :class:`handsyn.robots.VectorRetargeting`), empty when unsupported.
    mimicry : dict
        Palm frame and digit base/tip points for the mimicry measure (see :mod:`handsyn.robots.mimicry`).
    glove_pairing : dict
        ``{robot joint: {glove DoF: weight}}``: the stated rule that pairs a data-glove posture (rad) with a robot
        posture, ``q = reference + sum_k w_k glove_k`` (:func:`handsyn.pls.pairing.postures_from_glove`); empty
        when the robot has none.
    sim : dict
        Physics settings applied to the loaded MuJoCo model (:mod:`handsyn.robots.sim_block`): gravity
        compensation, actuator gains / force ranges, excluded contacts, time step.
    view : dict
        Free camera for rendering: ``azimuth``, ``elevation`` (deg), ``distance`` (m), optional ``lookat`` [x, y, z].
    default_mapping : str
        The mapping used when none is named (YAML ``mapping``, default ``joint``; one of :func:`available_mappings`).
    """

    name: str
    description: str
    joints: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    neutral: np.ndarray
    reference: np.ndarray
    safe: np.ndarray
    actuators: tuple[str, ...]
    handedness: str | None = None
    coupling: tuple[dict[str, Any], ...] = ()
    mjcf: dict[str, str] = field(default_factory=dict)
    joint_map: dict[str, Any] = field(default_factory=dict)
    retarget: dict[str, Any] = field(default_factory=dict)
    view: dict[str, float] = field(default_factory=dict)
    mimicry: dict[str, Any] = field(default_factory=dict)
    sim: dict[str, Any] = field(default_factory=dict)
    glove_pairing: dict[str, dict[str, float]] = field(default_factory=dict)
    source: str = ""
    default_mapping: str = "joint"

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    def index(self, joint: str) -> int:
        """Position of a command joint (raises :class:`InputError` naming the robot's joints)."""
        try:
            return self.joints.index(joint)
        except ValueError:
            raise InputError(f"robot {self.name!r} has no joint {joint!r}; joints: {', '.join(self.joints)}") from None

    def posture(self, name: str) -> np.ndarray:
        """One of the named postures (``neutral``, ``reference``, ``safe``), a copy, rad."""
        if name not in _POSTURES:
            raise InputError(f"unknown posture {name!r}; expected one of {', '.join(_POSTURES)}")
        return np.array(getattr(self, name), dtype=float)

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(np.all(np.isfinite(q)) and np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def to_dict(self) -> dict[str, Any]:
        """A plain summary (for ``handsyn robots show`` and the link's ``welcome`` message)."""
        return {
            "name": self.name, "description": self.description, "handedness": self.handedness,
            "joints": list(self.joints), "lower": self.lower.tolist(), "upper": self.upper.tolist(),
            "velocity": self.velocity.tolist(), "neutral": self.neutral.tolist(),
            "reference": self.reference.tolist(), "safe": self.safe.tolist(),
            "coupling": [dict(c) for c in self.coupling], "mjcf": dict(self.mjcf), "source": self.source,
            "mappings": available_mappings(self), "default_mapping": self.default_mapping,
        }


def available_mappings(spec: RobotSpec) -> list[str]:
    out = []
    if spec.joint_map:
        out += ["joint", "synergy"]
    if spec.retarget:
        out.append("vector")
    if spec.joint_map and spec.mimicry:
        out.append("direction")
    return out


def robot_search_dirs() -> list[Path]:
    """Folders searched for robot YAML files: ``$HANDSYN_ROBOTS`` (``os.pathsep`` separated) then the package."""
    dirs = [Path(p) for p in os.environ.get(ROBOTS_ENV, "").split(os.pathsep) if p]
    dirs.append(Path(str(resources.files("handsyn.robots") / "data")))
    return dirs


def list_robots() -> list[str]:
    """Names of all robots found (sorted, first occurrence wins)."""
    names: set[str] = set()
    for d in robot_search_dirs():
        if d.is_dir():
            names.update(p.stem for p in d.glob("*.yaml"))
    return sorted(names)


def _find_yaml(name: str) -> Path:
    p = Path(name)
    try:
        if p.suffix in (".yaml", ".yml"):
            if not p.is_file():
                raise InputError(f"robot description {p} does not exist")
            return p
        for d in robot_search_dirs():
            cand = d / f"{name}.yaml"
            if cand.is_file():
                return cand
    except (OSError, ValueError) as exc:   # a name the file system refuses (too long, NUL): no such robot
        raise InputError(f"unknown robot {excerpt(name)}: {getattr(exc, 'strerror', None) or exc}") from None
    raise InputError(f"unknown robot {name!r}; known robots: {', '.join(list_robots())} "
                     f"(add one as a YAML file, see docs/robots.md)")


class _YAMLLimit(Exception):
    """A robot YAML file beyond one of the limits above."""


_SafeLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when present: ~10x faster


def _check_yaml_events(text: str) -> None:
    """Depth, alias uses and expanded size of a YAML document, from its parse events (nothing is built yet).

    The expanded size counts every value once per use, so aliases repeated inside aliases (an "alias bomb")
    are measured without being expanded.
    """
    stack: list[int] = []          # values counted so far in each open collection
    anchored: list[str | None] = []
    sizes: dict[str, int] = {}     # anchor -> expanded size of its node
    aliases = total = 0
    for ev in yaml.parse(text, Loader=_SafeLoader):
        if isinstance(ev, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            stack.append(1)
            anchored.append(ev.anchor)
            if len(stack) > _MAX_YAML_DEPTH:
                raise _YAMLLimit(f"YAML nested deeper than {_MAX_YAML_DEPTH} levels")
            continue
        if isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            n, anchor = stack.pop(), anchored.pop()
        elif isinstance(ev, yaml.ScalarEvent):
            n, anchor = 1, ev.anchor
        elif isinstance(ev, yaml.AliasEvent):
            aliases += 1
            if aliases > _MAX_YAML_ALIASES:
                raise _YAMLLimit(f"more than {_MAX_YAML_ALIASES} YAML aliases (*name)")
            n, anchor = sizes.get(ev.anchor, 1), None
        else:
            continue
        if anchor is not None:
            sizes[anchor] = n
        if stack:
            stack[-1] += n
        else:
            total += n
        if (stack[0] if stack else total) > _MAX_YAML_NODES or total > _MAX_YAML_NODES:
            raise _YAMLLimit(f"YAML expands to more than {_MAX_YAML_NODES} values (aliases repeated in aliases)")


def _read_yaml(path: Path) -> Any:
    """Parse a robot file: size limit, UTF-8, safe YAML with depth / alias / size limits."""
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_ROBOT_FILE_BYTES + 1)
    except OSError as exc:
        raise InputError(f"{path}: cannot read robot description ({exc.strerror or exc})") from None
    if len(data) > MAX_ROBOT_FILE_BYTES:
        raise InputError(f"{path}: robot description is larger than {MAX_ROBOT_FILE_BYTES // 1024} KB "
                         "(a robot file is a few KB)")
    text = decode_utf8(data, path, "robot description")
    try:
        _check_yaml_events(text)
        check_duplicate_keys(path, yaml.compose(text, Loader=_SafeLoader))
        return yaml.load(text, Loader=_SafeLoader)  # noqa: S506 - the safe loader (C or Python)
    except _YAMLLimit as exc:
        raise InputError(f"{path}: {exc}; a robot description needs none of that") from None
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not valid YAML: {shorten(str(exc), 300)}") from None
    except InputError:
        raise
    except ValueError as exc:  # an integer of more than 4,300 digits (Python's int/str conversion limit)
        raise InputError(f"{path}: unreadable value ({shorten(str(exc), 120)})") from None


def _join(names: list[str], limit: int = 200) -> str:
    """Names joined by commas, cut to ``limit`` characters with "…"."""
    text = ", ".join(n if len(n) <= 40 else n[:39] + "…" for n in names[:20])
    return text if len(text) <= limit and len(names) <= 20 else text[:limit - 1] + "…"


def _posture(raw: Any, key: str, joints: tuple[str, ...], lower: np.ndarray, upper: np.ndarray,
             src: Path) -> np.ndarray:
    """A posture from a list, or a mapping joint -> value with optional ``"*"`` default.

    A value is a number (rad) or a string ``"P%"``: P percent of the way from the lower to the upper limit.
    """
    n = len(joints)

    def value(v: Any, i: int, where: str) -> float:
        if isinstance(v, str) and v.strip().endswith("%"):
            try:
                frac = float(v.strip()[:-1]) / 100.0
            except ValueError:
                raise InputError(f"{src}: {where}: bad percentage {excerpt(v)}") from None
            if not np.isfinite(frac):
                raise InputError(f"{src}: {where}: bad percentage {excerpt(v)}")
            return float(lower[i] + frac * (upper[i] - lower[i]))
        f = finite_float(v)
        if f is not None:
            return f
        raise InputError(f"{src}: {where}: expected a finite number (rad) or 'P%', got {excerpt(v)}")

    if isinstance(raw, list):
        if len(raw) != n:
            raise InputError(f"{src}: posture {key!r} has {len(raw)} values, the robot has {n} joints")
        out = np.array([value(v, i, f"{key}[{i}]") for i, v in enumerate(raw)])
    elif isinstance(raw, dict):
        unknown = set(raw) - set(joints) - {"*"}
        if unknown:
            raise InputError(f"{src}: posture {key!r} names unknown joints: "
                             f"{_join(sorted(map(str, unknown)))}")
        if "*" not in raw and set(raw) != set(joints):
            missing = [j for j in joints if j not in raw]
            raise InputError(f"{src}: posture {key!r} lacks joints {_join(missing)} "
                             "(or give a '*' default)")
        out = np.array([value(raw.get(j, raw.get("*")), i, f"{key}.{j}") for i, j in enumerate(joints)])
    else:
        raise InputError(f"{src}: posture {key!r} must be a list or a mapping joint -> value")
    bad = [joints[i] for i in range(n) if not (lower[i] - 1e-9 <= out[i] <= upper[i] + 1e-9)]
    if bad:
        raise InputError(f"{src}: posture {key!r} is outside the joint limits at {_join(bad)}")
    return out


def load_robot(name: str | os.PathLike[str]) -> RobotSpec:
    """Load a robot description by name (``mitra``, ``allegro``, ...) or from a YAML path.

    Raises
    ------
    InputError
        Unknown robot, or a YAML file that breaks the format (the message names file and field).
    """
    path = _find_yaml(str(name))
    raw = _read_yaml(path)
    if not isinstance(raw, dict):
        raise InputError(f"{path}: a robot description must be a YAML mapping")
    for key in ("name", "joints"):
        if key not in raw:
            raise InputError(f"{path}: missing required field {key!r}")
    for key in ("name", "description"):
        if key in raw and not isinstance(raw[key], str):
            raise InputError(f"{path}: {key!r} must be a string, got {excerpt(raw[key])}")
    jl = raw["joints"]
    if not isinstance(jl, list) or not jl:
        raise InputError(f"{path}: 'joints' must be a non-empty list")
    if len(jl) > MAX_ROBOT_JOINTS:
        raise InputError(f"{path}: {len(jl)} joints; handsyn drives at most {MAX_ROBOT_JOINTS}")
    names, lo, hi, vel, act = [], [], [], [], []
    for i, j in enumerate(jl):
        if not isinstance(j, dict) or "name" not in j:
            raise InputError(f"{path}: joints[{i}] must be a mapping with a 'name'")
        if not isinstance(j["name"], str) or not j["name"]:
            raise InputError(f"{path}: joints[{i}].name must be a non-empty string, got {excerpt(j['name'])}")
        if not isinstance(j.get("actuator", ""), str):
            raise InputError(f"{path}: joints[{i}].actuator must be a string, got {excerpt(j['actuator'])}")
        jn = excerpt(j["name"])
        limits = {}
        for key in ("lower", "upper", "velocity"):
            v = finite_float(j.get(key))
            if v is None:
                raise InputError(f"{path}: joint {jn}: {key!r} must be a finite number, got {excerpt(j.get(key))}")
            limits[key] = v
        if not limits["lower"] < limits["upper"]:
            raise InputError(f"{path}: joint {jn}: lower {limits['lower']} must be below upper {limits['upper']}")
        if not limits["velocity"] > 0:
            raise InputError(f"{path}: joint {jn}: velocity limit must be > 0, got {limits['velocity']}")
        names.append(j["name"])
        lo.append(limits["lower"])
        hi.append(limits["upper"])
        vel.append(limits["velocity"])
        act.append(str(j.get("actuator", j["name"])))
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise InputError(f"{path}: duplicate joint names: {_join(dup)}")
    joints = tuple(names)
    lower, upper = np.array(lo), np.array(hi)
    postures = {}
    for key in _POSTURES:
        default = raw.get("neutral", {"*": "0%"}) if key != "neutral" else {"*": "0%"}
        postures[key] = _posture(raw.get(key, default), key, joints, lower, upper, path)
    coupling = []
    raw_coupling = raw.get("coupling", []) or []
    if not isinstance(raw_coupling, list):
        raise InputError(f"{path}: 'coupling' must be a list of {{joint, follows, ratio}} entries")
    for i, c in enumerate(raw_coupling):
        if not isinstance(c, dict) or not {"joint", "follows", "ratio"} <= set(c):
            raise InputError(f"{path}: each coupling entry needs 'joint', 'follows' and 'ratio'")
        if not isinstance(c["joint"], str):
            raise InputError(f"{path}: coupling[{i}].joint must be a joint name, got {excerpt(c['joint'])}")
        if c["follows"] not in joints:
            raise InputError(f"{path}: coupling follows unknown joint {excerpt(c['follows'])}")
        if not _is_finite_number(c["ratio"]):
            raise InputError(f"{path}: coupling of {excerpt(c['joint'])}: 'ratio' must be a finite number, "
                             f"got {excerpt(c['ratio'])}")
        coupling.append({"joint": str(c["joint"]), "follows": str(c["follows"]), "ratio": float(c["ratio"])})
    mjcf = raw.get("mjcf") or {}
    if mjcf and not (isinstance(mjcf, dict) and len(mjcf) == 1 and set(mjcf) <= {"package", "search", "path"}
                     and all(isinstance(v, str) for v in mjcf.values())):
        raise InputError(f"{path}: 'mjcf' must be {{package: FILE}}, {{search: RELATIVE_PATH}} or {{path: FILE}}")
    handed = raw.get("handedness")
    if handed not in (None, "right", "left"):
        raise InputError(f"{path}: 'handedness' must be right, left or absent, got {excerpt(handed)}")
    jm = _joint_map(raw.get("joint_map") or {}, joints, path)
    retarget = raw.get("retarget") or {}
    if not isinstance(retarget, dict):
        raise InputError(f"{path}: 'retarget' must be a mapping (see docs/robots.md)")
    mimicry = raw.get("mimicry") or {}
    if not isinstance(mimicry, dict):
        raise InputError(f"{path}: 'mimicry' must be a mapping with 'palm' and 'fingers' (see docs/robots.md)")
    spec = RobotSpec(
        name=str(raw["name"]), description=str(raw.get("description", "")), joints=joints,
        lower=lower, upper=upper, velocity=np.array(vel), actuators=tuple(act), handedness=handed,
        coupling=tuple(coupling), mjcf={str(k): str(v) for k, v in mjcf.items()}, joint_map=jm,
        retarget=retarget, view=_view(raw.get("view"), path), mimicry=mimicry,
        sim=parse_sim_block(raw.get("sim"), joints, path),
        glove_pairing=_glove_pairing(raw.get("glove_pairing"), joints, path), source=str(path), **postures)
    if "mapping" not in raw:
        return spec
    default = raw["mapping"]
    if default not in available_mappings(spec):
        raise InputError(f"{path}: 'mapping' (the default mapping) must be one this robot supports "
                         f"({', '.join(available_mappings(spec)) or 'none'}), got {excerpt(default)}")
    return replace(spec, default_mapping=str(default))


def _is_finite_number(v: Any) -> bool:
    return finite_float(v) is not None


def _joint_map(jm: Any, joints: tuple[str, ...], path: Path) -> dict[str, Any]:
    """Check the ``joint_map`` block (structure, joint and human-angle names, numbers); returns it."""
    if not jm:
        return {}
    if not isinstance(jm, dict):
        raise InputError(f"{path}: 'joint_map' must be a mapping (see docs/robots.md)")
    for key in ("human_reference_deg", "human_range_deg", "gain"):
        if key in jm and not _is_finite_number(jm[key]):
            raise InputError(f"{path}: joint_map.{key} must be a finite number, got {excerpt(jm[key])}")
    if "human_range_deg" in jm and jm["human_range_deg"] == 0:
        raise InputError(f"{path}: joint_map.human_range_deg must not be 0")
    sm = jm.get("smoothing", 1)
    if not isinstance(sm, int) or isinstance(sm, bool) or sm < 1:
        raise InputError(f"{path}: joint_map.smoothing must be a whole number of frames >= 1, got {excerpt(sm)}")
    table = jm.get("joints", {})
    if not isinstance(table, dict):
        raise InputError(f"{path}: joint_map.joints must be a mapping robot joint -> {{human angle: weight}}")
    unknown = [str(j) for j in table if j not in joints]
    if unknown:
        raise InputError(f"{path}: joint_map names unknown joints: {_join(sorted(unknown))}")
    for jname, entry in table.items():
        where = f"{path}: joint_map.joints.{jname}"
        opts = entry if isinstance(entry, dict) and "sources" in entry else {}
        sources = entry.get("sources") if opts else entry
        if not isinstance(sources, dict) or not sources:
            raise InputError(f"{where} must map human angle names to weights")
        for hname, w in sources.items():
            if hname not in HUMAN_ANGLES:
                raise InputError(f"{where}: unknown human angle {excerpt(hname)}; known: {', '.join(HUMAN_ANGLES)}")
            if not _is_finite_number(w):
                raise InputError(f"{where}.{hname}: weight must be a finite number, got {excerpt(w)}")
        for key in ("human_reference_deg", "human_range_deg", "gain"):
            if key in opts and not _is_finite_number(opts[key]):
                raise InputError(f"{where}.{key} must be a finite number, got {excerpt(opts[key])}")
        if opts.get("human_range_deg") == 0:
            raise InputError(f"{where}.human_range_deg must not be 0")
    return jm


def _glove_pairing(raw: Any, joints: tuple[str, ...], path: Path) -> dict[str, dict[str, float]]:
    """The YAML ``glove_pairing`` block: ``{JOINT: {GLOVE_DOF: weight}}``, weights finite numbers."""
    if raw is None:
        return {}
    if not isinstance(raw, dict) or not raw:
        raise InputError(f"{path}: 'glove_pairing' must map robot joints to {{glove DoF: weight}}, "
                         f"got {excerpt(raw)}")
    out: dict[str, dict[str, float]] = {}
    for joint, sources in raw.items():
        if joint not in joints:
            raise InputError(f"{path}: glove_pairing names {excerpt(joint)}, not a joint of this robot "
                             f"({', '.join(joints)})")
        if not isinstance(sources, dict) or not sources:
            raise InputError(f"{path}: glove_pairing.{joint} must map glove DoF names to weights, "
                             f"got {excerpt(sources)}")
        row = {}
        for dof, w in sources.items():
            if not isinstance(dof, str) or isinstance(w, bool) or not isinstance(w, (int, float)) \
                    or not np.isfinite(w) or abs(w) > 1e3:
                raise InputError(f"{path}: glove_pairing.{joint}.{excerpt(dof)} must be a finite number within "
                                 f"+-1000, got {excerpt(w)}")
            row[dof] = float(w)
        out[str(joint)] = row
    return out


def _view(raw: Any, path: Path) -> dict[str, Any]:
    if raw is None:
        return {}
    if not isinstance(raw, dict) or set(raw) - {"azimuth", "elevation", "distance", "lookat"}:
        raise InputError(f"{path}: 'view' takes azimuth, elevation, distance and lookat")
    for key in ("azimuth", "elevation", "distance"):
        if key in raw and not _is_finite_number(raw[key]):
            raise InputError(f"{path}: view.{key} must be a number, got {excerpt(raw[key])}")
    look = raw.get("lookat")
    if look is not None and not (isinstance(look, list) and len(look) == 3 and all(map(_is_finite_number, look))):
        raise InputError(f"{path}: view.lookat must be [x, y, z] in metres, got {excerpt(look)}")
    return dict(raw)


def resolve_mjcf(spec: RobotSpec, mjcf: str | os.PathLike[str] | None = None) -> Path:
    """Path of the robot's MJCF file.

    Order: ``mjcf`` argument (``--mjcf``), the package copy (``mjcf: {package: ...}``), then each folder in
    ``$HANDSYN_ROBOT_MODELS`` joined with ``mjcf: {search: ...}``.

    Raises
    ------
    InputError
        Saying where it looked and how to point handsyn at the model.
    """
    if mjcf is not None:
        p = Path(mjcf)
        if p.is_dir() and "search" in spec.mjcf:
            p = p / spec.mjcf["search"]
        if not p.is_file():
            raise InputError(f"MJCF file {p} does not exist")
        return p
    if "package" in spec.mjcf:
        p = Path(spec.source).parent / spec.mjcf["package"]
        if not p.is_file():
            raise InputError(f"robot {spec.name!r}: packaged MJCF {p} is missing")
        return p
    if "path" in spec.mjcf:
        p = Path(os.path.expanduser(spec.mjcf["path"]))
        if not p.is_absolute():
            p = Path(spec.source).parent / p
        if not p.is_file():
            raise InputError(f"robot {spec.name!r}: MJCF {p} does not exist")
        return p
    if "search" in spec.mjcf:
        rel = spec.mjcf["search"]
        dirs = [Path(d) for d in os.environ.get(MODELS_ENV, "").split(os.pathsep) if d]
        for d in dirs:
            if (d / rel).is_file():
                return d / rel
        where = ", ".join(str(d) for d in dirs) or f"(${MODELS_ENV} is not set)"
        raise InputError(
            f"robot {spec.name!r} needs the MJCF model {rel}; not found in {where}. Get mujoco_menagerie "
            f"(github.com/google-deepmind/mujoco_menagerie) and pass --mjcf PATH/{rel} or set "
            f"{MODELS_ENV}=PATH_TO_MENAGERIE")
    raise InputError(f"robot {spec.name!r} has no MJCF model (its YAML has no 'mjcf' entry)")
