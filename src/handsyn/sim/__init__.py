"""MuJoCo simulation of the robot hands: position actuators follow commands; off-screen rendering to RGB arrays.

The model is the robot's MJCF adjusted by its YAML ``sim:`` block (:func:`load_sim_model`); how closely the
simulated joints follow their commands over a run is :class:`TrackingMeter`'s.

A grasp with contact (an object fitted to the posture, the grip force EMG sets, slip and penetration) is
:class:`GraspScene` (:mod:`handsyn.sim.grasp_scene`), run from a recording or a live stream by
:mod:`handsyn.sim.grasp_run`.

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
    from handsyn.sim.grasp_run import GraspSummary, causal_activation, simulate_live, simulate_recording, summarise
    from handsyn.sim.grasp_scene import (GRASP_SHAPES, ContactParams, GraspObject, GraspScene, GraspTrace, fit_object,
                                         force_activation_curve, time_to_grip)
    from handsyn.sim.physics import SelfContacts, load_sim_model
    from handsyn.sim.robot_sim import RobotSim, SimBackend
    from handsyn.sim.tracking import TrackingMeter, tracking_table

_EXPORTS: dict[str, str] = {"RobotSim": "robot_sim", "SimBackend": "robot_sim", "TrackingMeter": "tracking",
                            "tracking_table": "tracking", "SelfContacts": "physics", "load_sim_model": "physics",
                            "PalmCamera": "camera", "person_palm_axes": "camera", "camera_landmarks": "camera",
                            **dict.fromkeys(("GraspScene", "GraspObject", "GraspTrace", "ContactParams", "fit_object",
                                             "force_activation_curve", "time_to_grip", "GRASP_SHAPES"), "grasp_scene"),
                            **dict.fromkeys(("causal_activation", "simulate_recording", "simulate_live", "summarise",
                                             "GraspSummary"), "grasp_run")}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
