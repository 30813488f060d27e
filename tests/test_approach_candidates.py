"""The spots next to a frontier (nbv.candidates.approach_points): where nearest-frontier exploration drives,
and, with ``PlannerConfig.frontier_candidates``, extra NBV candidates scored by eq. 1."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

import nbv
from nbv.candidates import approach_points
from nbv.frontiers import free_curves
from nbv.paths import free_space

SENSOR = nbv.SensorModel.from_degrees(5.5, 85.0)
R = 0.25


def _room_with_a_door(lo: float, hi: float, depth: float = 4.0) -> nbv.MapSnapshot:
    """A seen room [0, depth] x [0, 4] whose wall x = depth is open (a frontier) between y = lo and hi."""
    ring = np.array([[0, 0], [depth, 0], [depth, lo], [depth, hi], [depth, 4], [0, 4], [0, 0]], float)
    segs = np.stack([ring[:-1], ring[1:]], axis=1)
    door = np.isclose(segs[:, 0, 0], depth) & np.isclose(segs[:, 1, 0], depth) & (segs[:, 0, 1] == lo)
    return nbv.MapSnapshot(shapely.Polygon(ring), segs[~door], segs[door])


@settings(max_examples=40, deadline=None)
@given(lo=st.floats(0.3, 2.5), width=st.floats(0.6, 1.2), depth=st.floats(2.0, 5.0))
def test_the_spots_lie_in_the_robots_part_next_to_the_frontier(lo, width, depth):
    snap = _room_with_a_door(lo, lo + width, depth)
    curves = free_curves(snap)
    which = curves.longer_than(0.5)
    space = free_space(snap, R)
    part = space.parts[0]
    pts, far, curve = approach_points(snap, curves, which, part, SENSOR.r_max, 0.25, 2 * R)
    # every point of the frontier (0.25 m apart), each in sight of its spot
    assert len(pts) == np.ceil(curves.lengths[which] / 0.25).sum() and np.isclose(
        curves.lengths[which], width
    )
    assert np.isin(curve, which).all()
    assert (shapely.distance(part, shapely.points(pts)) < 1e-6).all()  # on the shrunk region
    door = shapely.LineString([(depth, lo), (depth, lo + width)])
    pull = shapely.distance(door, shapely.points(pts))
    # pulled straight back from the door by the radius (the shrunk region's edge), or round its jambs
    assert (pull >= R - 1e-6).all() and (pull <= 2 * R + 1e-6).all()
    assert not far.any()


def test_the_option_adds_the_door_spots_to_the_candidates_and_nothing_else_changes_without_it():
    snap = _room_with_a_door(1.5, 2.5)
    robot = (1.0, 1.0, 0.0)
    plain = nbv.make_planner("nbv", nbv.PlannerConfig(seed=4)).plan(snap, robot, SENSOR, R)
    again = nbv.make_planner("nbv", nbv.PlannerConfig(seed=4)).plan(snap, robot, SENSOR, R)
    assert "frontier_candidates" not in plain.counts and plain.goal == again.goal
    cfg = nbv.PlannerConfig(seed=4, frontier_candidates=True)
    res = nbv.make_planner("nbv", cfg).plan(snap, robot, SENSOR, R)
    assert res.counts["frontier_candidates"] == 4  # 1 m of frontier, 0.25 m apart
    door = shapely.LineString([(4.0, 1.5), (4.0, 2.5)])
    near = [c for c in res.candidates if shapely.distance(door, shapely.Point(c.position)) <= 2 * R + 1e-6]
    assert len(near) >= 4
    # a spot in the door's mouth sees more of the unexplored room beyond than any view from farther back
    best_near = max(c.A for c in near)
    assert best_near >= max(c.A for c in plain.candidates)
