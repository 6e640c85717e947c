"""Live outputs of ``handsyn run`` (rank 8), fed each frame through :mod:`handsyn.runtime.sinks` without slowing the loop.

The browser 3-D view: :class:`ViewSink` (``--view``; ``handsyn view`` replays a recording). Foxglove:
:class:`FoxgloveSink` (``--foxglove``), a WebSocket server of the channels of :mod:`handsyn.link.channels`. ROS 2:
:class:`Ros2Sink` (``--ros2``), the same messages under ROS 2's names and types. The names load on first use
(:func:`handsyn.lazy.lazy_exports`): importing one output loads neither the others' libraries nor MuJoCo.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from handsyn.lazy import lazy_exports

if TYPE_CHECKING:  # the same names as _EXPORTS (tests/test_import_flow.py checks that they agree)
    from handsyn.live.foxglove_server import FoxgloveSink, parse_address
    from handsyn.live.ros2_publisher import Ros2Sink, ros2_available
    from handsyn.live.view import ViewSink
    from handsyn.live.view_address import (VIEW_TOKEN_ENV, ViewAddress, check_port_free, check_view_bind,
                                           parse_view_address)
    from handsyn.live.view_meshes import RobotMeshes
    from handsyn.live.view_replay import read_recording, replay

_EXPORTS: dict[str, str] = {
    "FoxgloveSink": "foxglove_server", "parse_address": "foxglove_server",
    "Ros2Sink": "ros2_publisher", "ros2_available": "ros2_publisher",
    "ViewSink": "view", "ViewAddress": "view_address", "parse_view_address": "view_address",
    "check_view_bind": "view_address", "check_port_free": "view_address", "VIEW_TOKEN_ENV": "view_address",
    "RobotMeshes": "view_meshes", "read_recording": "view_replay", "replay": "view_replay",
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
