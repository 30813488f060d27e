"""Exhausted frontiers (``MapSnapshot(exhausted=...)``, ``nbv.frontiers_in_sight``; ``[run]
exhaust_frontiers``): free pieces an unproductive sensing operation had in sight are no free curve, stop
the gain's rays, and are not walls."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

import nbv

SENSOR = nbv.SensorModel.from_degrees(6.0, 70.0)
R = 0.3


def corridor(exhausted=None, exhausted_tol: float = 0.05) -> nbv.MapSnapshot:
    """A 10 x 4 m room whose west (x = 0) and east (x = 10) walls are frontiers, each in 4 pieces."""
    y = np.linspace(0, 4, 5)
    west = np.stack([np.stack([np.zeros(4), y[1:]], 1), np.stack([np.zeros(4), y[:-1]], 1)], 1)
    east = np.stack([np.stack([np.full(4, 10.0), y[:-1]], 1), np.stack([np.full(4, 10.0), y[1:]], 1)], 1)
    solid = np.array([[[0, 0], [10, 0]], [[10, 4], [0, 4]]], float)
    return nbv.MapSnapshot(
        shapely.box(0, 0, 10, 4),
        solid,
        np.concatenate([west, east]),
        exhausted=exhausted,
        exhausted_tol=exhausted_tol,
    )


#: the east frontier as a rebuilt map would give it back: 2 cm off, cut at other points
EAST_MARK = np.array([[[10.02, -0.1], [10.02, 2.5]], [[10.02, 2.5], [10.02, 4.1]]])


def test_marks_near_free_pieces_and_only_those():
    snap = corridor(EAST_MARK)
    b = snap.boundary
    mid = b.segments.mean(axis=1)
    np.testing.assert_array_equal(b.is_exhausted, ~b.is_solid & (mid[:, 0] > 5))
    assert not (b.is_exhausted & b.is_solid).any()
    np.testing.assert_array_equal(b.is_frontier, ~b.is_solid & (mid[:, 0] < 5))
    np.testing.assert_array_equal(b.is_opaque, b.is_solid | b.is_exhausted)
    # farther from the marks than exhausted_tol: nothing is exhausted
    assert not corridor(EAST_MARK, exhausted_tol=0.01).boundary.is_exhausted.any()
    assert not corridor().boundary.is_exhausted.any()
    with pytest.raises(ValueError, match="exhausted edges"):
        corridor(np.full((1, 2, 2), np.nan))
    with pytest.raises(ValueError, match="exhausted_tol"):
        corridor(EAST_MARK, exhausted_tol=-1)


def test_exhausted_pieces_belong_to_no_free_curve():
    assert len(nbv.free_curves(corridor())) == 2
    curves = nbv.free_curves(corridor(EAST_MARK))
    assert len(curves) == 1 and curves.lengths[0] == pytest.approx(4.0)
    west = np.array([[[0.0, -1], [0.0, 5]]])
    assert not nbv.exploration_complete(corridor(EAST_MARK), 0.5)
    assert nbv.exploration_complete(corridor(np.concatenate([EAST_MARK, west])), 0.5)


def test_gain_stops_at_an_exhausted_piece_and_overlap_does_not_count_it():
    from nbv.planner import cast_from, first_hits, overlap_of

    q = np.array([[8.0, 2.0]])
    zeta = []
    for snap, east_open in ((corridor(), True), (corridor(EAST_MARK), False)):
        hits = cast_from(snap, q, SENSOR, 360)
        per_ray = nbv.gain_per_ray(hits, snap.boundary.is_opaque)[0]
        east = per_ray[:20]  # rays within 20 deg of east leave through x = 10 at t <= 2.1 m
        assert (east > 0).all() if east_open else (east == 0).all()
        assert per_ray[180] == 0  # west: the frontier at x = 0 is 8 m off, beyond r_max
        zeta.append(overlap_of(snap, first_hits(snap, q, hits), SENSOR, 0.05)[0])
    assert zeta[0] > 1.0 and zeta[1] == pytest.approx(zeta[0])  # the walls seen, not the marks


def test_planners_leave_an_exhausted_frontier_alone():
    robot = (8.0, 2.0, 0.0)
    for name in ("nbv", "nearest_frontier"):
        planner = nbv.make_planner(name, nbv.PlannerConfig(seed=2))
        east = planner.plan(corridor(), robot, SENSOR, R)
        west = planner.plan(corridor(EAST_MARK), robot, SENSOR, R)
        assert east.goal is not None and west.goal is not None
        if name == "nearest_frontier":
            assert east.goal[0] > 5  # the east frontier is 2 m away, the west one 8 m
        assert west.goal[0] < 5, name  # only the west frontier is left
        assert all(c.A == 0 or c.position[0] < 8 for c in west.candidates)
    both = np.concatenate([EAST_MARK, [[[0.0, -1], [0.0, 5]]]])
    res = nbv.make_planner("nbv").plan(corridor(both), robot, SENSOR, R)
    assert res.stop_reason == nbv.StopReason.NO_FREE_EDGE


def test_frontiers_in_sight_are_the_first_frontier_pieces_rays_meet_within_the_radius():
    """A pillar (x 6-7, y 1.6-2.4) hides the middle of the east frontier from (2, 2): only its two outer
    pieces are in sight; within 3 m of (2, 2) none is; from (9, 2) within 2 m, the whole east frontier."""
    room = [(0, 0), (10, 0), (10, 1.5), (10, 2.5), (10, 4), (0, 4)]
    pillar = [(6, 1.6), (7, 1.6), (7, 2.4), (6, 2.4)]
    snap = nbv.MapSnapshot.from_labelled_rings(
        [room, pillar], [[True, False, False, False, True, True], [True] * 4]
    )
    seen = nbv.frontiers_in_sight(snap, (2.0, 2.0), 10.0)
    ends = np.sort(seen[:, :, 1], axis=1)
    assert len(seen) == 2 and (seen[:, :, 0] == 10).all()
    np.testing.assert_allclose(ends[np.argsort(ends[:, 0])], [[0, 1.5], [2.5, 4]])
    assert len(nbv.frontiers_in_sight(snap, (2.0, 2.0), 3.0)) == 0
    near = nbv.frontiers_in_sight(snap, (9.0, 2.0), 2.0)
    assert len(near) == 3 and (near[:, :, 0] == 10).all()
    marked = nbv.MapSnapshot.from_labelled_rings(
        [room, pillar], [[True, False, False, False, True, True], [True] * 4]
    )
    again = nbv.MapSnapshot(marked.region, marked.solid, marked.free, exhausted=near)
    assert len(nbv.frontiers_in_sight(again, (9.0, 2.0), 2.0)) == 0  # exhausted ones are not frontiers
    with pytest.raises(ValueError, match="finite"):
        nbv.frontiers_in_sight(snap, (np.nan, 0.0), 2.0)


def gap_and_beyond() -> nbv.MapSnapshot:
    """Room A (6 x 4 m) whose west wall (x = 0) is a frontier; in its east wall a 0.3 m gap, narrower
    than the disc, into region B (x 6.2-9.5), seen through the gap, whose far side (x = 9.5) is a
    frontier."""
    region = shapely.union_all(
        [shapely.box(0, 0, 6, 4), shapely.box(5.9, 1.85, 6.3, 2.15), shapely.box(6.2, 0.5, 9.5, 3.5)]
    )
    ring = np.asarray(shapely.orient_polygons(region).exterior.coords)
    seg = np.stack([ring[:-1], ring[1:]], axis=1)
    free = np.isin(seg[:, :, 0], (0.0, 9.5)).all(axis=1)
    return nbv.MapSnapshot(region, seg[~free], seg[free])


def test_unresolved_frontiers_are_those_seen_about_as_close_as_the_robot_can_get():
    snap = gap_and_beyond()
    robot = (5.5, 2.0)
    seen = nbv.frontiers_in_sight(snap, robot, SENSOR.r_max)
    assert sorted(seen[:, 0, 0]) == [0.0, 9.5]  # both frontiers are in sight
    left = nbv.unresolved_frontiers(snap, robot, SENSOR.r_max, 0.2)
    # beyond the gap: 4 m off, but no reachable position is more than 0.5 m nearer
    assert len(left) == 1 and (left[:, :, 0] == 9.5).all()
    # with a disc that fits through the gap, B is reachable and its frontier is not taken
    assert len(nbv.unresolved_frontiers(snap, robot, SENSOR.r_max, 0.1)) == 0
    # seen from across room A, the west frontier stays; from 1 m it is taken
    near = nbv.unresolved_frontiers(snap, (1.0, 2.0), SENSOR.r_max, 0.2)
    assert len(near) == 1 and (near[:, :, 0] == 0).all()
    with pytest.raises(ValueError, match="slack"):
        nbv.unresolved_frontiers(snap, robot, SENSOR.r_max, 0.2, slack=-1.0)


def test_exploration_marks_what_it_cannot_resolve_and_ends(tmp_path):
    """``[run] exhaust_frontiers`` in a room with a 0.3 m gap into a second room (the disc needs 0.5 m): the
    second room is seen through the gap but never entered, and views of it add slivers. With the option
    the unproductive views mark frontiers exhausted (reported in metres) and the run ends before the view
    limit (by the termination test on one machine, with no reachable candidate on another), with the same
    coverage of the reachable room; without it, when no candidate is left. It used to take fewer sensing
    operations too (23 against 27); since the safe region keeps the room round a robot beside a wall
    (safe_region._thales_bound) the views by the gap each add a little, fewer are unproductive, and it
    takes more (33 against 29, 23.9 m against 16.7 m). Run with ``[planner] useful_gain`` and
    ``walled_frontier_reach`` off, which leave fewer unproductive views to mark: with the defaults both
    runs end with no reachable candidate (24 sensing operations, 16.6 m, and 29, 19.5 m with the option),
    at the same coverage."""
    from free_space_world import free_space_world

    from hybridmap.config import load_config
    from hybridmap.explore import explore

    region = shapely.union_all(
        [shapely.box(0, 0, 6, 4), shapely.box(5.9, 1.85, 6.3, 2.15), shapely.box(6.2, 0.5, 9.2, 3.5)]
    )
    world = free_space_world(tmp_path, "gap", region)
    reports = {}
    for on in (False, True):
        over = [f"world.path={world}", "world.start=[1.0, 2.0, 0.0]", "run.max_views=60"]
        over += ["planner.useful_gain=0", "planner.walled_frontier_reach=0"]
        cfg = load_config(None, [*over, "run.progress=false", f"run.exhaust_frontiers={str(on).lower()}"])
        reports[on] = explore(cfg).report
    off, on = reports[False], reports[True]
    assert off["exhausted_frontier_m"] == 0.0 and on["exhausted_frontier_m"] > 1.0
    assert on["coverage"] >= 0.99 and off["coverage"] >= 0.99
    # how the run with the option ends depends on the last bits of the floating point (an exploration is
    # chaotic): on one machine by the termination test (session 14), on another (session 15: 27 sensing
    # operations, 15.9 m, against 35 and 25.0 m without) with no reachable candidate while a 4 m frontier
    # beyond the gap was seen from too far to be marked. Either way it ends before the view limit.
    ends = ("complete", "no reachable candidate")
    assert on["termination"].startswith(ends) and off["termination"].startswith(ends), on["termination"]
    assert on["sensing_operations"] < 60 and off["sensing_operations"] < 60
