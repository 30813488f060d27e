"""The exploration benchmark's bootstrap (benchmarks/exploration_stats.ratio_interval): where no
draw has a plan that counts, there is no interval, and no crash."""

from __future__ import annotations

import numpy as np
from bench_modules import load_benchmark


def test_no_interval_where_neither_strategy_ever_reached_the_goal():
    bench = load_benchmark("bench_exploration")
    rows = [
        {"world": "a", "strategy": s, "seed": str(k), "path_to_95": ""}
        for s in ("nbv_pg", "frontier")
        for k in (1, 2)
    ]
    assert bench.path_ratios(rows, ["a"], "nbv_pg", 95, strict=False) == []
    for strict in (False, True):
        assert all(np.isnan(bench.ratio_interval(rows, ["a"], "nbv_pg", 95, strict, n=20)))
