"""The robot's MuJoCo model as handsyn simulates it: the MJCF adjusted by the robot's ``sim:`` block; self-contacts.

The MJCF files (MuJoCo Menagerie's) are not ours and not shipped, so the settings of the robot description
(:mod:`handsyn.robots.sim_block`) are applied to the loaded model: gravity compensation and excluded contact pairs
through :class:`mujoco.MjSpec` before compiling, actuator gains and force ranges on the compiled model.
"""
from __future__ import annotations

import os
from collections.abc import Callable

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402  (after choosing the GL backend)
import numpy as np  # noqa: E402

from handsyn.errors import InputError, excerpt  # noqa: E402
from handsyn.robots.kinematics import load_mjcf  # noqa: E402
from handsyn.robots.spec import RobotSpec, resolve_mjcf  # noqa: E402

__all__ = ["load_sim_model", "SelfContacts"]


def load_sim_model(spec: RobotSpec, mjcf: str | os.PathLike[str] | None = None,
                   edit: Callable[[mujoco.MjSpec], None] | None = None) -> mujoco.MjModel:
    """The robot's MuJoCo model with its ``sim:`` block applied (the plain MJCF when the block is empty).

    ``edit``, when given, changes the :class:`mujoco.MjSpec` after the block and before compiling (a scene adds
    its objects: :mod:`handsyn.sim.grasp_scene`).

    Raises
    ------
    InputError
        The MJCF does not load, or the block names a body the model does not have (file and key named).
    """
    block = spec.sim
    if not block and edit is None:
        return load_mjcf(spec, mjcf)
    path = resolve_mjcf(spec, mjcf)
    try:
        ms = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        raise InputError(f"{path}: MuJoCo cannot load this MJCF: {exc}") from None
    bodies = {b.name for b in ms.bodies}
    for i, pair in enumerate(block.get("exclude_contacts", [])):
        missing = [b for b in pair if b not in bodies]
        if missing:
            raise InputError(f"{spec.source}: sim.exclude_contacts[{i}]: the model {path.name} has no body "
                             f"{excerpt(missing[0])}")
        ex = ms.add_exclude()
        ex.bodyname1, ex.bodyname2 = pair
    if block.get("gravity_compensation"):
        for b in ms.bodies[1:]:        # not the world body
            b.gravcomp = 1.0
    if "timestep" in block:
        ms.option.timestep = block["timestep"]
    if edit is not None:
        edit(ms)
    try:
        model = ms.compile()
    except ValueError as exc:
        raise InputError(f"{spec.source}: sim: MuJoCo cannot compile {path.name} with these settings: {exc}") from None
    _set_actuators(model, spec)
    return model


def _set_actuators(model: mujoco.MjModel, spec: RobotSpec) -> None:
    """Position-actuator gains: force = kp (ctrl - q) - kv qdot, clipped to forcerange."""
    for joint, entry in spec.sim.get("actuators", {}).items():
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, spec.actuators[spec.index(joint)])
        if a < 0:
            raise InputError(f"{spec.source}: sim.actuators.{joint}: the model has no actuator "
                             f"{excerpt(spec.actuators[spec.index(joint)])}")
        if "kp" in entry:
            model.actuator_gainprm[a, 0] = entry["kp"]
            model.actuator_biasprm[a, 1] = -entry["kp"]
        if "kv" in entry:
            model.actuator_biasprm[a, 2] = -entry["kv"]
        if "forcerange" in entry:
            fr = entry["forcerange"]
            model.actuator_forcelimited[a] = fr is not None
            if fr is not None:
                model.actuator_forcerange[a] = fr


class SelfContacts:
    """Which command joints move a body that touches another body of the robot (its own palm, a finger).

    Parameters
    ----------
    model : mujoco.MjModel
    actuators : array of int (n_joints,)
        The actuator of each command joint (joint or tendon transmission).
    """

    def __init__(self, model: mujoco.MjModel, actuators: np.ndarray) -> None:
        parent = model.body_parentid
        moved = np.zeros((len(actuators), model.nbody), dtype=bool)   # joint k moves body b
        for k, a in enumerate(actuators):
            trn = int(model.actuator_trnid[a, 0])
            if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_TENDON:
                adr, num = model.tendon_adr[trn], model.tendon_num[trn]
                jnts = [int(model.wrap_objid[w]) for w in range(adr, adr + num)
                        if model.wrap_type[w] == mujoco.mjtWrap.mjWRAP_JOINT]
            else:
                jnts = [trn]
            for j in jnts:
                moved[k, model.jnt_bodyid[j]] = True
        for b in range(1, model.nbody):          # bodies come after their parents: a subtree is one pass
            moved[:, b] |= moved[:, parent[b]]
        self.moved = moved
        self._geom_body = model.geom_bodyid

    def touching(self, data: mujoco.MjData) -> np.ndarray:
        """(n_joints,) bool: the joint moves a body in contact (penetrating or touching) with another robot body."""
        n = data.ncon
        con = data.contact
        hit = con.dist[:n] <= 0
        b1, b2 = self._geom_body[con.geom1[:n][hit]], self._geom_body[con.geom2[:n][hit]]
        # a joint that moves both bodies does not press them together
        return np.any(self.moved[:, b1] ^ self.moved[:, b2], axis=1)
