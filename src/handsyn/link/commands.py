"""Check a validated ``joint_command`` against the served robot and turn it into a joint target."""
from __future__ import annotations

from typing import Any

import numpy as np

from handsyn.link.protocol import ProtocolError, brief_repr
from handsyn.robots.spec import RobotSpec

__all__ = ["joint_target", "LIMIT_TOL"]

LIMIT_TOL = 1e-6  # rad; commands this far past a limit still count as inside (float round trips)


def joint_target(spec: RobotSpec, msg: dict[str, Any], current: np.ndarray) -> np.ndarray:
    """The target (n_joints,) rad a joint command asks for, clipped to the limits.

    Parameters
    ----------
    spec : RobotSpec
    msg : dict
        A message that passed :func:`handsyn.link.validate_client_message`.
    current : ndarray (n_joints,)
        The current target; joints an object-form command does not name keep it.

    Raises
    ------
    ProtocolError
        ``unknown_robot``, ``unknown_joint`` (name or list length) or ``out_of_limits`` (outside the limits by
        more than :data:`LIMIT_TOL`, or not finite).
    """
    seq = msg["seq"]
    if msg["robot"] != spec.name:
        raise ProtocolError("unknown_robot", f"this is robot {spec.name!r}, not {brief_repr(msg['robot'])}", seq)
    pos = msg["positions"]
    if isinstance(pos, list):
        if len(pos) != spec.n_joints:
            raise ProtocolError("unknown_joint", f"positions list has {len(pos)} values; robot {spec.name!r} "
                                f"has {spec.n_joints} joints", seq)
        target = np.array([float(v) for v in pos], dtype=float)
    else:
        unknown = [brief_repr(k, 24) for k in pos if k not in spec.joints]
        if unknown:
            raise ProtocolError("unknown_joint", f"unknown joints {', '.join(unknown[:5])}; robot "
                                f"{spec.name!r} has {', '.join(spec.joints)}", seq)
        target = np.array(current, dtype=float)
        for k, v in pos.items():
            target[spec.index(k)] = float(v)
    bad = [spec.joints[i] for i in np.flatnonzero(~np.isfinite(target) | (target < spec.lower - LIMIT_TOL)
                                                   | (target > spec.upper + LIMIT_TOL))]
    if bad:
        raise ProtocolError("out_of_limits", f"targets outside the joint limits at {', '.join(bad[:5])}", seq)
    return np.clip(target, spec.lower, spec.upper)
