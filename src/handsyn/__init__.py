"""handsyn: teach and steer robot hands with natural gestures.

Data flows one way: ``capture`` (MediaPipe, recorded files) -> ``hand`` (landmarks -> joint angles, finger
states, the hand state) -> ``gestures`` (static, dynamic) and ``synergies`` -> ``robots`` -> ``link`` / ``sim`` ->
``runtime`` (the live loops); ``cli`` wires them together. ``errors``, ``atomic``, ``persist``, ``datasets`` and
``viz`` support every stage. No module imports from a later stage (``tests/test_import_flow.py``). Subpackages are
imported lazily so ``import handsyn`` stays cheap.
"""
from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_SUBPACKAGES = ("capture", "hand", "gestures", "datasets", "persist", "viz", "synergies", "robots", "link", "sim",
                "runtime", "emg", "body", "social")

__all__ = ["__version__", *_SUBPACKAGES]


def __getattr__(name: str) -> Any:
    if name in _SUBPACKAGES:
        return importlib.import_module(f"handsyn.{name}")
    raise AttributeError(f"module 'handsyn' has no attribute {name!r}")
