"""PLS control laws (Wu & Asada, paper 001), all of it: the law, paired postures by a robot's rule, the robot mapping.

One package, modules at the rank of what they need (``tests/test_import_flow.py``, ``LAYERS``); the commands are
``handsyn pls fit|pair|teach|report`` (:mod:`handsyn.cli.pls`). See ``docs/synergy-control.md``.

=============== ===== =============================================================================================
module          rank  holds
=============== ===== =============================================================================================
``law``         4     :class:`PLSControlLaw` (``y = x A + b``, whole or per sub-synergy group), its law file,
                      :func:`error_summary` (a synergies-rank estimator)
``pairing``     5     :func:`postures_from_glove`: robot postures paired with glove postures by the robot YAML's
                      ``glove_pairing`` rule (reads a :class:`~handsyn.robots.RobotSpec`)
``mapping``     5     :class:`PLSMapping`: a law driving a robot from a :class:`~handsyn.hand.HandState` (a robots
                      mapping; :func:`handsyn.robots.make_mapping` builds it for ``pls:LAW``)
``teaching``    5     :class:`TeachingSession`: a person teaches the robot's postures, pair by pair (``handsyn pls
                      teach``), as the paper's pairs were chosen
=============== ===== =============================================================================================

The names load on first use (:func:`handsyn.lazy.lazy_exports`): ``from handsyn.pls import PLSControlLaw`` loads
no robot code.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from handsyn.lazy import lazy_exports

if TYPE_CHECKING:  # the same names as _EXPORTS (tests/test_import_flow.py checks that they agree)
    from handsyn.pls.law import (LAW_KIND, LAW_KIND_VERSION, MAX_ANGLE, UNITS, GroupVariance, PLSControlLaw,
                                 error_summary, parse_groups)
    from handsyn.pls.mapping import PLSMapping
    from handsyn.pls.pairing import postures_from_glove
    from handsyn.pls.teaching import HandSample, TaughtPair, TeachingSession

_EXPORTS: dict[str, str] = {
    **dict.fromkeys(("PLSControlLaw", "GroupVariance", "parse_groups", "error_summary", "LAW_KIND",
                     "LAW_KIND_VERSION", "UNITS", "MAX_ANGLE"), "law"),
    "postures_from_glove": "pairing",
    "PLSMapping": "mapping",
    **dict.fromkeys(("TeachingSession", "TaughtPair", "HandSample"), "teaching"),
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
