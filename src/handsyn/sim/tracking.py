"""How closely the simulated robot follows its commands: per-joint |sim - command| over a run.

A joint whose moving bodies touch another part of the robot (its palm, a neighbouring finger) while it is far from
its command was commanded into the robot's own body: such frames are counted (``self_contact``) so that an
error the physics cannot remove is reported as such, not hidden.
"""
from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["TrackingMeter", "tracking_table", "REACHED_RAD"]

REACHED_RAD = 0.05   # a joint within this of its command has reached it (issue 19: median <= 0.05 rad)


class TrackingMeter:
    """Collect |sim - command| per joint and frame; summarise per joint.

    Parameters
    ----------
    joints : sequence of str
        Command joint names (n_joints,).
    """

    def __init__(self, joints: tuple[str, ...] | list[str]) -> None:
        self.joints = tuple(joints)
        self._err: list[np.ndarray] = []
        self._blocked: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self._err)

    def add(self, command: np.ndarray, positions: np.ndarray, touching: np.ndarray | None = None) -> float:
        """One frame: ``command`` and simulated ``positions`` (n_joints,) rad; ``touching`` (n_joints,) bool, the
        joints pressing on the robot's own body (:meth:`handsyn.sim.RobotSim.self_contacts`).

        Returns
        -------
        float
            This frame's largest |sim - command|, rad.
        """
        err = np.abs(np.asarray(positions, dtype=float) - np.asarray(command, dtype=float))
        if err.shape != (len(self.joints),):
            raise ValueError(f"expected {len(self.joints)} joints, got {err.shape}")
        self._err.append(err)
        t = np.zeros(err.shape, dtype=bool) if touching is None else np.asarray(touching, dtype=bool)
        self._blocked.append(t & (err > REACHED_RAD))
        return float(err.max())

    @property
    def errors(self) -> np.ndarray:
        """(n_frames, n_joints) |sim - command|, rad."""
        return np.array(self._err).reshape(-1, len(self.joints))

    def summary(self, worst: int = 3) -> dict[str, Any]:
        """Numbers of the run (rad).

        Returns
        -------
        dict
            ``frames``; ``median`` / ``p95`` over all (frame, joint) values; ``frame_max_median`` (median of each
            frame's largest error); ``self_contact`` (share of (frame, joint) values off by more than
            :data:`REACHED_RAD` while the joint pressed on the robot's own body); ``free_median`` (the median of
            the other values: how well the physics follows what it can reach; None when there are none);
            ``joints`` {name: {median, p95,
            max, self_contact}}; ``worst``: the ``worst`` joints by p95, worst first. Empty when no frame was added.
        """
        if not self._err:
            return {}
        e = self.errors
        b = np.array(self._blocked)
        med, p95 = np.median(e, axis=0), np.percentile(e, 95, axis=0)
        order = np.argsort(-p95, kind="stable")[:worst]
        return {
            "frames": int(e.shape[0]),
            "median": float(np.median(e)), "p95": float(np.percentile(e, 95)),
            "frame_max_median": float(np.median(e.max(axis=1))),
            "self_contact": float(b.mean()),
            "free_median": float(np.median(e[~b])) if (~b).any() else None,
            "joints": {j: {"median": float(med[k]), "p95": float(p95[k]), "max": float(e[:, k].max()),
                           "self_contact": float(b[:, k].mean())} for k, j in enumerate(self.joints)},
            "worst": [self.joints[k] for k in order],
        }

    def table(self) -> str:
        """The summary as a text table (see :func:`tracking_table`)."""
        return tracking_table(self.summary())


def _num(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


def tracking_table(summary: dict[str, Any]) -> str:
    """A per-joint table of a :meth:`TrackingMeter.summary` (median, p95, max in rad; self-contact share)."""
    if not summary:
        return ""
    width = max(8, *(len(j) for j in summary["joints"]))
    lines = [f"sim vs command per joint, rad ({summary['frames']} frames; median {summary['median']:.3f}, "
             f"p95 {summary['p95']:.3f}; worst: {', '.join(summary['worst'])}; "
             f"{100 * summary['self_contact']:.1f} % held off by the robot's own body, median of the rest "
             f"{_num(summary['free_median'])})",
             f"  {'joint':<{width}}  median     p95     max  into own body"]
    for j, s in summary["joints"].items():
        lines.append(f"  {j:<{width}}  {s['median']:6.3f}  {s['p95']:6.3f}  {s['max']:6.3f}  "
                     f"{100 * s['self_contact']:5.1f} %")
    return "\n".join(lines)
