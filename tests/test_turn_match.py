"""The heading change of a turn on the spot from the two scans around it (slam.turn_match), and its use
in the mapper where ALIGN finds too few pairs."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.laser import LaserModel
from drivers.se2 import compose, wrap_angle
from drivers.world import World
from drivers.world_files import bundled_world
from slam.turn_match import match_turn

LASER = LaserModel(r_max=5.5, tau=np.deg2rad(85.0), fov=2 * np.pi, n_beams=360, range_sigma=0.01)


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from(["apartment", "loop_lab", "office_small_obstacles"]),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.floats(-np.pi, np.pi),
    st.floats(-0.15, 0.15),
    st.integers(0, 2**31 - 1),
)
def test_turn_is_recovered_within_its_sigma(name, u, v, turn, odo_error, seed):
    """Anywhere in a bundled world, a turn on the spot (with up to 2 cm of slip) is measured within
    3 sigma of the truth from an odometry guess up to 8.6 deg off, or refused; never wrong."""
    world = bundled_world(name)
    inner = world.free.buffer(-0.3)
    x0, y0, x1, y1 = inner.bounds
    xy = np.array([x0 + u * (x1 - x0), y0 + v * (y1 - y0)])
    if not shapely.contains_xy(inner, *xy):
        xy = np.asarray(inner.representative_point().coords[0])
    rng = np.random.default_rng(seed)
    before = np.r_[xy, rng.uniform(-np.pi, np.pi)]
    slip = rng.normal(0.0, 0.01, 2)
    after = before + np.r_[slip if shapely.contains_xy(inner, *(xy + slip)) else 0.0 * slip, turn]
    a, b = LASER.scan(world, before, rng), LASER.scan(world, after, rng)
    m = match_turn(a.ranges, b.ranges, a.angle_increment, turn + odo_error, translation_sigma=0.03)
    if m is not None:
        assert abs(wrap_angle(m.dtheta - turn)) <= 3 * m.sigma, (m, turn)
        assert m.beams >= 5


def test_a_rotationally_symmetric_view_is_refused():
    """From the centre of a regular 12-gon every turn by 30 deg looks the same: no distinct minimum."""
    ang = np.arange(12) * (2 * np.pi / 12)
    room = World.from_geometry("dodecagon", shapely.Polygon(np.c_[3 * np.cos(ang), 3 * np.sin(ang)]))
    rng = np.random.default_rng(0)
    a = LASER.scan(room, (0.0, 0.0, 0.0), rng)
    b = LASER.scan(room, (0.0, 0.0, 0.7), rng)
    assert match_turn(a.ranges, b.ranges, a.angle_increment, 0.7) is None
    # in a square (not symmetric under any shift within 30 deg of the guess) it is measured
    square = World.from_geometry("square", shapely.box(-3, -2, 3, 2))
    a = LASER.scan(square, (0.5, 0.3, 0.0), rng)
    b = LASER.scan(square, (0.5, 0.3, 0.7), rng)
    m = match_turn(a.ranges, b.ranges, a.angle_increment, 0.75)
    assert m is not None and abs(m.dtheta - 0.7) < np.deg2rad(0.5)


def test_an_empty_view_and_a_partial_scan_are_refused():
    hall = World.from_geometry("hall", shapely.box(-20, -20, 20, 20))
    rng = np.random.default_rng(1)
    a = LASER.scan(hall, (0.0, 0.0, 0.0), rng)  # nothing within r_max
    assert not np.isfinite(a.ranges).any()
    assert match_turn(a.ranges, a.ranges, a.angle_increment, 0.3) is None
    with pytest.raises(ValueError, match="full-circle"):
        match_turn(np.ones(180), np.ones(180), np.deg2rad(1.0), 0.0)


def _hall_mapper(graph: bool, seed: int):
    """A 30 x 30 m hall, wider than the sensor's range, with two short wall stubs near the centre; the
    default config's mapper (with or without the pose graph) after its first scan at the origin.
    Returns (world, mapper, rng, start pose)."""
    from pathlib import Path

    from hybridmap.config import load_config
    from hybridmap.explore import build_mapper

    free = shapely.box(-15, -15, 15, 15).difference(
        shapely.union_all([shapely.box(4.5, -0.2, 4.6, 0.2), shapely.box(-0.2, 4.8, 0.2, 4.9)])
    )
    hall = World.from_geometry("hall_with_stubs", free)
    cfg = load_config(
        Path(__file__).resolve().parents[1] / "configs" / "default.toml",
        [f"slam.pose_graph={str(graph).lower()}"],
    )
    mapper = build_mapper(cfg, LASER)
    rng = np.random.default_rng(seed)
    start = np.array([0.0, 0.0, 0.0])
    mapper.add(LASER.scan(hall, start, rng), start, start, first_pose=start)
    return hall, mapper, rng, start


@pytest.mark.parametrize("graph", [True, False])
def test_mapper_measures_a_turn_where_align_sees_too_little(graph):
    """A hall wider than the sensor's range with two short wall stubs in view (a handful of returns,
    too few for ALIGN's point-to-line pairs): a 120 deg turn on the spot whose odometry is 8 deg short
    ends within half a degree of the true heading (it kept the 8 deg before)."""
    hall, mapper, rng, start = _hall_mapper(graph, seed=3)
    truth = compose(start, (0.0, 0.0, np.deg2rad(120.0)))
    odom = compose(start, (0.0, 0.0, np.deg2rad(112.0)))
    kf = mapper.add(LASER.scan(hall, truth, rng), odom, truth)
    assert not kf.align_ok  # ALIGN cannot: the stubs give too few pairs
    assert mapper.turns_measured == 1
    assert abs(wrap_angle(mapper.poses[-1][2] - truth[2])) < np.deg2rad(0.5)


@pytest.mark.parametrize("graph", [True, False])
def test_pose_tracking_measures_a_turn_on_the_way(graph):
    """The same hall, between sensing operations: the robot drives 1 m (a tracking scan there), then
    turns 120 deg on the spot with odometry 8 deg short; the tracking scan after the turn, matched
    against the one before it, brings the tracker's heading within half a degree of the truth. A leg
    driven without turning measures nothing."""
    hall, mapper, rng, _ = _hall_mapper(graph, seed=5)
    leg = np.array([1.0, 0.0, 0.0])
    mapper.predict(leg)
    mapper.localise(LASER.scan(hall, leg, rng))
    assert mapper.track_turns_measured == 0
    before = mapper.tracker.pose
    truth = compose(leg, (0.0, 0.0, np.deg2rad(120.0)))
    mapper.predict((0.0, 0.0, np.deg2rad(112.0)))
    assert abs(wrap_angle(mapper.tracker.pose[2] - truth[2])) > np.deg2rad(7.0)
    assert mapper.localise(LASER.scan(hall, truth, rng))
    assert mapper.track_turns_measured == 1
    assert abs(wrap_angle(mapper.tracker.pose[2] - truth[2])) < np.deg2rad(0.5)
    assert np.hypot(*(mapper.tracker.pose[:2] - before[:2])) < 0.02  # the position is left alone
