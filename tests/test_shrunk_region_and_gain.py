"""The planner's geometry (Sections 4 and 6): the invariants found broken, each pinned by a test,
and those found right against references of their own, kept."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_nbv_properties import maps, naive_path_lengths, random_points

import nbv
from nbv.paths import shrink
from nbv.raycast import cast_rays, ray_directions

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _reflex_corner(turn: float) -> shapely.Polygon:
    """A room whose wall along the x axis turns right by ``turn`` (rad) at the origin: a reflex corner of
    the region, round which the shrunk region's boundary is an arc of radius R."""
    d = 10.0 * np.array([np.cos(turn), -np.sin(turn)])
    return shapely.Polygon([(-10, 0), (0, 0), tuple(d), (10, 10), (-10, 10)])


def _clearance(region: shapely.Geometry, shrunk: shapely.Geometry, near: float = 2.0) -> float:
    """The least distance (m) from the shrunk region's boundary within ``near`` of the origin, densified
    to 0.1 mm, to the region's boundary."""
    arc = shrunk.boundary.intersection(shapely.Point(0, 0).buffer(near))
    pts = shapely.get_coordinates(shapely.segmentize(arc, 1e-4))
    return float(shapely.distance(region.boundary, shapely.points(pts)).min())


@SETTINGS
@given(turn=st.floats(0.01, 2.0), radius=st.floats(0.05, 0.8))
def test_the_shrunk_region_keeps_the_robot_radius_off_a_reflex_corner(turn, radius):
    """Section 6.2 step 1: every point of the shrunk region is at least R from the region's boundary.
    GEOS rounds an arc's chord count, so a chord may span 1.5 angle quanta; padded for one quantum only,
    a corner turning by 0.147 rad came R * 1.5e-3 inside (0.45 mm at R 0.3 m)."""
    region = _reflex_corner(turn)
    assert _clearance(region, shrink(region, radius)) >= radius * (1 - 1e-9)


def test_the_shrunk_region_keeps_the_robot_radius_at_the_worst_turn():
    region = _reflex_corner(0.147)  # 1.498 angle quanta of pi / 32: one chord for the whole arc
    assert _clearance(region, shrink(region, 0.3)) >= 0.3 * (1 - 1e-9)
    # and the planner's free space is that region
    ring = shapely.get_coordinates(region.exterior)[:-1]
    snap = nbv.MapSnapshot.from_labelled_rings([ring], [[True, True, False, True, True]])
    assert _clearance(region, nbv.free_space(snap, 0.3).shrunk) >= 0.3 * (1 - 1e-9)


# -------------------------------------------------------------- checks found right, kept as invariants
def _visible_outside_area(snap: nbv.MapSnapshot, q: np.ndarray, r_max: float, n: int = 40000) -> float:
    """The area of Section 4.3 from its definition: the region visible from ``q`` within ``r_max`` with
    only the solid curves opaque (a star of ``n`` rays, the cast checked against shapely elsewhere),
    minus the safe region (shapely's polygon difference)."""
    solid = snap.boundary.segments[snap.boundary.is_solid]
    dist = cast_rays(q[None], solid, n, r_max).first()[0][0]
    star = shapely.Polygon(q + ray_directions(n) * dist[:, None]).buffer(0)
    return float(star.difference(snap.region).area)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(maps, st.floats(3.0, 9.0))
def test_gain_is_the_unexplored_area_in_sight_without_bias(m, r_max):
    """A(q) (``gain_form="area"``) converges on the area outside S_g in sight through the free curves:
    cut at solid curves and at r_max, each piece once however many free curves the ray crosses; within
    2 % + 0.05 r_max m^2 at 1440 rays (measured: a fifth of that over 480 candidates)."""
    snap, seed = m
    q = random_points(snap.region, 2, np.random.default_rng(seed))
    A = nbv.visibility_gain(cast_rays(q, snap.boundary.segments, 1440, r_max), snap.boundary.is_solid)
    for i in range(len(q)):
        exact = _visible_outside_area(snap, q[i], r_max)
        assert abs(A[i] - exact) <= 0.02 * exact + 0.05 * r_max, (q[i], A[i], exact)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(maps, st.floats(0.1, 0.5))
def test_paths_from_a_start_on_the_shrunk_boundary_are_shortest_and_inside(m, radius):
    """Section 6.2 from where nearest-frontier goals leave the robot: on the shrunk region's boundary (or
    at one of its reflex vertices). The lengths are the complete visibility graph's and every path stays
    in the shrunk region."""
    snap, seed = m
    rng = np.random.default_rng(seed)
    space = nbv.free_space(snap, radius)
    if not space.parts:
        return
    part = max(range(len(space.parts)), key=lambda i: space.parts[i].area)
    ring = space.parts[part].exterior
    starts = [shapely.get_coordinates(ring.interpolate(rng.uniform(0, ring.length)))[0]]
    nodes = space.nodes[space.node_part == part]
    if len(nodes):
        starts.append(nodes[rng.integers(len(nodes))])
    targets = random_points(space.parts[part], 4, rng)
    for s in starts:
        start = nbv.locate_start(space, s, 0.0)
        assert start is not None and start.part == part and not start.snapped
        tree = nbv.shortest_paths(space, start)
        L, via = tree.connect(targets)
        np.testing.assert_allclose(L, naive_path_lengths(space, s, targets), rtol=1e-9, atol=1e-9)
        for i in np.flatnonzero(np.isfinite(L)):
            assert space.path_inside(tree.path(targets[i], int(via[i])))
