"""Mimicry test helper shared by tests/test_mimicry.py and tests/test_direction_retargeting.py."""
from __future__ import annotations

import numpy as np

from handsyn.hand import HandState
from handsyn.hand.depth import scale_depth
from handsyn.robots import RobotSpec, make_mapping
from handsyn.robots.mimicry import MimicryMeter, RobotFingerDirections


def command_medians(spec: RobotSpec, mapping: str, world: np.ndarray) -> dict[str, float]:
    """Per robot digit, the median mimicry cosine of ``mapping``'s clamped command over right-hand world
    landmarks ``world`` (n_frames, 21, 3) m, read with their depth scaled as the live loop and the meter read them
    (:func:`handsyn.hand.depth.scale_depth`)."""
    meter = MimicryMeter(RobotFingerDirections(spec))
    m = make_mapping(mapping, spec)
    for w in world:
        q = np.clip(m.map(HandState.from_landmarks(scale_depth(w), "Right")), spec.lower, spec.upper)
        meter.add(w, "Right", q)
    return {d: s["median"] for d, s in meter.summary()["command"].items()}
