"""Goal commitment across the legs of a long path (hybridmap.explore.Commitment, ``[run]
commit_to_goal``): the goal chosen at one sensing operation is kept at the next while it stays valid."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

import nbv
from hybridmap.explore import COMMIT_MIN_GAIN_SHARE, Commitment

R = 0.25
SENSOR = nbv.SensorModel.from_degrees(5.5, 85.0)


def _corridor(open_east: bool) -> nbv.MapSnapshot:
    """A 12 x 2 m corridor mapped from its west end; its east end is a free edge when ``open_east``."""
    region = shapely.box(0, 0, 12, 2)
    xy = shapely.get_coordinates(region.exterior)[:-1]
    nxt = np.roll(xy, -1, axis=0)
    east = (xy[:, 0] == 12) & (nxt[:, 0] == 12)
    return nbv.MapSnapshot.from_labelled_rings([xy], [~east if open_east else np.ones(len(xy), bool)])


@pytest.fixture(scope="module")
def planned():
    snap = _corridor(open_east=True)
    planner = nbv.make_planner("nbv", nbv.PlannerConfig(seed=0))
    result = planner.plan(snap, (1.0, 1.0, 0.0), SENSOR, R)
    assert result.goal is not None and result.goal[0] > 5.0  # the only gain is at the far end
    return snap, planner, result


def test_a_committed_goal_is_kept_from_the_next_leg(planned):
    snap, planner, result = planned
    committed = Commitment.of(result)
    assert committed is not None and committed.require_overlap
    assert committed.min_gain == pytest.approx(COMMIT_MIN_GAIN_SHARE * result.candidates[0].A)
    kept = committed.keep(snap, (3.0, 1.0, 0.0), R, SENSOR, planner, nbv.Blacklist(radius=0.4))
    assert kept is not None and kept.goal == committed.goal
    assert np.allclose(kept.path[0], (3.0, 1.0)) and np.allclose(kept.path[-1], committed.goal)
    assert committed.min_gain <= kept.candidates[0].A


def test_a_goal_that_lost_its_gain_or_was_blacklisted_or_reached_is_dropped(planned):
    snap, planner, result = planned
    committed = Commitment.of(result)
    closed = _corridor(open_east=False)  # the far end turned out to be a wall: nothing left to see
    assert committed.keep(closed, (3.0, 1.0, 0.0), R, SENSOR, planner, None) is None
    bl = nbv.Blacklist(radius=0.4, goals=[committed.goal])
    assert committed.keep(snap, (3.0, 1.0, 0.0), R, SENSOR, planner, bl) is None
    at_goal = (*committed.goal, 0.0)
    assert committed.keep(snap, at_goal, R, SENSOR, planner, None) is None


def test_a_path_cut_in_its_last_segment_is_not_taken_as_driven_whole():
    from hybridmap.legs import leg_is_whole_path, truncate_path

    straight = np.array([[0.0, 0.0], [5.0, 0.0]])
    leg = truncate_path(straight, 2.0)
    assert len(leg) == len(straight) and np.allclose(leg[-1], (2.0, 0.0))
    assert not leg_is_whole_path(leg, straight)
    bent = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.5]])
    assert leg_is_whole_path(truncate_path(bent, 2.0), bent)
    assert not leg_is_whole_path(truncate_path(bent, 1.2), bent)
    # a path only a little longer than a leg is driven whole: no sensing operation 10 cm short of its goal
    assert leg_is_whole_path(truncate_path(straight, 4.9, slack=0.25), straight)
    assert not leg_is_whole_path(truncate_path(straight, 4.7, slack=0.25), straight)
