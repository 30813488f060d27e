"""Review of the planner's geometry (Sections 4 and 6): invariants found broken, each pinned by a test."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import nbv
from nbv.paths import shrink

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
