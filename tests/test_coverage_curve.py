"""The exploration benchmark's measures (benchmarks/exploration_runs.py, known_map_bound.py): the
coverage curve holds one point per sensing operation, at the true path driven before it (the report's
``path_length_m``), not at the sum of straight lines between sensing positions; the bound with the map
known measures its legs the same way."""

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


def test_the_curve_is_the_path_driven_and_one_point_per_sensing_operation(runs):
    """A whole run of nearest frontier in the bundled apartment (it ends complete, sensing after its last
    leg): the curve's last point lies at the report's path, which the straight lines between sensing
    positions fell short of by 8 % (legs bend round door jambs), and it has one point per sensing
    operation."""
    from hybridmap.explore import explore, load_config_world

    cfg = runs.run_config("apartment", "frontier", 1, 300)
    curve, on_step = runs.coverage_recorder(load_config_world(cfg), cfg.robot.planning_radius)
    report = explore(cfg, on_step).report
    assert report["termination"].startswith("complete")
    assert len(curve) == report["sensing_operations"]
    assert curve[-1][0] == pytest.approx(report["path_length_m"], abs=1e-3)
    assert np.all(np.diff([p for p, _ in curve]) >= 0.0)


def test_the_known_map_bound_measures_a_leg_along_its_bends():
    """``Drive.leg`` adds the length of the leg driven (its shortest path round corners), as the runs'
    path is measured, not the straight line from where it starts to where it ends."""
    from hybridmap.legs import path_length, truncate_path

    bound = load_benchmark("known_map_bound")
    plan = bound.load_plan("apartment", 1)
    d = bound.Drive(plan)
    tree = bound._tree(plan, d.at)
    bent = None
    for k in np.argsort(-np.hypot(*(plan.views - d.at).T)):
        length, via = tree.connect(plan.views[k : k + 1])
        if not np.isfinite(length[0]):
            continue
        leg = truncate_path(tree.path(plan.views[k], int(via[0])), plan.max_leg, bound.LEG_SLACK_M)
        driven = path_length(np.vstack((d.at, leg)))
        if driven - np.hypot(*(leg[-1] - d.at)) > 0.05:
            bent = tree.path(plan.views[k], int(via[0]))
            break
    assert bent is not None, "no first leg round a corner from the start"
    d.leg(bent)
    assert d.path == pytest.approx(driven, abs=1e-9)


def test_the_report_says_how_far_old_curves_fall_short_of_the_path_driven(runs):
    """The method's text gives, per strategy, the median shortfall of the curve's last point against the
    path driven over the runs that ended complete (a run stopped at the view limit drove a last leg it
    never sensed after)."""
    import exploration_tables

    def row(strategy, end, path, termination="complete: no free curve longer than the threshold"):
        curve = f"[[0.0, 0.5], [{end}, 0.99]]"
        return {"strategy": strategy, "curve": curve, "path_m": str(path), "termination": termination}

    rows = [row("nbv", 9.0, 10.0), row("nbv", 19.0, 20.0), row("nbv", 5.0, 20.0, "view limit")]
    rows += [row("frontier", 10.0, 10.0)]
    text = exploration_tables._path_measure(rows, ["nbv", "frontier"])
    assert "by a median 7.5 % (nbv), 0.0 % (frontier)" in text
    assert "Views to 90 %" not in text  # the rows carry no sensing operation count
    for r, views in zip(rows, ("2", "1", "2", "2"), strict=True):
        r["views"] = views  # the second has two points for one sensing operation
    assert (
        "in 1 of these 4 runs the curve holds more points than sensing operations"
        in exploration_tables._path_measure(rows, ["nbv", "frontier"])
    )
