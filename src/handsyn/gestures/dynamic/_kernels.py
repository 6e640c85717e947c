"""The scaled forward algorithm over a bank of discrete HMMs, compiled.

Same scheme as the NumPy reference (``hmm._forward_by_symbol``): one (1, N) x (N, N) step per symbol and model,
multiplied by the symbol's emission column, rescaled every ``rescale_every`` steps (with the same ``1e-300``
guard), so a model that cannot emit the sequence scores ``-inf`` in both. ``tests/test_kernels.py`` compares the
two, and ``benchmarks/bench_dynamic.py`` both with hmmlearn.
"""
from __future__ import annotations

import math

import numpy as np

from handsyn.jit import njit

__all__ = ["forward_bank_kernel"]

_TINY = 1e-300


@njit
def forward_bank_kernel(start: np.ndarray, trans: np.ndarray, emit_vmn: np.ndarray, obs: np.ndarray,
                        rescale_every: int, out: np.ndarray) -> None:
    """log P(obs | model m) for every model: start (M, N), trans (M, N, N), emit_vmn (V, M, N), out (M,)."""
    M, N = start.shape
    T = obs.size
    a = np.empty(N)
    buf = np.empty(N)
    for m in range(M):
        e0 = obs[0]
        for j in range(N):
            a[j] = start[m, j] * emit_vmn[e0, m, j]
        logc = 0.0
        for t in range(1, T):
            et = obs[t]
            for j in range(N):
                buf[j] = 0.0
            for i in range(N):
                ai = a[i]
                if ai != 0.0:
                    for j in range(N):
                        buf[j] += ai * trans[m, i, j]
            for j in range(N):
                a[j] = buf[j] * emit_vmn[et, m, j]
            if t % rescale_every == 0:
                s = 0.0
                for j in range(N):
                    s += a[j]
                s += _TINY
                logc += math.log(s)
                for j in range(N):
                    a[j] /= s
        s = 0.0
        for j in range(N):
            s += a[j]
        out[m] = logc + (math.log(s) if s > 0.0 else -np.inf)
