"""Forward kinematics of a robot's command space with MuJoCo: command joints -> MJCF joint positions -> points.

Command joints are the robot's actuators (see :class:`RobotSpec`). A joint actuator sets one joint; a fixed-tendon
actuator (Shadow's coupled distal pairs) sets the tendon length, split equally over its joints; the YAML's
``coupling`` entries make passive joints follow a command joint (Mitra's PIP/DIP). Other joints stay at ``qpos0``.
"""
from __future__ import annotations

import os

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402  (after choosing the GL backend)
import numpy as np  # noqa: E402

from handsyn.errors import InputError
from handsyn.robots.spec import RobotSpec, resolve_mjcf

__all__ = ["RobotKinematics", "load_mjcf", "palm_frame"]


def load_mjcf(spec: RobotSpec, mjcf: str | os.PathLike[str] | None = None) -> mujoco.MjModel:
    """Load the robot's MuJoCo model (see :func:`handsyn.robots.resolve_mjcf` for where it is looked up)."""
    path = resolve_mjcf(spec, mjcf)
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise InputError(f"{path}: MuJoCo cannot load this MJCF: {exc}") from None


def _cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross costs ~20 us on 3-vectors; this is the per-frame path
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def palm_frame(origin: np.ndarray, index: np.ndarray, middle: np.ndarray, side: np.ndarray) -> np.ndarray:
    """Palm axes as a rotation matrix, built the same way for a human hand and a robot hand.

    y points from the origin (wrist) to the middle knuckle, z is the palm normal ``(index - o) x (side - o)``
    made orthogonal to y, x = y x z. Inputs are 3-vectors (any common frame); returns (3, 3), columns x, y, z.
    """
    y = middle - origin
    y = y / np.sqrt(y @ y)
    n = _cross3(index - origin, side - origin)
    z = n - (n @ y) * y
    z = z / np.sqrt(z @ z)
    out = np.empty((3, 3))
    out[:, 0] = _cross3(y, z)
    out[:, 1] = y
    out[:, 2] = z
    return out


class RobotKinematics:
    """MuJoCo forward kinematics and point Jacobians as functions of the command joints.

    Parameters
    ----------
    spec : RobotSpec
    model : mujoco.MjModel, optional
        Already loaded model (else loaded via :func:`load_mjcf`).
    mjcf : path, optional
        Explicit MJCF path (``--mjcf``).

    Attributes
    ----------
    transmission : ndarray (nq, n_joints)
        The linear map from command joints to MJCF joint positions, ``qpos = qpos0 + transmission @ cmd``:
        1 for a joint actuator, the tendon's split for a fixed-tendon one, the ratio for a coupled joint.
    driven : ndarray of bool (nq,)
        MJCF joints some command moves; the others stay at ``qpos0``.
    """

    def __init__(self, spec: RobotSpec, model: mujoco.MjModel | None = None,
                 mjcf: str | os.PathLike[str] | None = None) -> None:
        self.spec = spec
        self.model = model if model is not None else load_mjcf(spec, mjcf)
        self.data = mujoco.MjData(self.model)
        m = self.model
        if np.any((m.jnt_type != mujoco.mjtJoint.mjJNT_HINGE) & (m.jnt_type != mujoco.mjtJoint.mjJNT_SLIDE)):
            raise InputError(f"robot {spec.name!r}: only hinge and slide joints are supported in the hand model")
        # hinge/slide joints: qpos address == dof address order, one each
        self.transmission = np.zeros((m.nq, spec.n_joints))
        self.actuator_ids = np.zeros(spec.n_joints, dtype=int)
        for i, act in enumerate(spec.actuators):
            aid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, act)
            if aid < 0:
                raise InputError(f"robot {spec.name!r}: joint {spec.joints[i]!r} names actuator {act!r}, "
                                 f"which the MJCF does not have")
            self.actuator_ids[i] = aid
            trn, obj = m.actuator_trntype[aid], m.actuator_trnid[aid, 0]
            if trn == mujoco.mjtTrn.mjTRN_JOINT:
                self.transmission[m.jnt_qposadr[obj], i] = 1.0
            elif trn == mujoco.mjtTrn.mjTRN_TENDON:
                adr, num = m.tendon_adr[obj], m.tendon_num[obj]
                ids, coef = m.wrap_objid[adr:adr + num], m.wrap_prm[adr:adr + num]
                for jid, c in zip(ids, coef):
                    self.transmission[m.jnt_qposadr[jid], i] = c / float(np.sum(coef ** 2))
            else:
                raise InputError(f"robot {spec.name!r}: actuator {act!r} has an unsupported transmission")
        for c in spec.coupling:
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, c["joint"])
            if jid < 0:
                raise InputError(f"robot {spec.name!r}: coupled joint {c['joint']!r} is not in the MJCF")
            self.transmission[m.jnt_qposadr[jid], spec.index(c["follows"])] = c["ratio"]
        self.driven = np.any(self.transmission != 0, axis=1)
        self.qpos0 = np.where(self.driven, 0.0, m.qpos0)
        self._check_limits()
        self._jacp = np.zeros((3, m.nv))

    def _check_limits(self, tol: float = 1e-4) -> None:
        """The YAML limits must lie inside the model's: every command within them keeps each actuated and
        coupled joint inside its MJCF range and each actuator inside its control range (``tol`` rad)."""
        m, spec = self.model, self.spec
        lo = np.minimum(self.transmission * spec.lower, self.transmission * spec.upper).sum(axis=1) + self.qpos0
        hi = np.maximum(self.transmission * spec.lower, self.transmission * spec.upper).sum(axis=1) + self.qpos0
        for j in range(m.njnt):
            a = m.jnt_qposadr[j]
            if m.jnt_limited[j] and self.driven[a]:
                r = m.jnt_range[j]
                if lo[a] < r[0] - tol or hi[a] > r[1] + tol:
                    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
                    raise InputError(
                        f"{spec.source}: the joint limits let MJCF joint {name!r} reach [{lo[a]:.4f}, {hi[a]:.4f}] "
                        f"rad, outside its range [{r[0]:.4f}, {r[1]:.4f}]; narrow the YAML limits (or the "
                        f"coupling ratio) of the joints driving it")
        for i, aid in enumerate(self.actuator_ids):
            r = m.actuator_ctrlrange[aid]
            if m.actuator_ctrllimited[aid] and (spec.lower[i] < r[0] - tol or spec.upper[i] > r[1] + tol):
                raise InputError(
                    f"{spec.source}: joint {spec.joints[i]!r}: limits [{spec.lower[i]:.4f}, {spec.upper[i]:.4f}] "
                    f"exceed the control range [{r[0]:.4f}, {r[1]:.4f}] of MJCF actuator {spec.actuators[i]!r}")

    def tip_model(self, bodies: list[int], offsets: np.ndarray) -> dict[str, np.ndarray]:
        """Precompute what :meth:`tips` needs for points fixed in ``bodies`` at ``offsets`` (n, 3) m."""
        m = self.model
        mask = np.zeros((len(bodies), m.njnt))
        for t, b in enumerate(bodies):
            while b > 0:  # the joints of the body and of its ancestors move the point
                for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                    mask[t, j] = 1.0
                b = m.body_parentid[b]
        hinge = m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE
        return {"bodies": np.asarray(bodies), "offsets": np.asarray(offsets, dtype=float)[:, :, None],
                "mask": mask[..., None].astype(bool), "hinge": hinge[None, :, None],
                "transmission_jnt": self.transmission[m.jnt_qposadr]}

    def tips(self, cmd: np.ndarray, tm: dict[str, np.ndarray], jacobian: bool = False
             ) -> tuple[np.ndarray, np.ndarray | None]:
        """World positions (n, 3) of the points of ``tm`` at ``cmd``, and optionally d(point)/d(cmd) (n, 3, n_joints).

        The Jacobian is analytic and vectorised: a hinge joint moves a point by ``axis x (point - anchor)``, a
        slide joint along its axis (MuJoCo's ``xaxis``/``xanchor`` after ``mj_kinematics``).
        """
        d = self.data
        d.qpos[:] = self.qpos0 + self.transmission @ cmd
        mujoco.mj_kinematics(self.model, d)
        b = tm["bodies"]
        p = d.xpos[b] + (d.xmat[b].reshape(-1, 3, 3) @ tm["offsets"])[:, :, 0]
        if not jacobian:
            return p, None
        ax = d.xaxis[None]                                          # (1, njnt, 3)
        r = p[:, None, :] - d.xanchor[None]                         # (n, njnt, 3)
        cr = np.empty_like(r)
        cr[..., 0] = ax[..., 1] * r[..., 2] - ax[..., 2] * r[..., 1]
        cr[..., 1] = ax[..., 2] * r[..., 0] - ax[..., 0] * r[..., 2]
        cr[..., 2] = ax[..., 0] * r[..., 1] - ax[..., 1] * r[..., 0]
        jq = np.where(tm["mask"], np.where(tm["hinge"], cr, ax), 0.0)   # d(point)/d(joint), zero off-chain
        return p, jq.transpose(0, 2, 1) @ tm["transmission_jnt"]

    def qpos(self, cmd: np.ndarray) -> np.ndarray:
        """MJCF joint positions (nq,) for command joints ``cmd`` (n_joints,), rad."""
        return self.qpos0 + self.transmission @ cmd

    def command_from_qpos(self, qpos: np.ndarray) -> np.ndarray:
        """Command-space reading (n_joints,) of MJCF joint positions: each actuator's length (joint or tendon)."""
        m = self.model
        out = np.empty(self.spec.n_joints)
        for i, aid in enumerate(self.actuator_ids):
            obj = m.actuator_trnid[aid, 0]
            if m.actuator_trntype[aid] == mujoco.mjtTrn.mjTRN_JOINT:
                out[i] = qpos[m.jnt_qposadr[obj]]
            else:
                adr, num = m.tendon_adr[obj], m.tendon_num[obj]
                out[i] = sum(c * qpos[m.jnt_qposadr[j]] for j, c in zip(m.wrap_objid[adr:adr + num],
                                                                       m.wrap_prm[adr:adr + num]))
        return out

    def set_command(self, cmd: np.ndarray, jacobians: bool = False) -> None:
        """Put the kinematic state at ``cmd``; with ``jacobians`` also prepare :meth:`point_jacobian`."""
        self.data.qpos[:] = self.qpos(cmd)
        mujoco.mj_kinematics(self.model, self.data)
        if jacobians:
            mujoco.mj_comPos(self.model, self.data)

    def body_id(self, name: str) -> int:
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        if bid < 0:
            raise InputError(f"robot {self.spec.name!r}: the MJCF has no body {name!r}")
        return bid

    def point(self, body: int, offset: np.ndarray) -> np.ndarray:
        """World position (3,) of a point fixed in a body (``offset`` in the body frame, m)."""
        return self.data.xpos[body] + self.data.xmat[body].reshape(3, 3) @ offset

    def point_jacobian(self, body: int, point: np.ndarray) -> np.ndarray:
        """d(point)/d(cmd), shape (3, n_joints), at the state of the last :meth:`set_command` (``jacobians``)."""
        mujoco.mj_jac(self.model, self.data, self._jacp, None, point, body)
        # hinge/slide only: dof i <-> qpos i
        return self._jacp @ self.transmission
