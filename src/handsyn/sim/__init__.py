"""MuJoCo simulation of the robot hands: position actuators follow commands; off-screen PNG/MP4 rendering.

Imported lazily so ``import handsyn.sim.gl_backend`` (which must run before MuJoCo loads) stays cheap.
"""
from __future__ import annotations

import importlib
from typing import Any

__all__ = ["RobotSim", "SimBackend", "compose_side_by_side", "render_side_by_side", "configure_gl", "gl_backend"]

_WHERE = {"RobotSim": "robot_sim", "SimBackend": "robot_sim", "compose_side_by_side": "side_by_side",
          "render_side_by_side": "side_by_side", "configure_gl": "gl_backend", "gl_backend": "gl_backend"}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f"handsyn.sim.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'handsyn.sim' has no attribute {name!r}")
