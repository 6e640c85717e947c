"""MuJoCo simulation of the robot hands: position actuators follow commands; off-screen rendering to RGB arrays.

The GL backend is chosen by :mod:`handsyn.mujoco_gl` before MuJoCo loads. The side-by-side video that runs the
whole loop is :func:`handsyn.runtime.render_side_by_side`.
"""
from handsyn.sim.robot_sim import RobotSim, SimBackend

__all__ = ["RobotSim", "SimBackend"]
