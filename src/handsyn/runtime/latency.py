"""Per-stage latency bookkeeping for the real-time loop (median and p99, milliseconds), in bounded memory.

A live loop runs for hours, so durations are not kept one by one: each stage keeps an exact count, sum, minimum
and maximum and a histogram on logarithmic bins (each bin ``BIN_RATIO`` = 1 % wider than the last, from 100 ns to
1000 s). A quantile is read off the histogram and is within half a bin (0.5 %) of the exact sample quantile;
memory per stage is fixed (about 22 KB) however many frames pass.

Recording is on the live loop's per-frame path (four or five stages a frame), so it is kept to plain Python
arithmetic: the histogram is a list of ints (a NumPy element update costs several times more), and
:meth:`StageTimer.stage` is a small slotted context manager rather than a generator.
"""
from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from itertools import accumulate
from types import TracebackType

__all__ = ["StageTimer", "StreamingQuantiles", "CAPTURE_TO_COMMAND", "process_age_s"]

CAPTURE_TO_COMMAND = "capture->command"
"""The end-to-end row of a live loop's :class:`StageTimer`: from a frame leaving its source (a camera read, a paced
file frame due; :class:`handsyn.runtime.stream.Captured`) to its command sent (and recorded)."""

MIN_SECONDS = 1e-7
MAX_SECONDS = 1e3
BIN_RATIO = 1.01


class StreamingQuantiles:
    """Quantiles of a stream of positive durations in fixed memory (log-binned histogram).

    Count, mean, minimum and maximum are exact; :meth:`quantile` is within a relative ``(BIN_RATIO - 1) / 2``
    of the sample quantile for values in ``[MIN_SECONDS, MAX_SECONDS]`` (values outside are clamped into the
    first/last bin, but still count exactly towards min/max/mean).
    """

    _LOG_RATIO = math.log(BIN_RATIO)
    _LOG_MIN = math.log(MIN_SECONDS)
    N_BINS = int(math.ceil(math.log(MAX_SECONDS / MIN_SECONDS) / math.log(BIN_RATIO))) + 1

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        """Forget every duration."""
        self.counts: list[int] = [0] * self.N_BINS
        self.n = 0
        self.total = 0.0
        self.min = math.inf
        self.max = -math.inf

    def add(self, seconds: float) -> None:
        """Record one duration (seconds)."""
        s = float(seconds)
        self.n += 1
        self.total += s
        if s < self.min:
            self.min = s
        if s > self.max:
            self.max = s
        if s > MIN_SECONDS:
            i = int((math.log(s) - _LOG_MIN) / _LOG_RATIO)
            self.counts[i if i < _N_BINS else _N_BINS - 1] += 1
        else:
            self.counts[0] += 1

    @property
    def mean(self) -> float:
        return self.total / self.n if self.n else math.nan

    def quantile(self, q: float) -> float:
        """Estimate of the ``q``-quantile (0 <= q <= 1, numpy's default linear definition), seconds."""
        if not 0.0 <= q <= 1.0:
            raise ValueError(f"quantile must be in [0, 1], got {q}")
        if self.n == 0:
            return math.nan
        if q == 0.0:
            return self.min
        if q == 1.0:
            return self.max
        rank = q * (self.n - 1)                        # 0-based rank numpy interpolates at
        need = math.floor(rank) + 1                    # the first bin whose cumulative count reaches it
        i = next(k for k, c in enumerate(accumulate(self.counts)) if c >= need)
        # the bin's geometric centre, clipped to the exact extremes (the first/last bins are open-ended)
        centre = math.exp(self._LOG_MIN + (i + 0.5) * self._LOG_RATIO)
        return min(max(centre, self.min), self.max)


_LOG_RATIO = StreamingQuantiles._LOG_RATIO
_LOG_MIN = StreamingQuantiles._LOG_MIN
_N_BINS = StreamingQuantiles.N_BINS


class _Stage:
    """``with timer.stage(name):`` — adds the duration of its block to ``timer`` (also when the block raises)."""

    __slots__ = ("timer", "name", "t0")

    def __init__(self, timer: StageTimer, name: str) -> None:
        self.timer, self.name, self.t0 = timer, name, 0.0

    def __enter__(self) -> None:
        self.t0 = time.perf_counter()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.timer.add(self.name, time.perf_counter() - self.t0)


class StageTimer:
    """Collect durations per named stage; :meth:`summary` gives count, mean, median, p99 and max in ms.

    Memory is bounded: each stage holds a :class:`StreamingQuantiles` of fixed size, never the samples.
    """

    def __init__(self) -> None:
        self.stages: dict[str, StreamingQuantiles] = {}

    def _get(self, name: str) -> StreamingQuantiles:
        s = self.stages.get(name)
        if s is None:
            s = self.stages[name] = StreamingQuantiles()
        return s

    def stage(self, name: str) -> _Stage:
        """A context manager that adds the duration of its block to stage ``name`` (also when it raises)."""
        return _Stage(self, name)

    def add(self, name: str, seconds: float) -> None:
        """Record one duration (seconds) of stage ``name``."""
        s = self.stages.get(name)
        if s is None:
            s = self.stages[name] = StreamingQuantiles()
        s.add(seconds)

    def recorder(self, name: str) -> Callable[[float], None]:
        """``add`` for one stage, bound once: ``rec = timer.recorder("mapping"); rec(seconds)``.

        Valid for the life of the timer (:meth:`reset` empties stages in place); a hot loop saves the name look-up.
        """
        return self._get(name).add

    def reset(self) -> None:
        """Forget every duration of every stage (e.g. after a warm-up); :meth:`summary` is empty afterwards."""
        for s in self.stages.values():
            s.clear()

    def summary(self) -> dict[str, dict[str, float]]:
        """Per stage that recorded anything since the last :meth:`reset`: n, mean, median, p99 and max (ms)."""
        out = {}
        for name, s in self.stages.items():
            if s.n == 0:
                continue
            out[name] = {"n": s.n, "mean_ms": s.mean * 1e3, "median_ms": s.quantile(0.5) * 1e3,
                         "p99_ms": s.quantile(0.99) * 1e3, "max_ms": s.max * 1e3}
        return out

    def table(self) -> str:
        """A small text table of :meth:`summary`."""
        summary = self.summary()
        w = max([12, *(len(name) for name in summary)])
        rows = [f"{'stage':<{w}} {'n':>6} {'median ms':>10} {'p99 ms':>9} {'max ms':>9}"]
        for name, s in summary.items():
            rows.append(f"{name:<{w}} {s['n']:>6d} {s['median_ms']:>10.3f} {s['p99_ms']:>9.3f} {s['max_ms']:>9.3f}")
        return "\n".join(rows)


def process_age_s() -> float | None:
    """Seconds since this process started (Linux: ``/proc/self/stat``, to the kernel's clock tick, 10 ms), or None
    where that cannot be read. The start-up a user waits for includes the interpreter and every import."""
    try:
        with open("/proc/self/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        started = int(fields[19]) / os.sysconf("SC_CLK_TCK")    # field 22, starttime: ticks after boot
        age = time.clock_gettime(time.CLOCK_BOOTTIME) - started
    except (OSError, ValueError, IndexError, AttributeError):
        return None
    return age if 0 <= age < 1e7 else None
