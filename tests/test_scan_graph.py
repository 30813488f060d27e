"""slam.scan_graph: the point-matching front end and the pose graph over keyframes (log replay, issue 7).

Simulated scans along the Figure 18 corridor loop of ``loop_lab`` with noisy odometry: tracking alone
drifts along the featureless corridors; the verified loop closures remove the mismatch where the loop
closes. Real scans: ``tests/test_replay.py`` scores the replay on Intel relations.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

from drivers.laser import LaserModel
from drivers.odometry import OdometryModel
from drivers.se2 import between, compose
from drivers.world_files import bundled_world
from hybridmap.metrics import loop_mismatch
from slam.scan_graph import ScanGraph, ScanGraphParams
from slam.scan_matcher import scan_points

C = 3.925  # corridor centre line (see drivers/worlds/make_worlds.py)
ROUTE = np.array([[C, C], [21.075, C], [21.075, 11.075], [C, 11.075], [C, C], [8.0, C]])


def _tour(step: float = 0.1) -> np.ndarray:
    """True sensor poses every ``step`` m along the loop, heading along the motion."""
    poses = []
    for a, b in pairwise(ROUTE):
        n = int(np.ceil(np.hypot(*(b - a)) / step))
        th = np.arctan2(*(b - a)[::-1])
        poses += [[*(a + (b - a) * k / n), th] for k in range(n)]
    return np.array(poses)


@pytest.fixture(scope="module")
def tour():
    world = bundled_world("loop_lab")
    laser = LaserModel(r_max=5.5, n_beams=360, range_sigma=0.01)
    rng = np.random.default_rng(3)
    truth = _tour()
    noise = OdometryModel(alpha1=0.003, alpha2=0.0005, alpha3=0.001, alpha4=0.0005)
    odom = [truth[0]]
    for a, b in pairwise(truth):
        odom.append(compose(odom[-1], noise.sample(between(a, b), rng)))
    points = [scan_points(laser.scan(world, p, rng)) for p in truth]
    return truth, np.array(odom), points


def _run(tour, loop_closures: bool):
    truth, odom, points = tour
    sg = ScanGraph(ScanGraphParams(loop_closures=loop_closures), first_pose=truth[0])
    ests = [sg.add_scan(p, o) for p, o in zip(points, odom, strict=True)]
    return sg, np.array([sg.scan_pose(e) for e in ests])


def test_loop_closures_remove_the_mismatch_of_tracking(tour):
    truth = tour[0]
    sg_open, open_loop = _run(tour, loop_closures=False)
    sg, closed = _run(tour, loop_closures=True)
    assert sg_open.failed_matches == 0 and sg.failed_matches == 0
    assert sg.loop_closures and not sg_open.loop_closures
    # every closure is between keyframes that are truly near each other
    kf = sg.keyframe_poses
    assert all(np.hypot(*(kf[i, :2] - kf[j, :2])) < sg.params.loop_search_radius for i, j in sg.loop_closures)
    gap = 15 * int(1 / 0.1)
    mm_open = loop_mismatch(open_loop, truth, min_gap=gap)["mismatch_m"]
    mm = loop_mismatch(closed, truth, min_gap=gap)["mismatch_m"]
    assert mm < 0.03, (mm, mm_open)
    assert mm < mm_open / 3, (mm, mm_open)


def test_keyframes_follow_the_matched_motion_and_every_scan_is_placed(tour):
    truth, odom, points = tour
    sg = ScanGraph(ScanGraphParams(loop_closures=False), first_pose=truth[0])
    ests = [sg.add_scan(p, o) for p, o in zip(points[:60], odom[:60], strict=True)]
    # 6 m of straight corridor, a keyframe after 0.2 m of matched motion
    assert 6 / 0.3 <= sg.n_keyframes <= 6 / 0.2 + 1  # scans every 0.1 m: a keyframe every 2 or 3
    assert [e.keyframe for e in ests] == sorted(e.keyframe for e in ests)
    assert all(e.is_keyframe == np.allclose(e.relative, 0) for e in ests)
    placed = np.array([sg.scan_pose(e) for e in ests])
    # across the corridor (y) and in heading the walls hold the estimate; along it odometry drifts slowly
    assert np.abs(placed[:, 1] - truth[:60, 1]).max() < 0.03
    assert np.abs(placed[:, 2] - truth[:60, 2]).max() < np.deg2rad(1.0)


def test_empty_scans_fall_back_to_odometry(tour):
    truth, odom, points = tour
    sg = ScanGraph(ScanGraphParams(), first_pose=truth[0])
    sg.add_scan(points[0], odom[0])
    est = sg.add_scan(np.zeros((0, 2)), odom[1])
    assert not est.ok and est.reason
    np.testing.assert_allclose(sg.tracked_pose, compose(truth[0], between(odom[0], odom[1])), atol=1e-9)


def test_corridor_factors_claim_the_along_wall_spread_of_every_step_since_the_keyframe():
    """A featureless corridor (81 x 2 m, its ends never in range), a slippery base (alpha3 0.2^2), ten
    scans per keyframe: along the walls the scans fix nothing, and a keyframe factor's error there is the
    odometry of every step since the last keyframe. The factors claimed only the last step's variance
    (sd 6.5 mm against a true 13 mm; 22 % beyond the 1 % bound; found by a review). Now the claimed sd
    is within 0.7-2x the true one and at most 5 % of the factors lie beyond the 1 % bound."""
    import shapely

    from drivers.laser import LaserModel
    from drivers.odometry import OdometryModel
    from drivers.se2 import compose
    from drivers.world import World
    from slam.factor_calibration import factor_errors
    from slam.scan_graph import ScanGraph, ScanGraphParams
    from slam.scan_matcher import scan_points

    world = World.from_geometry("corridor", shapely.box(-1, -1, 80, 1))
    laser = LaserModel(r_max=5.5, n_beams=360, range_sigma=0.01)
    odo = OdometryModel(alpha1=0.05**2, alpha2=0.01**2, alpha3=0.2**2, alpha4=0.01**2)
    params = ScanGraphParams(odometry=odo, loop_closures=False)
    along, claimed = [], []
    for run in range(4):
        rng = np.random.default_rng(run)
        graph = ScanGraph(params, first_pose=np.array([6.0, 0.0, 0.0]))
        truth, odom, kf_truth = np.array([6.0, 0.0, 0.0]), np.array([6.0, 0.0, 0.0]), []
        for k in range(600):  # 2 cm a scan, 12 m
            if k:
                u = np.array([0.02, 0.0, 0.0])
                truth = compose(truth, odo.sample(u, rng))
                truth[1] = np.clip(truth[1], -0.5, 0.5)
                odom = compose(odom, u)
            if graph.add_scan(scan_points(laser.scan(world, truth, rng)), odom).is_keyframe:
                kf_truth.append(truth.copy())
        factors = [f for f in graph.graph.factors if f.j is not None]
        for e, f in zip(factor_errors(factors, np.array(kf_truth)), factors, strict=True):
            if f.kind.value != "align":
                continue
            c, s = np.cos(f.measurement[2]), np.sin(f.measurement[2])
            axis = np.array([c, -s, 0.0])  # the corridor's axis (map x) in the factor's frame
            along.append(axis @ e.error)
            claimed.append(axis @ f.covariance @ axis)
    along, claimed = np.array(along), np.array(claimed)
    assert len(along) > 100
    ratio = np.sqrt(claimed.mean()) / along.std()
    assert 0.7 < ratio < 2.0, ratio
    assert np.mean(along**2 / claimed > 6.63) < 0.05
