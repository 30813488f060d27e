"""The exploration benchmark's goal figure (benchmarks/exploration_stats.py): a strategy is set
against nearest frontier on the same starts (plan and seed), also where frontier was run on more seeds."""

from __future__ import annotations

import pytest
from bench_modules import load_benchmark
from hypothesis import given, settings
from hypothesis import strategies as st


@pytest.fixture(scope="module")
def bench():
    return load_benchmark("bench_exploration")


def _row(world: str, strategy: str, seed: int, path95: float | None) -> dict:
    return {
        "world": world,
        "strategy": strategy,
        "seed": str(seed),
        "path_to_95": "" if path95 is None else str(path95),
    }


def test_a_variant_run_on_three_seeds_is_set_against_frontier_on_those_three(bench):
    """nbv_pg_cont was run on seeds 1-3, frontier_gtol0 on 1-6: frontier's slow starts 4-6, which the
    variant never drove from, made the variant look twice as good (0.50x instead of 1.00x)."""
    rows = [_row("a", "nbv_pg_cont", k, 10.0) for k in (1, 2, 3)]
    rows += [_row("a", "frontier_gtol0", k, 10.0 if k <= 3 else 30.0) for k in range(1, 7)]
    assert bench.frontier_for("nbv_pg_cont") == "frontier_gtol0"
    assert bench.path_ratios(rows, ["a"], "nbv_pg_cont", 95, strict=False) == [1.0]
    assert bench.ratio_interval(rows, ["a"], "nbv_pg_cont", 95, strict=False, n=200) == (1.0, 1.0, 0.0)


paths = st.one_of(st.none(), st.floats(0.0, 100.0, allow_nan=False).map(lambda x: round(x, 2)))


@settings(max_examples=60, deadline=None)
@given(
    mine=st.lists(st.tuples(paths, paths), min_size=1, max_size=6),
    extra=st.lists(paths, min_size=1, max_size=4),
)
def test_frontier_runs_on_seeds_the_strategy_lacks_do_not_move_its_figure(bench, mine, extra):
    """Whatever the paths, adding frontier runs on seeds the strategy was not run on leaves the ratio and
    its bootstrap interval as they were."""
    rows = []
    for k, (a, b) in enumerate(mine, 1):
        rows += [_row("a", "nbv_pg", k, a), _row("a", "frontier", k, b)]
    more = rows + [_row("a", "frontier", len(mine) + 1 + k, p) for k, p in enumerate(extra)]
    for strict in (False, True):
        assert bench.path_ratios(more, ["a"], "nbv_pg", 95, strict) == bench.path_ratios(
            rows, ["a"], "nbv_pg", 95, strict
        )
        first = bench.ratio_interval(rows, ["a"], "nbv_pg", 95, strict, n=50)
        again = bench.ratio_interval(more, ["a"], "nbv_pg", 95, strict, n=50)
        assert first == pytest.approx(again, nan_ok=True)
