"""Solid edges are lower confidence bounds on the walls (Section 5.2), so the union of many noisy views
(Section 5.4) stays inside the true free space: issue #6 asks for less than 0.5 % of the mapped area."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivers.laser import LaserModel
from drivers.se2 import transform_points
from drivers.world import World
from drivers.world_files import bundled_world
from hybridmap.global_map import GlobalMap, merge_local_models
from hybridmap.polylines import _MIN_COS, extract_polylines
from hybridmap.safe_region import NOISE_SIGMAS, local_safe_region

EPS = 0.03  # the polyline tolerance the mapper uses for this laser (max(eps, noise bound))


def _views(world: World, laser: LaserModel, n: int, seed: int):
    rng = np.random.default_rng(seed)
    pts = world.sample_free_points(rng, n, min_clearance=0.3)
    poses = np.column_stack((pts, rng.uniform(-np.pi, np.pi, len(pts))))
    return [(p, laser.scan(world, p, rng)) for p in poses]


def _union(views, laser: LaserModel, confidence: float | None = None) -> GlobalMap:
    noise = laser.noise_bound()
    sensor = laser.sensor_model()
    kw = {} if confidence is None else {"confidence": confidence}
    items = []
    for pose, scan in views:
        pls = extract_polylines(scan, EPS, noise, sensor.tau)
        items.append((pose, local_safe_region(scan, pls, sensor, EPS, noise, **kw)))
    return merge_local_models(items, resolution=0.01, label_tol=EPS)


@pytest.mark.parametrize("name, n_beams", [("apartment", 360), ("office_small_obstacles", 720)])
def test_union_of_noisy_views_at_true_poses_stays_inside_free_space(name: str, n_beams: int) -> None:
    world = bundled_world(name)
    laser = LaserModel(n_beams=n_beams)  # r_max 5.5 m, tau 85 deg, sigma 1 cm truncated at 3 sigma
    views = _views(world, laser, 20, seed=1)
    g = _union(views, laser)
    outside = g.region.difference(world.free).area / g.region.area
    assert outside < 1.5e-3, f"{100 * outside:.3f} % of the union lies outside the free space"
    # the fitted walls themselves (no inset) lie past the wall half of the time, and the union keeps the
    # outermost of all views: several times more area outside
    g0 = _union(views, laser, confidence=0.0)
    outside0 = g0.region.difference(world.free).area / g0.region.area
    assert outside0 > 2 * outside
    # the price: a few millimetres along the walls
    assert g.region.area > 0.985 * g0.region.area
    assert g.region.intersection(world.free).area > 0.98 * g0.region.intersection(world.free).area


def test_fit_standard_error_matches_the_wall_position_error() -> None:
    """``fit_se`` predicts how far a fitted segment end lies off its wall: z = offset / (sigma * fit_se)
    has unit spread on the long walls of a box room (short pieces at grazing incidence spread more)."""
    w, h = 10.0, 7.0
    world = World.from_geometry("box", shapely.box(0, 0, w, h))
    laser = LaserModel(r_max=4.0, n_beams=360, range_sigma=0.01)
    walls = [(np.array([0.0, -1.0]), 0.0), (np.array([0.0, 1.0]), h), (np.array([-1.0, 0.0]), 0.0)]
    walls.append((np.array([1.0, 0.0]), w))  # outward normal n and offset c: n.x = c on the wall
    z = []
    for pose, scan in _views(world, laser, 80, seed=0):
        for pl in extract_polylines(scan, EPS, laser.noise_bound(), laser.tau):
            if len(pl.vertices) < 2:
                continue
            v = transform_points(pose, pl.vertices)
            for m in np.flatnonzero(pl.supported):
                a, b = v[m], v[m + 1]
                if np.hypot(*(b - a)) < 1.0:
                    continue
                n, c = min(walls, key=lambda nc: abs(nc[0] @ (0.5 * (a + b)) - nc[1]))
                z.extend((np.array([n @ a, n @ b]) - c) / (laser.range_sigma * pl.fit_se[m]))
    z = np.array(z)
    assert len(z) > 200
    assert abs(z.mean()) < 0.2
    assert 0.8 < z.std() < 1.3, z.std()
    assert np.mean(z > 2) < 0.05  # the default inset (2 standard errors) leaves a few per cent past the wall


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10**6),
    sigma=st.sampled_from([0.005, 0.01, 0.02]),
    confidence=st.floats(0.5, 3.0),
)
def test_inset_moves_vertices_along_their_rays_to_the_confidence_bound(seed, sigma, confidence) -> None:
    world = bundled_world("apartment")
    laser = LaserModel(range_sigma=sigma)
    ((_, scan),) = _views(world, laser, 1, seed)
    margin = confidence * laser.noise_bound() / NOISE_SIGMAS
    for pl in extract_polylines(scan, max(EPS, 2 * laser.noise_bound()), laser.noise_bound(), laser.tau):
        q = pl.inset(margin)
        assert q.vertices.shape == pl.vertices.shape
        assert np.array_equal(q.supported, pl.supported)
        if len(pl.vertices) < 2:
            continue
        r0, r1 = np.hypot(*pl.vertices.T), np.hypot(*q.vertices.T)
        assert (r1 <= r0 + 1e-12).all() and (r1 > 0).all()  # towards the sensor, never past it
        cross = pl.vertices[:, 0] * q.vertices[:, 1] - pl.vertices[:, 1] * q.vertices[:, 0]
        assert np.allclose(cross, 0.0, atol=1e-9)  # on the same beam
        # both ends of every segment lie at least margin * fit_se inside the fitted line (sensor side)
        for m in range(len(pl.supported)):
            a, b = pl.vertices[m], pl.vertices[m + 1]
            d = b - a
            nrm = np.array([d[1], -d[0]]) / np.hypot(*d)
            nrm = nrm if nrm @ a >= 0 else -nrm  # pointing away from the sensor
            depth = nrm @ a - q.vertices[m : m + 2] @ nrm
            need = margin * pl.fit_se[m]
            reachable = r0[m : m + 2] > need + 1e-6  # a vertex cannot go past the sensor
            # at grazing incidence the move along the ray is capped (polylines._MIN_COS): not tested there
            ends = pl.vertices[m : m + 2]
            cos = np.abs(ends @ nrm) / np.hypot(*ends.T)
            reachable &= cos >= _MIN_COS
            assert (depth[reachable] >= need[reachable] - 1e-9).all()
