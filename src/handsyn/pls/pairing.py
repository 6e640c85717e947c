"""Paired human/robot postures built by a stated rule, for learning control laws where no paired recording exists.

:func:`postures_from_glove` pairs each real CyberGlove posture with a robot posture by the robot's YAML
``glove_pairing`` rule (``{robot joint: {glove DoF: weight}}``, radians on both sides), clipped to the robot's joint
limits. The shipped rule is the supernumerary robotic fingers' (``sr_fingers``, Wu & Asada paper 001): the robotic
thumb RT follows the human thumb and the robotic finger RF the mean of the four fingers. The paper's pairs were
chosen by a person wearing the device; these are not, and say so.
"""
from __future__ import annotations

import numpy as np

from handsyn.errors import InputError
from handsyn.robots.spec import RobotSpec

__all__ = ["postures_from_glove"]


def postures_from_glove(angles: np.ndarray, dof: tuple[str, ...], spec: RobotSpec) -> np.ndarray:
    """Robot postures (n, spec.n_joints) rad for glove postures ``angles`` (n, len(dof)) rad by the robot's
    ``glove_pairing`` rule: ``q = reference + sum_k w_k angle_k``, clipped to the joint limits.

    Raises
    ------
    InputError
        The robot has no ``glove_pairing`` block, or the glove data lacks a DoF the rule reads.
    """
    if not spec.glove_pairing:
        raise InputError(f"robot {spec.name!r} has no 'glove_pairing' rule in {spec.source} (see docs/robots.md)")
    a = np.asarray(angles, dtype=float)
    if a.ndim != 2 or a.shape[1] != len(dof):
        raise InputError(f"glove postures must be (n, {len(dof)}), got {a.shape}")
    W = np.zeros((len(dof), spec.n_joints))
    for joint, sources in spec.glove_pairing.items():
        j = spec.index(joint)
        for name, w in sources.items():
            if name not in dof:
                raise InputError(f"the {spec.name} glove_pairing rule reads glove DoF {name!r}, which the data lacks")
            W[dof.index(name), j] = w
    return np.clip(spec.reference + a @ W, spec.lower, spec.upper)
