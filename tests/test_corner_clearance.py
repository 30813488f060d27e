"""Paths that keep clear of the corners they bend round (``planner.corner_clearance``,
nbv.paths.keep_clear)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

import nbv

R = 0.3
ROOM = [(0, 0), (10, 0), (10, 6), (0, 6)]


def room_with_pillar(pillar: list[tuple[float, float]]) -> nbv.MapSnapshot:
    """A 10 m x 6 m room (its east wall a frontier) with a solid pillar."""
    return nbv.MapSnapshot.from_labelled_rings([ROOM, pillar], [[True, False, True, True], [True] * 4])


def path_round(
    snap: nbv.MapSnapshot, clearance: float, a=(1.0, 3.0), b=(9.0, 3.0)
) -> tuple[np.ndarray, float]:
    space = nbv.free_space(snap, R)
    tree = nbv.shortest_paths(space, nbv.locate_start(space, a, R), clearance)
    L, via = tree.connect(np.array([b]))
    return tree.path(np.array(b), int(via[0])), float(L[0])


def test_bends_keep_the_clearance_from_the_pillar_where_there_is_room():
    pillar = [(4, 1), (4, 5), (6, 5), (6, 1)]  # 1 m on either side: 0.4 m of shrunk region
    snap = room_with_pillar(pillar)
    shortest, L = path_round(snap, 0.0)
    clear, _ = path_round(snap, 0.1)
    block = shapely.Polygon(pillar)
    assert shapely.distance(block, shapely.LineString(shortest)) == pytest.approx(R, abs=2e-3)
    # the whole path, not only its bends, passes 0.1 m farther from the pillar
    assert shapely.distance(block, shapely.LineString(clear)) >= R + 0.1 - 2e-3
    assert nbv.free_space(snap, R).shrunk.buffer(1e-6).covers(shapely.LineString(clear))
    length = np.hypot(*np.diff(clear, axis=0).T).sum()
    # longer by at most the clearance times the angle turned round each of the two corners (pi / 2)
    assert L < length < L + 2 * 0.1 * np.pi / 2


def test_a_narrow_gap_keeps_what_room_there_is():
    # 0.65 m between the pillar and the north wall: 0.05 m of shrunk region, less than the clearance;
    # the south gap (0.3 m) is shut
    pillar = [(4, 0.3), (4, 5.35), (6, 5.35), (6, 0.3)]
    snap = room_with_pillar(pillar)
    clear, _ = path_round(snap, 0.1)
    assert nbv.free_space(snap, R).shrunk.buffer(1e-6).covers(shapely.LineString(clear))
    block = shapely.Polygon(pillar)
    d = shapely.distance(block, shapely.points(clear[1:-1]))
    # along the gap's 0.05 m only a quarter of the clearance fits (half would cross into the north wall's
    # margin); on the arcs round the corners, where the diagonal leaves room, all of it
    assert d.min() == pytest.approx(R + 0.025, abs=2e-3)
    assert d.max() == pytest.approx(R + 0.1, abs=2e-3)
    assert shapely.distance(shapely.LineString(ROOM[2:] + ROOM[:1]), shapely.LineString(clear)) >= R - 2e-3


def test_planner_and_frontier_baseline_drive_the_clear_paths():
    pillar = [(4, 1), (4, 5), (6, 5), (6, 1)]
    snap = room_with_pillar(pillar)
    sensor = nbv.SensorModel.from_degrees(6.0, 70.0)
    block = shapely.Polygon(pillar)
    for clearance in (0.0, 0.1):
        cfg = nbv.PlannerConfig(seed=3, min_overlap=0.0, corner_clearance=clearance)
        for planner in (nbv.NBVPlanner(cfg), nbv.NearestFrontierPlanner(cfg)):
            res = planner.plan(snap, (1.0, 3.0, 0.0), sensor, R)
            assert res.goal is not None and res.goal[0] > 6.0, planner.name  # behind the pillar
            d = shapely.distance(block, shapely.points(res.path[1:-1])).min()  # the goal itself stays
            assert d >= R + clearance - 2e-3, (planner.name, clearance, d)
            if clearance == 0.0:
                assert d == pytest.approx(R, abs=2e-3), planner.name


def test_negative_clearance_is_refused():
    with pytest.raises(ValueError, match="corner_clearance"):
        nbv.PlannerConfig(corner_clearance=-0.1)
