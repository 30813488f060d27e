"""Odometry motion model and the simulated robot: drift, collisions, sensing, reproducibility."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import box

from drivers.laser import LaserModel
from drivers.odometry import OdometryModel
from drivers.robot import SimulatedRobot
from drivers.se2 import between, compose, wrap_angle
from drivers.world import World
from drivers.world_files import bundled_world

OPEN = World.from_geometry("open", box(0, 0, 40, 40))
ROOM = World.from_geometry("room", box(0, 0, 4, 4))


# -- odometry model ------------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(dx=st.floats(-3, 3), dy=st.floats(-3, 3), dth=st.floats(-3.1, 3.1))
def test_decompose_compose_roundtrip(dx: float, dy: float, dth: float) -> None:
    delta = np.array([dx, dy, dth])
    back = OdometryModel.compose_motion(*OdometryModel.decompose(delta))
    np.testing.assert_allclose(back[:2], delta[:2], atol=1e-9)
    assert np.cos(back[2] - dth) == pytest.approx(1.0)


def test_noiseless_sample_is_exact() -> None:
    m = OdometryModel.noiseless()
    delta = np.array([1.0, 0.5, 0.7])
    np.testing.assert_allclose(m.sample(delta, 0), delta, atol=1e-12)
    assert m.is_noiseless and not OdometryModel().is_noiseless
    with pytest.raises(ValueError, match=r"alpha1 must be >= 0, got -1\.0"):
        OdometryModel(alpha1=-1.0)
    for bad in ((-1.0, 0.0, 0.0), (0.0, float("nan"), 0.0), (0.1, 0.1)):
        with pytest.raises(ValueError, match=r"min_std must be three numbers >= 0"):
            OdometryModel(min_std=bad)


@pytest.mark.parametrize("frame", ["start", "end"])
def test_covariance_matches_monte_carlo(frame: str) -> None:
    m = OdometryModel(alpha1=0.03**2, alpha2=0.02**2, alpha3=0.03**2, alpha4=0.02**2, min_std=(0, 0, 0))
    delta = np.array([1.2, 0.4, 0.6])
    rng = np.random.default_rng(0)
    samples = np.array([m.sample(delta, rng) for _ in range(20000)])
    if frame == "start":
        err = samples - delta
        err[:, 2] = wrap_angle(err[:, 2])
    else:  # noisy = delta * Exp(xi): xi ~ between(delta, noisy) to first order
        err = np.array([between(delta, s) for s in samples])
    emp = np.cov(err.T)
    cov = m.covariance(delta, frame=frame)
    assert np.allclose(emp, cov, rtol=0.1, atol=2e-5), (emp, cov)
    assert np.all(np.linalg.eigvalsh(cov) > 0)


def test_covariance_floor_and_growth() -> None:
    m = OdometryModel()
    c0 = m.covariance(np.zeros(3))
    np.testing.assert_allclose(c0, np.diag(np.square(m.min_std)))
    c1 = m.covariance(np.array([1.0, 0, 0]))
    c4 = m.covariance(np.array([4.0, 0, 0]))
    assert c4[0, 0] > 10 * (c1[0, 0] - c0[0, 0])  # variance grows with the square of the distance
    assert c1[0, 0] == pytest.approx(m.alpha3 * 1.0 + m.min_std[0] ** 2)
    with pytest.raises(ValueError, match="frame must be 'end' or 'start', got 'world'"):
        m.covariance(np.zeros(3), frame="world")


def test_chained_covariance_matches_monte_carlo() -> None:
    """MotionResult.odom_covariance (propagated over the steps of a path) is the covariance of the error
    xi with true_delta = odom_delta * Exp(xi): what a BetweenFactorPose2 on odom_delta needs."""
    path = np.array([[21.0, 20.0], [21.5, 21.0], [20.5, 21.5]])
    xis, covs = [], []
    for seed in range(3000):
        robot = SimulatedRobot(OPEN, (20.0, 20.0, 0.0), seed=seed)
        res = robot.move_along(path, final_heading=0.5)
        true_delta = between(res.true_start, res.true_end)
        xis.append(between(res.odom_delta, true_delta))
        covs.append(res.odom_covariance)
    emp = np.cov(np.array(xis).T)
    cov = covs[0] - np.diag(np.square(OdometryModel().min_std))
    np.testing.assert_allclose(covs[0], covs[-1])  # depends on the commanded motion only
    np.testing.assert_allclose(emp, cov, rtol=0.15, atol=3e-6)


# -- robot -------------------------------------------------------------------------------------------------


def test_zero_noise_odometry_equals_truth() -> None:
    world = bundled_world("apartment")
    start = world.auto_start_pose(0)
    robot = SimulatedRobot(world, start, odometry_model=OdometryModel.noiseless(), seed=1, sensing="quarters")
    res = robot.move_along(start[:2] + np.array([[0.3, 0.0], [0.3, 0.3]]), final_heading=1.0)
    assert not res.collided and res.waypoints_reached == 2
    np.testing.assert_allclose(robot.true_pose, robot.odom_pose, atol=1e-12)
    np.testing.assert_allclose(res.odom_delta, between(res.odom_start, res.odom_end))
    np.testing.assert_allclose(res.true_end, robot.true_pose)
    assert res.distance == pytest.approx(0.6)
    assert robot.true_pose[2] == pytest.approx(1.0)
    for r in robot.sense():
        np.testing.assert_allclose(r.odom_pose, r.true_pose, atol=1e-12)
    np.testing.assert_allclose(robot.true_pose, robot.odom_pose, atol=1e-12)


def _final_error(seed: int, length: float) -> float:
    robot = SimulatedRobot(OPEN, (2.0, 20.0, 0.0), seed=seed)
    path = np.column_stack((2.0 + np.arange(1, int(length) + 1), np.full(int(length), 20.0)))
    robot.move_along(path)
    return float(np.hypot(*(robot.true_pose[:2] - robot.odom_pose[:2])))


def test_odometry_error_grows_with_distance() -> None:
    e2 = np.array([_final_error(s, 2) for s in range(200)])
    e8 = np.array([_final_error(s, 8) for s in range(200)])
    e32 = np.array([_final_error(s, 32) for s in range(200)])
    assert e2.mean() > 0.005  # there is drift ...
    assert e8.mean() > 2 * e2.mean()  # ... and it grows with distance
    assert e32.mean() > 2 * e8.mean()


def test_heading_error_grows_with_rotation() -> None:
    def err(seed: int, turns: int) -> float:
        robot = SimulatedRobot(OPEN, (20.0, 20.0, 0.0), seed=seed)
        for _ in range(turns):
            robot.turn(np.pi / 2)
        return abs(float(wrap_angle(robot.true_pose[2] - robot.odom_pose[2])))

    one = np.mean([err(s, 1) for s in range(300)])
    sixteen = np.mean([err(s, 16) for s in range(300)])
    assert one == pytest.approx(0.05 * np.pi / 2 * np.sqrt(2 / np.pi), rel=0.15)  # E|N(0, s)| = s sqrt(2/pi)
    assert sixteen == pytest.approx(4 * one, rel=0.2)  # random walk: sqrt(16) times larger


def test_collision_stops_before_the_wall() -> None:
    robot = SimulatedRobot(ROOM, (2.0, 2.0, 0.0), radius=0.2, odometry_model=OdometryModel.noiseless())
    res = robot.move_along([[10.0, 2.0], [10.0, 10.0]])
    assert res.collided and res.waypoints_reached == 0
    assert robot.true_pose[0] == pytest.approx(4.0 - 0.2 - robot.contact_margin, abs=1e-9)
    assert ROOM.clearance(robot.true_pose[:2]) > robot.radius
    np.testing.assert_allclose(robot.odom_pose, robot.true_pose, atol=1e-12)  # encoders counted what happened
    assert res.distance == pytest.approx(1.8 - robot.contact_margin)
    # pushing again: no motion, collision again; moving away works
    again = robot.move_along([[10.0, 2.0]])
    assert again.collided and again.distance == pytest.approx(0.0, abs=1e-9)
    away = robot.move_along([[2.0, 2.0]])
    assert not away.collided and robot.true_pose[0] == pytest.approx(2.0)
    assert robot.collisions == 2


def test_glass_stops_the_robot_with_noise() -> None:
    world = bundled_world("glass_door")
    for seed in range(10):
        robot = SimulatedRobot(world, (3.0, 2.0, 0.0), radius=0.2, seed=seed)
        res = robot.move_along([[8.0, 2.0]])
        assert res.collided
        assert robot.true_pose[0] < 5.05 - 0.2
        assert world.clearance(robot.true_pose[:2]) > 0.2


def test_same_seed_same_run() -> None:
    world = bundled_world("house")
    start = world.auto_start_pose(3)

    def run(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        robot = SimulatedRobot(world, start, seed=seed)
        robot.move_along(start[:2] + np.array([[0.4, 0.1], [0.2, 0.5]]))
        ranges = np.concatenate([r.scan.ranges for r in robot.sense()])
        return robot.true_pose, robot.odom_pose, ranges

    a, b, c = run(11), run(11), run(12)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], c[0])


def test_sense_modes_and_clock() -> None:
    world = bundled_world("loop_lab")
    start = np.array([12.5, 3.925, 0.0])
    full = SimulatedRobot(world, start, seed=0)
    (r,) = full.sense()
    assert r.scan.n == 360 and r.scan.is_full_circle
    np.testing.assert_allclose(r.odom_pose, start)
    np.testing.assert_allclose(r.true_pose, start)
    quarters = SimulatedRobot(world, start, seed=0, sensing="quarters", laser=LaserModel(n_beams=360))
    readings = quarters.sense()
    assert len(readings) == 4
    t = [x.scan.timestamp for x in readings]
    assert all(b > a for a, b in pairwise(t))
    for k, x in enumerate(readings):
        assert x.scan.fov == pytest.approx(np.pi * 360 / 359)
        assert np.cos(x.odom_pose[2] - k * np.pi / 2) == pytest.approx(1.0)  # odometry: exact 90-deg turns
        assert np.hypot(*(x.true_pose[:2] - start[:2])) < 0.1
    # the true headings differ from the odometry ones (noisy turns)
    assert any(abs(wrap_angle(x.true_pose[2] - x.odom_pose[2])) > 1e-6 for x in readings[1:])
    # a laser mounted ahead of the centre
    off = SimulatedRobot(world, start, seed=0, laser_offset=(0.1, 0.0, 0.0))
    np.testing.assert_allclose(off.sense()[0].odom_pose, compose(start, [0.1, 0, 0]))


def test_bad_start_pose() -> None:
    with pytest.raises(ValueError, match="collision"):
        SimulatedRobot(ROOM, (0.1, 2.0, 0.0), radius=0.2)
    with pytest.raises(ValueError, match="collision"):
        SimulatedRobot(ROOM, (5.0, 2.0, 0.0))
    with pytest.raises(ValueError, match="sensing"):
        SimulatedRobot(ROOM, (2.0, 2.0, 0.0), sensing="sideways")
