"""Paired human/robot postures built by a stated rule, for learning control laws where no paired recording exists.

:func:`sr_fingers_from_glove` pairs each real CyberGlove posture with a posture of the supernumerary robotic
fingers (``sr_fingers``, Wu & Asada paper 001): the robotic thumb RT follows the human thumb and the robotic finger
RF the mean of the four fingers (the YAML's ``joint_map`` rule written for the glove's sensors), clipped to the
robot's joint limits. The paper's pairs were chosen by a person wearing the device; these are not, and say so.
"""
from __future__ import annotations

import numpy as np

from handsyn.errors import InputError
from handsyn.robots.spec import RobotSpec

__all__ = ["SR_FINGERS_RULE", "sr_fingers_from_glove"]

SR_FINGERS_RULE: dict[str, dict[str, float]] = {
    "rt_j1": {"T_Rot": 1.0, "T_ABD": 0.5},
    "rt_j2": {"T_MCP": 1.0},
    "rt_j3": {"T_IP": 1.0},
    "rf_j1": {"I_ABD": 0.25, "M_ABD": 0.25, "R_ABD": 0.25, "L_ABD": 0.25},
    "rf_j2": {"I_MCP": 0.25, "M_MCP": 0.25, "R_MCP": 0.25, "L_MCP": 0.25},
    "rf_j3": {"I_PIP": 0.25, "M_PIP": 0.25, "R_PIP": 0.25, "L_PIP": 0.25},
}
"""Robot joint -> {glove DoF: weight}; angles in radians on both sides (1 rad of human joint = 1 rad of robot)."""


def sr_fingers_from_glove(angles: np.ndarray, dof: tuple[str, ...], spec: RobotSpec) -> np.ndarray:
    """Robot postures (n, spec.n_joints) rad for glove postures ``angles`` (n, len(dof)) rad by :data:`SR_FINGERS_RULE`.

    Raises
    ------
    InputError
        The robot lacks a joint of the rule, or the glove data lacks a DoF it reads.
    """
    a = np.asarray(angles, dtype=float)
    if a.ndim != 2 or a.shape[1] != len(dof):
        raise InputError(f"glove postures must be (n, {len(dof)}), got {a.shape}")
    W = np.zeros((len(dof), spec.n_joints))
    for joint, sources in SR_FINGERS_RULE.items():
        j = spec.index(joint)
        for name, w in sources.items():
            if name not in dof:
                raise InputError(f"the sr_fingers rule reads glove DoF {name!r}, which the data lacks")
            W[dof.index(name), j] = w
    return np.clip(spec.reference + a @ W, spec.lower, spec.upper)
