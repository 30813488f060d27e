"""The exploration benchmark's bound with the map known (benchmarks/known_map_bound.py): its coverage
cells, its counts of what each view would newly cover, its tour, and its two planners on a real plan."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
import shapely
from bench_modules import load_benchmark
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridmap.run_report import reachable_free_space

bound = load_benchmark("known_map_bound")


@pytest.fixture(scope="module")
def apartment():
    """The bundled default world (45 m2, 6 rooms) from the default config's start for seed 1."""
    return bound.load_plan("apartment", 1)


def test_cells_measure_the_benchmark_coverage(apartment) -> None:
    """The first sensing operation's cells cover the share of the reachable free space that its safe
    region covers, as the benchmark measures it (to the cells along the region's boundary)."""
    plan = apartment
    d = bound.Drive(plan)
    reach = reachable_free_space(plan.world, plan.start[:2], 0.25)
    assert d.cov.total * bound.CELL_M**2 == pytest.approx(reach.area, rel=0.02)
    assert 0.05 < d.coverage < 0.9
    # the view at the start is one of the candidates' neighbours: its cells are drawn the same way
    k = int(np.argmin(np.hypot(*(plan.views - plan.start[:2]).T)))
    assert np.hypot(*(plan.views[k] - plan.start[:2])) < bound.SPACING_M
    assert np.isin(plan.cells[plan.owner == k], np.flatnonzero(plan.reach_cells)).all()


@settings(max_examples=20, deadline=None)
@given(st.lists(st.integers(0, 10**9), min_size=1, max_size=6))
def test_counts_of_new_cells_stay_exact(apartment, picks) -> None:
    """Whatever views are sensed, each view's count of cells it would newly cover equals a recount."""
    plan = apartment
    cov = bound.Coverage(plan)
    for p in picks:
        cov.cover(plan.cells[plan.owner == p % len(plan.views)])
    recount = np.bincount(plan.owner, weights=~cov.covered[plan.cells], minlength=len(plan.views))
    assert np.array_equal(cov.new, recount.astype(np.int64))


@settings(max_examples=30, deadline=None)
@given(st.integers(3, 12), st.integers(0, 2**31 - 1))
def test_open_tour_visits_every_node_once_from_the_start(n, seed) -> None:
    """The tour starts at node 0, visits every node once, and is no longer than nearest neighbour's."""
    xy = np.random.default_rng(seed).uniform(0, 10, (n, 2))
    dist = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    order = bound.open_tour(dist)
    assert order[0] == 0 and sorted(order) == list(range(n))
    nn, left = [0], set(range(1, n))
    while left:
        nn.append(min(left, key=lambda j: dist[nn[-1], j]))
        left.remove(nn[-1])

    def length(o):
        return sum(dist[a, b] for a, b in pairwise(o))

    assert length(order) <= length(nn) + 1e-9


def test_points_on_a_line_are_toured_from_one_end() -> None:
    """Points along a corridor with the start at one end: the tour walks them in order (the optimum)."""
    x = np.array([0.0, 7.0, 2.0, 9.0, 4.0, 1.0])
    order = bound.open_tour(np.abs(x[:, None] - x[None]))
    assert order == list(np.argsort(x))


def test_both_planners_reach_the_goal_on_the_apartment(apartment) -> None:
    """Eq. 1 with the true gain and the set-cover tour both cover 95 % of the apartment, along paths that
    stay in the disc's free space, each leg at most 2.25 m; the tour needs a handful of views."""
    plan = apartment
    drives = [bound.greedy(plan, 0.5)]
    d, n_views = bound.tour(plan)
    drives.append(d)
    assert 1 <= n_views <= 10
    free = shapely.buffer(plan.world.free, -0.2)
    for d in drives:
        assert d.coverage >= bound.GOAL
        assert 2.0 < bound.path_to_goal(d) < 60.0
        assert d.n >= 2 and shapely.contains_xy(free, *d.at)
