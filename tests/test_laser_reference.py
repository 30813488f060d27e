"""The simulated laser against Definition 2.1 and the corner rule of Section 3.2: an
independent, per-ray reference on random worlds with obstacles, and the exact boundaries (incidence and
range just under and over their limits, beams through vertices and along walls, glass, noise bound)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from drivers.laser import LaserModel, truncated_normal
from drivers.world import World


def _random_world(rng: np.random.Generator) -> World:
    """A 10 x 8 m room with up to five random star-shaped obstacles (chair legs to pillars)."""
    free = box(0, 0, 10, 8)
    for _ in range(int(rng.integers(0, 6))):
        c = rng.uniform(1, 9, 2)
        k = int(rng.integers(3, 7))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        r = rng.uniform(0.03, 1.0, k)
        free = free.difference(Polygon(c + np.column_stack((r * np.cos(ang), r * np.sin(ang)))).buffer(0))
    return World.from_geometry("random", free)


def _normal_into_free(world: World, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The unit normal of segment ab pointing into the free space, found by probing the polygon (not
    from the walls' direction convention)."""
    d = (b - a) / np.hypot(*(b - a))
    n = np.array([-d[1], d[0]])
    mid = 0.5 * (a + b)
    return n if bool(world.contains(mid + 1e-7 * n)) else -n


def _reference_range(world: World, o: np.ndarray, angle: float, laser: LaserModel) -> float:
    """Definition 2.1 for one beam, slowly: the nearest crossing over ALL wall segments (no back-face
    culling), range <= r_max, incidence from the probed normal (the normalised sum of the two probed
    normals within ``corner_tol`` of a vertex, Section 3.2) at most tau."""
    u = np.array([np.cos(angle), np.sin(angle)])
    ray = shapely.LineString([o, o + 2 * laser.r_max * u])
    best, hit_segs = np.inf, []
    for a, b in world.walls:
        inter = ray.intersection(shapely.LineString([a, b]))
        if inter.is_empty:
            continue
        t = float(shapely.distance(shapely.Point(o), inter))
        if t < best - 1e-9:
            best, hit_segs = t, [(a, b)]
        elif abs(t - best) <= 1e-9:
            hit_segs.append((a, b))
    if best > laser.r_max:
        return np.inf
    p = o + best * u
    normals = []
    for a, b in hit_segs:
        n = _normal_into_free(world, a, b)
        at_vertex = min(np.hypot(*(p - a)), np.hypot(*(p - b))) <= laser.corner_tol
        if at_vertex:  # the corner: average with the normal of the other segment at that vertex
            v = a if np.hypot(*(p - a)) <= laser.corner_tol else b
            for a2, b2 in world.walls:
                if (np.allclose(a2, v) or np.allclose(b2, v)) and not (
                    np.allclose(a2, a) and np.allclose(b2, b)
                ):
                    n = n + _normal_into_free(world, a2, b2)
            n = n / np.hypot(*n)
        normals.append(n)
    cos_inc = max(float(n @ -u) for n in normals)
    return best if cos_inc >= np.cos(laser.tau) - 1e-12 else np.inf


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    tau_deg=st.floats(20.0, 89.0),
    r_max=st.floats(0.5, 12.0),
)
def test_vectorised_laser_matches_per_ray_reference(seed: int, tau_deg: float, r_max: float) -> None:
    rng = np.random.default_rng(seed)
    world = _random_world(rng)
    xy = world.sample_free_points(rng, 1, min_clearance=0.01, largest_only=False)[0]
    pose = np.array([xy[0], xy[1], rng.uniform(-np.pi, np.pi)])
    laser = LaserModel(r_max=r_max, tau=np.deg2rad(tau_deg), range_sigma=0.0, n_beams=90)
    got = laser.true_ranges(world, pose)
    ref = np.array([_reference_range(world, pose[:2], pose[2] + a, laser) for a in laser.beam_angles()])
    np.testing.assert_array_equal(np.isfinite(got), np.isfinite(ref))
    np.testing.assert_allclose(got[np.isfinite(got)], ref[np.isfinite(ref)], atol=1e-9, rtol=0)


# -- exact boundaries ------------------------------------------------------------------------------------

BAR = World.from_geometry("bar", box(-60, -60, 60, 60).difference(box(-50, 1.0, 50, 1.05)))


@pytest.mark.parametrize("tau_deg", [10.0, 45.0, 60.0, 85.0])
def test_incidence_just_under_and_over_tau(tau_deg: float) -> None:
    """The bar's face y = 1 seen from the origin: the beam at phi has incidence 90 deg - phi. A beam 1e-9
    rad inside the limit returns, one 1e-9 rad outside does not (and is still stopped by the face)."""
    tau = np.deg2rad(tau_deg)
    laser = LaserModel(r_max=500.0, tau=tau, range_sigma=0.0, n_beams=1, fov=1e-3)
    phi = np.pi / 2 - tau
    inside = laser.true_ranges(BAR, (0.0, 0.0, phi + 1e-9))
    outside = laser.true_ranges(BAR, (0.0, 0.0, phi - 1e-9))
    assert inside[0] == pytest.approx(1.0 / np.sin(phi + 1e-9), rel=1e-12)
    assert np.isinf(outside[0])


def test_range_just_under_and_over_rmax() -> None:
    """Range constraint d <= r_max: a wall head-on 1e-9 m inside r_max returns, 1e-9 m beyond does not."""
    world = World.from_geometry("sq", box(-3, -3, 3, 3))
    near = LaserModel(r_max=3.0 + 1e-9, range_sigma=0.0, n_beams=1, fov=1e-3)
    far = LaserModel(r_max=3.0 - 1e-9, range_sigma=0.0, n_beams=1, fov=1e-3)
    assert near.true_ranges(world, (0.0, 0.0, 0.0))[0] == pytest.approx(3.0, abs=1e-12)
    assert np.isinf(far.true_ranges(world, (0.0, 0.0, 0.0))[0])


def test_beams_through_vertices_and_along_walls() -> None:
    """An L-shaped room and a square post, sensor at the origin, beams straight at vertices:
    - the post's near corner (2, 2) is seen head-on by its averaged normal (Section 3.2);
    - its silhouette corner (3, 2): the averaged normal faces away, no return, and the beam is stopped
      there (the open segment to anything behind passes through a boundary point);
    - along the wall y = 0 (x in [1, 4]) from the reflex corner (1, 0) of the L: the beam meets the
      reflex corner, averaged normal at 45 deg: seen iff tau >= 45 deg; the far end (4, 0) never."""
    free = box(-1, -2, 1, 3).union(box(1, 0, 4, 3)).difference(box(2, 2, 3, 2.5))
    world = World.from_geometry("L", free)
    o = np.array([0.0, 0.0])
    for tau_deg, seen_reflex in ((44.0, False), (46.0, True)):
        laser = LaserModel(r_max=10.0, tau=np.deg2rad(tau_deg), range_sigma=0.0, n_beams=1, fov=1e-3)
        r = laser.true_ranges(world, (*o, np.pi / 4))
        assert r[0] == pytest.approx(np.sqrt(8.0), abs=1e-12)
        assert np.isinf(laser.true_ranges(world, (*o, np.arctan2(2.0, 3.0)))[0])
        along = laser.true_ranges(world, (*o, 0.0))[0]
        assert (along == pytest.approx(1.0, abs=1e-12)) if seen_reflex else np.isinf(along)
    # the reference agrees beam by beam, vertices included
    laser = LaserModel(r_max=10.0, tau=np.deg2rad(50.0), range_sigma=0.0, n_beams=360)
    got = laser.true_ranges(world, (*o, 0.0))
    ref = np.array([_reference_range(world, o, a, laser) for a in laser.beam_angles()])
    np.testing.assert_array_equal(np.isfinite(got), np.isfinite(ref))
    np.testing.assert_allclose(got[np.isfinite(got)], ref[np.isfinite(ref)], atol=1e-9, rtol=0)


def test_small_obstacle_occludes_and_is_seen() -> None:
    """A 2 cm chair leg 2 m ahead: the beam at it returns its front face, nothing behind it returns."""
    world = World.from_geometry("leg", box(-5, -5, 5, 5).difference(box(1.99, -0.01, 2.01, 0.01)))
    laser = LaserModel(r_max=10.0, range_sigma=0.0, n_beams=3, fov=np.deg2rad(1.0))
    r = laser.true_ranges(world, (0.0, 0.0, 0.0))
    assert r[1] == pytest.approx(1.99, abs=1e-12)
    assert r[0] == pytest.approx(5.0 / np.cos(np.deg2rad(0.5)), abs=1e-9)  # beams beside it pass
    assert r[2] == pytest.approx(r[0], abs=1e-12)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), sigma=st.floats(1e-4, 0.2))
def test_noise_bound_holds_for_every_sample(seed: int, sigma: float) -> None:
    """Every returned range is within noise_bound() = 3 sigma of the true one (the safe region's
    assumption), at most r_max, and a no-return beam stays no return."""
    rng = np.random.default_rng(seed)
    world = _random_world(rng)
    xy = world.sample_free_points(rng, 1, min_clearance=0.01)[0]
    pose = np.array([xy[0], xy[1], rng.uniform(-np.pi, np.pi)])
    laser = LaserModel(r_max=4.0, range_sigma=sigma, n_beams=360)
    true = laser.true_ranges(world, pose)
    for _ in range(5):
        r = laser.scan(world, pose, rng).ranges
        assert np.isinf(r[np.isinf(true)]).all()
        ok = np.isfinite(r)
        assert (r[ok] <= laser.r_max).all()
        assert (np.abs(r[ok] - true[ok]) <= laser.noise_bound() * (1 + 1e-12) + 1e-15).all()
    z = truncated_normal(rng, 200_000)
    assert np.abs(z).max() <= 3.0 * (1 + 1e-15)


def test_rep103_beam_order_and_fov_centring() -> None:
    """REP 103: x forward, counter-clockwise positive, beams in increasing angle. A post on the robot's
    LEFT (+y when heading 0; -x when heading +90 deg) is seen by the beams at +90 deg, and a 90-deg fov is
    centred on the heading."""
    world = World.from_geometry("post", box(-5, -5, 5, 5).difference(box(-0.1, 1.9, 0.1, 2.1)))
    laser = LaserModel(r_max=10.0, range_sigma=0.0, n_beams=4)  # beams at -180, -90, 0, 90 deg
    np.testing.assert_allclose(laser.beam_angles(), np.deg2rad([-180.0, -90.0, 0.0, 90.0]))
    np.testing.assert_allclose(laser.true_ranges(world, (0.0, 0.0, 0.0)), [5.0, 5.0, 5.0, 1.9], atol=1e-12)
    turned = World.from_geometry("post", box(-5, -5, 5, 5).difference(box(-2.1, -0.1, -1.9, 0.1)))
    np.testing.assert_allclose(
        laser.true_ranges(turned, (0.0, 0.0, np.pi / 2)), [5.0, 5.0, 5.0, 1.9], atol=1e-12
    )
    narrow = LaserModel(r_max=10.0, range_sigma=0.0, fov=np.pi / 2, n_beams=3)  # -45, 0, 45 deg
    r = narrow.true_ranges(world, (0.0, 0.0, np.pi / 4))  # heading 45 deg: beams at 0, 45, 90 deg
    np.testing.assert_allclose(r, [5.0, 5.0 * np.sqrt(2.0), 1.9], atol=1e-12)
