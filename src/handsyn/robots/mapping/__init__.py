"""Human hand state -> robot joint targets, behind one interface (:class:`Mapping`)."""
from handsyn.robots.mapping.base import Mapping, MovingAverage
from handsyn.robots.mapping.direction import DirectionRetargeting
from handsyn.robots.mapping.joint import JointMapping
from handsyn.robots.mapping.pls import PLSMapping
from handsyn.robots.mapping.synergy import SynergyMapping
from handsyn.robots.mapping.vector import VectorRetargeting

__all__ = ["Mapping", "MovingAverage", "JointMapping", "SynergyMapping", "VectorRetargeting", "PLSMapping",
           "DirectionRetargeting"]
