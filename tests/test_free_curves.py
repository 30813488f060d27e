"""Each free-curve case of the appendix (proof of Theorem 3.1) against hand-computed geometry."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from drivers.scan import Scan
from hybridmap.polylines import extract_polylines
from hybridmap.safe_region import local_safe_region
from nbv.sensor import SensorModel

EPS = 0.01
N = 720
INC = 2 * np.pi / N


def _scan(hits: dict[int, float], r_max: float = 5.0, n: int = N, angle_min: float = 0.0) -> Scan:
    r = np.full(n, np.inf)
    for i, v in hits.items():
        r[i] = v
    return Scan(r, angle_min, 2 * np.pi / n if angle_min == 0.0 else INC, r_max)


def _region(scan: Scan, tau_deg: float, noise: float = 0.0):
    sensor = SensorModel.from_degrees(scan.range_max, tau_deg)
    pls = extract_polylines(scan, EPS, noise, sensor.tau)
    return local_safe_region(scan, pls, sensor, EPS, noise), sensor


def _continuation(rho: float, dist: float, lam: float, margin: float = EPS, gap: float = INC) -> float:
    """The worst-case continuation of an isolated end point (see ``_end_continuation``): within the first
    beam gap the steepest visible approach (a shrinking spiral), then the {v} spiral growing from there."""
    base = rho - margin
    if dist <= gap:
        return base * np.exp(-lam * dist)
    return base * np.exp(lam * (dist - 2 * gap))


def _radius_at(region, theta: float) -> float:
    """Largest distance from the sensor reached by the region along the ray at theta."""
    ray = shapely.LineString([(0, 0), (20 * np.cos(theta), 20 * np.sin(theta))])
    inter = region.polygon.intersection(ray)
    return float(shapely.Point(0, 0).hausdorff_distance(inter)) if not inter.is_empty else 0.0


def test_case_ee_no_return_is_the_range_disc():
    """{e,e} (and the empty list Pi on a full circle): the free curve is the circle of radius r_max."""
    region, _ = _region(_scan({}), 60)
    r = np.hypot(*region.ring.T)
    assert np.allclose(r, 5.0)
    assert not region.solid.any()
    assert region.polygon.area == pytest.approx(np.pi * 25, rel=2e-3)
    assert region.polygon.area < np.pi * 25  # chords lie inside the arc


def test_case_vv_c_two_spirals_meet_in_the_middle():
    """{v,v} situation (c): rho1 exp(-l b) < rho2 < rho1 exp(l b): s1+ and s2- meet at p."""
    tau = 60.0
    lam = np.tan(np.deg2rad(tau))
    i1, i2, rho = 0, 40, 1.0  # beta = 20 degrees
    region, _ = _region(_scan({i1: rho, i2: rho}, r_max=10.0), tau)
    beta = (i2 - i1) * INC
    assert _radius_at(region, beta / 2) == pytest.approx(_continuation(rho, beta / 2, lam), rel=1e-3)
    # a quarter of the way, the lower envelope is s1+
    assert _radius_at(region, beta / 4) == pytest.approx(_continuation(rho, beta / 4, lam), rel=1e-3)


def test_case_vv_a_radial_segment_then_spiral():
    """{v,v} situation (a): rho2 exp(l b) < rho1: the curve drops along l1 to p, then follows s2- to p2."""
    tau = 45.0
    lam = 1.0
    i2 = 20  # beta = 10 degrees
    beta = i2 * INC
    rho1, rho2 = 3.0, 1.0
    assert rho2 * np.exp(lam * beta) < rho1
    region, _ = _region(_scan({0: rho1, i2: rho2}, r_max=10.0), tau)
    for frac in (0.0 + 1e-6, 0.5, 0.9):
        th = frac * beta
        assert _radius_at(region, th) == pytest.approx(_continuation(rho2, beta - th, lam), rel=1e-3)


def test_case_ve_spiral_then_range_arc():
    """{v,e}: s1+ from p1 until it leaves the range, then the arc of radius r_max."""
    tau = 70.0
    lam = np.tan(np.deg2rad(tau))
    r_max = 4.0
    region, _ = _region(_scan({0: 1.0, 1: 1.0, 2: 1.0, 300: 1.0, 301: 1.0}, r_max=r_max), tau)
    # far from both ends the region reaches r_max exactly
    assert _radius_at(region, np.deg2rad(75)) == pytest.approx(r_max, rel=1e-3)
    # just after the first cluster (too short to extend), the boundary is the spiral s1+
    th = 2 * INC + np.deg2rad(5)
    r = _radius_at(region, th)
    assert r < r_max
    assert r == pytest.approx(_continuation(1.0, th - 2 * INC, lam), rel=0.01)


def test_case_vo_spiral_then_segment_along_l2():
    """{v,o}: s1+ from the near end p1 cuts l2 below the far p2: spiral, then a segment along l2."""
    tau = 45.0
    lam = 1.0
    near = {i: 1.0 for i in range(0, 5)}
    far = {i: 3.0 for i in range(25, 40)}
    region, _ = _region(_scan(near | far, r_max=10.0), tau)
    a2 = 25 * INC
    # along l2 the region reaches from the spiral's height up to the far polyline (radial segment)
    ring_r = np.hypot(*region.ring.T)
    ring_t = np.arctan2(region.ring[:, 1], region.ring[:, 0])
    on_l2 = np.isclose(ring_t, a2, atol=1e-9)
    assert on_l2.sum() >= 2
    assert ring_r[on_l2].max() == pytest.approx(3.0, abs=EPS)
    assert ring_r[on_l2].min() < 2.0
    # between the clusters the boundary is s1+ from the near end
    b1 = 4 * INC
    th = b1 + INC + 0.5 * (a2 - b1 - 2 * INC)
    assert _radius_at(region, th) == pytest.approx(_continuation(1.0, th - b1, lam), rel=0.01)


def test_occlusion_gap_is_capped_by_the_occluder_extension():
    """A near wall ending between two beams: the region in that gap stays below the near wall's line."""
    near = {i: 1.0 / np.cos((i - 10) * INC) for i in range(0, 21)}  # the line x = 1 seen around theta = 0
    near = {i - 10: r for i, r in near.items()}
    far = {i: 4.0 for i in range(11, 60)}
    hits = {i % N: r for i, r in (near | far).items()}
    region, _ = _region(_scan(hits, r_max=10.0), 80)
    # in the gap between beam 10 (last near hit) and beam 11 (first far hit) the region stays at x <= 1
    lo, hi = 10.001 * INC, 10.999 * INC  # strictly inside the gap (its rays bound the region)
    wedge = shapely.Polygon([(0, 0), (9 * np.cos(lo), 9 * np.sin(lo)), (9 * np.cos(hi), 9 * np.sin(hi))])
    gap = region.polygon.intersection(wedge)
    assert gap.area > 0
    assert gap.bounds[2] <= 1.0 + 1e-9


def test_limited_field_of_view_closes_at_the_sensor():
    """A 180-degree scan: the region is closed by radial free edges through the sensor."""
    n = 360
    r = np.full(n, 2.0)
    scan = Scan(r, -np.pi / 2, np.pi / n, 5.0)
    sensor = SensorModel.from_degrees(5.0, 80, 180)
    region = local_safe_region(scan, extract_polylines(scan, EPS, 0.0, sensor.tau), sensor, EPS)
    assert np.allclose(region.ring[0], 0.0)
    assert not region.solid[0] and not region.solid[-1]
    assert region.polygon.bounds[0] >= -1e-9  # nothing behind the sensor
    assert region.polygon.area == pytest.approx(np.pi * 4 / 2, rel=0.01)


def test_limited_fov_without_returns_is_empty():
    scan = Scan(np.full(180, np.inf), -np.pi / 2, np.pi / 180, 5.0)
    region, _ = _region(scan, 80)
    assert region.is_empty


def test_circular_room_is_one_closed_solid_polyline():
    """From the centre of a round room every beam sees the wall: one cluster, no free edge of note."""
    region, _ = _region(_scan({i: 3.0 for i in range(N)}, r_max=5.0), 60)
    free = region.free_edges()
    free_len = np.hypot(*(free[:, 1] - free[:, 0]).T).sum()
    assert free_len < 0.05
    assert region.polygon.area == pytest.approx(np.pi * 9, rel=1e-3)


def test_a_full_circle_with_a_float32_increment_is_one_closed_region():
    """A ROS LaserScan stores its increment as float32: 360 beams of float32(2 pi / 360) fall 4.9e-8 rad
    short of a full turn. Read as a 359.99-degree scan, the region was closed through the sensor (a
    radial free edge in a room seen all round); one beam fewer is a limited field of view."""
    inc = float(np.float32(2 * np.pi / 360))
    assert 360 * inc < 2 * np.pi
    scan = Scan(np.full(360, 3.0), 0.0, inc, 5.0)
    assert scan.is_full_circle
    region, _ = _region(scan, 60)
    assert np.hypot(*region.ring.T).min() > 2.9  # no vertex at the sensor
    assert region.polygon.area == pytest.approx(np.pi * 9, rel=1e-3)
    assert not Scan(np.full(359, 3.0), 0.0, inc, 5.0).is_full_circle
