"""Robot hands as data, human-to-robot mappings and the safety filter every command passes through.

``load_robot("mitra")`` reads ``data/mitra.yaml``; ``make_mapping("joint"|"synergy"|"vector", spec)`` builds a
mapping; :class:`RobotCommander` = mapping + :class:`SafetyFilter` (joint and velocity limits). Mappings read a
:class:`handsyn.hand.HandState`.
"""
from handsyn.robots.commander import MAPPINGS, RobotCommander, make_mapping, resolve_mapping
from handsyn.robots.emg_grasp import GRASP_POSTURES, EmgGraspController, grasp_coefficients
from handsyn.robots.dual_arm import DualArmIK
from handsyn.robots.kinematic_tree import KinematicTree
from handsyn.robots.kinematics import RobotKinematics, load_mjcf, palm_frame
from handsyn.robots.mapping import (DirectionRetargeting, JointMapping, Mapping, MovingAverage, SynergyMapping,
                                    VectorRetargeting)
from handsyn.robots.qp_ik import ExactQPSolver, RecurrentNetworkSolver, xi_bounds
from handsyn.robots.safety import SafetyFilter
from handsyn.robots.spec import MODELS_ENV, ROBOTS_ENV, RobotSpec, list_robots, load_robot, resolve_mjcf

__all__ = [
    "RobotSpec", "load_robot", "list_robots", "resolve_mjcf", "MODELS_ENV", "ROBOTS_ENV",
    "RobotKinematics", "load_mjcf", "palm_frame", "KinematicTree",
    "Mapping", "MovingAverage", "JointMapping", "SynergyMapping", "VectorRetargeting", "DirectionRetargeting",
    "SafetyFilter", "RobotCommander", "make_mapping", "resolve_mapping", "MAPPINGS",
    "EmgGraspController", "GRASP_POSTURES", "grasp_coefficients",
    "DualArmIK", "ExactQPSolver", "RecurrentNetworkSolver", "xi_bounds",
]
