"""Pick an off-screen OpenGL backend for MuJoCo before ``mujoco`` is first imported.

MuJoCo reads ``MUJOCO_GL`` once, at import. Without a display we choose EGL (GPU or Mesa's software EGL), then
OSMesa (``apt-get install libosmesa6``); a value the user set is always kept.
"""
from __future__ import annotations

import ctypes.util
import os
import sys

__all__ = ["configure_gl", "gl_backend"]


def configure_gl() -> str:
    """Set ``MUJOCO_GL`` if unset and there is no display; returns the backend in effect (may be '')."""
    if "MUJOCO_GL" in os.environ:
        return os.environ["MUJOCO_GL"]
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY") and "mujoco" not in sys.modules:
        if ctypes.util.find_library("EGL"):
            os.environ["MUJOCO_GL"] = "egl"
        elif ctypes.util.find_library("OSMesa"):
            os.environ["MUJOCO_GL"] = "osmesa"
            os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    return os.environ.get("MUJOCO_GL", "")


def gl_backend() -> str:
    """The backend MuJoCo will use (``egl``, ``osmesa``, ``glfw`` or '' for its default)."""
    return os.environ.get("MUJOCO_GL", "")
