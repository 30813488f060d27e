"""``[run] retry_without_margin``: when no candidate is reachable by the planner's disc (robot radius plus
safety margin), the planner is asked once more with a smaller disc (hybridmap.explore.retry_radius), so
that a door the margin closes does not end the exploration."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely

import nbv
from hybridmap.config import load_config
from hybridmap.explore import explore, retry_radius

REPO = Path(__file__).resolve().parents[1]
DOOR_WORLD = REPO / "tests" / "data" / "narrow_door.geojson"  # a 0.5 m door, then an L-shaped corridor
SENSOR = nbv.SensorModel.from_degrees(5.5, 85.0)


def _cfg(*overrides: str):
    return load_config(
        REPO / "configs" / "default.toml",
        [
            f'world.path="{DOOR_WORLD}"',
            "world.start=[2.0, 1.5, 0.0]",
            "run.progress=false",
            "run.max_views=60",
            *overrides,
        ],
    )


def _two_rooms(door: float) -> nbv.MapSnapshot:
    """A 3 x 3 m room and, through a 0.1 m wall with a ``door`` wide opening, a corridor turning north
    into a second room whose east side (x = 7) is a frontier, out of sight from the first room;
    everything else is seen wall."""
    a = shapely.box(0, 0, 3, 3)
    b = shapely.union(shapely.box(3.1, 0, 4.1, 3.01), shapely.box(3.1, 3, 7, 6))
    gap = shapely.box(2.99, 1.5 - door / 2, 3.11, 1.5 + door / 2)
    region = shapely.union_all([a, b, gap]).normalize()
    ring = np.asarray(shapely.get_coordinates(region.exterior))
    segs = np.stack([ring[:-1], ring[1:]], axis=1)
    frontier = np.all(np.isclose(segs[:, :, 0], 7.0), axis=1)
    return nbv.MapSnapshot(region, segs[~frontier], segs[frontier])


def test_a_smaller_disc_opens_a_door_the_margin_closes():
    """The premise, on the planner alone: a 0.46 m door is shut for a disc of 0.25 m (robot 0.2 m plus a
    5 cm margin) and open for one of 0.2 m, whose path to the far room goes through it."""
    snap = _two_rooms(0.46)
    planner = nbv.make_planner("nbv", nbv.PlannerConfig())
    robot = np.array([1.5, 1.5, 0.0])
    wide = planner.plan(snap, robot, SENSOR, 0.25)
    assert wide.stop_reason == nbv.StopReason.NO_CANDIDATE
    tight = planner.plan(snap, robot, SENSOR, 0.2)
    assert not tight.stopped and tight.goal[1] > 3.0
    path = shapely.LineString(tight.path)
    assert path.intersects(shapely.box(2.99, 1.27, 3.11, 1.73))  # through the door
    assert shapely.buffer(path, 0.2 - 1e-6).within(snap.region)


def test_retry_radius_by_where_the_robot_stands():
    """Bare radius for a robot outside the shrunk region (it stands in the door); half the margin in the
    open or after a retry; nothing for other endings or when switched off."""
    cfg = _cfg()
    snap = _two_rooms(0.46)
    planner = nbv.make_planner("nbv", nbv.PlannerConfig())
    in_open = planner.plan(snap, np.array([1.5, 1.5, 0.0]), SENSOR, 0.25)
    in_door = planner.plan(snap, np.array([2.95, 1.5, 0.0]), SENSOR, 0.25)
    assert in_open.stop_reason == in_door.stop_reason == nbv.StopReason.NO_CANDIDATE
    assert in_door.start is not None and in_door.start.snapped
    r, m = cfg.robot.radius, cfg.robot.safety_margin
    assert retry_radius(cfg, in_door) == pytest.approx(r)
    assert retry_radius(cfg, in_open) == pytest.approx(r + m / 2)
    # led into the door by a retry already: no tighter than half the margin (no ratchet)
    assert retry_radius(cfg, in_door, after_retry=True) == pytest.approx(r + m / 2)
    assert retry_radius(cfg, None) is None
    goal = planner.plan(snap, np.array([1.5, 1.5, 0.0]), SENSOR, 0.2)
    assert retry_radius(cfg, goal) is None
    assert retry_radius(_cfg("run.retry_without_margin=false"), in_door) is None
    assert retry_radius(_cfg("robot.safety_margin=0.0"), in_door) is None


def test_exploration_goes_on_through_the_door():
    """A 0.5 m door, exactly the planner's disc: without the retry the far corridor is never entered (the
    safe region draws the door narrower than it is); with it the robot gets through in most seeds. The door
    stays tight for a 0.4 m robot (5 cm a side, half the margin against the safe region's own inset):
    measured on seeds 1-6, 4 got through without a contact, one (seed 4) touched the jamb and stayed."""
    off = explore(_cfg("run.retry_without_margin=false", "run.seed=1")).report
    assert off["coverage_of_component"] < 0.6
    assert off["termination"] == str(nbv.StopReason.NO_CANDIDATE)
    reports = [explore(_cfg(f"run.seed={seed}")).report for seed in range(1, 7)]
    through = [r for r in reports if r["coverage_of_component"] > 0.9]
    assert len(through) >= 3, [r["coverage_of_component"] for r in reports]
    assert all(r["margin_retries"] >= 1 for r in through)
    assert sum(r["collisions"] > 0 for r in reports) <= 1, [r["collisions"] for r in reports]


def test_guard_bump_only_where_the_map_does_not_hold_the_wall():
    """``[run] guard_bump_unmapped_only``: a wall point on the safe region's boundary (a seen door jamb) or
    outside it leaves no bump; one 4 cm inside the region leaves a disc just covering it; off, every stop
    leaves the 0.1 m disc (BUMP_RADIUS_M). A 0.1 m disc on each jamb of a 0.55 m door shuts it for a
    0.5 m planning disc; without them the door stays open."""
    from hybridmap.explore import BUMP_RADIUS_M, guard_bump, snapshot_of

    region = shapely.box(0, 0, 4, 3)
    assert guard_bump(np.array([4.0, 1.0]), region, True) is None  # on the boundary
    assert guard_bump(np.array([4.2, 1.0]), region, True) is None  # outside
    inside = guard_bump(np.array([3.96, 1.0]), region, True)
    assert inside[:2] == pytest.approx([3.96, 1.0]) and inside[2] == pytest.approx(0.06)
    deep = guard_bump(np.array([2.0, 1.5]), region, True)
    assert deep[2] == pytest.approx(BUMP_RADIUS_M)
    assert guard_bump(np.array([4.0, 1.0]), region, False) == pytest.approx([4.0, 1.0])

    class _Model:  # the GlobalMap interface snapshot_of reads
        def __init__(self, region):
            self.region, self.small_obstacles = region, []

        def solid_edges(self):
            ring = np.asarray(shapely.get_coordinates(self.region.exterior))
            return np.stack([ring[:-1], ring[1:]], axis=1)

        def free_edges(self):
            return np.zeros((0, 2, 2))

    door = 0.55
    two = shapely.union_all(
        [
            shapely.box(0, 0, 3, 3),
            shapely.box(3.1, 0, 6.1, 3),
            shapely.box(2.99, 1.5 - door / 2, 3.11, 1.5 + door / 2),
        ]
    )
    jambs = [np.array([3.05, 1.5 - door / 2]), np.array([3.05, 1.5 + door / 2])]
    model = _Model(two)
    parts = [len(nbv.free_space(snapshot_of(model, bumps=b), 0.25).parts) for b in ([], jambs)]
    assert parts == [1, 2]
    assert all(guard_bump(j, two, True) is None for j in jambs)
