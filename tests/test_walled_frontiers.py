"""Frontiers that are none (``GlobalMap.walled_free_edges``, ``[planner] walled_frontier_reach``): a view
registered a few centimetres off leaves a sliver of its safe region through a seen wall, and the union
(Section 5.4) keeps it; the sliver's far side is a free edge behind the wall. Found on the HouseExpo plan
7d66e6a53e8a, where such a sliver held the NBV robot in front of the wall for 230 sensing operations."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

import nbv
from hybridmap.explore import snapshot_of
from hybridmap.global_map import edges_along, edges_behind, merge_local_models
from hybridmap.safe_region import LocalSafeRegion

SENSOR = nbv.SensorModel.from_degrees(5.5, 85.0)
REACH = 0.15


def room_view(door: tuple[float, float] = (1.0, 2.0)) -> LocalSafeRegion:
    """A 4 x 3 m room seen whole from inside: every wall solid but a doorway in the west wall (y from
    ``door[0]`` to ``door[1]``, 1 m by default), the only frontier."""
    ring = np.array([(0, 0), (4, 0), (4, 3), (0, 3), (0, door[1]), (0, door[0])], float)
    return LocalSafeRegion(ring, np.array([True, True, True, True, False, True]))


def sliver_view(depth: float) -> LocalSafeRegion:
    """A view of the room's east half whose region, registered ``depth`` too far east, reaches through
    the east wall (x = 4) between y = 0.8 and 2.6; its east edge is free (the wall there was not seen)."""
    ring = np.array([(2.5, 0.8), (4 + depth, 0.8), (4 + depth + 0.02, 2.6), (2.5, 2.6)], float)
    return LocalSafeRegion(ring, np.zeros(4, bool))


def merged(depth: float, pose=(0.0, 0.0, 0.0), door: tuple[float, float] = (1.0, 2.0)):
    items = [(np.asarray(pose, float), room_view(door)), (np.asarray(pose, float), sliver_view(depth))]
    return merge_local_models(items, resolution=0.01, label_tol=0.02)


def on_east_wall(edges: np.ndarray, pose=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(k,) True for edges lying beyond the room's east wall (x >= 4 in the room's frame)."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    mids = edges.mean(axis=1) - np.asarray(pose[:2])
    x_room = c * mids[:, 0] + s * mids[:, 1]
    return x_room >= 4.0 - 1e-6


def test_the_far_side_of_a_sliver_is_walled_and_the_doorway_is_not():
    model = merged(0.06)
    free = model.free_edges()
    walled = model.walled_free_edges(REACH)
    beyond = on_east_wall(free)
    assert beyond.sum() >= 3  # the sliver's east edge and its two short sides
    # exactly the sliver's edges: all free edges beyond the wall, none of the doorway
    np.testing.assert_array_equal(
        np.sort(walled.reshape(-1, 4), axis=0), np.sort(free[beyond].reshape(-1, 4), axis=0)
    )
    door = free[~beyond]
    assert len(door) and not edges_behind(door, model.sources, REACH).any()
    # a door narrower than twice the reach lies within it of the jambs all along, but beside them, not
    # behind: still a frontier (the first rule, distance alone, closed the 0.54 m doors of a plan)
    narrow = merged(0.06, door=(1.4, 1.65))
    door = narrow.free_edges()[~on_east_wall(narrow.free_edges())]
    assert edges_along(door, narrow.sources, REACH).all()
    assert len(door) and not edges_behind(door, narrow.sources, REACH).any()
    # a sliver deeper than the reach is a real opening (a wall seen from one side, a room behind it)
    deep = merged(0.4)
    assert not on_east_wall(deep.walled_free_edges(REACH)).any()
    assert merged(0.06).walled_free_edges(0.0).shape == (0, 2, 2)  # 0: off (the paper)


@settings(max_examples=40, deadline=None)
@given(
    depth=st.floats(0.005, REACH - 0.03),
    x=st.floats(-20, 20),
    y=st.floats(-20, 20),
    theta=st.floats(-np.pi, np.pi),
)
def test_walled_edges_are_the_sliver_in_any_frame(depth, x, y, theta):
    """Wherever the scene is placed, the walled free edges are the sliver's, and the doorway (1 m, far
    wider than twice the reach) stays a frontier."""
    pose = (x, y, theta)
    model = merged(depth, pose)
    free, walled = model.free_edges(), model.walled_free_edges(REACH)
    beyond = on_east_wall(free, pose)
    assert on_east_wall(walled, pose).all()
    assert len(walled) == beyond.sum()
    door_len = np.hypot(*np.diff(free[~beyond], axis=1)[:, 0].T).sum()
    assert abs(door_len - 1.0) < 1e-5  # the union's 1e-6 m grid


def test_the_planner_stops_at_a_walled_sliver_instead_of_looking_through_the_wall():
    """With the doorway seen shut (all walls solid), only the sliver's edges are free: as the map
    gives them, the planner sends the robot to the east wall, whose gain counts the area behind it;
    with them marked, the exploration is complete."""
    room = LocalSafeRegion(np.array([(0, 0), (4, 0), (4, 3), (0, 3)], float), np.ones(4, bool))
    model = merge_local_models(
        [(np.zeros(3), room), (np.zeros(3), sliver_view(0.06))], resolution=0.01, label_tol=0.02
    )
    robot = (1.0, 1.5, 0.0)
    planner = nbv.make_planner("nbv", nbv.PlannerConfig(seed=3))
    as_given = planner.plan(snapshot_of(model), robot, SENSOR, 0.25)
    assert as_given.goal is not None and as_given.goal[0] > 2.5
    assert as_given.candidates[0].A > 1.0  # m^2 "seen" through the wall
    marked = snapshot_of(model, exhausted=model.walled_free_edges(REACH))
    res = planner.plan(marked, robot, SENSOR, 0.25)
    assert res.stop_reason == nbv.StopReason.NO_FREE_EDGE
    assert shapely.equals(marked.region, model.region)  # marks change labels, not the map
