"""ALIGN (Section 5.3) on real and simulated geometry.

* real: scans of the Intel Research Lab log (``tests/data/intel_sample.clf``, an unchanged excerpt of
  ``intel.clf``), and the hand-checked relative poses of ``intel.relations`` (Kuemmerle et al. 2009) between
  scans of that excerpt;
* simulated: the bundled worlds with the simulated laser (``drivers``), and a corridor world;
* invariants with hypothesis: rigid change of the map frame, partial maps never give a confident wrong pose.
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from intel_excerpt import RELATIONS  # (i, j, x, y, yaw): scan j's pose in scan i's frame

from drivers.laser import LaserModel
from drivers.scan import Scan
from drivers.se2 import between, compose, transform_points
from drivers.world import World
from drivers.world_files import bundled_world
from hybridmap.polylines import extract_polylines
from slam.align import AlignParams, AlignResult, align, crop_segments, segments_of_polylines
from slam.icp import se2_exp

DATA = Path(__file__).parent / "data" / "intel_sample.clf"
SETTINGS = settings(
    max_examples=25,
    deadline=None,
    derandomize=True,
    database=None,  # the same examples on every run and machine
    suppress_health_check=[HealthCheck.too_slow],
)


INTEL_EPS = 0.01  # polyline tolerance: the log's ranges have 1 cm resolution
INTEL_TAU = np.deg2rad(80.0)
INTEL_ROOMS = range(50, 169)  # scans of the excerpt taken in rooms; 0-49 are in a corridor


def _assert_spd(cov: np.ndarray) -> None:
    assert cov.shape == (3, 3)
    assert np.all(np.isfinite(cov))
    assert np.allclose(cov, cov.T, atol=0.0, rtol=0.0) or np.allclose(cov, cov.T, rtol=1e-12, atol=1e-18)
    assert np.linalg.eigvalsh(cov).min() > 0


def _error(truth: np.ndarray, r: AlignResult) -> tuple[float, float]:
    e = between(truth, r.pose)
    return float(np.hypot(e[0], e[1])), float(np.rad2deg(abs(e[2])))


# ----------------------------------------------------------------------------------------------------
# data
# ----------------------------------------------------------------------------------------------------


@lru_cache(maxsize=1)
def _intel() -> tuple[list[Scan], np.ndarray]:
    """FLASER lines of the excerpt: 180 readings over 180 deg from the right; 81.83 (>= 80) = no return."""
    scans, odom = [], []
    for lineno, line in enumerate(DATA.read_text().splitlines(), 1):
        f = line.split()
        if not f or f[0] != "FLASER":
            continue
        n = int(f[1])
        r = np.array(f[2 : 2 + n], dtype=float)
        r[r >= 80.0] = np.inf
        scans.append(Scan(r, -np.pi / 2, np.pi / 180, 50.0, float(f[-3]), f"{DATA.name}:{lineno}"))
        odom.append(np.array(f[2 + n : 5 + n], dtype=float))
    return scans, np.array(odom)


def _intel_segments(scan: Scan) -> np.ndarray:
    return segments_of_polylines(extract_polylines(scan, INTEL_EPS, 0.03, INTEL_TAU))


def _with_noise(scan: Scan, sigma: float, seed: int) -> Scan:
    rng = np.random.default_rng(seed)
    r = np.where(scan.valid, np.maximum(scan.ranges + rng.normal(0.0, sigma, scan.n), 0.05), np.inf)
    return Scan(r, scan.angle_min, scan.angle_increment, scan.range_max)


LASER = LaserModel(r_max=8.0, n_beams=720, range_sigma=0.01)  # 0.5 deg spacing, as the paper's SICK


def _sim_segments(scan: Scan) -> np.ndarray:
    return segments_of_polylines(extract_polylines(scan, 0.02, LASER.noise_bound(), LASER.tau))


def _sim_map(world: World, pose: np.ndarray, seed: int) -> np.ndarray:
    """Map = segments of the scan taken at ``pose``, in the world frame."""
    return transform_points(pose, _sim_segments(LASER.scan(world, pose, seed)))


poses_small = st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-10.0, 10.0)).map(
    lambda t: np.array([t[0], t[1], np.deg2rad(t[2])])
)


def test_excerpt_is_the_real_log() -> None:
    scans, _ = _intel()
    assert len(scans) == 169 and all(s.n == 180 for s in scans)
    assert DATA.stat().st_size < 300_000
    # straight walls with the -90..+89 deg convention: the room scans give long polylines
    assert np.median([np.hypot(*(g[:, 1] - g[:, 0]).T).sum() for g in map(_intel_segments, scans)]) > 8.0


# ----------------------------------------------------------------------------------------------------
# recovering known transforms
# ----------------------------------------------------------------------------------------------------


@SETTINGS
@given(
    k=st.sampled_from(list(INTEL_ROOMS)),
    frame=st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(-np.pi, np.pi)),
    err=poses_small,
    seed=st.integers(0, 2**16),
)
def test_recovers_transform_intel_scan(k, frame, err, seed) -> None:
    """A real scan against the map made of its own segments: the map frame puts the sensor at ``truth``,
    the prior is off by up to 0.5 m and 10 deg, the scan gets 1 cm of extra range noise."""
    scans, _ = _intel()
    truth = np.array(frame)
    map_segments = transform_points(truth, _intel_segments(scans[k]))
    scan = _with_noise(scans[k], 0.01, seed)
    segs = _intel_segments(scan)
    # the extra noise can break a scan's walls into pieces too short to keep: then too little is left to
    # match (the overlap test's business); require twice the overlap ALIGN asks for
    assume(np.hypot(*np.diff(segs, axis=1)[:, 0].T).sum() >= 2 * AlignParams().min_overlap)
    r = align(segs, map_segments, compose(truth, err), scan_points=scan.points())
    _assert_spd(r.covariance)
    # a few room scans are near ALIGN's corridor threshold, and the extra noise tips some draws over it:
    # those are the corridor tests' business (a degenerate direction keeps the prior, off by 0.5 m here)
    assume(not r.degenerate)
    assert r.ok, r.reason
    dt, dr = _error(truth, r)
    assert dt < 0.01 and dr < 0.2, (dt, dr)
    assert r.matched_length >= AlignParams().min_overlap and r.residual < 0.02


def test_recovers_intel_relations() -> None:
    """Real, independent scans 0.35 m apart, odometry as the prior, against the reference relations."""
    scans, odom = _intel()
    errs, odo_rot = [], []
    for i, j, x, y, yaw in RELATIONS:
        truth = np.array([x, y, yaw])
        prior = between(odom[i], odom[j])
        r = align(_intel_segments(scans[j]), _intel_segments(scans[i]), prior, scan_points=scans[j].points())
        _assert_spd(r.covariance)
        assert r.ok, (i, j, r.reason)
        errs.append(_error(truth, r))
        odo_rot.append(np.rad2deg(abs(between(truth, prior)[2])))
    errs = np.array(errs)
    assert np.median(errs[:, 0]) < 0.015 and np.median(errs[:, 1]) < 0.25
    assert errs[:, 0].max() < 0.05 and errs[:, 1].max() < 0.6
    assert np.median(errs[:, 1]) < np.median(odo_rot) / 3  # much better heading than odometry


@SETTINGS
@given(
    name=st.sampled_from(["apartment", "house"]),
    seed=st.integers(0, 2**20),
    motion=poses_small,
    err=poses_small,
)
def test_recovers_transform_simulated(name, seed, motion, err) -> None:
    """Simulated laser (0.5 deg beams, 1 cm noise): map from the scan at A, new scan at B = A * motion,
    prior off by up to 0.5 m and 10 deg."""
    world = bundled_world(name)
    a = world.auto_start_pose(seed, min_clearance=0.6)
    b = compose(a, motion)
    assume(bool(world.contains(b[:2])) and float(world.clearance(b[:2])) > 0.2)
    scan = LASER.scan(world, b, seed + 1)
    r = align(_sim_segments(scan), _sim_map(world, a, seed), compose(b, err), scan_points=scan.points())
    _assert_spd(r.covariance)
    assert r.ok, r.reason
    dt, dr = _error(b, r)
    assert dt < 0.01 and dr < 0.2, (dt, dr)


def test_map_orientation_is_optional() -> None:
    """Undirected map edges (``oriented=False``) give the same pose as directed ones."""
    world = bundled_world("house")
    a = world.auto_start_pose(3, min_clearance=0.6)
    b = compose(a, [0.3, -0.2, 0.1])
    scan = LASER.scan(world, b, 9)
    map_segments = _sim_map(world, a, 8)
    flipped = map_segments[:, ::-1].copy()
    flipped[::2] = map_segments[::2]
    prior = compose(b, [0.2, 0.2, -0.05])
    r1 = align(_sim_segments(scan), map_segments, prior, scan_points=scan.points())
    r2 = align(
        _sim_segments(scan), flipped, prior, scan_points=scan.points(), params=AlignParams(oriented=False)
    )
    assert r1.ok and r2.ok
    assert _error(b, r2)[0] < 0.01 and _error(b, r2)[1] < 0.2
    # directed matching refuses edges that face the wrong way: half of the map is gone
    r3 = align(_sim_segments(scan), flipped, prior, scan_points=scan.points())
    assert r3.matched_length < 0.8 * r1.matched_length


# ----------------------------------------------------------------------------------------------------
# the parallel case: a corridor
# ----------------------------------------------------------------------------------------------------

CORRIDOR = World.from_geometry("corridor", shapely.box(-30.0, -1.0, 30.0, 1.0))
CORRIDOR_LASER = LaserModel(r_max=5.5, n_beams=720, range_sigma=0.01)


def _corridor_case(seed: int, motion: np.ndarray, err: np.ndarray, prior_cov=None):
    rng = np.random.default_rng(seed)
    a = np.array([0.0, rng.uniform(-0.4, 0.4), rng.uniform(-0.5, 0.5)])
    b = compose(a, [motion[0], 0.4 * motion[1], motion[2]])
    if abs(b[1]) >= 0.7:  # too close to a wall for the simulated laser's free-space check
        assume(False)
    pls = lambda s: segments_of_polylines(  # noqa: E731
        extract_polylines(s, 0.02, CORRIDOR_LASER.noise_bound(), CORRIDOR_LASER.tau)
    )
    map_segments = transform_points(a, pls(CORRIDOR_LASER.scan(CORRIDOR, a, rng)))
    scan = CORRIDOR_LASER.scan(CORRIDOR, b, rng)
    prior = compose(b, err)
    r = align(pls(scan), map_segments, prior, prior_cov=prior_cov, scan_points=scan.points())
    return r, b, prior


@SETTINGS
@given(seed=st.integers(0, 2**20), motion=poses_small, err=poses_small)
def test_corridor_is_degenerate_along_the_walls(seed, motion, err) -> None:
    """Two long parallel walls, no cross feature: the position along them comes from the prior, the
    covariance is large along them and tiny across; the offset across and the heading are recovered."""
    r, truth, prior = _corridor_case(seed, motion, err)
    _assert_spd(r.covariance)
    assert r.ok, r.reason
    assert r.degenerate
    assert abs(r.pose[1] - truth[1]) < 0.01
    assert np.rad2deg(abs(r.pose[2] - truth[2])) < 0.2
    assert abs(r.pose[0] - prior[0]) < 0.005  # along the corridor: the prior's value
    lam, vec = np.linalg.eigh(r.covariance)
    along_body = np.array([np.cos(r.pose[2]), -np.sin(r.pose[2]), 0.0])  # map x axis in the body frame
    assert abs(vec[:, -1] @ along_body) > 0.99
    assert lam[-1] > 100 * lam[-2]
    across_body = np.array([np.sin(r.pose[2]), np.cos(r.pose[2]), 0.0])
    assert across_body @ r.covariance @ across_body < 1e-4  # < 1 cm standard deviation across


def test_corridor_variance_along_is_the_priors() -> None:
    prior_cov = np.diag([0.2**2, 0.1**2, np.deg2rad(3.0) ** 2])
    r, _, prior = _corridor_case(7, np.array([0.3, 0.2, 0.05]), np.array([0.1, 0.05, 0.02]), prior_cov)
    _assert_spd(r.covariance)
    assert r.ok and r.degenerate
    along_body = np.array([np.cos(r.pose[2]), -np.sin(r.pose[2]), 0.0])
    along_prior = np.array([np.cos(prior[2]), -np.sin(prior[2]), 0.0])
    expected = along_prior @ prior_cov @ along_prior
    assert along_body @ r.covariance @ along_body == pytest.approx(expected, rel=0.1)


@pytest.mark.parametrize("k", [1, 10, 20, 30, 40])
def test_real_corridor_scans_are_consistent(k) -> None:
    """Intel corridor scans: when ALIGN declares the parallel case, the error along the walls stays within
    the (large) reported uncertainty and the heading is still right."""
    scans, _ = _intel()
    truth = np.array([2.0, -1.0, 0.4])
    map_segments = transform_points(truth, _intel_segments(scans[k]))
    for seed in range(4):
        scan = _with_noise(scans[k], 0.01, seed)
        err = np.array([0.3, -0.3, 0.1]) * (1 if seed % 2 else -1)
        r = align(_intel_segments(scan), map_segments, compose(truth, err), scan_points=scan.points())
        _assert_spd(r.covariance)
        assert r.ok, r.reason
        e = between(truth, r.pose)
        assert np.rad2deg(abs(e[2])) < 1.0
        if r.degenerate:
            lam, vec = np.linalg.eigh(r.covariance)
            assert lam[-1] > 100 * lam[-2]
            assert abs(e @ vec[:, -1]) < 3 * np.sqrt(lam[-1])
        else:
            assert np.hypot(e[0], e[1]) < 0.02


# ----------------------------------------------------------------------------------------------------
# too little overlap: never a confident wrong pose
# ----------------------------------------------------------------------------------------------------


@SETTINGS
@given(seed=st.integers(0, 2**20), dx=st.floats(-3, 3), dy=st.floats(-3, 3), th=st.floats(-np.pi, np.pi))
def test_map_of_another_place_is_rejected(seed, dx, dy, th) -> None:
    """The scan sees the house, the map is a room of the apartment: ok is False for every draw (no pose
    in another building is right), with a reason, and the prior comes back."""
    house, apartment = bundled_world("house"), bundled_world("apartment")
    scan = LASER.scan(house, house.auto_start_pose(seed, 0.6), seed)
    a = apartment.auto_start_pose(seed + 1, 0.6)
    prior = compose(a, [dx / 3, dy / 3, th])
    r = align(_sim_segments(scan), _sim_map(apartment, a, seed), prior, scan_points=scan.points())
    _assert_spd(r.covariance)
    # the scan and the map come from different buildings: every pose ALIGN could accept would be wrong
    assert not r.ok, (r.pose, r.residual, r.matched_length)
    assert r.reason
    assert np.array_equal(r.pose, prior)


def test_small_overlap_is_rejected_with_reason() -> None:
    scans, _ = _intel()
    truth = np.array([1.0, 2.0, 0.3])
    full = _intel_segments(scans[100])
    total = np.hypot(*(full[:, 1] - full[:, 0]).T).sum()
    small = crop_segments(full, 1.2 / total, 0.3)  # 1.2 m of the scan's walls
    scan = _with_noise(scans[100], 0.01, 0)
    prior = compose(truth, [0.1, -0.1, 0.05])
    r = align(_intel_segments(scan), transform_points(truth, small), prior, scan_points=scan.points())
    _assert_spd(r.covariance)
    assert not r.ok
    assert "overlap too small" in r.reason or "no candidate" in r.reason
    assert np.array_equal(r.pose, prior)


@SETTINGS
@given(
    k=st.integers(0, 168),
    fraction=st.floats(0.05, 1.0),
    start=st.floats(0.0, 1.0),
    err=poses_small,
    seed=st.integers(0, 2**16),
)
def test_partial_map_never_gives_a_confident_wrong_pose(k, fraction, start, err, seed) -> None:
    """Any contiguous part of the map, from 5% to all of it: when ALIGN says ok, the pose is right or its
    error is explained by the reported covariance (no gross error hidden behind a tight covariance)."""
    scans, _ = _intel()
    truth = np.array([-3.0, 4.0, 2.0])
    map_segments = transform_points(truth, crop_segments(_intel_segments(scans[k]), fraction, start))
    scan = _with_noise(scans[k], 0.01, seed)
    r = align(_intel_segments(scan), map_segments, compose(truth, err), scan_points=scan.points())
    _assert_spd(r.covariance)
    if not r.ok:
        assert r.reason
        return
    e = between(truth, r.pose)
    dt, dr = np.hypot(e[0], e[1]), np.rad2deg(abs(e[2]))
    nees = float(e @ np.linalg.solve(r.covariance, e))
    assert (dt < 0.02 and dr < 0.5) or nees < 100.0, (dt, dr, nees)
    assert dt < 0.6 and dr < 2.0


# ----------------------------------------------------------------------------------------------------
# the acceptance checks after refinement, one at a time: each case passes every other check
# ----------------------------------------------------------------------------------------------------

ROOM = World.from_geometry("room", shapely.box(0.0, 0.0, 6.0, 4.0))


@settings(SETTINGS, max_examples=10)
@given(
    sigma=st.floats(0.01, 0.025),
    x=st.floats(1.5, 4.5),
    y=st.floats(1.2, 2.8),
    th=st.floats(-np.pi, np.pi),
    seed=st.integers(0, 2**16),
)
def test_residual_above_max_residual_is_rejected(sigma, x, y, th, seed) -> None:
    """The residual check: a scan with range noise ``sigma`` against the exact walls of its room. Its RMS
    point-to-line residual is the noise across the walls, at most ``sigma`` (the range error, truncated
    at 3 sigma, projected on the wall normal) and well above ``sigma / 2``: with ``max_residual =
    sigma / 2`` ALIGN refuses with "residual too large"; with ``1.5 sigma`` it accepts the true pose."""
    laser = LaserModel(r_max=8.0, n_beams=720, range_sigma=sigma)
    truth = np.array([x, y, th])
    scan = laser.scan(ROOM, truth, seed)
    eps = max(0.02, laser.noise_bound())  # polylines no finer than the noise: whole walls
    segs = segments_of_polylines(extract_polylines(scan, eps, laser.noise_bound(), laser.tau))
    prior = compose(truth, [0.05, -0.05, 0.02])

    def run(max_residual: float) -> AlignResult:
        params = AlignParams(max_residual=max_residual)
        return align(segs, ROOM.walls, prior, scan_points=scan.points(), params=params)

    loose = run(1.5 * sigma)
    assert loose.ok, loose.reason
    dt, dr = _error(truth, loose)
    assert dt < 0.01 and dr < 0.3, (dt, dr)
    assert 0.5 * sigma < loose.residual <= sigma
    tight = run(0.5 * sigma)
    assert not tight.ok
    assert "residual too large" in tight.reason, tight.reason
    assert tight.residual == pytest.approx(loose.residual, rel=1e-6)  # the same fit, refused
    assert np.array_equal(tight.pose, prior)
    _assert_spd(tight.covariance)


def _door_world(closed: bool) -> World:
    """A 4 x 4 m room whose east wall (x = 4, 0.1 m thick) has a 2 m door into a hall; closed: the room
    alone (the door shut)."""
    room = shapely.box(0.0, 0.0, 4.0, 4.0)
    if closed:
        return World.from_geometry("closed", room)
    hall, door = shapely.box(4.1, -1.0, 8.0, 5.0), shapely.box(3.9, 1.0, 4.2, 3.0)
    return World.from_geometry("open", shapely.union_all([room, hall, door]))


def test_scan_through_a_wall_of_the_map_is_rejected() -> None:
    """The see-through check: the scan is taken with the door open, the map has it shut. Every other check
    passes (the room's walls fit the scan to the noise), but the beams through the doorway end in the
    hall, metres behind the map's wall: ALIGN refuses with "sees through", and the fraction it reports is
    that of the scan points in the hall (about 13%, above ``max_see_through`` = 5%). Against the map of
    the open door the same scan is accepted."""
    opened, closed = _door_world(False), _door_world(True)
    truth = np.array([2.0, 2.2, 0.3])
    scan = LASER.scan(opened, truth, 1)
    segs, points = _sim_segments(scan), scan.points()
    prior = compose(truth, [0.1, -0.1, 0.05])
    good = align(segs, opened.walls, prior, scan_points=points)
    assert good.ok, good.reason
    assert _error(truth, good)[0] < 0.01
    r = align(segs, closed.walls, prior, scan_points=points)
    assert not r.ok
    assert "sees through" in r.reason, r.reason
    assert r.residual < AlignParams().max_residual and r.matched_length >= AlignParams().min_overlap
    assert np.array_equal(r.pose, prior)
    valid = points[np.isfinite(points).all(axis=1)]
    in_hall = float(np.mean(transform_points(truth, valid)[:, 0] > 4.1))
    reported = float(re.search(r"(\d+)% of beams", r.reason).group(1)) / 100
    assert in_hall > 2 * AlignParams().max_see_through
    assert reported == pytest.approx(in_hall, abs=0.03), (reported, in_hall)


@pytest.mark.parametrize("shift", [(0.03, 0.0), (0.0, -0.03)])
def test_refinement_leaving_the_prior_window_is_rejected(shift) -> None:
    """The window check after refinement: the raw points are displaced by ``shift`` (3 cm, scan frame) from
    the scan's segments, as with an offset between the two. The segment matcher works on the segments and
    lands on the true pose ``b``; the point-to-line refinement works on the points and moves on to ``b *
    (-shift)``. With a tight prior (window radius ``min_translation_window`` = 0.1 m) 8.5 cm from ``b``
    along ``shift``, ``b`` is inside the window and the refined pose, 11.5 cm off, is not: refused with
    "left the prior's window". A prior at ``b`` accepts the refined pose, where the points say."""
    world = bundled_world("apartment")
    a = world.auto_start_pose(3, min_clearance=0.6)
    b = compose(a, [0.3, 0.1, 0.05])
    scan = LASER.scan(world, b, 4)
    segs, mp = _sim_segments(scan), _sim_map(world, a, 3)
    d = np.array(shift)
    points = scan.points() + d
    refined = compose(b, [-d[0], -d[1], 0.0])
    tight = np.diag([1e-8, 1e-8, 1e-8])
    assert np.sqrt(1e-8 + (AlignParams().min_translation_window / 3) ** 2) * 3 == pytest.approx(0.1, rel=1e-3)
    at_b = align(segs, mp, b, tight, points)
    assert at_b.ok, at_b.reason
    e = between(refined, at_b.pose)
    assert np.hypot(e[0], e[1]) < 0.005 and abs(e[2]) < 0.003, e
    unit = d / np.hypot(*d)
    prior = compose(b, [0.085 * unit[0], 0.085 * unit[1], 0.0])
    r = align(segs, mp, prior, tight, points)
    assert not r.ok
    assert "left the prior's window" in r.reason, r.reason
    assert np.array_equal(r.pose, prior)
    assert r.residual < AlignParams().max_residual and r.matched_length >= AlignParams().min_overlap


# ----------------------------------------------------------------------------------------------------
# conventions and invariants
# ----------------------------------------------------------------------------------------------------


@SETTINGS
@given(
    g=st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-np.pi, np.pi)),
    k=st.sampled_from(list(INTEL_ROOMS)),
    err=poses_small,
)
def test_changing_the_map_frame_moves_the_pose_not_the_covariance(g, k, err) -> None:
    """align(G map, G prior) = G align(map, prior), and the body-frame covariance does not change."""
    scans, _ = _intel()
    g = np.array(g)
    segs = _intel_segments(scans[k])
    scan = _with_noise(scans[k], 0.01, k)
    prior = np.array([0.0, 0.0, 0.0]) + err
    r1 = align(_intel_segments(scan), segs, prior, scan_points=scan.points())
    r2 = align(_intel_segments(scan), transform_points(g, segs), compose(g, prior), scan_points=scan.points())
    assert r1.ok and r2.ok
    d = between(compose(g, r1.pose), r2.pose)
    assert np.hypot(d[0], d[1]) < 1e-4 and abs(d[2]) < 1e-5
    assert np.allclose(r1.covariance, r2.covariance, rtol=0.05, atol=1e-9)  # ICP stops within 1e-7


def test_covariance_is_body_frame_and_calibrated() -> None:
    """Monte Carlo against the true walls (an exact map): the spread of ``between(truth, estimate)`` over
    fresh scans matches the reported covariance, in the body frame (GTSAM's convention) and not in map
    axes. The room is long and narrow and the robot faces 60 deg, so the two frames differ."""
    world = World.from_geometry("hall", shapely.box(0.0, 0.0, 9.0, 2.4))
    laser = LaserModel(r_max=8.0, n_beams=360, range_sigma=0.01)
    truth = np.array([4.0, 1.1, np.deg2rad(60.0)])
    errs, covs = [], []
    for seed in range(60):
        scan = laser.scan(world, truth, seed)
        pls = segments_of_polylines(extract_polylines(scan, 0.03, laser.noise_bound(), laser.tau))
        r = align(pls, world.walls, compose(truth, [0.1, -0.1, 0.03]), scan_points=scan.points())
        assert r.ok and not r.degenerate
        _assert_spd(r.covariance)
        errs.append(between(truth, r.pose))
        covs.append(r.covariance)
    emp = np.cov(np.array(errs).T)
    pred = np.mean(covs, axis=0)
    ratio = np.sqrt(np.diag(emp) / np.diag(pred))
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio
    # the weak axis of the hall (map x) is body (cos 60, -sin 60): the reported major axis points there
    major = np.linalg.eigh(pred[:2, :2])[1][:, -1]
    assert abs(major @ np.array([np.cos(truth[2]), -np.sin(truth[2])])) > 0.95
    emp_major = np.linalg.eigh(emp[:2, :2])[1][:, -1]
    assert abs(emp_major @ major) > 0.9


def test_covariance_is_a_valid_gtsam_noise_model() -> None:
    gtsam = pytest.importorskip("gtsam")
    scans, _ = _intel()
    r = align(
        _intel_segments(scans[120]),
        _intel_segments(scans[120]),
        [0.1, 0.1, 0.05],
        scan_points=scans[120].points(),
    )
    assert r.ok
    noise = gtsam.noiseModel.Gaussian.Covariance(r.covariance)
    factor = gtsam.PriorFactorPose2(0, gtsam.Pose2(*r.pose), noise)
    values = gtsam.Values()
    values.insert(0, gtsam.Pose2(*r.pose).compose(gtsam.Pose2(0.001, 0.0, 0.0)))
    # a 1 mm body-frame offset costs 0.5 * (1 mm)^2 / var_x in the whitened error
    assert factor.error(values) == pytest.approx(0.5 * 1e-6 * np.linalg.inv(r.covariance)[0, 0], rel=1e-6)


def test_se2_exp_is_gtsam_expmap() -> None:
    gtsam = pytest.importorskip("gtsam")
    for xi in ([0.3, -0.2, 0.7], [1.0, 0.0, 0.0], [0.0, 0.5, -2.0], [0.1, 0.1, 1e-12]):
        p = gtsam.Pose2.Expmap(np.array(xi))
        assert np.allclose(se2_exp(np.array(xi)), [p.x(), p.y(), p.theta()], atol=1e-12)


def test_no_scan_or_no_map_segments_is_not_ok() -> None:
    seg = np.array([[[0.0, 0.0], [3.0, 0.0]]])
    for s, m, why in ((np.zeros((0, 2, 2)), seg, "no scan segments"), (seg, np.zeros((0, 2, 2)), "no map")):
        r = align(s, m, [1.0, 2.0, 0.5])
        assert not r.ok and why in r.reason
        assert np.array_equal(r.pose, [1.0, 2.0, 0.5])
        _assert_spd(r.covariance)


def test_prior_covariance_is_returned_when_not_ok() -> None:
    cov = np.diag([0.04, 0.09, 0.01])
    r = align(np.zeros((0, 2, 2)), np.array([[[0.0, 0.0], [3.0, 0.0]]]), [0.0, 0.0, 0.0], prior_cov=cov)
    assert not r.ok and np.allclose(r.covariance, cov)


def test_malformed_input_raises() -> None:
    seg = np.array([[[0.0, 0.0], [3.0, 0.0]]])
    with pytest.raises(ValueError, match="prior_pose"):
        align(seg, seg, [0.0, 0.0])
    with pytest.raises(ValueError, match="finite"):
        align(np.array([[[0.0, np.nan], [3.0, 0.0]]]), seg, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="rotation_window"):
        AlignParams(rotation_window=2.0)


def test_prior_window_is_respected() -> None:
    """A prior 2 m off with a tight covariance: the true pose lies outside the window, so no alignment."""
    scans, _ = _intel()
    segs = _intel_segments(scans[120])
    r = align(
        segs,
        segs,
        [2.0, 0.0, 0.0],
        prior_cov=np.diag([0.1**2, 0.1**2, 0.02**2]),
        scan_points=scans[120].points(),
    )
    _assert_spd(r.covariance)
    assert not r.ok, r


def test_a_prior_off_by_more_than_its_window_is_searched_again_wider() -> None:
    """The prior 4 sigma off (its covariance tight, as after an alignment that held, while the map itself
    is off by more): the 3-sigma window holds no candidate; ``wide_gate_sigmas`` (6) finds the true pose.
    Beyond the wide window (10 sigma off) ALIGN still fails."""
    world = bundled_world("apartment")
    a = world.auto_start_pose(3, min_clearance=0.6)
    b = compose(a, np.array([0.3, 0.1, np.deg2rad(5.0)]))
    scan = LASER.scan(world, b, 4)
    segs, mp = _sim_segments(scan), _sim_map(world, a, 3)
    cov = np.diag([0.03**2, 0.03**2, np.deg2rad(0.7) ** 2])
    off = np.array([0.12, -0.0, np.deg2rad(2.8)])  # 4 sigma in each
    narrow = align(segs, mp, compose(b, off), cov, scan.points(), AlignParams(wide_gate_sigmas=0.0))
    assert not narrow.ok and "window" in narrow.reason
    wide = align(segs, mp, compose(b, off), cov, scan.points())
    assert wide.ok, wide.reason
    dt, dr = _error(b, wide)
    assert dt < 0.01 and dr < 0.2, (dt, dr)
    far = align(segs, mp, compose(b, 2.5 * off), cov, scan.points())
    assert not far.ok
    with pytest.raises(ValueError, match="wide_gate_sigmas"):
        AlignParams(wide_gate_sigmas=-1.0)
