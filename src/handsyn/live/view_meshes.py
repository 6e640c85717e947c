"""A robot hand's MuJoCo geoms as triangle meshes, and their poses by forward kinematics of a command.

:class:`RobotMeshes` reads the visible geoms of the robot's MJCF once (groups 0-2, the ones MuJoCo's own viewer
shows; menagerie models keep their collision geoms in group 3) as vertices and faces in each geom's frame, with
its colour (the material's when it has one). :meth:`RobotMeshes.poses` puts the robot at a command on its own
private ``MjData`` (``mujoco.mj_kinematics``: positions only, no dynamics) and returns every geom's world pose; the
loop's simulation and kinematics are never touched.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from handsyn.errors import InputError  # noqa: E402
from handsyn.robots.kinematics import RobotKinematics, palm_frame  # noqa: E402

if TYPE_CHECKING:
    from handsyn.robots.spec import RobotSpec

__all__ = ["GeomMesh", "RobotMeshes", "geom_mesh"]

_PALM_POINTS = ("wrist", "index", "middle", "side")
VISIBLE_GROUPS = 3   # geom groups below this are drawn (MuJoCo's viewer default)


@dataclass(frozen=True)
class GeomMesh:
    """One geom as a triangle mesh in its own frame.

    Attributes
    ----------
    geom : int
        MuJoCo geom id.
    name : str
        Geom name, or ``geom<id>``.
    vertices : ndarray (n, 3) float32
        m, in the geom's frame.
    faces : ndarray (m, 3) uint32
        Vertex indices, counter-clockwise seen from outside.
    rgb : tuple of int
        Colour, 0-255.
    opacity : float
        0-1 (the geom's alpha).
    """

    geom: int
    name: str
    vertices: np.ndarray
    faces: np.ndarray
    rgb: tuple[int, int, int]
    opacity: float


def _primitive(kind: int, size: np.ndarray) -> Any:
    import trimesh.creation as tc

    t = mujoco.mjtGeom
    if kind == t.mjGEOM_SPHERE:
        return tc.icosphere(subdivisions=2, radius=float(size[0]))
    if kind == t.mjGEOM_CAPSULE:      # MuJoCo: radius, half-length of the cylinder part, along z
        return tc.capsule(height=2.0 * float(size[1]), radius=float(size[0]), count=[16, 16])
    if kind == t.mjGEOM_CYLINDER:
        return tc.cylinder(radius=float(size[0]), height=2.0 * float(size[1]), sections=24)
    if kind == t.mjGEOM_BOX:          # half-sizes
        return tc.box(extents=2.0 * np.asarray(size, dtype=float))
    if kind == t.mjGEOM_ELLIPSOID:
        m = tc.icosphere(subdivisions=2, radius=1.0)
        m.apply_scale(np.asarray(size, dtype=float))
        return m
    return None


def geom_mesh(model: mujoco.MjModel, g: int) -> GeomMesh | None:
    """Geom ``g`` of ``model`` as a :class:`GeomMesh`, or None for one not drawn (a plane, a height field, an
    invisible or collision-only geom)."""
    if model.geom_group[g] >= VISIBLE_GROUPS:
        return None
    mat = int(model.geom_matid[g])
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
    if rgba[3] <= 0.0:
        return None
    kind = int(model.geom_type[g])
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        va, vn = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
        fa, fn = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
        # MuJoCo stores mesh vertices in the geom's frame (it re-centres the mesh and moves geom_pos to match)
        verts = np.asarray(model.mesh_vert[va:va + vn], dtype=np.float32)
        faces = np.asarray(model.mesh_face[fa:fa + fn], dtype=np.uint32)
    else:
        prim = _primitive(kind, model.geom_size[g])
        if prim is None:
            return None
        verts = np.asarray(prim.vertices, dtype=np.float32)
        faces = np.asarray(prim.faces, dtype=np.uint32)
    if len(verts) == 0 or len(faces) == 0:
        return None
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
    rgb = tuple(int(round(float(c) * 255)) for c in np.clip(rgba[:3], 0.0, 1.0))
    return GeomMesh(g, name, verts, faces, (rgb[0], rgb[1], rgb[2]), float(min(rgba[3], 1.0)))


class RobotMeshes:
    """The robot's drawable geoms and their poses at a command, on a private ``MjData``.

    Parameters
    ----------
    spec : RobotSpec
        The robot.
    mjcf : path, optional
        Its MJCF (``--mjcf``); else found as :func:`handsyn.robots.resolve_mjcf` finds it.

    Attributes
    ----------
    meshes : list of GeomMesh
        The geoms drawn, in geom id order.
    has_palm : bool
        The YAML names the palm's points (``mimicry.palm``): :meth:`palm` gives the palm frame.
    """

    def __init__(self, spec: RobotSpec, mjcf: str | os.PathLike[str] | None = None) -> None:
        self.spec = spec
        self.kin = RobotKinematics(spec, mjcf=mjcf)     # its own model and MjData: never the loop's
        self.model, self.data = self.kin.model, self.kin.data
        self.meshes = [gm for g in range(self.model.ngeom) if (gm := geom_mesh(self.model, g)) is not None]
        if not self.meshes:
            raise InputError(f"robot {spec.name!r}: its MJCF has no visible geom to draw")
        self._geoms = np.array([gm.geom for gm in self.meshes])
        palm = (spec.mimicry or {}).get("palm")
        self.has_palm = isinstance(palm, dict) and set(palm) == set(_PALM_POINTS)
        if self.has_palm:
            self._palm_bodies = np.array([self.kin.body_id(str(palm[k]["body"])) for k in _PALM_POINTS])
            self._palm_offsets = np.array([np.asarray(palm[k].get("offset", (0.0, 0.0, 0.0)), dtype=float)
                                           for k in _PALM_POINTS])
        self.poses(spec.safe)

    @property
    def n_vertices(self) -> int:
        return int(sum(len(m.vertices) for m in self.meshes))

    def poses(self, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics of ``command`` (n_joints,) rad; returns the drawn geoms' positions (n, 3) m and
        orientations as unit quaternions (n, 4) w, x, y, z, in the model's world frame."""
        cmd = np.asarray(command, dtype=float)
        if cmd.shape != (self.spec.n_joints,):
            raise InputError(f"robot {self.spec.name!r} takes {self.spec.n_joints} joint values, got {cmd.shape}")
        self.kin.set_command(cmd)        # qpos from the command, then mujoco.mj_kinematics on self.data
        d = self.data
        pos = d.geom_xpos[self._geoms].copy()
        quat = np.empty((len(self._geoms), 4))
        for i, g in enumerate(self._geoms):
            mujoco.mju_mat2Quat(quat[i], d.geom_xmat[g])
        return pos, quat

    def palm(self) -> tuple[np.ndarray, np.ndarray] | None:
        """At the posture of the last :meth:`poses`: the palm's wrist point (3,) m and axes (3, 3) (columns x to the
        index, y wrist to middle knuckle, z palm normal), or None when the YAML names no palm."""
        if not self.has_palm:
            return None
        d = self.data
        p = d.xpos[self._palm_bodies] + np.einsum("nij,nj->ni", d.xmat[self._palm_bodies].reshape(-1, 3, 3),
                                                  self._palm_offsets)
        return p[0], palm_frame(p[0], p[1], p[2], p[3])

    def bounds(self, positions: np.ndarray, quats: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds (lo (3,), hi (3,)) m of every drawn vertex at these poses."""
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for gm, p, q in zip(self.meshes, positions, quats):
            R = np.empty(9)
            mujoco.mju_quat2Mat(R, q)
            v = gm.vertices @ R.reshape(3, 3).T + p
            lo, hi = np.minimum(lo, v.min(axis=0)), np.maximum(hi, v.max(axis=0))
        return lo, hi
