"""Compiled per-frame hand kernels, called by :class:`handsyn.hand.HandAngles`; the NumPy references are
:func:`handsyn.hand.angles.all_joint_angles` and :meth:`handsyn.hand.HandState.from_landmarks`
(``tests/test_kernels.py`` compares them on real landmarks)."""
from __future__ import annotations

import math

import numpy as np

from handsyn.hand.angles import _ALL_IDX, _PROX_BASE, _PROX_END
from handsyn.jit import njit

__all__ = ["joint_angles_kernel", "checked_angles_kernel", "checked_angles", "LANDMARKS_OK", "LANDMARKS_NOT_FINITE",
           "ANGLES_NOT_FINITE"]

LANDMARKS_OK, LANDMARKS_NOT_FINITE, ANGLES_NOT_FINITE = 0, 1, 2
"""Status codes of :func:`checked_angles_kernel`."""

_TRIPLES = np.ascontiguousarray(_ALL_IDX, dtype=np.int64)        # (15, 3) proximal, joint, distal
_BASE = np.array(_PROX_BASE, dtype=np.int64)
_END = np.array(_PROX_END, dtype=np.int64)
_DEG = 180.0 / math.pi


@njit
def _angle3(u0: float, u1: float, u2: float, v0: float, v1: float, v2: float) -> float:
    dot = u0 * v0 + u1 * v1 + u2 * v2
    c0 = u1 * v2 - u2 * v1
    c1 = u2 * v0 - u0 * v2
    c2 = u0 * v1 - u1 * v0
    return math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), dot) * _DEG


@njit
def joint_angles_kernel(lm: np.ndarray, triples: np.ndarray, base: np.ndarray, end: np.ndarray,
                        out: np.ndarray) -> None:
    """:func:`~handsyn.hand.angles.all_joint_angles` of one hand: lm (21, 3) -> out (20,) degrees, in place."""
    for k in range(15):
        a, j, b = triples[k, 0], triples[k, 1], triples[k, 2]
        out[k] = _angle3(lm[j, 0] - lm[a, 0], lm[j, 1] - lm[a, 1], lm[j, 2] - lm[a, 2],
                         lm[b, 0] - lm[j, 0], lm[b, 1] - lm[j, 1], lm[b, 2] - lm[j, 2])
    dx = lm[9, 0] - lm[0, 0]
    dy = lm[9, 1] - lm[0, 1]
    out[15] = math.atan2(abs(dx), -dy) * _DEG
    p0, p1, p2 = lm[5, 0] - lm[0, 0], lm[5, 1] - lm[0, 1], lm[5, 2] - lm[0, 2]
    q0, q1, q2 = lm[17, 0] - lm[0, 0], lm[17, 1] - lm[0, 1], lm[17, 2] - lm[0, 2]
    n0 = p1 * q2 - p2 * q1
    n1 = p2 * q0 - p0 * q2
    n2 = p0 * q1 - p1 * q0
    nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    n0, n1, n2 = n0 / nn, n1 / nn, n2 / nn
    v = np.empty((5, 3))
    for f in range(5):
        w0 = lm[end[f], 0] - lm[base[f], 0]
        w1 = lm[end[f], 1] - lm[base[f], 1]
        w2 = lm[end[f], 2] - lm[base[f], 2]
        s = w0 * n0 + w1 * n1 + w2 * n2
        v[f, 0], v[f, 1], v[f, 2] = w0 - s * n0, w1 - s * n1, w2 - s * n2
    for f in range(4):
        out[16 + f] = _angle3(v[f, 0], v[f, 1], v[f, 2], v[f + 1, 0], v[f + 1, 1], v[f + 1, 2])


@njit
def checked_angles_kernel(lm: np.ndarray, triples: np.ndarray, base: np.ndarray, end: np.ndarray,
                          out: np.ndarray) -> int:
    """:func:`joint_angles_kernel` with :meth:`HandState.from_landmarks`'s finiteness checks, in one call.

    Returns ``LANDMARKS_OK`` (0), ``LANDMARKS_NOT_FINITE`` (1, ``out`` untouched) or ``ANGLES_NOT_FINITE`` (2).
    """
    for i in range(lm.shape[0]):
        for c in range(3):
            if not math.isfinite(lm[i, c]):
                return LANDMARKS_NOT_FINITE
    joint_angles_kernel(lm, triples, base, end, out)
    for k in range(out.size):
        if not math.isfinite(out[k]):
            return ANGLES_NOT_FINITE
    return LANDMARKS_OK


def checked_angles(lm: np.ndarray, out: np.ndarray) -> int:
    """:func:`checked_angles_kernel` of landmarks ``lm`` (21, 3) float C-contiguous into ``out`` (20,)."""
    return checked_angles_kernel(lm, _TRIPLES, _BASE, _END, out)
