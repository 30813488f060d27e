"""Scan-to-scan links (slam.scan_links) on simulated scans of bundled worlds: a link recovers the true
relative pose of two keyframes from a perturbed estimate, within its own covariance; a corridor leaves
the direction along its walls to the estimate; a large correction is refused; relocalisation after a
failed ALIGN finds a pose far outside the links' gate; and the mapper uses links in place of ALIGN's
factor."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sim_poses import free_pose_near

from drivers.laser import LaserModel
from drivers.se2 import between, compose, wrap_angle
from drivers.world import World
from drivers.world_files import bundled_world
from slam.scan_links import ScanLinker, ScanLinkParams
from slam.scan_matcher import scan_points

LASER = LaserModel(r_max=5.5, n_beams=360, range_sigma=0.01)
APARTMENT = bundled_world("apartment")
CORRIDOR = World.from_geometry("corridor", shapely.box(-30.0, -1.0, 30.0, 1.0))
SETTINGS = settings(
    max_examples=20, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


def _pair(world: World, seed: int, dist: float) -> tuple[np.ndarray, np.ndarray, ScanLinker]:
    rng = np.random.default_rng(seed)
    a = world.auto_start_pose(rng, min_clearance=0.6)
    b = free_pose_near(world, a, rng, dist)
    linker = ScanLinker()
    linker.add(scan_points(LASER.scan(world, a, rng)))
    linker.add(scan_points(LASER.scan(world, b, rng)))
    return a, b, linker


def _chi2(truth_rel: np.ndarray, delta: np.ndarray, cov: np.ndarray) -> float:
    e = between(truth_rel, delta)
    e[2] = wrap_angle(e[2])
    return float(e @ np.linalg.solve(cov, e))


@SETTINGS
@given(
    seed=st.integers(0, 10_000),
    dx=st.floats(-0.03, 0.03),
    dy=st.floats(-0.03, 0.03),
    dth=st.floats(-0.5, 0.5),
)
def test_link_recovers_the_relative_pose(seed: int, dx: float, dy: float, dth: float) -> None:
    """Two apartment scans up to 1.5 m apart, the second's estimate off by up to 3 cm / 0.5 deg: the
    link's relative pose is within 1.5 cm / 0.3 deg of the truth and within its covariance (chi2 of
    3 dof below 16: a covariance that claims more than the data hold would fail)."""
    a, b, linker = _pair(APARTMENT, seed, 1.5)
    est_b = compose(b, [dx, dy, np.deg2rad(dth)])
    links = linker.link(np.vstack((a, est_b)), 1)
    if not links:  # too little overlap (a wall between them): nothing is claimed
        return
    (link,) = links
    truth = between(a, b)
    e = between(truth, link.delta)
    assert np.hypot(e[0], e[1]) < 0.015 and np.rad2deg(abs(e[2])) < 0.3, e
    assert _chi2(truth, link.delta, link.covariance) < 16.0
    assert np.allclose(link.covariance, link.covariance.T) and np.linalg.eigvalsh(link.covariance).min() > 0


def test_links_are_found_between_overlapping_scans() -> None:
    """Half of the pairs 1 m apart in the apartment overlap enough to be linked."""
    found = 0
    for seed in range(10):
        a, b, linker = _pair(APARTMENT, seed, 1.0)
        found += bool(linker.link(np.vstack((a, b)), 1))
    assert found >= 5


def test_corridor_leaves_the_along_wall_direction_to_the_estimate() -> None:
    """In a featureless corridor the link corrects the cross-corridor offset and the heading, keeps the
    estimate's position along the walls, and says so in its covariance (metres, not millimetres)."""
    rng = np.random.default_rng(3)
    a, b = np.array([0.0, 0.1, 0.05]), np.array([1.0, -0.2, -0.02])
    linker = ScanLinker()
    linker.add(scan_points(LASER.scan(CORRIDOR, a, rng)))
    linker.add(scan_points(LASER.scan(CORRIDOR, b, rng)))
    est_b = np.add(b, [0.04, 0.02, 0.005])
    (link,) = linker.link(np.vstack((a, est_b)), 1)
    got = compose(a, link.delta)
    assert abs(got[1] - b[1]) < 0.005 and abs(got[2] - b[2]) < np.deg2rad(0.2)
    assert abs(got[0] - est_b[0]) < 0.01  # along the walls: the estimate's
    lam = np.linalg.eigvalsh(link.covariance[:2, :2])
    assert np.sqrt(lam[-1]) > 0.1 and np.sqrt(lam[0]) < 0.01


def test_a_link_that_would_move_the_pose_far_is_refused() -> None:
    """An estimate 20 cm off is outside the gate: a link refines, it does not relocalise."""
    a, b, linker = _pair(APARTMENT, 5, 0.8)
    assert linker.link(np.vstack((a, b)), 1)
    assert not linker.link(np.vstack((a, compose(b, [0.2, 0.0, 0.0]))), 1)


def test_neighbours_are_the_nearest_within_range() -> None:
    linker = ScanLinker(ScanLinkParams(neighbours=2, max_distance=3.0))
    poses = np.array([[0.0, 0, 0], [5.0, 0, 0], [1.0, 0, 0], [2.5, 0, 0], [0.5, 0, 0]])
    assert list(linker.neighbours(poses, 4)) == [0, 2]
    linker = ScanLinker(ScanLinkParams(neighbours=5, max_distance=3.0))
    assert list(linker.neighbours(poses, 4)) == [0, 2, 3]  # node 1 is 4.5 m away


def test_relocalise_recovers_a_pose_far_outside_the_gate() -> None:
    """After a failed ALIGN: a prior 35 cm / 6 deg off (prior sigma 12 cm / 2 deg) is relocalised
    against the earlier scans to within 1 cm."""
    rng = np.random.default_rng(11)
    a = APARTMENT.auto_start_pose(rng, min_clearance=0.6)
    b = free_pose_near(APARTMENT, a, rng, 0.8)
    linker = ScanLinker()
    linker.add(scan_points(LASER.scan(APARTMENT, a, rng)))
    linker.add(scan_points(LASER.scan(APARTMENT, b, rng)))
    prior = compose(b, [0.25, -0.25, np.deg2rad(6.0)])
    res = linker.relocalise(a[None, :], 1, prior, np.diag([0.12, 0.12, np.deg2rad(2.0)]) ** 2)
    assert res.ok, res.reason
    e = between(b, res.pose)
    assert np.hypot(e[0], e[1]) < 0.01 and np.rad2deg(abs(e[2])) < 0.2


def test_the_mapper_links_scans_and_keeps_align_factors_for_the_rest(tmp_path) -> None:
    """A short exploration of the apartment: links hold for most keyframes, and ALIGN's factor enters
    the graph only for a keyframe without a link (so the two counts add up to at most one per node)."""
    from hybridmap.config import load_config
    from hybridmap.explore import explore

    cfg = load_config(None, overrides=["world.path=apartment", "run.max_views=8", "run.seed=2"])
    res = explore(cfg)
    n = res.report["sensing_operations"]
    linked = {r.j for r in res.mapper.graph.factors if r.kind.value == "scan"}
    aligned = {r.j for r in res.mapper.graph.factors if r.kind.value == "align"}
    assert len(linked) >= n - 2, (linked, n)
    assert not linked & aligned
    assert res.report["factor_counts"]["scan"] >= len(linked)


def test_align_factor_modes_for_a_keyframe_no_scan_link_holds() -> None:
    """``slam.align_factor``: with no scan links at all (``slam.scan_links = 0``) and no loop closure yet,
    "pose" gives every aligned keyframe ALIGN's factor and the estimates leave the odometry chain; "none"
    leaves the odometry chain alone (every estimate is the previous one composed with the odometry);
    "heading" ties each aligned keyframe to its predecessor with the odometry's translation and ALIGN's
    heading change."""
    from hybridmap.config import ConfigError, load_config
    from hybridmap.explore import explore
    from hybridmap.mapper import MapperSettings

    def run(kind: str):
        over = ["world.path=apartment", "run.max_views=6", "run.seed=2", "slam.scan_links=0"]
        return explore(load_config(None, overrides=[*over, f"slam.align_factor={kind}"])).mapper

    def factors(mapper, kind: str) -> list:
        return [r for r in mapper.graph.factors if r.kind.value == kind]

    def off_chain(mapper) -> float:
        odo = factors(mapper, "odometry")
        assert len(odo) == len(mapper.poses) - 1
        gaps = [compose(mapper.poses[r.i], r.measurement)[:2] - mapper.poses[r.j][:2] for r in odo]
        return float(np.hypot(*np.array(gaps).T).max())

    pose = run("pose")
    aligned = {r.j for r in factors(pose, "align")}
    assert aligned == {k.index for k in pose.keyframes[1:] if k.align_ok} and len(aligned) >= 3
    assert off_chain(pose) > 1e-3
    none = run("none")
    assert not factors(none, "align") + factors(none, "loop")
    assert off_chain(none) < 1e-6
    heading = run("heading")
    odo = {r.j: r.measurement for r in factors(heading, "odometry")}
    head = factors(heading, "align")
    assert head and all(r.i == r.j - 1 and np.allclose(r.measurement[:2], odo[r.j][:2]) for r in head)
    assert all(r.covariance[0, 0] >= 1.0 for r in head)  # no pull on the position
    with pytest.raises(ConfigError, match="align_factor"):
        load_config(None, overrides=["slam.align_factor=maybe"])
    with pytest.raises(ValueError, match="align_factor"):
        MapperSettings(align_factor="maybe")


def test_covariance_scale_multiplies_icps_covariance_and_comes_from_the_config() -> None:
    """``slam.scan_link_covariance_scale`` reaches the mapper's linker, and a link's covariance is ICP's
    Gauss-Newton covariance times the scale plus the floor: the same match at scale 1 and at 4."""
    from hybridmap.config import ConfigError, load_config
    from hybridmap.explore import build_mapper_for

    cfg = load_config(None, overrides=["slam.scan_link_covariance_scale=1.5"])
    assert build_mapper_for(cfg, LASER.sensor_model(), 0.03).linker.params.covariance_scale == 1.5
    with pytest.raises(ConfigError, match="scan_link_covariance_scale"):
        load_config(None, overrides=["slam.scan_link_covariance_scale=0"])

    rng = np.random.default_rng(3)
    a = APARTMENT.auto_start_pose(rng, min_clearance=0.6)
    b = free_pose_near(APARTMENT, a, rng, 1.0)
    scans = [scan_points(LASER.scan(APARTMENT, p, rng)) for p in (a, b)]
    est = np.vstack((a, compose(b, [0.01, -0.01, np.deg2rad(0.2)])))
    covs = {}
    for scale in (1.0, 4.0):
        linker = ScanLinker(ScanLinkParams(covariance_scale=scale))
        for pts in scans:
            linker.add(pts)
        (link,) = linker.link(est, 1)
        covs[scale] = link.covariance - np.diag(np.square(linker.params.floor))
    assert np.allclose(covs[4.0], 4.0 * covs[1.0], rtol=1e-9, atol=0.0)
    assert np.linalg.eigvalsh(covs[1.0]).min() > 0


def test_link_covariance_is_neither_much_too_large_nor_too_small() -> None:
    """Over 60 apartment pairs up to 1.5 m apart (estimates off by up to 3 cm / 0.5 deg), the links' mean
    squared Mahalanobis error against the truth lies within a factor 10 of its chi-square mean of 3 for 3
    dof: a covariance claiming much less than the data hold fails the upper bound, one claiming far
    more than needed (which lets the odometry outweigh every link) the lower one. Measured: 0.71 at the
    default scale 4 (the bulk conservative, as docs/factor_calibration.md finds over whole runs)."""
    rng = np.random.default_rng(1)
    chi2 = []
    for seed in range(60):
        a, b, linker = _pair(APARTMENT, seed, 1.5)
        off = [rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), np.deg2rad(rng.uniform(-0.5, 0.5))]
        links = linker.link(np.vstack((a, compose(b, off))), 1)
        if links:
            chi2.append(_chi2(between(a, b), links[0].delta, links[0].covariance))
    assert len(chi2) >= 40
    assert 0.3 < float(np.mean(chi2)) < 30.0, np.mean(chi2)
