"""The leg guard (hybridmap.legs.confirmed_leg, ``[run] leg_guard``): a leg is driven only as far as the
robot's disc keeps clear of the walls the last sensing operation sees."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from shapely.ops import substring

from hybridmap.legs import confirmed_leg

R = 0.2
WALL = shapely.linestrings([[-5.0, 1.0], [5.0, 1.0]])  # the line y = 1
CONFIGS = Path(__file__).resolve().parents[1] / "configs"
MM = st.floats(-3, 3).map(lambda v: round(v, 3))  # coordinates in m, to the millimetre


def _length(path: np.ndarray) -> float:
    return float(np.hypot(*np.diff(path, axis=0).T).sum())


def test_a_leg_into_a_wall_stops_a_radius_before_it():
    leg = np.array([[0.0, 0.0], [0.0, 3.0]])
    kept = confirmed_leg(leg, WALL, R)
    assert kept[-1] == pytest.approx([0.0, 1.0 - R], abs=1e-6)
    assert shapely.distance(shapely.points(kept[-1]), WALL) == pytest.approx(R, abs=1e-6)


def test_a_leg_along_a_wall_beyond_the_radius_is_whole():
    leg = np.array([[-2.0, 0.7], [0.0, 0.7], [2.0, 0.5]])
    assert np.array_equal(confirmed_leg(leg, WALL, R), leg)
    assert np.array_equal(confirmed_leg(leg, shapely.GeometryCollection(), R), leg)


def test_a_robot_nearer_than_its_radius_may_move_away_but_not_nearer():
    away = np.array([[0.0, 0.85], [0.0, -1.0]])
    along = np.array([[0.0, 0.85], [2.0, 0.85]])
    towards = np.array([[0.0, 0.85], [0.5, 0.95]])
    assert np.array_equal(confirmed_leg(away, WALL, R), away)
    assert np.array_equal(confirmed_leg(along, WALL, R), along)
    assert _length(confirmed_leg(towards, WALL, R)) < 0.01  # the start (and the 1 mm slack)


def test_a_leg_past_a_wall_end_is_cut_where_the_disc_would_touch_it():
    end = shapely.linestrings([[1.0, -3.0], [1.0, 0.0]])  # a wall ending at (1, 0)
    leg = np.array([[0.0, -1.0], [0.0, 0.1], [2.0, 0.1]])  # round the end, 0.1 m past it: too close
    kept = confirmed_leg(leg, end, R)
    assert kept[1] == pytest.approx([0.0, 0.1])
    assert shapely.distance(shapely.points(kept[-1]), end) == pytest.approx(R, abs=1e-3)
    assert kept[-1][0] < 1.0


@settings(max_examples=200, deadline=None)
@given(
    pts=st.lists(st.tuples(MM, MM), min_size=2, max_size=5),
    walls=st.lists(st.tuples(MM, MM, MM, MM), min_size=1, max_size=4),
    radius=st.floats(0.05, 0.5),
)
def test_the_kept_part_is_a_prefix_that_keeps_clear_and_is_the_longest(pts, walls, radius):
    leg = np.array(pts)
    walls = [w for w in walls if np.hypot(w[2] - w[0], w[3] - w[1]) > 1e-6]
    assume(walls)
    geom = shapely.MultiLineString([[(a, b), (c, d)] for a, b, c, d in walls])
    kept = confirmed_leg(leg, geom, radius)
    line = shapely.linestrings(leg) if _length(leg) > 0 else None
    assert np.array_equal(kept[0], leg[0])
    assert np.array_equal(kept[:-1], leg[: len(kept) - 1])
    if line is None or len(kept) == 1:
        done = 0.0
    else:
        assert shapely.distance(shapely.points(kept[-1]), line) < 1e-9  # the cut lies on the leg
        done = _length(kept)
    start_clear = float(shapely.distance(shapely.points(leg[0]), geom))
    need = min(radius, start_clear - 1e-3)
    if len(kept) > 1:  # clear of the walls, up to the buffer's polygonisation (0.12 % of the radius)
        assert float(shapely.distance(shapely.linestrings(kept), geom)) >= need - 2e-3 * radius
    if not np.array_equal(kept, leg) and line is not None and need > 0:
        # 1 cm further along the leg the disc would come too near
        further = shapely.line_interpolate_point(line, min(done + 0.01, line.length))
        seg = shapely.linestrings([kept[-1], shapely.get_coordinates(further)[0]])
        assert float(shapely.distance(seg, geom)) < need + 1e-6


def test_the_guard_stops_a_path_the_map_gives_through_a_wall():
    """A path straight into a wall the robot sees (as a misregistered map would give): with the guard
    the robot stops before the wall, without contact, and the leg is reported cut. It keeps the
    planner's disc (radius plus safety margin) less the guard's tolerance clear of the wall's polyline,
    which lies within the fit's eps of the returns: measured 0.250 m from the wall (R 0.2 m, margin
    0.05 m, tolerance 0.025 m, eps 0.02 m; 0.276 m without the tolerance); keeping the radius alone, as
    the guard first did, stopped it at 0.225 m, and the tracker's heading corrections on the way then
    brought robots of the benchmark into contact."""
    from hybridmap.config import load_config
    from hybridmap.explore import _Session

    cfg = load_config(CONFIGS / "default.toml")
    run = _Session(cfg, None)
    run.sense()
    x, y, th = run.robot.true_pose
    target = np.array([[x + 30 * np.cos(th), y + 30 * np.sin(th)]])
    motion = run.move(target, guard=True)
    assert not motion.collided and motion.cut and not motion.reached_end
    assert motion.distance > 0.2
    clear = cfg.robot.planning_radius - cfg.run.guard_tolerance - cfg.mapping.eps
    assert float(run.world.clearance(run.robot.true_pose[:2])) >= clear
    # sensed again where it stopped, a path on into the wall confirms nothing: the robot stays, and the
    # wall ahead is kept out of the planner's free space like a bump
    run.sense()
    before = run.robot.true_pose.copy()
    again = run.move(target, guard=True)
    assert again.blocked and again.distance == 0.0 and np.array_equal(run.robot.true_pose, before)
    assert len(run.bumps) == 1 and float(run.world.clearance(run.bumps[0])) < 0.05


def _cfg(*overrides: str):
    from hybridmap.config import load_config

    return load_config(CONFIGS / "default.toml", list(overrides))


def test_the_guard_disc_is_the_planners_less_the_tolerance_never_below_the_radius():
    from hybridmap.explore import guard_radius

    cfg = _cfg("run.guard_tolerance=0")
    assert guard_radius(cfg) == pytest.approx(cfg.robot.planning_radius)  # 0 tolerance: the full disc
    cfg = _cfg()
    assert cfg.run.guard_tolerance == pytest.approx(0.025)  # the default
    assert guard_radius(cfg) == pytest.approx(cfg.robot.planning_radius - 0.025)
    # a retry's smaller disc (the bare radius, or half the margin) is not shrunk below the robot itself
    assert guard_radius(cfg, cfg.robot.radius) == pytest.approx(cfg.robot.radius)
    assert guard_radius(cfg, cfg.robot.radius + 0.01) == pytest.approx(cfg.robot.radius)
    assert guard_radius(_cfg("run.guard_tolerance=1.0")) == pytest.approx(cfg.robot.radius)


def test_a_negative_guard_tolerance_is_refused_naming_the_field():
    from hybridmap.config import ConfigError

    with pytest.raises(ConfigError, match="guard_tolerance"):
        _cfg("run.guard_tolerance=-0.01")


def test_the_tolerance_lets_a_door_pass_that_a_scan_sees_a_few_mm_narrower():
    """The map's region is a union of views, as far out as the farthest of them put a wall: a path the
    planner keeps at its radius (0.25 m) from the map's jambs passes 0.243 m from those of one scan
    (4650545388fd, a 0.65 m door; 6-11 mm measured). Without tolerance the guard stops the robot before
    the door (where the next leg, which must come nearer still, is refused at once); with 0.025 m the leg
    is whole; a post really in the way still stops it."""
    from hybridmap.explore import guard_radius

    half = 0.25 - 0.007  # the scan's jambs, 7 mm nearer to the path than the map's
    jambs = shapely.MultiLineString([[(0.0, half), (0.0, 2.0)], [(0.0, -half), (0.0, -2.0)]])
    leg = np.array([[-1.0, 0.0], [2.0, 0.0]])  # through the door
    strict, tolerant = guard_radius(_cfg("run.guard_tolerance=0")), guard_radius(_cfg())
    assert confirmed_leg(leg, jambs, strict)[-1][0] < 0.0  # stopped before the door
    assert np.array_equal(confirmed_leg(leg, jambs, tolerant), leg)
    post = shapely.union(jambs, shapely.linestrings([[1.0, -0.1], [1.0, 0.1]]))  # a post in the way
    kept = confirmed_leg(leg, post, tolerant)
    assert kept[-1][0] == pytest.approx(1.0 - tolerant, abs=2e-3)


def test_near_start_limits_how_far_a_robot_may_run_along_a_wall_nearer_than_its_disc():
    along = np.array([[0.0, 0.85], [2.0, 0.85]])  # 0.15 m from the wall y = 1, the disc 0.2 m
    assert np.array_equal(confirmed_leg(along, WALL, R), along)  # the start rule alone: the whole leg
    kept = confirmed_leg(along, WALL, R, near_start=0.5)
    assert _length(kept) == pytest.approx(0.5, abs=1e-6)  # then the whole disc must be clear: cut
    away = np.array([[0.0, 0.85], [0.0, 0.5], [2.0, 0.5]])  # steps away from it within 0.5 m, then along
    assert np.array_equal(confirmed_leg(away, WALL, R, near_start=0.5), away)
    clear = np.array([[0.0, 0.5], [2.0, 0.5]])  # starts clear: the rule does not apply
    assert np.array_equal(confirmed_leg(clear, WALL, R, near_start=0.5), clear)
    towards = np.array([[0.0, 0.5], [0.0, 0.9]])
    assert confirmed_leg(towards, WALL, R, near_start=0.5)[-1] == pytest.approx([0.0, 1.0 - R], abs=1e-6)


@settings(max_examples=150, deadline=None)
@given(
    pts=st.lists(st.tuples(MM, MM), min_size=2, max_size=5),
    walls=st.lists(st.tuples(MM, MM, MM, MM), min_size=1, max_size=4),
    radius=st.floats(0.05, 0.5),
    near=st.floats(0.05, 2.0),
)
def test_near_start_keeps_a_prefix_no_longer_than_the_start_rule_alone(pts, walls, radius, near):
    leg = np.array(pts)
    walls = [w for w in walls if np.hypot(w[2] - w[0], w[3] - w[1]) > 1e-6]
    assume(walls and _length(leg) > 1e-3)
    geom = shapely.MultiLineString([[(a, b), (c, d)] for a, b, c, d in walls])
    plain = confirmed_leg(leg, geom, radius)
    kept = confirmed_leg(leg, geom, radius, near_start=near)
    assert np.array_equal(kept[0], leg[0])
    assert _length(kept) <= _length(plain) + 1e-9
    line = shapely.linestrings(leg)
    if len(kept) > 1:
        assert shapely.distance(shapely.points(kept[-1]), line) < 1e-9  # the cut lies on the leg
    done = _length(kept) if len(kept) > 1 else 0.0
    if done > near + 1e-6:  # beyond its first metres the whole disc is clear of the walls
        beyond = substring(line, near + 1e-6, done)
        assert float(shapely.distance(beyond, geom)) >= radius * (1 - 2e-3) - 1e-9


def test_the_guard_on_tracking_scans_stops_a_leg_at_a_wall_its_first_scan_did_not_see(tmp_path):
    """``[run] guard_on_track``: a 12 m corridor whose end wall lies beyond r_max (5.5 m) of the leg's
    first scan; the leg guard confirms the whole path into it. With the guard on the tracking scans taken
    every 0.5 m on the way, the leg is cut once the end wall is in view and the robot stops the guard's
    disc short of it; without, it drives into the wall (as robots of the benchmark drove into walls their
    first scan saw at grazing incidence and the drifted map held a few cm off, session 27)."""

    from free_space_world import free_space_world

    from hybridmap.explore import _Session, guard_radius

    corridor = [[0.0, 0.0], [12.0, 0.0], [12.0, 2.0], [0.0, 2.0], [0.0, 0.0]]
    world = free_space_world(tmp_path, "corridor", corridor)
    moved = {}
    for on in (False, True):
        cfg = _cfg(
            f"world.path={world}",
            "world.start=[0.5, 1.0, 0.0]",
            f"run.guard_on_track={str(on).lower()}",
        )
        run = _Session(cfg, None)
        run.sense()
        motion = run.move(np.array([[11.9, 1.0]]), guard=True)
        moved[on] = (motion, float(run.world.clearance(run.robot.true_pose[:2])), run.guard_track_cuts)
    (plain, plain_clear, plain_cuts), (track, track_clear, track_cuts) = moved[False], moved[True]
    assert plain.collided and not plain.cut and plain_cuts == 0 and plain_clear < 0.21
    assert not track.collided and track.cut and not track.reached_end and track_cuts >= 1
    cfg = _cfg()
    assert track_clear >= guard_radius(cfg) - cfg.mapping.eps - 0.01
    assert track.distance > 10.0  # it went as far as the disc allows, not stopping at the first cut
