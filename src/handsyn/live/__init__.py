"""Live outputs of the loop (rank 8): the browser 3-D view, and Foxglove / ROS 2 publishers.

Each is a :class:`handsyn.runtime.sinks.FrameSink` that ``handsyn run`` puts in ``LoopConfig.sinks``. The names load
on first use (:func:`handsyn.lazy.lazy_exports`): importing the package loads neither viser nor MuJoCo.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from handsyn.lazy import lazy_exports

if TYPE_CHECKING:  # the same names as _EXPORTS (tests/test_import_flow.py checks that they agree)
    from handsyn.live.view import ViewSink
    from handsyn.live.view_address import (VIEW_TOKEN_ENV, ViewAddress, check_port_free, check_view_bind,
                                           parse_view_address)
    from handsyn.live.view_meshes import RobotMeshes
    from handsyn.live.view_replay import read_recording, replay

_EXPORTS: dict[str, str] = {
    "ViewSink": "view", "ViewAddress": "view_address", "parse_view_address": "view_address",
    "check_view_bind": "view_address", "check_port_free": "view_address", "VIEW_TOKEN_ENV": "view_address",
    "RobotMeshes": "view_meshes", "read_recording": "view_replay", "replay": "view_replay",
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
