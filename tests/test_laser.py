"""Simulated laser: Definition 2.1 (line of sight, range, incidence), Section 3.2 corners, fov, noise."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import truncnorm
from shapely.geometry import LineString, Point, box

from drivers.laser import LaserModel, cast_rays
from drivers.world import World
from drivers.world_files import bundled_world

SQUARE = World.from_geometry("square", box(-2, -2, 2, 2))
BUNDLED = [
    "apartment",
    "house",
    "large_house",
    "freiburg52",
    "office_small_obstacles",
    "glass_door",
    "loop_lab",
]


def _square_ranges(angles: np.ndarray, half: float = 2.0) -> np.ndarray:
    return half / np.maximum(np.abs(np.cos(angles)), np.abs(np.sin(angles)))


def test_square_room_exact_ranges() -> None:
    laser = LaserModel(range_sigma=0.0)
    s = laser.scan(SQUARE, (0.0, 0.0, 0.0), rng=0)
    assert s.n == 360 and s.is_full_circle
    assert s.angle_min == -np.pi and s.angle_increment == pytest.approx(2 * np.pi / 360)
    assert s.angles[-1] < np.pi - 1e-9  # no duplicated beam at +-pi
    assert s.valid.all()
    np.testing.assert_allclose(s.ranges, _square_ranges(s.angles), rtol=0, atol=1e-12)
    # rotated and off-centre sensor
    s2 = laser.scan(SQUARE, (0.5, -0.25, 0.3), rng=0)
    a = s2.angles + 0.3
    pts = np.array([0.5, -0.25]) + s2.ranges[:, None] * np.column_stack((np.cos(a), np.sin(a)))
    assert np.all(np.isclose(np.abs(pts).max(axis=1), 2.0, atol=1e-12))


def test_sensor_model_and_noise_bound() -> None:
    laser = LaserModel(r_max=4.0, tau=np.deg2rad(60), fov=np.pi, range_sigma=0.02)
    sm = laser.sensor_model()
    assert (sm.r_max, sm.tau, sm.fov) == (4.0, np.deg2rad(60), np.pi)
    assert laser.noise_bound() == pytest.approx(0.06)
    with pytest.raises(ValueError, match="n_beams must be a positive integer, got 0"):
        LaserModel(n_beams=0)
    with pytest.raises(ValueError, match=r"n_beams must be a positive integer, got 2\.5"):
        LaserModel(n_beams=2.5)
    with pytest.raises(ValueError, match=r"tau must be in \[0, pi/2\)"):
        LaserModel(tau=np.pi / 2)
    with pytest.raises(ValueError, match="range_sigma must be >= 0, got nan"):
        LaserModel(range_sigma=np.nan)
    with pytest.raises(ValueError, match="not in the free space"):
        laser.scan(SQUARE, (3.0, 0.0, 0.0), rng=0)


@pytest.mark.parametrize("tau_deg", [40.0, 60.0, 70.0, 85.0])
def test_incidence_switch_matches_tau(tau_deg: float) -> None:
    """A long wall at distance 1 (a thin bar) seen from the origin: the beam at angle phi meets it with
    incidence 90 deg - phi, so it returns iff phi >= 90 deg - tau. A grazing beam is still stopped by the
    wall (no return), it does not reach the far wall behind."""
    free = box(-60, -60, 60, 60).difference(box(-50, 1.0, 50, 1.05))
    world = World.from_geometry("bar", free)
    switch = np.deg2rad(90.0 - tau_deg)
    eps = np.deg2rad(0.01)
    laser = LaserModel(r_max=200.0, tau=np.deg2rad(tau_deg), fov=2 * eps, n_beams=3, range_sigma=0.0)
    s = laser.scan(world, (0.0, 0.0, switch), rng=0)  # beams at switch - eps, switch, switch + eps
    assert np.isinf(s.ranges[0])
    assert s.ranges[2] == pytest.approx(1.0 / np.sin(switch + eps), rel=1e-12)
    hits = cast_rays(world, (0.0, 0.0), [switch - eps], 200.0)
    assert hits.distance[0] == pytest.approx(1.0 / np.sin(switch - eps))  # occluded by the grazing wall
    assert np.arccos(hits.cos_incidence[0]) == pytest.approx(np.pi / 2 - (switch - eps))


def test_corner_uses_average_normal() -> None:
    """Section 3.2: from the centre of a square, the corner is seen head-on (averaged normal), although
    each adjacent wall is seen at 45 deg there; beams next to the corner are at ~45 deg incidence."""
    laser = LaserModel(tau=np.deg2rad(40), range_sigma=0.0, fov=np.deg2rad(2), n_beams=3)
    s = laser.scan(SQUARE, (0.0, 0.0, np.pi / 4), rng=0)  # beams at 44, 45, 46 deg
    assert np.isinf(s.ranges[0]) and np.isinf(s.ranges[2])
    assert s.ranges[1] == pytest.approx(np.sqrt(8.0))
    hit = cast_rays(SQUARE, (0, 0), [np.pi / 4], 5.0)
    assert hit.cos_incidence[0] == pytest.approx(1.0)


def test_range_limit() -> None:
    world = World.from_geometry("big", box(-10, -10, 10, 10))
    assert np.isinf(LaserModel(r_max=5.5, range_sigma=0).scan(world, (0, 0, 0), 0).ranges).all()
    s = LaserModel(r_max=12.0, range_sigma=0, tau=np.deg2rad(89)).scan(world, (0, 0, 0), 0)
    true = _square_ranges(s.angles, 10.0)
    np.testing.assert_array_equal(np.isfinite(s.ranges), true <= 12.0)
    np.testing.assert_allclose(s.ranges[np.isfinite(s.ranges)], true[true <= 12.0])


def test_occlusion_by_obstacle() -> None:
    world = World.from_geometry("post", box(-5, -5, 5, 5).difference(box(1, -0.25, 1.5, 0.25)))
    laser = LaserModel(range_sigma=0.0, n_beams=720)
    s = laser.scan(world, (0, 0, 0), 0)
    a = s.angles
    behind = np.abs(np.tan(a)) * 1.0 < 0.25 - 1e-9
    behind &= np.cos(a) > 0
    np.testing.assert_allclose(s.ranges[behind], 1.0 / np.cos(a[behind]))  # the post's front face
    assert s.angles[360] == pytest.approx(0.0) and s.ranges[360] == pytest.approx(1.0)
    assert s.angles[0] == -np.pi and s.ranges[0] == pytest.approx(5.0)  # the wall behind the sensor


def test_glass_is_invisible() -> None:
    world = bundled_world("glass_door")
    without = World.from_geometry("no glass", world.free)
    laser = LaserModel(r_max=10.0, range_sigma=0.0)
    pose = (2.5, 2.0, 0.0)
    s = laser.scan(world, pose, 0)
    np.testing.assert_array_equal(s.ranges, laser.scan(without, pose, 0).ranges)
    assert s.ranges[180] == pytest.approx(7.5)  # beam along +x crosses the glass at x = 5.05, hits x = 10
    assert not world.segment_is_free((2.5, 2.0), (9.0, 2.0))  # but the robot cannot pass


@pytest.mark.parametrize("fov_deg,n", [(180.0, 361), (270.0, 540), (90.0, 2), (360.0, 720)])
def test_field_of_view(fov_deg: float, n: int) -> None:
    fov = np.deg2rad(fov_deg)
    laser = LaserModel(fov=fov, n_beams=n, range_sigma=0.0)
    s = laser.scan(SQUARE, (0.0, 0.0, 1.0), 0)
    assert s.n == n
    assert s.angles.min() >= -fov / 2 - 1e-12 and s.angles.max() <= fov / 2 + 1e-12
    if fov_deg < 360:
        assert s.angles[0] == pytest.approx(-fov / 2) and s.angles[-1] == pytest.approx(fov / 2)
    np.testing.assert_allclose(s.ranges, _square_ranges(s.angles + 1.0), atol=1e-12)


def test_noise_truncated_with_right_std() -> None:
    sigma = 0.02
    laser = LaserModel(range_sigma=sigma, n_beams=360, r_max=5.5)
    rng = np.random.default_rng(42)
    true = _square_ranges(laser.beam_angles())
    err = np.concatenate([laser.scan(SQUARE, (0, 0, 0), rng).ranges - true for _ in range(200)])
    assert np.isfinite(err).all()
    assert np.abs(err).max() <= laser.noise_bound() + 1e-12
    assert np.abs(err).max() > 2.5 * sigma  # the tails are there, up to the bound
    expected_std = truncnorm.std(-3, 3) * sigma  # 0.9866 sigma
    assert err.std() == pytest.approx(expected_std, rel=0.03)
    assert abs(err.mean()) < 4 * expected_std / np.sqrt(err.size)


def test_noisy_ranges_beyond_rmax_are_no_return() -> None:
    laser = LaserModel(r_max=2.0, range_sigma=0.01, n_beams=4)  # axis beams: true range exactly r_max
    rng = np.random.default_rng(3)
    ranges = np.concatenate([laser.scan(SQUARE, (0, 0, 0), rng).ranges for _ in range(300)])
    ok = np.isfinite(ranges)
    assert 0.3 < ok.mean() < 0.7
    assert (ranges[ok] <= 2.0).all()


def test_deterministic_given_rng() -> None:
    world = bundled_world("house")
    laser = LaserModel()
    pose = world.auto_start_pose(0)
    a = laser.scan(world, pose, np.random.default_rng(5))
    b = laser.scan(world, pose, np.random.default_rng(5))
    c = laser.scan(world, pose, np.random.default_rng(6))
    np.testing.assert_array_equal(a.ranges, b.ranges)
    assert not np.array_equal(a.ranges, c.ranges)
    assert a.source == "simulator:house"


def _reference_first_hit(walls: shapely.Geometry, o: np.ndarray, angle: float, r_max: float) -> float:
    """Slow reference: intersect one ray with all walls, nearest intersection distance."""
    ray = LineString([o, o + r_max * np.array([np.cos(angle), np.sin(angle)])])
    inter = ray.intersection(walls)
    if inter.is_empty:
        return np.inf
    return float(shapely.distance(Point(o), inter))


@pytest.mark.parametrize("name", BUNDLED)
def test_matches_slow_shapely_reference(name: str) -> None:
    world = bundled_world(name)
    walls = shapely.MultiLineString(list(world.walls))
    laser = LaserModel(range_sigma=0.0, n_beams=180)
    for pose in [world.auto_start_pose(k, min_clearance=0.3) for k in range(3)]:
        angles = pose[2] + laser.beam_angles()
        hits = cast_rays(world, pose[:2], angles, laser.r_max)
        ref = np.array([_reference_first_hit(walls, pose[:2], a, laser.r_max) for a in angles])
        np.testing.assert_array_equal(np.isfinite(hits.distance), np.isfinite(ref))
        fin = np.isfinite(ref)
        np.testing.assert_allclose(hits.distance[fin], ref[fin], atol=1e-9)
        r = laser.true_ranges(world, pose)
        seen = np.isfinite(r)
        assert (hits.cos_incidence[seen] >= np.cos(laser.tau) - 1e-12).all()
        assert (~seen[fin] == (hits.cos_incidence[fin] < np.cos(laser.tau) - 1e-12)).all()


@settings(max_examples=30, deadline=None)
@given(name=st.sampled_from(BUNDLED), seed=st.integers(0, 2**32 - 1))
def test_returned_points_lie_on_visible_walls(name: str, seed: int) -> None:
    world = bundled_world(name)
    rng = np.random.default_rng(seed)
    xy = world.sample_free_points(rng, 1, min_clearance=0.05)[0]
    pose = np.array([xy[0], xy[1], rng.uniform(-np.pi, np.pi)])
    laser = LaserModel(range_sigma=0.01)
    s = laser.scan(world, pose, rng)
    ok = s.valid
    a = s.angles[ok] + pose[2]
    u = np.column_stack((np.cos(a), np.sin(a)))
    pts = pose[:2] + s.ranges[ok, None] * u
    walls = shapely.MultiLineString(list(world.walls))
    # on a wall, within the noise bound
    assert (shapely.distance(shapely.points(pts), walls) <= laser.noise_bound() + 1e-9).all()
    assert (s.ranges[ok] <= laser.r_max).all()
    # the open segment from the sensor to the surface crosses no wall (line of sight, Definition 2.1)
    near = pose[:2] + np.maximum(s.ranges[ok, None] - laser.noise_bound() - 1e-6, 0.0) * u
    sight = shapely.linestrings(np.stack((np.broadcast_to(pose[:2], near.shape), near), axis=1))
    assert not shapely.intersects(sight, walls).any()


def test_quarter_scans_cover_the_circle() -> None:
    world = bundled_world("loop_lab")
    laser = LaserModel(n_beams=360)
    pose = np.array([12.5, 3.925, 0.3])
    quarters = laser.scan_quarters(world, pose, rng=1, timestamp=10.0)
    assert len(quarters) == 4
    world_angles = []
    for k, (scan, p) in enumerate(quarters):
        assert scan.n == 360 and scan.fov == pytest.approx(np.pi * 360 / 359)
        assert scan.angles[0] == pytest.approx(-np.pi / 2) and scan.angles[-1] == pytest.approx(np.pi / 2)
        np.testing.assert_allclose(p[:2], pose[:2])
        assert np.cos(p[2] - pose[2] - k * np.pi / 2) == pytest.approx(1.0)
        assert scan.timestamp == pytest.approx(10.0 + 0.032 * k)
        world_angles.append(scan.angles + p[2])
    a = np.sort(np.mod(np.concatenate(world_angles), 2 * np.pi))
    gaps = np.diff(np.concatenate((a, [a[0] + 2 * np.pi])))
    assert gaps.max() <= np.pi / 359 + 1e-9
    # with jitter: the sensor moves a little and stays in free space
    jit = laser.scan_quarters(world, pose, rng=2, position_jitter=0.01, heading_jitter=np.deg2rad(1))
    moved = [np.hypot(*(p[:2] - pose[:2])) for _, p in jit]
    assert moved[0] == 0.0 and 0 < max(moved) < 0.1
    assert world.contains(np.array([p[:2] for _, p in jit])).all()
