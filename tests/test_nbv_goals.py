"""validate_goal: an operator's goal is checked like a candidate (Section 7.1's navigation monitor)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

import nbv
from nbv.goals import GoalRefusal

R = 0.3
SENSOR = nbv.SensorModel.from_degrees(6.0, 70.0)


@pytest.fixture(scope="module")
def two_rooms() -> nbv.MapSnapshot:
    """Rooms A [0,4]x[0,4] and B [4.2,8]x[0,4] joined by a 0.4 m door, too narrow for a 0.6 m robot."""
    boxes = [shapely.box(0, 0, 4, 4), shapely.box(4.2, 0, 8, 4), shapely.box(3.9, 1.8, 4.3, 2.2)]
    region = shapely.union_all(boxes)
    rings = [shapely.get_coordinates(region.exterior)[:-1]]
    xy = rings[0]
    nxt = np.roll(xy, -1, axis=0)
    labels = [~((xy[:, 0] == 8) & (nxt[:, 0] == 8))]  # B's east wall is a frontier
    return nbv.MapSnapshot.from_labelled_rings(rings, labels)


def test_valid_goal_returns_its_path(two_rooms):
    check = nbv.validate_goal(two_rooms, (1, 1, 0), (3, 3), R, sensor=SENSOR)
    assert check.goal == (3, 3)
    assert np.allclose(check.path, [(1, 1), (3, 3)])
    assert pytest.approx(np.hypot(2, 2)) == check.L
    assert not check.start_snapped
    assert check.zeta > 0 and check.A == 0  # room A has no frontier


@pytest.mark.parametrize(
    ("goal", "reason"),
    [
        ((-1.0, 2.0), GoalRefusal.OUTSIDE_REGION),
        ((4.1, 3.0), GoalRefusal.OUTSIDE_REGION),  # inside the wall between the rooms
        ((0.1, 2.0), GoalRefusal.IN_MARGIN),  # 0.1 m from a wall, robot radius 0.3 m
        ((4.1, 2.0), GoalRefusal.IN_MARGIN),  # in the doorway, which the shrunk region does not cover
        ((6.0, 2.0), GoalRefusal.UNREACHABLE),  # room B: another component of the shrunk region
    ],
)
def test_refusals_say_why(two_rooms, goal, reason):
    with pytest.raises(nbv.GoalRefused) as err:
        nbv.validate_goal(two_rooms, (1, 1, 0), goal, R)
    assert err.value.reason == reason
    assert reason.value in str(err.value)


def test_blacklisted_goal_is_refused(two_rooms):
    bl = nbv.Blacklist(radius=0.5, goals=[(3.0, 3.0)])
    with pytest.raises(nbv.GoalRefused) as err:
        nbv.validate_goal(two_rooms, (1, 1, 0), (3.2, 3.1), R, blacklist=bl)
    assert err.value.reason == GoalRefusal.BLACKLISTED
    assert nbv.validate_goal(two_rooms, (1, 1, 0), (2.0, 2.0), R, blacklist=bl).L > 0


def test_robot_outside_and_low_overlap_are_refused(two_rooms):
    with pytest.raises(nbv.GoalRefused) as err:
        nbv.validate_goal(two_rooms, (-2, -2, 0), (2, 2), R)
    assert err.value.reason == GoalRefusal.ROBOT_OUTSIDE
    cfg = nbv.PlannerConfig(min_overlap=1e6)
    with pytest.raises(nbv.GoalRefused) as err:
        nbv.validate_goal(two_rooms, (1, 1, 0), (2, 2), R, sensor=SENSOR, config=cfg, require_overlap=True)
    assert err.value.reason == GoalRefusal.LOW_OVERLAP
    # the angle of known wall in view: a full circle cannot be asked of a room with free edges
    cfg = nbv.PlannerConfig(min_overlap=0.0, min_overlap_angle=2 * np.pi - 1e-6)
    with pytest.raises(nbv.GoalRefused, match="deg") as err:
        nbv.validate_goal(two_rooms, (1, 1, 0), (2, 2), R, sensor=SENSOR, config=cfg, require_overlap=True)
    assert err.value.reason == GoalRefusal.LOW_OVERLAP
    cfg = nbv.PlannerConfig(min_overlap=0.0, min_overlap_angle=np.deg2rad(10.0))
    check = nbv.validate_goal(
        two_rooms, (1, 1, 0), (2, 2), R, sensor=SENSOR, config=cfg, require_overlap=True
    )
    assert check.zeta > 0


def test_goal_around_a_corner_gets_a_bent_path():
    ring = [(0, 0), (6, 0), (6, 6), (4, 6), (4, 2), (0, 2)]
    snap = nbv.MapSnapshot.from_labelled_rings([ring], [[True] * 6])
    check = nbv.validate_goal(snap, (1, 1, 0), (5, 5), R)
    bends = check.path[1:-1]  # on the arc of radius R round the corner (4, 2) of the exact erosion
    assert len(bends) >= 1 and np.allclose(np.hypot(*(bends - (4, 2)).T), R, atol=2e-3)
    assert np.hypot(4, 4) < check.L


def test_goal_validation_rejects_malformed_input(two_rooms):
    with pytest.raises(ValueError, match="goal"):
        nbv.validate_goal(two_rooms, (1, 1, 0), (1, 2, 3), R)
    with pytest.raises(ValueError, match="sensor"):
        nbv.validate_goal(two_rooms, (1, 1, 0), (2, 2), R, require_overlap=True)
