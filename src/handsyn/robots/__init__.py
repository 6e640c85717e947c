"""Robot hands as data, human-to-robot mappings and the safety filter every command passes through.

``load_robot("mitra")`` reads ``data/mitra.yaml``; ``add_urdf_robot("hand.urdf", DIR)`` writes a robot (YAML +
MJCF) from a URDF hand; ``make_mapping("joint"|"synergy"|"vector"|"direction", spec)`` builds a
mapping; :class:`RobotCommander` = mapping + :class:`SafetyFilter` (joint and velocity limits). Mappings read a
:class:`handsyn.hand.HandState`.

The names below load on first use (:func:`handsyn.lazy.lazy_exports`): ``from handsyn.robots.spec import
load_robot`` or ``from handsyn.robots import load_robot`` reads the robot descriptions without loading the
mappings (PLS -> scikit-learn, vector -> MuJoCo, numba).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from handsyn.lazy import lazy_exports

if TYPE_CHECKING:  # the same names as _EXPORTS (tests/test_import_flow.py checks that they agree)
    from handsyn.robots.arm_hand import ArmHandModel
    from handsyn.robots.arm_hand_spec import ArmHandSpec, DualArmHandSpec, list_arm_hands, load_arm_hand
    from handsyn.robots.arm_qp import ArmPoseIK
    from handsyn.robots.commander import MAPPINGS, RobotCommander, make_mapping, resolve_mapping
    from handsyn.robots.dual_arm import DualArmIK
    from handsyn.robots.kinematic_tree import KinematicTree
    from handsyn.robots.kinematics import RobotKinematics, load_mjcf, palm_frame
    from handsyn.robots.mapping import (DirectionRetargeting, JointMapping, Mapping, MovingAverage, SynergyMapping,
                                        VectorRetargeting)
    from handsyn.robots.qp_ik import ExactQPSolver, ProjectionSolver, RecurrentNetworkSolver, xi_bounds
    from handsyn.robots.contact_hold import ContactEvent, ContactHold
    from handsyn.robots.safety import SafetyFilter
    from handsyn.robots.spec import MODELS_ENV, ROBOTS_ENV, RobotSpec, list_robots, load_robot, resolve_mjcf
    from handsyn.robots.urdf_robot import AddedRobot, add_urdf_robot, urdf_robot_name

# public name -> the submodule that defines it, in __all__ order
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(("RobotSpec", "load_robot", "list_robots", "resolve_mjcf", "MODELS_ENV", "ROBOTS_ENV"), "spec"),
    **dict.fromkeys(("RobotKinematics", "load_mjcf", "palm_frame"), "kinematics"),
    "KinematicTree": "kinematic_tree",
    **dict.fromkeys(("Mapping", "MovingAverage", "JointMapping", "SynergyMapping", "VectorRetargeting",
                      "DirectionRetargeting"), "mapping"),
    "SafetyFilter": "safety",
    "ContactHold": "contact_hold", "ContactEvent": "contact_hold",
    **dict.fromkeys(("RobotCommander", "make_mapping", "resolve_mapping", "MAPPINGS"), "commander"),
    "DualArmIK": "dual_arm",
    **dict.fromkeys(("ExactQPSolver", "RecurrentNetworkSolver", "ProjectionSolver", "xi_bounds"), "qp_ik"),
    **dict.fromkeys(("add_urdf_robot", "AddedRobot", "urdf_robot_name"), "urdf_robot"),
    **dict.fromkeys(("ArmHandSpec", "DualArmHandSpec", "load_arm_hand", "list_arm_hands"), "arm_hand_spec"),
    "ArmHandModel": "arm_hand",
    "ArmPoseIK": "arm_qp",
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
