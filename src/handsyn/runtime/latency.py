"""Per-stage latency bookkeeping for the real-time loop (median and p99, milliseconds)."""
from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

__all__ = ["StageTimer"]


class StageTimer:
    """Collect durations per named stage; :meth:`summary` gives count, median, p99 and max in ms."""

    def __init__(self) -> None:
        self.samples: dict[str, list[float]] = defaultdict(list)

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.samples[name].append(time.perf_counter() - t0)

    def add(self, name: str, seconds: float) -> None:
        self.samples[name].append(seconds)

    def summary(self) -> dict[str, dict[str, float]]:
        out = {}
        for name, s in self.samples.items():
            a = np.asarray(s) * 1e3
            out[name] = {"n": int(a.size), "median_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99)),
                         "max_ms": float(a.max())}
        return out

    def table(self) -> str:
        """A small text table of :meth:`summary`."""
        rows = [f"{'stage':<12} {'n':>6} {'median ms':>10} {'p99 ms':>9} {'max ms':>9}"]
        for name, s in self.summary().items():
            rows.append(f"{name:<12} {s['n']:>6d} {s['median_ms']:>10.3f} {s['p99_ms']:>9.3f} {s['max_ms']:>9.3f}")
        return "\n".join(rows)
