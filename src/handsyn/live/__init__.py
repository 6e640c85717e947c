"""Live outputs of ``handsyn run``, fed each frame through :mod:`handsyn.runtime.sinks` without slowing the loop.

Foxglove: :class:`FoxgloveSink` (``--foxglove``), a WebSocket server of the channels of
:mod:`handsyn.link.channels`. ROS 2: :class:`Ros2Sink` (``--ros2``), the same messages under ROS 2's names and
types. The names below load on first use, so importing one output does not load the others' libraries.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from handsyn.lazy import lazy_exports

if TYPE_CHECKING:
    from handsyn.live.foxglove_server import FoxgloveSink, parse_address
    from handsyn.live.ros2_publisher import Ros2Sink, ros2_available

_EXPORTS: dict[str, str] = {
    "FoxgloveSink": "foxglove_server", "parse_address": "foxglove_server",
    "Ros2Sink": "ros2_publisher", "ros2_available": "ros2_publisher",
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
