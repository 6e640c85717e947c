"""Compiled per-frame kernels: numba, cached on disk, with a switch back to the NumPy reference code.

Every kernel in handsyn (the ``_kernels`` modules of ``hand``, ``gestures``, ``synergies`` and ``robots``,
``robots/qp_ik_numba.py``) has a NumPy reference that the tests compare it with on real landmarks. Each stage's
public object picks its own (a ``jit`` argument, default :func:`jit_enabled`); nothing outside a package calls
its kernels. ``HANDSYN_NO_JIT=1`` (read at import) runs the NumPy
path everywhere and never imports numba. Kernels compile on their first call (about 20 s once per machine, then
loaded from numba's on-disk cache: ``__pycache__`` next to the source, or ``NUMBA_CACHE_DIR``).
"""
from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["JIT_ENABLED", "njit", "jit_enabled"]

F = TypeVar("F", bound=Callable[..., Any])

JIT_ENABLED: bool = os.environ.get("HANDSYN_NO_JIT", "").strip().lower() in ("", "0", "false", "no")
"""False when ``HANDSYN_NO_JIT`` is set (to anything but 0/false/no)."""


def jit_enabled(jit: bool | None = None) -> bool:
    """Whether to use the compiled kernels: ``jit`` if given (False always wins), else :data:`JIT_ENABLED`."""
    return JIT_ENABLED and (True if jit is None else bool(jit))


def njit(func: F) -> F:
    """Compile in nopython mode, cached; NumPy's floating-point error model (0/0 is NaN, not an exception).

    ``HANDSYN_NO_JIT``: the plain Python function (callers take their NumPy path instead). numba is imported on the
    first kernel defined, not with this module.
    """
    if not JIT_ENABLED:
        return func
    import numba

    return numba.njit(cache=True, nogil=True, error_model="numpy")(func)  # type: ignore[no-any-return]
