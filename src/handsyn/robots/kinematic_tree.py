"""A robot's kinematic tree as flat arrays, extracted once from a MuJoCo model, for compiled forward kinematics.

:class:`KinematicTree` holds the bodies that move a set of points (the points' bodies and all their ancestors), their
fixed offsets from the parent, their joints (axes, anchors) and the linear map from command joints to joint angles
(:attr:`handsyn.robots.RobotKinematics.transmission`). :mod:`handsyn.robots._vector_kernels` evaluates it exactly as
MuJoCo's ``mj_kinematics`` does (``tests/test_vector_kernels.py`` compares them). Only hinge and slide joints are
representable; :func:`tree_support` says why a model is not.
"""
from __future__ import annotations

from dataclasses import dataclass

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402  (after choosing the GL backend)
import numpy as np  # noqa: E402

from handsyn.errors import InputError

__all__ = ["KinematicTree", "UnsupportedKinematics", "HINGE", "SLIDE", "tree_support"]

HINGE: int = int(mujoco.mjtJoint.mjJNT_HINGE)
SLIDE: int = int(mujoco.mjtJoint.mjJNT_SLIDE)


class UnsupportedKinematics(InputError):
    """The model uses something the compiled forward kinematics cannot represent (the message says what)."""


def _ancestors(model: mujoco.MjModel, bodies: list[int]) -> list[int]:
    """The given bodies and all their ancestors below the world, in MuJoCo's (topological) body order."""
    keep: set[int] = set()
    for b in bodies:
        while b > 0 and b not in keep:
            keep.add(int(b))
            b = int(model.body_parentid[b])
    return sorted(keep)


def _body_name(model: mujoco.MjModel, b: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"#{b}"


def tree_support(model: mujoco.MjModel, bodies: list[int]) -> str | None:
    """Why the points fixed in ``bodies`` cannot be moved by the compiled kinematics, or None when they can.

    Their chains (the bodies and their ancestors) may hold hinge and slide joints only, and no mocap body (its pose
    is read from ``MjData.mocap_pos`` at run time, not from the model).
    """
    for b in _ancestors(model, bodies):
        if model.body_mocapid[b] >= 0:
            return f"body {_body_name(model, b)!r} is a mocap body"
        for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
            if model.jnt_type[j] not in (HINGE, SLIDE):
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"
                kind = mujoco.mjtJoint(int(model.jnt_type[j])).name
                return f"joint {name!r} of body {_body_name(model, b)!r} is a {kind} joint (hinge/slide only)"
    return None


@dataclass(frozen=True)
class KinematicTree:
    """The bodies, joints and points of a kinematic tree as contiguous arrays (MuJoCo conventions, metres).

    Attributes
    ----------
    body_ids : int64 (n_bodies,)
        MuJoCo ids of the tree's bodies, parents before children.
    parent : int64 (n_bodies,)
        Index of each body's parent in the tree, -1 for the world.
    body_pose : float (n_bodies, 7)
        Position (3) and unit quaternion (w, x, y, z) of each body in its parent's frame.
    jnt_ids : int64 (n_joints,)
        MuJoCo ids of the tree's joints, in the order the kernels apply them.
    jnt_start : int64 (n_bodies + 1,)
        Joints of body ``i`` are ``jnt_start[i]:jnt_start[i + 1]``, applied in that order.
    jnt_type : int64 (n_joints,)
        :data:`HINGE` or :data:`SLIDE`.
    jnt_geom : float (n_joints, 7)
        Axis (3) and anchor (3) in the body frame, and the angle at a zero command (``qpos - qpos0`` of MuJoCo).
    tr_ptr, tr_cmd, tr_coef : int64 (n_joints + 1,), int64 (nnz,), float (nnz,)
        The command -> joint map as sparse rows: angle of joint ``j`` = ``jnt_geom[j, 6]`` +
        ``sum(tr_coef[k] * cmd[tr_cmd[k]] for k in tr_ptr[j]:tr_ptr[j + 1])``.
    pt_body : int64 (n_points,)
        Tree index of each point's body.
    pt_offset : float (n_points, 3)
        Each point in its body's frame.
    pt_ptr, pt_jnt : int64 (n_points + 1,), int64 (...)
        The joints that move point ``t`` (of its body and of its ancestors): ``pt_jnt[pt_ptr[t]:pt_ptr[t + 1]]``.
    """

    body_ids: np.ndarray
    parent: np.ndarray
    body_pose: np.ndarray
    jnt_ids: np.ndarray
    jnt_start: np.ndarray
    jnt_type: np.ndarray
    jnt_geom: np.ndarray
    tr_ptr: np.ndarray
    tr_cmd: np.ndarray
    tr_coef: np.ndarray
    pt_body: np.ndarray
    pt_offset: np.ndarray
    pt_ptr: np.ndarray
    pt_jnt: np.ndarray

    @classmethod
    def from_model(cls, model: mujoco.MjModel, transmission: np.ndarray, qpos_base: np.ndarray,
                   bodies: list[int], offsets: np.ndarray) -> KinematicTree:
        """The tree moving points fixed in ``bodies`` at ``offsets`` (n, 3) m.

        ``qpos = qpos_base + transmission @ cmd`` is the model's joint position (nq,) at command ``cmd``
        (:class:`handsyn.robots.RobotKinematics`' ``qpos0`` and ``transmission``).

        Raises
        ------
        UnsupportedKinematics
            When :func:`tree_support` finds something the compiled kinematics cannot represent.
        """
        reason = tree_support(model, bodies)
        if reason is not None:
            raise UnsupportedKinematics(reason)
        offsets = np.asarray(offsets, dtype=float).reshape(len(bodies), 3)
        tree = _ancestors(model, bodies)
        index = {b: i for i, b in enumerate(tree)}
        parent = np.array([index.get(int(model.body_parentid[b]), -1) for b in tree], dtype=np.int64)
        pose = np.array([np.concatenate([model.body_pos[b], model.body_quat[b]]) for b in tree], dtype=float)
        jnt_start, jnt_type, geom, rows, jnt_index = [0], [], [], [], {}
        jnt_ids = []
        for b in tree:
            for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
                a = model.jnt_qposadr[j]
                jnt_index[j] = len(jnt_type)
                jnt_ids.append(j)
                jnt_type.append(int(model.jnt_type[j]))
                geom.append(np.concatenate([model.jnt_axis[j], model.jnt_pos[j], [qpos_base[a] - model.qpos0[a]]]))
                rows.append(np.asarray(transmission[a], dtype=float))
            jnt_start.append(len(jnt_type))
        tr_ptr, tr_cmd, tr_coef = [0], [], []
        for row in rows:
            nz = np.flatnonzero(row)
            tr_cmd.extend(nz.tolist())
            tr_coef.extend(row[nz].tolist())
            tr_ptr.append(len(tr_cmd))
        pt_ptr, pt_jnt = [0], []
        for b in bodies:
            chain = []
            while b > 0:
                chain.extend(jnt_index[j] for j in range(model.body_jntadr[b],
                                                         model.body_jntadr[b] + model.body_jntnum[b]))
                b = int(model.body_parentid[b])
            pt_jnt.extend(sorted(chain))
            pt_ptr.append(len(pt_jnt))
        i64 = np.int64
        return cls(body_ids=np.array(tree, dtype=i64), parent=parent, body_pose=np.ascontiguousarray(pose),
                   jnt_ids=np.array(jnt_ids, dtype=i64), jnt_start=np.array(jnt_start, dtype=i64),
                   jnt_type=np.array(jnt_type, dtype=i64),
                   jnt_geom=np.array(geom, dtype=float).reshape(-1, 7),
                   tr_ptr=np.array(tr_ptr, dtype=i64), tr_cmd=np.array(tr_cmd, dtype=i64),
                   tr_coef=np.array(tr_coef, dtype=float),
                   pt_body=np.array([index.get(int(b), -1) for b in bodies], dtype=i64),
                   pt_offset=np.ascontiguousarray(offsets), pt_ptr=np.array(pt_ptr, dtype=i64),
                   pt_jnt=np.array(pt_jnt, dtype=i64))

    @property
    def n_bodies(self) -> int:
        return int(self.body_ids.size)

    @property
    def n_joints(self) -> int:
        return int(self.jnt_type.size)

    @property
    def n_points(self) -> int:
        return int(self.pt_body.size)

    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """The tree as two arrays (ints, reals), the form the per-frame kernels take.

        ints = (n_bodies, n_joints, n_points, nnz, len(pt_jnt), parent, jnt_start, jnt_type, tr_ptr, tr_cmd,
        pt_body, pt_ptr, pt_jnt); reals = (body_pose, jnt_geom, tr_coef, pt_offset), each row-major.
        """
        ints = np.concatenate([[self.n_bodies, self.n_joints, self.n_points, self.tr_cmd.size, self.pt_jnt.size],
                               self.parent, self.jnt_start, self.jnt_type, self.tr_ptr, self.tr_cmd, self.pt_body,
                               self.pt_ptr, self.pt_jnt]).astype(np.int64)
        reals = np.concatenate([self.body_pose.ravel(), self.jnt_geom.ravel(), self.tr_coef,
                                self.pt_offset.ravel()]).astype(float)
        return ints, reals

    def arrays(self) -> tuple[np.ndarray, ...]:
        """The arrays the kernels take, in their argument order (``parent`` ... ``pt_jnt``)."""
        return (self.parent, self.body_pose, self.jnt_start, self.jnt_type, self.jnt_geom, self.tr_ptr,
                self.tr_cmd, self.tr_coef, self.pt_body, self.pt_offset, self.pt_ptr, self.pt_jnt)
