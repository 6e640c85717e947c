"""MuJoCo simulation of the robot hands: position actuators follow commands; off-screen rendering to RGB arrays.

The model is the robot's MJCF adjusted by its YAML ``sim:`` block (:func:`load_sim_model`); how closely the
simulated joints follow their commands over a run is :class:`TrackingMeter`'s.

A hand is rendered by :class:`PalmCamera` (:mod:`handsyn.sim.camera`): its palm shown as the person's camera shows
the person's, in a lit studio.

The GL backend is chosen by :mod:`handsyn.mujoco_gl` before MuJoCo loads. The side-by-side video that runs the
whole loop is :func:`handsyn.runtime.render_side_by_side`. The names load on first use
(:func:`handsyn.lazy.lazy_exports`), so a module that only may simulate (``handsyn robots serve --sim``) can import
this package without loading MuJoCo.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from handsyn.lazy import lazy_exports

if TYPE_CHECKING:  # the same names as _EXPORTS (tests/test_import_flow.py checks that they agree)
    from handsyn.sim.camera import PalmCamera, camera_landmarks, person_palm_axes
    from handsyn.sim.physics import SelfContacts, load_sim_model
    from handsyn.sim.robot_sim import RobotSim, SimBackend
    from handsyn.sim.tracking import TrackingMeter, tracking_table

_EXPORTS: dict[str, str] = {"RobotSim": "robot_sim", "SimBackend": "robot_sim", "TrackingMeter": "tracking",
                            "tracking_table": "tracking", "SelfContacts": "physics", "load_sim_model": "physics",
                            "PalmCamera": "camera", "person_palm_axes": "camera", "camera_landmarks": "camera"}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
