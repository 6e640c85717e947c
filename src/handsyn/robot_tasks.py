"""The robot task vocabulary: the names a recognised dynamic gesture becomes and the command link carries.

One tuple, spoken by two stages that must not import each other's heavy modules: the gesture state machine
(:mod:`handsyn.gestures.dynamic.state_machine` emits one per DETECTED event) and the command link
(:data:`handsyn.link.protocol.TASK_NAMES`, what a ``task_command`` may name). It lives at the foundation so the
link does not load the dynamic-gesture models (scikit-learn, hmmlearn, pandas) to learn six words.
"""
from __future__ import annotations

__all__ = ["TASKS"]

TASKS: tuple[str, ...] = ("home", "hover", "next", "open", "previous", "stop")
"""Robot tasks in alphabetical order; the same tuple object wherever it is re-exported."""
