"""Thread pools set on purpose: one BLAS thread while fitting models whose matrices are small.

The models handsyn trains (discrete HMMs, the temporal-feature classifiers, the static-gesture MLP) multiply
matrices of a few dozen to a few hundred rows. A multi-threaded BLAS spends more time waking and synchronising
its threads than computing on such matrices, and fights the other processes of the machine for the cores:
``handsyn train dynamic`` on SHREC'17 ran 3-4.6x faster with one BLAS thread (``benchmarks/bench_threads.py``).

``HANDSYN_BLAS_THREADS`` overrides the count: a positive integer sets it, ``0`` leaves the pools as they are
(whatever ``OPENBLAS_NUM_THREADS`` / ``OMP_NUM_THREADS`` or the library's default chose).
"""
from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

from threadpoolctl import threadpool_limits

from handsyn.errors import InputError

__all__ = ["FIT_BLAS_THREADS", "fit_blas_threads", "small_matrix_threads"]

FIT_BLAS_THREADS = 1
"""BLAS threads while fitting small-matrix models, unless ``HANDSYN_BLAS_THREADS`` says otherwise."""


def fit_blas_threads() -> int | None:
    """The BLAS thread count to use while fitting: ``None`` leaves the pools alone."""
    raw = os.environ.get("HANDSYN_BLAS_THREADS", "").strip()
    if not raw:
        return FIT_BLAS_THREADS
    try:
        n = int(raw)
    except ValueError:
        raise InputError(f"HANDSYN_BLAS_THREADS={raw!r}: expected a whole number of threads (0: leave the BLAS "
                         "thread pools as they are)") from None
    if n < 0:
        raise InputError(f"HANDSYN_BLAS_THREADS={n}: expected 0 or more threads")
    return n or None


@contextlib.contextmanager
def small_matrix_threads() -> Iterator[None]:
    """Limit the BLAS thread pools (OpenBLAS, MKL, BLIS...) for the ``with`` block; see the module docstring."""
    n = fit_blas_threads()
    if n is None:
        yield
        return
    with threadpool_limits(limits=n, user_api="blas"):
        yield
