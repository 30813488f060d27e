"""Geometric invariants of polylines (5.1) and local safe regions (Theorem 3.1) on real and random worlds.

- every scan point lies within ``eps`` of its polyline;
- the local safe region lies inside the true free space up to ``eps`` plus the noise bound, and so never
  contains an obstacle;
- the region is a valid polygon containing the sensor, star-shaped from it;
- past a polyline's end the free curve starts eps plus the noise bound nearer than the end, and the
  region keeps out of the disc on every unsupported segment (Thales, Section 3.2's corners);
- it is empty only for a partial view with no return.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import shapely.affinity
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivers.laser import LaserModel
from drivers.scan import Scan
from drivers.world import World
from drivers.world_files import bundled_world
from hybridmap.polylines import extract_polylines, point_polyline_distance
from hybridmap.safe_region import local_safe_region
from nbv.sensor import SensorModel

REAL = ["apartment", "house", "large_house", "freiburg52"]
MAX_GAP = 0.5  # [mapping] max_point_gap
# a sensor this far from the nearest wall (capped) has at least this share of it inside its own region:
# the end segment of a wall seen end-on, extended across the next beam gap, may come within 0.24x
# (hypothesis found it: apartment, 0.52 m from a door jamb); a pinched region had 0
ROOM_SHARE, ROOM_CAP_M = 0.1, 0.6
_worlds: dict[str, World] = {}


def real_world(name: str) -> World:
    if name not in _worlds:
        _worlds[name] = bundled_world(name)
    return _worlds[name]


@st.composite
def random_world(draw) -> World:
    """A union of overlapping rectangular rooms minus a few convex obstacles (at least 0.3 m across)."""
    world_seed = draw(st.integers(0, 2**32 - 1))
    return make_random_world(world_seed)


def make_random_world(world_seed: int) -> World:
    rng = np.random.default_rng(world_seed)
    rooms = []
    x, y = 0.0, 0.0
    for _ in range(int(rng.integers(1, 5))):
        w, h = rng.uniform(2.0, 8.0, 2)
        rooms.append(shapely.box(x, y, x + w, y + h))
        if rng.random() < 0.5:
            x += w * rng.uniform(0.5, 0.9)
            y += rng.uniform(-1.0, 1.0)
        else:
            y += h * rng.uniform(0.5, 0.9)
            x += rng.uniform(-1.0, 1.0)
    free = shapely.union_all(rooms)
    minx, miny, maxx, maxy = free.bounds
    for _ in range(int(rng.integers(0, 5))):
        # convex obstacles whose corners have inner angles >= 90 degrees: Section 3.2 assumes that at
        # least one edge at every corner is detected, which holds for such corners when tau >= 45 deg
        c = rng.uniform((minx, miny), (maxx, maxy))
        if rng.random() < 0.5:
            w, h = rng.uniform(0.3, 1.2, 2)
            obst = shapely.affinity.rotate(shapely.box(-w / 2, -h / 2, w / 2, h / 2), rng.uniform(0, 180))
        else:
            k = int(rng.integers(4, 9))
            ang = rng.uniform(0, 2 * np.pi) + 2 * np.pi * np.arange(k) / k
            obst = shapely.Polygon(rng.uniform(0.15, 0.6) * np.column_stack((np.cos(ang), np.sin(ang))))
        free = free.difference(shapely.affinity.translate(obst, *c))
    if isinstance(free, shapely.MultiPolygon):
        free = max(free.geoms, key=lambda g: g.area)
    free = shapely.set_precision(free, 1e-6)
    return World.from_geometry(f"random-{world_seed}", free, source="hypothesis")


def _pose_in(world: World, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pts = world.sample_free_points(rng, 1, min_clearance=0.1)
    return np.array([pts[0, 0], pts[0, 1], rng.uniform(-np.pi, np.pi)])


def resolving_beams(n_beams: int, r_max: float, fov_deg: float, feature: float, tau_deg: float) -> int:
    """At least ``n_beams``, and enough beams to resolve the world under Section 3.2's assumption.

    Definition 2.1 is a continuous sensor; a discrete one can miss a visible face narrower than its beam
    spacing (a 12 cm wall end seen head-on from 7 m falls between two 1-degree beams), and near a 90-degree
    corner seen along its bisector only the few degrees of each face whose incidence is below tau are
    visible (none at all when tau = 45 deg: the corner is then seen as a point, which no scanner samples).
    Section 3.2 assumes such corners are detected. So the beam spacing is at most half the smallest
    feature at r_max and at most half of (tau - 45 deg).
    """
    by_size = np.deg2rad(fov_deg) * r_max / (feature / 2)
    by_corner = fov_deg / ((tau_deg - 45.0) / 2)
    return max(n_beams, int(np.ceil(max(by_size, by_corner))))


def _check(
    world: World,
    pose,
    tau_deg: float,
    r_max: float,
    n_beams: int,
    sigma: float,
    fov_deg: float = 360,
    eps: float = 0.02,
    spiral: bool = False,
):
    laser = LaserModel(
        r_max=r_max, tau=np.deg2rad(tau_deg), fov=np.deg2rad(fov_deg), n_beams=n_beams, range_sigma=sigma
    )
    scan = laser.scan(world, pose, np.random.default_rng(7))
    noise = laser.noise_bound()
    eps = max(eps, 2 * noise)  # a fit tolerance below the noise would trace the noise, not the walls
    sensor = laser.sensor_model()
    polylines = extract_polylines(scan, eps, noise, sensor.tau, max_gap=MAX_GAP)
    # every scan point lies within eps of its own polyline, and no two neighbouring points of one polyline
    # are farther apart than the gap a doorway could hide in
    for pl in polylines:
        assert point_polyline_distance(pl.points, pl.vertices).max() <= eps + 1e-9
        assert np.hypot(*np.diff(pl.points, axis=0).T).max(initial=0.0) <= MAX_GAP + 1e-9
    covered = np.concatenate([pl.beams for pl in polylines]) if polylines else np.zeros(0, int)
    assert np.array_equal(np.sort(covered), np.flatnonzero(scan.valid))
    region = local_safe_region(scan, polylines, sensor, eps, noise, spiral_bounds_extension=spiral)
    if region.is_empty:
        # only a partial view with no return proves nothing free (every other scan proves some room)
        assert fov_deg < 360 and not scan.valid.any(), "an empty region from a scan that proves room"
        return None
    _check_free_curves_start_inside(region, eps + noise)
    poly = region.transformed(pose).polygon
    assert poly.is_valid, shapely.is_valid_reason(poly)
    assert len(region.solid) == len(region.ring)
    # inside the true free space up to eps plus the noise bound, plus what two beams cannot see: a corner
    # between two neighbouring returns (inner angle >= 90 deg, Section 3.2) stands at most half the beam
    # spacing off the chord joining them; hence never an obstacle inside the region
    spacing = scan.angle_increment * max(float(np.max(scan.ranges[scan.valid], initial=0.0)), 1e-9)
    tol = eps + noise + spacing / 2 + 1e-6
    outside = poly.difference(world.free.buffer(tol, quad_segs=4))
    assert outside.area < 1e-7, f"{outside.area:.2e} m^2 of the safe region lies outside the free space"
    # the sensor is in (or on) its own region and the region is star-shaped from it
    sensor_pt = shapely.Point(pose[:2])
    assert poly.buffer(1e-6).covers(sensor_pt)
    if fov_deg == 360:
        # and, seeing all round, it keeps room around itself: a robot beside a wall is not cut off from
        # its own position (a gap chord along a wall seen at grazing incidence pinched the region to the
        # sensor in 5 % of poses 0.25-0.6 m from a wall, before _thales_bound)
        room = ROOM_SHARE * min(float(world.clearance(pose[None, :2])[0]), ROOM_CAP_M)
        assert poly.contains(sensor_pt.buffer(room, quad_segs=8)), f"less than {room:.3f} m round the sensor"
    return poly


def _check_free_curves_start_inside(region, margin: float) -> None:
    """Past a polyline's end vertex ``p`` (sensor frame) the free curve starts at most ``|p| - margin``
    from the sensor on that ray (the appendix's worst-case continuation, its base pulled in by eps plus
    the noise bound): the wall seen up to ``p`` may lie ``margin`` nearer, and may go on unseen past
    ``p``. So the point at ``|p| - margin / 2`` just past the end is outside the region. (The containment
    check cannot see this: its tolerance holds the whole margin.)"""
    poly = region.polygon
    for pl in region.polylines:
        for p, d in ((pl.vertices[0], -1.0), (pl.vertices[-1], 1.0)):  # first end clockwise, last CCW
            rho = float(np.hypot(*p))
            if rho <= margin:
                continue
            th = np.arctan2(p[1], p[0]) + d * 1e-4
            probe = shapely.Point((rho - margin / 2) * np.cos(th), (rho - margin / 2) * np.sin(th))
            assert not poly.contains(probe), f"the free curve past {p} starts beyond |p| - margin"
        # an unsupported segment of a polyline is a chord across a beam gap hiding an unseen corner of
        # inner angle >= 90 deg (Section 3.2), which lies between the chord's two rays and in the disc on
        # the chord as diameter (Thales): the region keeps out of that part of the disc
        for a, b in pl.segments[~np.asarray(pl.supported, dtype=bool)]:
            h = 0.5 * float(np.hypot(*(b - a)))
            if h < 1e-6:
                continue
            far = 4.0 * max(float(np.hypot(*a)), float(np.hypot(*b)))
            wedge = shapely.Polygon([(0.0, 0.0), far * a / np.hypot(*a), far * b / np.hypot(*b)])
            disc = shapely.Point(*(0.5 * (a + b))).buffer(h * (1 - 1e-3), quad_segs=16)
            corner_room = disc.intersection(wedge)
            inside = poly.intersection(corner_room).area
            assert inside <= 1e-6 * disc.area, f"{inside:.2e} m^2 of the Thales disc on {a}-{b} in the region"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    name=st.sampled_from(REAL),
    seed=st.integers(0, 10**6),
    tau=st.floats(46, 89),  # tau = 45 exactly: see resolving_beams
    r_max=st.floats(2, 30),
    n_beams=st.sampled_from([360, 720]),
    sigma=st.sampled_from([0.0, 0.005, 0.01]),
    spiral=st.booleans(),
)
def test_safe_region_inside_free_space_on_real_plans(name, seed, tau, r_max, n_beams, sigma, spiral):
    world = real_world(name)
    n = resolving_beams(n_beams, r_max, 360, 0.10, tau)  # HouseExpo walls are 0.10-0.12 m thick
    _check(world, _pose_in(world, seed), tau, r_max, n, sigma, spiral=spiral)


@pytest.mark.xfail(
    strict=True, raises=AssertionError, reason="known limitation of the default (see the docstring)"
)
def test_region_keeps_room_round_a_sensor_on_the_line_of_a_grazed_wall():
    """Found by hypothesis (session 26): freiburg52, a sensor in a doorway 4.6 cm below the line of the
    wall beside the door, seen at up to 87 deg incidence (tau 87, r_max 4 m, sigma 0.01). The region is
    safe but its boundary passes 1.5 cm from the sensor, which stands 0.42 m from every wall: the wall's
    extension into the next beam gap, moved in by eps + noise across the line, passes 0.6 mm from the
    sensor (at 85 deg incidence that is 1 m closer along the ray). ``[mapping] spiral_bounds_extension``
    mends it (next test) but is not the default: see ``safe_region._line_or_spiral``."""
    world = real_world("freiburg52")
    n = resolving_beams(360, 4.0, 360, 0.10, 87.0)
    _check(world, _pose_in(world, 3645), 87.0, 4.0, n, 0.01)


def test_the_spiral_bound_on_extensions_keeps_room_round_that_sensor():
    """The same case with the extension also bounded by the spiral from the wall's last return: the
    region keeps its room round the sensor (and stays inside the free space)."""
    world = real_world("freiburg52")
    n = resolving_beams(360, 4.0, 360, 0.10, 87.0)
    poly = _check(world, _pose_in(world, 3645), 87.0, 4.0, n, 0.01, spiral=True)
    assert poly is not None


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    world=random_world(),
    seed=st.integers(0, 10**6),
    tau=st.floats(46, 89),  # tau = 45 exactly: see resolving_beams
    r_max=st.floats(2, 30),
    n_beams=st.sampled_from([360, 720]),
    sigma=st.sampled_from([0.0, 0.01]),
    fov=st.sampled_from([360.0, 180.0, 270.0]),
    spiral=st.booleans(),
)
def test_safe_region_inside_free_space_on_random_worlds(world, seed, tau, r_max, n_beams, sigma, fov, spiral):
    n = resolving_beams(n_beams, r_max, fov, 0.3, tau)  # obstacles are at least 0.3 m across
    _check(world, _pose_in(world, seed), tau, r_max, n, sigma, fov, spiral=spiral)


def test_nan_parameters_are_refused() -> None:
    """NaN tolerances used to pass ``eps <= 0``: 360 one-beam polylines, or an empty safe region."""
    scan = Scan(np.full(360, 2.0), 0.0, np.deg2rad(1.0), 5.0)
    tau = np.deg2rad(85.0)
    for args, msg in [
        ((np.nan, 0.03, tau), "eps must be > 0, got nan"),
        ((0.02, np.nan, tau), "noise_bound must be >= 0, got nan"),
        ((0.02, 0.03, np.nan), r"tau must be in \[0, pi/2\), got nan"),
    ]:
        with pytest.raises(ValueError, match=msg):
            extract_polylines(scan, *args)
    polys = extract_polylines(scan, 0.02, 0.03, tau)
    sensor = SensorModel(r_max=5.0, tau=tau)
    with pytest.raises(ValueError, match="eps must be > 0, got nan"):
        local_safe_region(scan, polys, sensor, np.nan, 0.03)
    with pytest.raises(ValueError, match="noise_bound must be >= 0, got -1"):
        local_safe_region(scan, polys, sensor, 0.02, -1.0)
