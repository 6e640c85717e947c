"""Start a live loop on the NumPy reference code and switch to the compiled kernels once they are ready.

Compiling every per-frame kernel takes about 15 s of one core on a machine whose numba cache is empty (and loading
them from the cache still takes seconds), while the NumPy reference path is ready at once and gives the same
commands (``tests/test_kernels.py``). So :func:`handsyn.runtime.run_loop` starts on a NumPy
:class:`~handsyn.runtime.pipeline.FramePipeline` and builds the compiled one in a background thread
(:class:`CompiledSwitch`), begun once the first frame is through so that it does not delay the first command;
between two frames, once it is built, the loop hands it the running state (:func:`carry_state`) and goes on with
it. The first command no longer waits for the compiler (``benchmarks/bench_startup.py first``).

What carries over, so that the commands go on as if one pipeline had run throughout: the safety filter's last
command and counters, the hold timer, the mapping's moving average and warm start, the last synergy code, the
bad-frame count; the stage timer is shared. ``tests/test_warmup.py`` checks that a run switching mid-stream gives
the NumPy run's commands.
"""
from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from handsyn.gestures.choice import CommonFrameRecognizer, RuleFrameRecognizer

if TYPE_CHECKING:
    from handsyn.runtime.pipeline import FramePipeline

__all__ = ["CompiledSwitch", "carry_state", "recognizer_twin"]

log = logging.getLogger(__name__)


def recognizer_twin(recognizer: Any, jit: bool) -> Any:
    """The same recogniser (model, threshold, aspect handling) with its compiled kernel on or off; the object itself
    when it has no compiled path (a trained model file) or already runs as asked."""
    if isinstance(recognizer, CommonFrameRecognizer):
        if recognizer.jit == jit:
            return recognizer
        return CommonFrameRecognizer(recognizer.model, unknown_aspect=recognizer.unknown_aspect, jit=jit,
                                     name=recognizer.name, reject_threshold=recognizer.reject_threshold,
                                     reject_confidence=recognizer.reject_confidence)
    if isinstance(recognizer, RuleFrameRecognizer):
        return recognizer if recognizer._frame.jit == jit else RuleFrameRecognizer(jit=jit)
    return recognizer


def _carry_smoothing(old: Any, new: Any) -> None:
    """The moving average of a joint or synergy mapping: the NumPy path's last raw targets into the compiled ring."""
    smoother = getattr(old, "smoother", None) or getattr(old, "_smoother", None)
    ring, state = getattr(new, "_ring", None), getattr(new, "_state", None)
    if smoother is None or ring is None or state is None:
        return
    rows = list(smoother._buf)[-ring.shape[0]:] if smoother.window > 1 else []
    for k, row in enumerate(rows):
        ring[k] = row
    state[0], state[1] = len(rows) % ring.shape[0], len(rows)


def carry_state(old: FramePipeline, new: FramePipeline) -> None:
    """Make ``new`` go on where ``old`` is: the same robot, mapping and settings, built with other kernels.

    Carried: the safety filter's last command and counters, the hold timer and mapping errors, the mapping's warm
    start (``q``) and moving average, the last synergy code (the next frame's warm start), the bad-frame count and
    the stage timer.
    """
    oc, nc = old.commander, new.commander
    nc.filter.last = np.array(oc.filter.last, dtype=float)
    for attr in ("clamped", "rate_limited", "rejected_values"):
        setattr(nc.filter, attr, getattr(oc.filter, attr))
    nc.since_hand, nc.mapping_errors = oc.since_hand, oc.mapping_errors
    om, nm = oc.mapping, nc.mapping
    if hasattr(om, "q") and hasattr(nm, "q"):
        nm.q = None if om.q is None else np.array(om.q, dtype=float)
    _carry_smoothing(om, nm)
    new._code = None if old._code is None else np.array(old._code, dtype=float)
    new.bad_frames = old.bad_frames
    new.timer = old.timer


class CompiledSwitch:
    """The pipeline a loop runs: ``start`` (NumPy) until ``build()`` (compiled, run in a background thread) is
    ready, then the built one with :func:`carry_state` applied.

    Parameters
    ----------
    start : FramePipeline
        The pipeline to run until the compiled one is ready (the NumPy reference path).
    build : callable, optional
        Makes the compiled pipeline (compiling or loading every kernel); None: ``start`` throughout.
    begin : bool
        Start building at once; False: at :meth:`begin` (the loop begins after its first frame, so that the build,
        which holds the interpreter most of the time, does not delay the first command).

    Attributes
    ----------
    pipe : FramePipeline
        The pipeline to run the next frame on (:meth:`poll` updates it).
    switched_at : int or None
        The first frame (0-based) run on the compiled pipeline (0: every frame; None: none, or no switch).
    ready_s : float or None
        Seconds the background build took.
    error : str or None
        Why the compiled pipeline could not be built (the loop then runs the NumPy path to the end).
    """

    def __init__(self, start: FramePipeline, build: Callable[[], FramePipeline] | None = None,
                 begin: bool = True) -> None:
        self.pipe = start
        self.switched_at: int | None = None
        self.ready_s: float | None = None
        self.error: str | None = None
        self._built: FramePipeline | None = None
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        self._begun = False
        if build is not None:
            self._thread = threading.Thread(target=self._build, args=(build,), name="handsyn-compile", daemon=True)
            if begin:
                self.begin()
        else:
            self._done.set()

    def begin(self) -> None:
        """Start the background build (once; nothing to do without one)."""
        if self._thread is not None and not self._begun:
            self._begun = True
            self._thread.start()

    def _build(self, build: Callable[[], FramePipeline]) -> None:
        t0 = time.perf_counter()
        try:
            self._built = build()
        except Exception as exc:  # never the loop's end: it goes on with the reference path
            self.error = f"{type(exc).__name__}: {exc}"
            log.warning("compiled kernels unavailable, the NumPy reference path runs: %s", self.error)
        finally:
            self.ready_s = time.perf_counter() - t0
            self._done.set()

    @property
    def pending(self) -> bool:
        """True while the compiled pipeline is being built or waits to be switched in."""
        return not self._done.is_set() or self._built is not None

    def poll(self, frame_index: int) -> FramePipeline:
        """The pipeline for frame ``frame_index``: the compiled one as soon as it is built (state carried)."""
        if self._built is not None and self._done.is_set():
            new, self._built = self._built, None
            carry_state(self.pipe, new)
            self.pipe, self.switched_at = new, frame_index
        return self.pipe

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the background build to end (the end of a short run: its kernels land in numba's cache); True
        at once when it never began."""
        if self._thread is not None and not self._begun:
            return True
        return self._done.wait(timeout)

    def summary(self) -> dict[str, Any]:
        """For the run report: ``compiled`` (the pipeline that ran last is compiled), ``switched_at_frame``,
        ``ready_s`` and ``error``."""
        return {"compiled": bool(self.pipe.jit), "switched_at_frame": self.switched_at,
                "ready_s": self.ready_s, "error": self.error}
