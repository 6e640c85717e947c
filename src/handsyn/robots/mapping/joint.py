"""Joint-to-joint mapping (Olikkal et al. 2024 §4, §6): a reference posture, scaling and a moving average."""
from __future__ import annotations

import numpy as np

from handsyn.errors import InputError
from handsyn.hand.state import HUMAN_ANGLES, human_angle_index
from handsyn.jit import jit_enabled
from handsyn.robots._kernels import joint_map_kernel
from handsyn.robots.mapping.base import Mapping, MovingAverage
from handsyn.robots.spec import RobotSpec

__all__ = ["JointMapping"]


class JointMapping(Mapping):
    """Each robot joint follows a weighted sum of named human angles.

    ``target_j = reference_j + gain_j * (sum_k w_jk * human_k - human_reference_deg_j)``, then a moving average
    over ``smoothing`` frames. For Mitra the reference is the paper's 50 % flexed hand, so values above it flex
    the digit and values below extend it. The table comes from the robot YAML's ``joint_map`` (docs/robots.md).

    Parameters
    ----------
    spec : RobotSpec
    smoothing : int, optional
        Moving-average window in frames (default: the YAML's ``smoothing``, else 1).
    jit : bool, optional
        :meth:`map_arrays` (mapping + moving average) as one compiled call (default: yes unless
        ``HANDSYN_NO_JIT`` is set); False runs the NumPy reference (:meth:`map_angles` + :class:`MovingAverage`),
        which gives the same targets (``tests/test_kernels.py``).
    """

    name = "joint"

    def __init__(self, spec: RobotSpec, smoothing: int | None = None, jit: bool | None = None) -> None:
        self.spec = spec
        jm = spec.joint_map
        if not jm or not jm.get("joints"):
            raise InputError(f"robot {spec.name!r} has no joint_map in {spec.source}; the joint mapping needs one")
        span = spec.upper - spec.lower
        self.weights = np.zeros((spec.n_joints, len(HUMAN_ANGLES)))  # (n_joints, n_angles) per deg
        self.human_reference = np.zeros(spec.n_joints)
        self.gain = np.zeros(spec.n_joints)                               # rad per deg
        for jname, entry in jm["joints"].items():
            j = spec.index(jname)
            if isinstance(entry, dict) and "sources" in entry:
                sources, opts = entry["sources"], entry
            else:
                sources, opts = entry, {}
            if not isinstance(sources, dict) or not sources:
                raise InputError(f"{spec.source}: joint_map.{jname} must map human angle names to weights")
            for hname, w in sources.items():
                self.weights[j, human_angle_index(hname)] = float(w)
            self.human_reference[j] = float(opts.get("human_reference_deg", jm.get("human_reference_deg", 0.0)))
            gain = opts.get("gain", jm.get("gain"))
            if gain is None:
                rng = float(opts.get("human_range_deg", jm.get("human_range_deg", 90.0)))
                gain = span[j] / rng
            self.gain[j] = float(gain)
        self.mapped = np.any(self.weights != 0, axis=1)
        self.smoother = MovingAverage(jm.get("smoothing", 1) if smoothing is None else smoothing)
        self.jit = jit_enabled(jit)
        if self.jit:
            self._w = np.ascontiguousarray(self.weights)
            self._params = np.ascontiguousarray(np.stack([self.human_reference, self.gain, spec.reference,
                                                          self.mapped.astype(float)]), dtype=float)
            self._out = np.empty(spec.n_joints)       # map_arrays' result (the caller copies what it keeps)
            self._ring = np.zeros((self.smoother.window, spec.n_joints))   # the last raw targets
            self._state = np.zeros(2, dtype=np.int64)                       # next slot, rows filled
            self.map_arrays(None, np.zeros(self._w.shape[1]), None)        # compile / load the kernel now
            self.reset()

    def map_angles(self, angles_deg: np.ndarray) -> np.ndarray:
        """Targets (..., n_joints) from angle vectors (..., len(HUMAN_ANGLES)) in degrees, without smoothing.

        Unmapped joints stay at the reference posture.
        """
        a = np.asarray(angles_deg, dtype=float)
        drive = a @ self.weights.T - self.human_reference
        return self.spec.reference + np.where(self.mapped, self.gain * drive, 0.0)

    def map_arrays(self, landmarks: np.ndarray | None, angles_deg: np.ndarray, handedness: str | None = None
                   ) -> np.ndarray:
        """Smoothed targets (n_joints,) of one angle vector (len(HUMAN_ANGLES),) deg (the landmarks and the
        handedness are not read); compiled, the mapping's own buffer (see :meth:`Mapping.map_arrays`)."""
        if not self.jit:
            return self.smoother(self.map_angles(angles_deg))
        a = np.ascontiguousarray(angles_deg, dtype=float)
        if a.shape != (self._w.shape[1],):
            raise InputError(f"angles_deg must have shape ({self._w.shape[1]},), got {a.shape}")
        joint_map_kernel(a, self._w, self._params, self._ring, self._state, self._out)
        return self._out

    def reset(self) -> None:
        self.smoother.reset()
        if self.jit:
            self._state[:] = 0
