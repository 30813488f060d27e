"""Review of the exploration benchmark's measures (benchmarks/exploration_runs.py): the coverage curve
holds one point per sensing operation."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import shapely
from bench_modules import load_benchmark

from drivers.world import World


@pytest.fixture(scope="module")
def runs():
    load_benchmark("bench_exploration")  # puts benchmarks/ on the path for its sibling modules
    import exploration_runs

    return exploration_runs


def _mapper(n: int, region: shapely.Geometry) -> SimpleNamespace:
    return SimpleNamespace(n=n, global_map=lambda: SimpleNamespace(region=region))


def test_a_sensing_operation_notified_twice_is_one_point_of_the_curve(runs):
    """``explore`` notifies a sensing operation again when the leg guard refuses its leg (the planner is
    asked anew from the same view) and when the run stops after that: no second point, so the i-th point
    is the (i+1)-th sensing operation and ``views_to_95`` counts sensing operations."""
    world = World.from_geometry("box", shapely.box(0, 0, 4, 4))
    curve, on_step = runs.coverage_recorder(world, 0.25)
    left, whole = shapely.box(0, 0, 2, 4), shapely.box(0, 0, 4, 4)
    first = SimpleNamespace(true_pose=np.array([1.0, 2.0, 0.0]), travelled=0.0)
    on_step(first, _mapper(1, left))
    on_step(first, _mapper(1, left))  # a refused leg: planned again, nothing sensed
    second = SimpleNamespace(true_pose=np.array([3.0, 2.0, 0.0]), travelled=2.0)
    on_step(second, _mapper(2, whole))
    on_step(second, _mapper(2, whole))  # the stop
    assert len(curve) == 2
    assert curve[1] == (2.0, pytest.approx(1.0, abs=1e-3))
    assert runs.first_reaching(curve, 0.95) + 1 == 2  # views_to_95: the second sensing operation
