"""StageTimer / StreamingQuantiles: quantiles close to numpy's, memory fixed however many samples arrive."""
from __future__ import annotations

import sys
import tracemalloc

import numpy as np
import pytest

from handsyn.runtime.latency import BIN_RATIO, StageTimer, StreamingQuantiles


@pytest.mark.parametrize("q", [0.01, 0.25, 0.5, 0.9, 0.99, 0.999])
def test_quantiles_match_numpy_on_lognormal(q):
    rng = np.random.default_rng(7)
    x = rng.lognormal(mean=np.log(3e-4), sigma=0.8, size=50_000)   # latency-like: 0.3 ms median, long tail
    sq = StreamingQuantiles()
    for v in x:
        sq.add(v)
    exact = np.quantile(x, q)
    assert sq.quantile(q) == pytest.approx(exact, rel=BIN_RATIO - 1)


def test_count_mean_min_max_are_exact():
    x = np.random.default_rng(1).exponential(1e-3, size=5000)
    sq = StreamingQuantiles()
    for v in x:
        sq.add(v)
    assert sq.n == 5000
    assert sq.mean == pytest.approx(x.mean(), rel=1e-12)
    assert (sq.min, sq.max) == (x.min(), x.max())
    assert (sq.quantile(0.0), sq.quantile(1.0)) == (x.min(), x.max())


def test_bimodal_median_and_tail():
    # 98 % fast frames at 0.2 ms, 2 % slow at 5 ms: the median is fast, p99 lands in the slow mode
    x = np.r_[np.full(9800, 2e-4), np.full(200, 5e-3)]
    t = StageTimer()
    for v in np.random.default_rng(0).permutation(x):
        t.add("mapping", v)
    s = t.summary()["mapping"]
    assert s["n"] == 10_000
    assert s["median_ms"] == pytest.approx(0.2, rel=0.01)
    assert s["p99_ms"] == pytest.approx(5.0, rel=0.01)
    assert s["max_ms"] == pytest.approx(5.0)


def test_out_of_range_values_are_clamped_not_lost():
    sq = StreamingQuantiles()
    for v in (0.0, 1e-12, 5e3):
        sq.add(v)
    assert sq.n == 3 and sq.max == 5e3 and sq.min == 0.0
    assert sq.quantile(0.5) <= 1e-6


def test_quantile_rejects_bad_q():
    with pytest.raises(ValueError, match="quantile must be in"):
        StreamingQuantiles().quantile(1.5)


def _footprint(sq: StreamingQuantiles) -> int:
    return sum(sys.getsizeof(v) for v in vars(sq).values())   # an owned ndarray counts its data


def test_memory_is_bounded_after_a_million_adds():
    t = StageTimer()
    xs = np.random.default_rng(3).lognormal(np.log(3e-4), 0.5, 1_000_000).tolist()
    for v in xs[:1000]:
        t.add("angles", v)
    size_before = _footprint(t.stages["angles"])
    for v in xs:
        t.add("angles", v)
    assert t.stages["angles"].n == 1_001_000
    # the storage is a fixed histogram (~19 KB); the old timer kept a list: 8 MB of pointers + floats for 10^6
    assert _footprint(t.stages["angles"]) == size_before < 32_000
    # and nothing else grows: the Python heap over another 100,000 adds, traced
    tracemalloc.start()
    base, _ = tracemalloc.get_traced_memory()
    for v in xs[:100_000]:
        t.add("angles", v)
    grown, _ = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert grown - base < 10_000, (base, grown)


def test_stage_context_and_table():
    t = StageTimer()
    for _ in range(3):
        with t.stage("serialise"):
            pass
    assert t.summary()["serialise"]["n"] == 3
    assert "serialise" in t.table()
    t.reset()
    assert t.summary() == {}


def test_a_stage_that_raises_is_still_timed_and_stages_nest():
    t = StageTimer()
    with pytest.raises(ZeroDivisionError):
        with t.stage("mapping"):
            1 / 0
    with t.stage("outer"):
        with t.stage("inner"):
            sum(range(1000))
    s = t.summary()
    assert s["mapping"]["n"] == 1 and s["outer"]["n"] == s["inner"]["n"] == 1
    assert s["outer"]["max_ms"] >= s["inner"]["max_ms"] > 0
