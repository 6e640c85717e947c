"""Where every link of a robot is, for ``/tf`` and a drawing of the robot: MuJoCo forward kinematics of a command.

:class:`RobotFrames` loads the robot's MJCF once, keeps a private ``MjData`` (``mj_kinematics`` only: no physics,
no contact), and turns a command (the robot's command joints, rad) into the pose of every body relative to its
parent body, the form of ROS 2 ``geometry_msgs/TransformStamped`` / ``tf2_msgs/TFMessage``. The command ->
joint-position map is :class:`handsyn.robots.RobotKinematics`'s (actuator transmissions, Mitra's coupled PIP/DIP).
:meth:`RobotFrames.geoms` lists the visible geoms (MuJoCo groups 0-2) of each body in the body's own frame, the
shapes the Foxglove scene of the robot is drawn from (:mod:`handsyn.link.channels`).
"""
from __future__ import annotations

import os
from dataclasses import dataclass

from typing import TYPE_CHECKING, Any

import numpy as np

from handsyn import robots   # lazy: MuJoCo loads when a RobotFrames is built, not when this module is imported
from handsyn.errors import InputError
from handsyn.mujoco_gl import configure_gl

configure_gl()   # before anything here loads MuJoCo (tests/test_mujoco_gl_first.py)

if TYPE_CHECKING:
    from handsyn.robots import RobotSpec


def _mujoco() -> Any:
    configure_gl()     # MuJoCo's GL backend is chosen before it loads
    import mujoco

    return mujoco

__all__ = ["RobotFrames", "Geom", "WORLD_FRAME", "robot_frames_or_none"]

WORLD_FRAME = "world"
"""The fixed frame the robot's root bodies hang from (``header.frame_id`` of their transforms)."""

VISIBLE_GROUPS = (0, 1, 2)   # the geom groups MuJoCo's viewer draws by default; Menagerie puts collision in 3
MAX_MESH_TRIANGLES = 100_000  # above this (all meshes together) meshes are drawn as their bounding boxes


@dataclass(frozen=True)
class Geom:
    """One visible geom of a body, in the body's frame.

    Attributes
    ----------
    body : str
        The frame (body name) it is fixed in.
    kind : {"box", "sphere", "cylinder", "capsule", "ellipsoid", "mesh"}
    size : ndarray (3,)
        MuJoCo's ``geom_size``: half sizes (box, ellipsoid), radius (sphere), radius and half length (cylinder,
        capsule), m.
    pos : ndarray (3,)
        Centre in the body frame, m.
    quat : ndarray (4,)
        Orientation in the body frame, ``(x, y, z, w)``.
    rgba : ndarray (4,)
        Colour, 0..1.
    vertices : ndarray (nv, 3) or None
        A mesh's vertices in the geom frame, m; None for primitives.
    faces : ndarray of int (nf, 3) or None
        A mesh's triangles, as indices into ``vertices``.
    """

    body: str
    kind: str
    size: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    rgba: np.ndarray
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None


def _wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


class RobotFrames:
    """Forward kinematics of every body of a robot's MJCF, as parent -> child transforms.

    Parameters
    ----------
    spec : RobotSpec or str
        The robot (or its name / YAML file).
    mjcf : path, optional
        Explicit MJCF (``--mjcf``); else found as :func:`handsyn.robots.resolve_mjcf` does.

    Attributes
    ----------
    parents, children : list of str
        Frame names of each transform, parent and child (bodies in MuJoCo's order; a root body's parent is
        :data:`WORLD_FRAME`). An unnamed body is ``body<id>``.
    joint_names : list of str
        Every hinge / slide joint of the model, in ``qpos`` order (the names of ``/joint_states``).

    Examples
    --------
    >>> frames = RobotFrames("mitra")
    >>> t, q = frames.transforms(np.zeros(frames.spec.n_joints))
    >>> t.shape, q.shape, len(frames.children) == len(t)
    ((16, 3), (16, 4), True)
    """

    def __init__(self, spec: RobotSpec | str, mjcf: str | os.PathLike[str] | None = None) -> None:
        mujoco = _mujoco()
        self.spec = robots.load_robot(spec) if isinstance(spec, str) else spec
        self.kin = robots.RobotKinematics(self.spec, mjcf=mjcf)
        m = self.model = self.kin.model
        self.data = mujoco.MjData(m)   # private: nothing else steps it
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}" for b in range(m.nbody)]
        names[0] = WORLD_FRAME
        self.body_names = names
        self._bodies = np.arange(1, m.nbody)
        self._parent_ids = m.body_parentid[1:].copy()
        self.children = names[1:]
        self.parents = [names[p] for p in self._parent_ids]
        self.joint_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
                            for j in range(m.njnt)]
        self._qadr = m.jnt_qposadr.copy()
        self._mj = mujoco

    @property
    def n_frames(self) -> int:
        return len(self.children)

    def joint_positions(self, command: np.ndarray) -> np.ndarray:
        """Every MJCF joint's position (njnt,) rad (or m for a slide joint) at ``command`` (n_joints,) rad."""
        return self.kin.qpos(np.asarray(command, dtype=float))[self._qadr]

    def transforms(self, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each body's pose in its parent's frame at ``command``.

        Parameters
        ----------
        command : ndarray (n_joints,)
            The robot's command joints, rad.

        Returns
        -------
        translation : ndarray (n_frames, 3)
            m, in the parent frame.
        rotation : ndarray (n_frames, 4)
            Unit quaternions ``(x, y, z, w)`` (ROS order).
        """
        d = self.data
        d.qpos[:] = self.kin.qpos(np.asarray(command, dtype=float))
        self._mj.mj_kinematics(self.model, d)
        b, p = self._bodies, self._parent_ids
        rp = d.xmat[p].reshape(-1, 3, 3)
        t = np.einsum("nji,nj->ni", rp, d.xpos[b] - d.xpos[p])          # R_p^T (x_b - x_p)
        qp, qb = d.xquat[p], d.xquat[b]                                # (w, x, y, z)
        w1, v1 = qp[:, :1], -qp[:, 1:]                                 # conj(q_p)
        w2, v2 = qb[:, :1], qb[:, 1:]
        w = w1 * w2 - np.sum(v1 * v2, axis=1, keepdims=True)
        v = w1 * v2 + w2 * v1 + np.cross(v1, v2)
        q = np.concatenate([v, w], axis=1)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        return t, q

    def geoms(self, max_triangles: int = MAX_MESH_TRIANGLES) -> list[Geom]:
        """The visible geoms (groups 0-2) of the robot's bodies (the world body's floor and walls left out).

        Meshes come as triangles when all meshes together have at most ``max_triangles``; else each mesh is its
        bounding box (kind ``box``), so a detailed hand stays a small message.
        """
        m, mujoco = self.model, self._mj
        visible = [g for g in range(m.ngeom) if m.geom_bodyid[g] > 0 and int(m.geom_group[g]) in VISIBLE_GROUPS]
        mesh_ids = {int(m.geom_dataid[g]) for g in visible if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH}
        n_tri = sum(int(m.mesh_facenum[i]) for i in mesh_ids)
        out: list[Geom] = []
        kinds = {mujoco.mjtGeom.mjGEOM_BOX: "box", mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
                 mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder", mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
                 mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoid", mujoco.mjtGeom.mjGEOM_MESH: "mesh"}
        for g in visible:
            kind = kinds.get(int(m.geom_type[g]))
            if kind is None:       # planes, height fields, SDFs: not part of a hand
                continue
            rgba = m.geom_rgba[g].copy()
            if m.geom_matid[g] >= 0 and np.allclose(rgba, [0.5, 0.5, 0.5, 1]):
                rgba = m.mat_rgba[m.geom_matid[g]].copy()
            size, tri = m.geom_size[g].copy(), None
            if kind == "mesh":
                mid = int(m.geom_dataid[g])
                v0, nv = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
                f0, nf = int(m.mesh_faceadr[mid]), int(m.mesh_facenum[mid])
                verts = m.mesh_vert[v0:v0 + nv]
                if n_tri <= max_triangles:
                    tri = (verts.astype(float), m.mesh_face[f0:f0 + nf].astype(np.int64))
                else:
                    lo, hi = verts.min(axis=0), verts.max(axis=0)
                    kind, size = "box", (hi - lo) / 2
                    rgba = rgba.copy()
                    # the box's centre is off the geom origin by the mesh's centre
                    centre = (hi + lo) / 2
                    rot = np.empty(9)
                    mujoco.mju_quat2Mat(rot, m.geom_quat[g])
                    pos = m.geom_pos[g] + rot.reshape(3, 3) @ centre
                    out.append(Geom(self.body_names[m.geom_bodyid[g]], kind, np.asarray(size, dtype=float),
                                    pos.copy(), _wxyz_to_xyzw(m.geom_quat[g].copy()), rgba))
                    continue
            out.append(Geom(self.body_names[m.geom_bodyid[g]], kind, np.asarray(size, dtype=float),
                            m.geom_pos[g].copy(), _wxyz_to_xyzw(m.geom_quat[g].copy()), rgba,
                            *(tri if tri is not None else (None, None))))
        return out


def robot_frames_or_none(spec: RobotSpec, mjcf: str | os.PathLike[str] | None = None
                         ) -> tuple[RobotFrames | None, str | None]:
    """:class:`RobotFrames` of ``spec``, or None and why (no MJCF found, a joint kind the kinematics cannot
    follow): a run without the model still publishes its joint states, only not ``/tf`` and the drawing."""
    try:
        return RobotFrames(spec, mjcf), None
    except InputError as exc:
        return None, str(exc)
