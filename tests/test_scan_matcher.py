"""Scan-to-submap matching (slam.scan_matcher, slam.submap) on real and simulated scans.

* real: FLASER scans of the Intel Research Lab log (``tests/data/intel_sample.clf``, an unchanged excerpt
  of ``intel.clf``; scans 50-169 are in rooms), against themselves moved by known transforms and against
  the hand-checked relations of ``intel.relations`` (Kümmerle et al. 2009) between scans of the excerpt;
* simulated: the bundled ``apartment`` world and a corridor with the simulated laser (``drivers.laser``);
* the correlative search (Olson 2009) against brute force, and its robustness to a bad prior;
* bad input gives ``ok=False`` with a reason, never an exception.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from intel_excerpt import RELATIONS  # (i, j, x, y, yaw): scan j's pose in scan i's frame

from drivers.carmen import CarmenReader
from drivers.laser import LaserModel
from drivers.se2 import between, compose, inverse, transform_points
from drivers.world import World
from drivers.world_files import bundled_world
from slam.scan_matcher import MatchParams, MatchResult, correlative_search, match_scan, scan_points
from slam.submap import LikelihoodGrid, PointSubmap, SubmapParams, voxel_downsample

DATA = Path(__file__).parent / "data" / "intel_sample.clf"
SETTINGS = settings(
    max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
ROOMS = list(range(50, 169, 17))


@lru_cache(maxsize=1)
def _intel() -> tuple[list[np.ndarray], np.ndarray]:
    """Sensor-frame points and odometry of the excerpt's scans (the CARMEN reader: 81.83 m = no return)."""
    recs = list(CarmenReader(DATA))
    return [scan_points(r.scan) for r in recs], np.array([r.odom_pose for r in recs])


def _error(truth: np.ndarray, pose: np.ndarray) -> tuple[float, float]:
    e = between(truth, pose)
    return float(np.hypot(e[0], e[1])), float(np.rad2deg(abs(e[2])))


def _assert_spd(cov: np.ndarray) -> None:
    assert cov.shape == (3, 3) and np.all(np.isfinite(cov))
    assert np.allclose(cov, cov.T)
    assert np.linalg.eigvalsh(cov).min() > 0


def _self_case(k: int, truth: np.ndarray, map_pose=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, PointSubmap]:
    """Scan k as a submap at ``map_pose`` and the same points seen from ``map_pose * truth``."""
    pts, _ = _intel()
    sub = PointSubmap.from_keyframes([np.asarray(map_pose, dtype=float)], [pts[k]])
    return transform_points(inverse(truth), pts[k]), sub


# ------------------------------------------------------------------------------------------------------
# real scans
# ------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("k", ROOMS)
def test_recovers_known_transform_on_real_scans(k: int) -> None:
    """A real room scan against itself moved by (0.2 m, -0.15 m, 6 deg), prior at the origin."""
    truth = np.array([0.2, -0.15, np.deg2rad(6.0)])
    q, sub = _self_case(k, truth, map_pose=(3.0, -1.0, 0.7))
    r = match_scan(q, sub, np.array([3.0, -1.0, 0.7]), params=MatchParams(search="always"))
    assert r.ok, r.reason
    dt, dr = _error(compose([3.0, -1.0, 0.7], truth), r.pose)
    assert dt < 0.01 and dr < 0.1, (dt, dr)
    assert not r.degenerate
    assert r.rmse < 0.01 and r.inlier_fraction > 0.7 and r.n_pairs >= 100
    _assert_spd(r.covariance)


def test_recovers_intel_relations() -> None:
    """Independent real scans ~0.35 m apart, odometry as the prior, against the reference relations."""
    pts, odom = _intel()
    errs, odo = [], []
    for i, j, x, y, yaw in RELATIONS:
        truth = np.array([x, y, yaw])
        prior = between(odom[i], odom[j])
        r = match_scan(pts[j], PointSubmap.from_keyframes([np.zeros(3)], [pts[i]]), prior)
        assert r.ok, (i, j, r.reason)
        _assert_spd(r.covariance)
        errs.append(_error(truth, r.pose))
        odo.append(_error(truth, prior))
    errs, odo = np.array(errs), np.array(odo)
    assert np.median(errs[:, 0]) < 0.015 and np.median(errs[:, 1]) < 0.3
    assert errs[:, 0].max() < 0.05 and errs[:, 1].max() < 1.5
    assert np.median(errs[:, 1]) < np.median(odo[:, 1]) / 3  # much better heading than odometry


small = st.tuples(st.floats(-0.1, 0.1), st.floats(-0.1, 0.1), st.floats(-3.0, 3.0)).map(
    lambda t: np.array([t[0], t[1], np.deg2rad(t[2])])
)


@SETTINGS
@given(k=st.sampled_from(ROOMS), truth=small)
def test_scan_against_itself_moved_recovers_the_transform(k: int, truth: np.ndarray) -> None:
    """Property: a scan matched against its own submap after a small rigid motion, by plain ICP from the
    unmoved pose, recovers the motion."""
    q, sub = _self_case(k, truth)
    r = match_scan(q, sub, np.zeros(3), params=MatchParams(search="never"))
    assert r.ok, r.reason
    dt, dr = _error(truth, r.pose)
    assert dt < 0.005 and dr < 0.05, (dt, dr)


@pytest.mark.parametrize(
    "k, err",
    [(100, (0.3, 0.0, 10.0)), (100, (-0.3, 0.0, -10.0)), (120, (0.0, 0.3, 10.0)), (120, (0.0, -0.3, -10.0))],
)
def test_correlative_front_recovers_what_icp_misses(k: int, err: tuple[float, float, float]) -> None:
    """A 10 deg / 0.3 m prior error: ICP alone converges to a wrong pose, the correlative search first
    (Olson 2009) recovers the transform (these cases are ones where ICP fails; it succeeds on many)."""
    truth = np.array([0.1, 0.05, 0.2])
    q, sub = _self_case(k, truth)
    prior = compose(truth, [err[0], err[1], np.deg2rad(err[2])])
    icp = match_scan(q, sub, prior, params=MatchParams(search="never"))
    assert max(_error(truth, icp.pose)[0] / 0.05, _error(truth, icp.pose)[1] / 1.0) > 1.0
    r = match_scan(q, sub, prior, params=MatchParams(search="always"))
    assert r.ok and r.searched, r.reason
    dt, dr = _error(truth, r.pose)
    assert dt < 0.01 and dr < 0.1, (dt, dr)
    fb = match_scan(q, sub, prior)  # default: ICP, then the search because ICP's fit is poor
    assert fb.ok and _error(truth, fb.pose)[0] < 0.01


def test_wrong_place_is_rejected() -> None:
    """A scan of one room matched against a submap of another: not ok (too few inliers), pose = prior."""
    pts, _ = _intel()
    sub = PointSubmap.from_keyframes([np.zeros(3)], [pts[0]])
    r = match_scan(pts[160], sub, np.zeros(3), params=MatchParams(search="always"))
    assert not r.ok and r.reason
    assert np.array_equal(r.pose, np.zeros(3))


def test_changing_the_map_frame_moves_the_pose_not_the_covariance() -> None:
    """Body-frame (GTSAM) covariance: a rigid change of the map frame leaves it unchanged."""
    truth = np.array([0.05, -0.03, 0.02])
    g = np.array([4.0, -2.0, 1.1])
    q, sub = _self_case(100, truth)
    _, sub_g = _self_case(100, truth, map_pose=g)
    r = match_scan(q, sub, np.zeros(3))
    rg = match_scan(q, sub_g, g)
    assert r.ok and rg.ok
    assert _error(compose(g, r.pose), rg.pose)[0] < 1e-3
    assert np.allclose(r.covariance, rg.covariance, rtol=0.05, atol=1e-9)


def test_covariance_is_a_gtsam_noise_model() -> None:
    gtsam = pytest.importorskip("gtsam")
    q, sub = _self_case(80, np.array([0.05, 0.0, 0.01]))
    r = match_scan(q, sub, np.zeros(3))
    assert r.ok
    gtsam.noiseModel.Gaussian.Covariance(r.covariance)


# ------------------------------------------------------------------------------------------------------
# simulated scans
# ------------------------------------------------------------------------------------------------------

LASER = LaserModel(r_max=8.0, fov=np.pi, n_beams=181, range_sigma=0.01)  # 1 deg spacing, as FLASER


@pytest.mark.parametrize("seed", range(6))
def test_recovers_transform_simulated_apartment(seed: int) -> None:
    """Two simulated scans of the apartment 0.1-0.3 m apart, prior off by up to 0.1 m / 3 deg."""
    world = bundled_world("apartment")
    rng = np.random.default_rng(seed)
    a = world.auto_start_pose(rng, min_clearance=0.8)
    for _ in range(50):
        step = np.array([rng.uniform(0.1, 0.3), rng.uniform(-0.05, 0.05), rng.uniform(-0.1, 0.1)])
        b = compose(a, step)
        if bool(world.contains(b[:2])) and float(world.clearance(b[:2])) > 0.3:
            break
    sub = PointSubmap.from_keyframes([a], [scan_points(LASER.scan(world, a, rng))])
    scan_b = scan_points(LASER.scan(world, b, rng))
    prior = compose(b, [rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), np.deg2rad(rng.uniform(-3, 3))])
    r = match_scan(scan_b, sub, prior)
    assert r.ok, r.reason
    dt, dr = _error(b, r.pose)
    if r.degenerate:  # only the constrained directions are the data's
        assert dr < 0.5
    else:
        assert dt < 0.03 and dr < 0.5, (dt, dr)
    _assert_spd(r.covariance)


CORRIDOR = World.from_geometry("corridor", shapely.box(-30.0, -1.0, 30.0, 1.0))


@pytest.mark.parametrize("seed", range(4))
def test_corridor_is_flagged_degenerate(seed: int) -> None:
    """Two long parallel walls and nothing else in range: degenerate along the walls; the position along
    them is the prior's, with the prior's variance; across and heading are recovered."""
    rng = np.random.default_rng(seed)
    laser = LaserModel(r_max=5.5, fov=np.pi, n_beams=181, range_sigma=0.01)
    a = np.array([0.0, rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)])
    b = compose(a, [0.3, 0.0, rng.uniform(-0.05, 0.05)])
    sub = PointSubmap.from_keyframes([a], [scan_points(laser.scan(CORRIDOR, a, rng))])
    prior = compose(b, [0.15, 0.05, 0.02])
    prior_cov = np.diag([0.2**2, 0.2**2, 0.05**2])
    r = match_scan(scan_points(laser.scan(CORRIDOR, b, rng)), sub, prior, prior_cov=prior_cov)
    assert r.ok, r.reason
    assert r.degenerate
    assert abs(r.pose[1] - b[1]) < 0.01
    assert np.rad2deg(abs(r.pose[2] - b[2])) < 0.3
    assert abs(r.pose[0] - prior[0]) < 0.05  # along the walls: (about) the prior's value
    lam, vec = np.linalg.eigh(r.covariance[:2, :2])
    along = vec[:, -1]
    heading = r.pose[2]
    assert abs(along @ [np.cos(heading), -np.sin(heading)]) > 0.95  # map x seen in the body frame
    assert np.sqrt(lam[-1]) > 0.1 and np.sqrt(lam[0]) < 0.01
    _assert_spd(r.covariance)


def test_room_is_not_degenerate() -> None:
    q, sub = _self_case(120, np.array([0.05, 0.02, 0.01]))
    r = match_scan(q, sub, np.zeros(3))
    assert r.ok and not r.degenerate
    assert np.sqrt(np.diag(r.covariance)).max() < 0.01


# ------------------------------------------------------------------------------------------------------
# correlative search and submap internals
# ------------------------------------------------------------------------------------------------------


def _brute_force(pts: np.ndarray, grid: LikelihoodGrid, prior: np.ndarray, w: int, thetas: np.ndarray):
    best, arg = -1.0, None
    for th in thetas:
        c, s = np.cos(th), np.sin(th)
        x = c * pts[:, 0] - s * pts[:, 1] + prior[0]
        y = s * pts[:, 0] + c * pts[:, 1] + prior[1]
        ix = np.floor((x - grid.origin[0]) / grid.resolution).astype(int)
        iy = np.floor((y - grid.origin[1]) / grid.resolution).astype(int)
        for ox in range(-w, w + 1):
            for oy in range(-w, w + 1):
                gx = np.clip(ix + ox, 0, grid.fine.shape[0] - 1)
                gy = np.clip(iy + oy, 0, grid.fine.shape[1] - 1)
                v = float(grid.fine[gx, gy].astype(float).sum()) / len(pts)
                if v > best + 1e-12:
                    best, arg = v, (ox, oy, th)
    return best, arg


@pytest.mark.parametrize("k", [60, 130])
def test_branch_and_bound_equals_brute_force(k: int) -> None:
    """The coarse-to-fine search finds the best fine-grid score that exhaustive search finds."""
    pts, _ = _intel()
    sub = PointSubmap.from_keyframes([np.zeros(3)], [pts[k]])
    q = transform_points(inverse([0.13, -0.08, 0.05]), pts[k])[::3]
    prior = np.zeros(3)
    step = np.deg2rad(1.0)
    sr = correlative_search(q, sub.grid, prior, 0.25, np.deg2rad(4.0), theta_step=step)
    w = int(np.ceil(0.25 / sub.grid.resolution - 1e-9))
    best, _arg = _brute_force(q, sub.grid, prior, w, step * np.arange(-4, 5))
    assert sr.score == pytest.approx(best, abs=1e-6)
    assert sr.n_fine < sr.n_coarse * sub.grid.factor**2  # pruning happened


def test_coarse_grid_bounds_the_fine_grid() -> None:
    pts, _ = _intel()
    grid = PointSubmap.from_keyframes([np.zeros(3)], [pts[70]]).grid
    f = grid.factor
    nx, ny = grid.fine.shape
    i = np.random.default_rng(0).integers(0, nx - f, 200)
    j = np.random.default_rng(1).integers(0, ny - f, 200)
    blocks = np.array([grid.fine[a : a + f, b : b + f].max() for a, b in zip(i, j, strict=True)])
    assert np.allclose(grid.coarse[i, j], blocks)
    assert grid.fine[0].max() == 0 and grid.fine[-1].max() == 0


def test_submap_window_normals_and_voxels() -> None:
    """A straight wall: normals perpendicular to it; the sliding window keeps the last keyframes."""
    wall = np.column_stack((np.linspace(-2, 2, 200), np.full(200, 1.5)))
    sub = PointSubmap(SubmapParams(voxel=0.05), max_keyframes=2)
    for k in range(4):
        sub.add_keyframe(np.array([0.0, 0.0, 0.0]), wall, key=k)
    assert sub.keys == [2, 3] and sub.n_keyframes == 2
    assert sub.points.shape[0] <= 82  # two identical scans merged on 5 cm voxels
    n = sub.normals[sub.has_normal]
    assert sub.has_normal.mean() > 0.9
    assert np.allclose(np.abs(n[:, 1]), 1.0, atol=1e-6)
    assert voxel_downsample(np.zeros((0, 2)), 0.1).shape == (0, 2)


# ------------------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "points, what",
    [
        (np.zeros((0, 2)), "empty scan"),
        (np.array([]), "empty scan"),
        (np.full((50, 2), np.nan), "empty scan"),
        (np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]), "too few scan points"),
    ],
)
def test_bad_scan_is_not_ok_with_reason(points: np.ndarray, what: str) -> None:
    pts, _ = _intel()
    sub = PointSubmap.from_keyframes([np.zeros(3)], [pts[60]])
    prior = np.array([0.1, 0.2, 0.3])
    r = match_scan(points, sub, prior, prior_cov=np.eye(3) * 0.01)
    assert isinstance(r, MatchResult)
    assert not r.ok and what in r.reason
    assert np.array_equal(r.pose, prior) and np.allclose(r.covariance, np.eye(3) * 0.01)


def test_empty_submap_is_not_ok_with_reason() -> None:
    pts, _ = _intel()
    r = match_scan(pts[60], PointSubmap(), np.zeros(3))
    assert not r.ok and "empty submap" in r.reason
    _assert_spd(r.covariance)


def test_bad_prior_or_params_raise() -> None:
    pts, _ = _intel()
    sub = PointSubmap.from_keyframes([np.zeros(3)], [pts[60]])
    with pytest.raises(ValueError, match="prior_pose"):
        match_scan(pts[60], sub, np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="search"):
        MatchParams(search="sometimes")  # type: ignore[arg-type]
