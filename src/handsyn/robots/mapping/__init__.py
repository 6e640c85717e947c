"""Human hand state -> robot joint targets, behind one interface (:class:`Mapping`).

The names load on first use (:func:`handsyn.lazy.lazy_exports`): ``from handsyn.robots.mapping import
SynergyMapping`` loads no MuJoCo, which only the vector and direction mappings (robot kinematics) need. The PLS
control-law mapping lives with the rest of PLS, :class:`handsyn.pls.PLSMapping`; :func:`handsyn.robots.make_mapping`
builds it for ``pls:LAW``.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from handsyn.lazy import lazy_exports

if TYPE_CHECKING:  # the same names as _EXPORTS (tests/test_import_flow.py checks that they agree)
    from handsyn.robots.mapping.base import Mapping, MovingAverage
    from handsyn.robots.mapping.direction import DirectionRetargeting
    from handsyn.robots.mapping.joint import JointMapping
    from handsyn.robots.mapping.synergy import SynergyMapping
    from handsyn.robots.mapping.vector import VectorRetargeting

_EXPORTS: dict[str, str] = {
    "Mapping": "base", "MovingAverage": "base", "JointMapping": "joint", "SynergyMapping": "synergy",
    "VectorRetargeting": "vector", "DirectionRetargeting": "direction",
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
