"""PLS control-law mapping (Wu & Asada, paper 001 Eq. 6): robot joints = human angles x A + b, from a law file.

The law (:class:`handsyn.pls.PLSControlLaw`, ``handsyn pls fit``) names its human inputs and robot outputs.
For the live loop its inputs must be names of :data:`handsyn.robots.HUMAN_ANGLES` (what :class:`HandState`
carries) and its outputs joints of the robot; robot joints the law does not predict stay at the reference posture.
The law, the unit conversions and the scatter into the robot's joint order are folded into one matrix at
construction, so a frame costs one (20,) x (20, n_joints) product.
"""
from __future__ import annotations

import os

import numpy as np

from handsyn.errors import InputError
from handsyn.hand.state import HUMAN_ANGLES
from handsyn.robots.mapping.base import Mapping, MovingAverage
from handsyn.robots.spec import RobotSpec
from handsyn.pls.law import PLSControlLaw

__all__ = ["PLSMapping"]


class PLSMapping(Mapping):
    """Drive a robot with a PLS control law.

    Parameters
    ----------
    spec : RobotSpec
    law : PLSControlLaw or path
        A fitted law, or its file.
    smoothing : int
        Moving-average window over the targets, frames (1: none).

    Raises
    ------
    InputError
        The law reads inputs the runtime does not provide, or predicts joints the robot lacks.
    """

    name = "pls"

    def __init__(self, spec: RobotSpec, law: PLSControlLaw | str | os.PathLike[str], smoothing: int = 1) -> None:
        where = f"law {law}" if not isinstance(law, PLSControlLaw) else "the law"
        self.law = law if isinstance(law, PLSControlLaw) else PLSControlLaw.load(law)
        self.spec = spec
        unknown = [n for n in self.law.input_names_ if n not in HUMAN_ANGLES]
        if unknown:
            raise InputError(f"{where} reads {', '.join(unknown)}, which the live hand state does not provide; "
                             f"a law for `handsyn run` must take human angles from: {', '.join(HUMAN_ANGLES)}")
        missing = [n for n in self.law.output_names_ if n not in spec.joints]
        if missing:
            raise InputError(f"{where} predicts {', '.join(missing)}, which robot {spec.name!r} does not have "
                             f"(its joints: {', '.join(spec.joints)})")
        x_scale = np.pi / 180.0 if self.law.input_unit == "rad" else 1.0    # the hand state is in degrees
        y_scale = np.pi / 180.0 if self.law.output_unit == "deg" else 1.0   # robots take radians
        rows = [HUMAN_ANGLES.index(n) for n in self.law.input_names_]
        cols = [spec.index(n) for n in self.law.output_names_]
        self.matrix = np.zeros((len(HUMAN_ANGLES), spec.n_joints))           # deg -> rad, robot joint order
        self.matrix[np.ix_(rows, cols)] = self.law.coef_ * (x_scale * y_scale)
        self.offset = spec.reference.copy()
        self.offset[cols] = self.law.intercept_ * y_scale
        self.smoother = MovingAverage(smoothing)

    def map_angles(self, angles_deg: np.ndarray) -> np.ndarray:
        """Targets (..., n_joints) rad from human angle vectors (..., len(HUMAN_ANGLES)) deg, unsmoothed."""
        return np.asarray(angles_deg, dtype=float) @ self.matrix + self.offset

    def map_arrays(self, landmarks: np.ndarray | None, angles_deg: np.ndarray, handedness: str | None = None
                   ) -> np.ndarray:
        """Smoothed targets (n_joints,) rad of one angle vector (len(HUMAN_ANGLES),) deg (NumPy only)."""
        return self.smoother(np.asarray(angles_deg, dtype=float) @ self.matrix + self.offset)

    def reset(self) -> None:
        self.smoother.reset()
