"""Pose tracking between sensing positions (slam/pose_tracker.py): UKF on (x, y, theta)."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from drivers.odometry import compose_covariance
from drivers.se2 import between, compose, wrap_angle
from slam.pose_tracker import (
    PoseTracker,
    body_to_vector_covariance,
    odometry_covariance,
    vector_to_body_covariance,
)

ALPHAS = (0.002, 0.0005, 0.0002, 0.0001)  # rad^2/rad, rad^2/m, m^2/m, m^2/rad
ZERO = np.zeros((3, 3))


def _drive(tracker: PoseTracker, increments, alphas=ALPHAS) -> None:
    for u in increments:
        tracker.predict(u, odometry_covariance(u, alphas) if alphas is not None else ZERO)


def _arc(n: int, step: float, turn: float) -> list[np.ndarray]:
    return [np.array([step, 0.0, turn])] * n


def test_predict_only_with_zero_noise_is_dead_reckoning():
    rng = np.random.default_rng(3)
    increments = [
        np.array([rng.uniform(-0.05, 0.1), rng.uniform(-0.02, 0.02), rng.uniform(-0.3, 0.3)])
        for _ in range(400)
    ]
    start = np.array([1.0, -2.0, 3.0])
    tracker = PoseTracker(start, ZERO)
    _drive(tracker, increments, alphas=None)
    expected = start
    for u in increments:
        expected = compose(expected, u)
    assert np.allclose(tracker.pose[:2], expected[:2], atol=1e-9)
    assert abs(wrap_angle(tracker.pose[2] - expected[2])) < 1e-9
    assert np.abs(tracker.covariance).max() < 1e-12
    delta, cov = tracker.relative_motion()
    assert np.allclose(delta[:2], between(start, expected)[:2], atol=1e-9)
    assert np.abs(cov).max() < 1e-12


def test_covariance_grows_with_distance():
    tracker = PoseTracker(np.zeros(3), np.diag([1e-6, 1e-6, 1e-6]))
    traces, dets = [], []
    for _ in range(20):
        _drive(tracker, _arc(10, 0.05, 0.0))  # 0.5 m at odometry rate
        traces.append(np.trace(tracker.covariance[:2, :2]))
        dets.append(np.linalg.det(tracker.covariance))
    assert np.all(np.diff(traces) > 0)
    assert np.all(np.diff(dets) > 0)
    # along-track and heading variances are linear in distance; cross-track grows faster (heading drift)
    cov = tracker.covariance
    assert cov[0, 0] == pytest.approx(1e-6 + ALPHAS[2] * 10.0, rel=0.05)
    assert cov[2, 2] == pytest.approx(1e-6 + 2 * ALPHAS[1] * 10.0, rel=0.05)  # rot1 and rot2
    assert cov[1, 1] > cov[0, 0]


def _compose_many(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise SE(2) composition a_k * b_k of (N, 3) arrays."""
    c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
    return np.stack(
        [
            a[:, 0] + c * b[:, 0] - s * b[:, 1],
            a[:, 1] + s * b[:, 0] + c * b[:, 1],
            wrap_angle(a[:, 2] + b[:, 2]),
        ],
        axis=1,
    )


def _expmap_many(xi: np.ndarray) -> np.ndarray:
    """Row-wise Pose2 exponential map of tangent vectors (vx, vy, omega), as gtsam.Pose2.Expmap."""
    w = xi[:, 2]
    small = np.abs(w) < 1e-9
    safe = np.where(small, 1.0, w)
    a = np.where(small, 1.0, np.sin(w) / safe)
    b = np.where(small, 0.0, (1.0 - np.cos(w)) / safe)
    return np.stack([a * xi[:, 0] - b * xi[:, 1], b * xi[:, 0] + a * xi[:, 1], w], axis=1)


def test_expmap_helper_matches_gtsam():
    xi = np.array([[0.3, -0.2, 0.7], [0.1, 0.05, 0.0]])
    expected = [gtsam.Pose2.Expmap(v) for v in xi]
    assert np.allclose(_expmap_many(xi), [[p.x(), p.y(), p.theta()] for p in expected])


def test_covariance_matches_monte_carlo_dead_reckoning():
    """The UKF covariance of a curved path agrees with sampled noisy dead reckoning (frames are right)."""
    start, start_cov = np.array([0.5, 0.2, 2.5]), np.diag([1e-4, 4e-4, 1e-3])
    increment = np.array([0.1, 0.0, 0.05])
    tracker = PoseTracker(start, start_cov)
    _drive(tracker, [increment] * 60)
    rng = np.random.default_rng(11)
    n = 20000
    poses = _compose_many(
        np.tile(start, (n, 1)), _expmap_many(rng.multivariate_normal(np.zeros(3), start_cov, n))
    )
    noise_cov = odometry_covariance(increment, ALPHAS)
    for _ in range(60):  # x <- x * (u * Exp(noise)): noise in the body frame at the increment
        noisy = _compose_many(
            np.tile(increment, (n, 1)), _expmap_many(rng.multivariate_normal(np.zeros(3), noise_cov, n))
        )
        poses = _compose_many(poses, noisy)
    assert np.allclose(tracker.pose[:2], poses[:, :2].mean(axis=0), atol=5e-3)  # the UKF mean is E[x, y]
    mean_heading = np.arctan2(np.sin(poses[:, 2]).mean(), np.cos(poses[:, 2]).mean())
    assert abs(wrap_angle(tracker.pose[2] - mean_heading)) < 5e-3
    offsets = poses - tracker.pose
    offsets[:, 2] = wrap_angle(offsets[:, 2])
    sampled = np.cov(offsets.T)  # map-frame (x, y, theta) covariance
    tracked = body_to_vector_covariance(tracker.covariance, tracker.pose[2])
    assert np.allclose(tracked, sampled, atol=0.05 * np.abs(sampled).max())
    assert np.allclose(np.diag(tracked), np.diag(sampled), rtol=0.1)


def test_alignment_update_pulls_to_the_measurement_and_shrinks_covariance():
    tracker = PoseTracker(np.zeros(3), np.diag([1e-4, 1e-4, 1e-4]))
    _drive(tracker, _arc(40, 0.05, 0.01))
    before = tracker.covariance
    measured = tracker.pose + np.array([0.08, -0.05, 0.03])
    align_cov = np.diag([1e-6, 1e-6, 1e-7])
    tracker.update_pose(measured, align_cov)
    assert np.allclose(tracker.pose, measured, atol=2e-3)
    after = tracker.covariance
    assert np.all(np.linalg.eigvalsh(before - after) > 0)  # shrinks in every direction
    assert np.all(np.diag(after) <= np.diag(align_cov) * 1.01)


def test_alignment_update_does_not_enter_the_odometry_factor():
    tracker = PoseTracker(np.zeros(3), ZERO)
    increments = _arc(20, 0.05, 0.02)
    _drive(tracker, increments)
    delta_before, cov_before = tracker.relative_motion()
    tracker.update_pose(tracker.pose + np.array([0.1, 0.1, 0.05]), np.diag([1e-4, 1e-4, 1e-4]))
    delta_after, cov_after = tracker.relative_motion()
    assert np.allclose(delta_before, delta_after) and np.allclose(cov_before, cov_after)


def test_mark_keyframe_returns_the_relative_motion_and_restarts():
    start = np.array([3.0, 1.0, -2.0])
    tracker = PoseTracker(start, np.diag([0.01, 0.01, 0.01]))
    first, second = _arc(15, 0.1, 0.04), _arc(10, 0.1, -0.03)
    _drive(tracker, first)
    delta, cov = tracker.mark_keyframe()
    fresh = PoseTracker(np.zeros(3), ZERO)  # the odometry factor excludes the start pose's uncertainty
    _drive(fresh, first)
    assert np.allclose(delta, fresh.pose, atol=1e-12)
    assert np.allclose(cov, fresh.covariance, atol=1e-12)
    _drive(tracker, second)
    _, cov2 = tracker.mark_keyframe()
    assert np.trace(cov2) < np.trace(cov)  # 1.0 m of motion since the keyframe, not 1.5 m
    assert np.allclose(tracker.relative_motion()[0], 0.0) and np.allclose(tracker.relative_motion()[1], 0.0)


def test_keyframe_deltas_chain_to_the_dead_reckoned_pose():
    start = np.array([3.0, 1.0, -2.0])
    tracker = PoseTracker(start, ZERO)
    pose = start
    for segment in (_arc(15, 0.1, 0.04), _arc(10, -0.1, -0.03), _arc(5, 0.0, 0.5)):
        _drive(tracker, segment, alphas=None)
        delta, _ = tracker.mark_keyframe()
        pose = compose(pose, delta)
    assert np.allclose(pose[:2], tracker.pose[:2], atol=1e-9)
    assert abs(wrap_angle(pose[2] - tracker.pose[2])) < 1e-9


def test_turning_through_pi_has_no_two_pi_error():
    cov0 = np.diag([1e-4, 1e-4, 4e-3])
    turn = _arc(20, 0.01, 0.01)  # +0.2 rad
    near_pi = PoseTracker(np.array([0.0, 0.0, np.pi - 0.1]), cov0)
    elsewhere = PoseTracker(np.array([0.0, 0.0, 0.3]), cov0)
    _drive(near_pi, turn)
    _drive(elsewhere, turn)
    assert near_pi.pose[2] == pytest.approx(-np.pi + 0.1, abs=1e-6)
    # same motion, same body-frame covariance, whatever the heading (no wrapping artefact)
    assert np.allclose(near_pi.covariance, elsewhere.covariance, atol=1e-9)
    assert near_pi.covariance[2, 2] < 0.01
    # a measurement just across the cut (+pi - 0.02 vs. the estimate -pi + 0.1) is 0.12 rad away, not 2 pi
    near_pi.update_pose(
        np.array([near_pi.pose[0], near_pi.pose[1], np.pi - 0.02]), np.diag([1e-4, 1e-4, 1e-6])
    )
    assert abs(wrap_angle(near_pi.pose[2] - (np.pi - 0.02))) < 5e-3
    assert near_pi.covariance[2, 2] < 1e-5


def test_reset_reanchors_the_map_filter():
    tracker = PoseTracker(np.zeros(3), ZERO)
    _drive(tracker, _arc(10, 0.1, 0.0))
    cov = np.diag([1e-3, 2e-3, 3e-4])
    tracker.reset(np.array([1.0, 2.0, 3.5]), cov)
    pose, prior_cov = tracker.align_prior()
    assert np.allclose(pose, [1.0, 2.0, wrap_angle(3.5)])
    assert np.allclose(prior_cov, cov)


def test_odometry_covariance_matches_sampled_thrun_model():
    a1, a2, a3, a4 = alphas = (0.01, 0.004, 0.003, 0.002)
    rng = np.random.default_rng(5)
    for u in (np.array([0.4, 0.1, 0.6]), np.array([-0.3, 0.05, -0.2]), np.array([0.0, 0.0, 1.0])):
        rot1 = np.arctan2(u[1], u[0])
        trans = np.hypot(u[0], u[1])
        if abs(rot1) > np.pi / 2:
            rot1, trans = wrap_angle(rot1 - np.pi), -trans
        rot2 = wrap_angle(u[2] - rot1)
        n = 20000
        r1 = rot1 + rng.normal(0, np.sqrt(a1 * abs(rot1) + a2 * abs(trans)), n)
        t = trans + rng.normal(0, np.sqrt(a3 * abs(trans) + a4 * (abs(rot1) + abs(rot2))), n)
        r2 = rot2 + rng.normal(0, np.sqrt(a1 * abs(rot2) + a2 * abs(trans)), n)
        samples = np.stack([t * np.cos(r1), t * np.sin(r1), wrap_angle(r1 + r2)], axis=1)
        local = np.array([gtsam.Pose2(*u).localCoordinates(gtsam.Pose2(*s)) for s in samples])
        cov = odometry_covariance(u, alphas)
        assert np.allclose(cov, np.cov(local.T), atol=0.05 * np.abs(cov).max())


def test_odometry_covariance_does_not_depend_on_the_rate():
    one_step = PoseTracker(np.zeros(3), ZERO)
    _drive(one_step, [np.array([1.0, 0.0, 0.0])])
    many_steps = PoseTracker(np.zeros(3), ZERO)
    _drive(many_steps, _arc(50, 0.02, 0.0))
    for k in (0, 2):  # along-track and heading variances add up linearly
        assert many_steps.covariance[k, k] == pytest.approx(one_step.covariance[k, k], rel=1e-4)


def test_frame_conversions_are_inverse():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(3, 3))
    cov = a @ a.T
    assert np.allclose(vector_to_body_covariance(body_to_vector_covariance(cov, 2.2), 2.2), cov)
    rotated = body_to_vector_covariance(np.diag([4.0, 1.0, 0.1]), np.pi / 2)
    assert np.allclose(rotated, np.diag([1.0, 4.0, 0.1]))  # body x along map y


def test_the_mapper_tracks_between_sensing_operations_and_catches_up_the_rest():
    """``Mapper.predict`` feeds the tracker at odometry rate; ``add`` takes ALIGN's prior from it, catches
    up odometry nobody fed, and its odometry factor is the tracker's relative motion."""
    from drivers.laser import LaserModel
    from drivers.odometry import OdometryModel
    from drivers.world_files import bundled_world
    from hybridmap.local_model import LocalModelParams
    from hybridmap.mapper import Mapper, MapperSettings

    world, laser = bundled_world("apartment"), LaserModel()
    rng = np.random.default_rng(0)
    start = world.auto_start_pose(1)
    odo = OdometryModel()
    mapper = Mapper(
        laser.sensor_model(), LocalModelParams(eps=0.03), MapperSettings(align=False, pose_graph=False), odo
    )
    mapper.add(laser.scan(world, start, rng), start, first_pose=start)
    legs = [np.array([0.3, 0.0, 0.2]), np.array([0.2, 0.05, -0.1])]
    for u in legs[:1]:  # only the first leg is fed: the second is caught up from the odometry poses
        mapper.predict(u)
    odom = compose(compose(start, legs[0]), legs[1])
    mapper.add(laser.scan(world, start, rng), odom)
    # no ALIGN: the tracked prediction (the UKF's mean of the uncertain motion differs from the composed
    # mean by second-order terms, micrometres here)
    np.testing.assert_allclose(mapper.poses[-1], odom, atol=1e-4)
    # the tracker restarted at the estimate, with the prediction's uncertainty (ALIGN did not hold)
    np.testing.assert_allclose(mapper.tracker.pose, mapper.poses[-1], atol=1e-12)
    expect = compose_covariance(odo.covariance(legs[0]), legs[1], odo.covariance(legs[1]))
    np.testing.assert_allclose(mapper.tracker.covariance, expect, rtol=0.05, atol=1e-7)


def _kalman_update(x, p, z, r):
    """The linear Kalman update of a direct pose measurement (the reference for the UKF's)."""
    k = p @ np.linalg.inv(p + r)
    y = np.subtract(z, x)
    y[2] = wrap_angle(y[2])
    return x + k @ y, (np.eye(3) - k) @ p


@pytest.mark.parametrize("heading", [0.3, 3.05])  # the second one across +-pi
def test_two_updates_without_a_predict_between_them_are_sequential_kalman_updates(heading):
    """A heading measurement (a turn on the spot) and then a full pose measurement (the scan match that
    follows), with no odometry between them: the second must fuse against the first's posterior, as the
    linear Kalman filter does (filterpy's update reuses the last predict's sigma points otherwise)."""
    tracker = PoseTracker(np.array([1.0, 2.0, heading]), np.diag([1e-4, 1e-4, 1e-4]))
    _drive(tracker, [np.array([0.0, 0.0, 2.7])])  # a turn on the spot: heading variance ~ 5e-3
    x, p = tracker.pose, body_to_vector_covariance(tracker.covariance, tracker.pose[2])
    z1, r1 = x + np.array([0.0, 0.0, 0.12]), np.diag([1.0, 1.0, 2e-4])
    z2, r2 = x + np.array([0.01, -0.02, 0.1]), np.diag([3e-5, 3e-5, 1.4e-5])
    for z, r in ((z1, r1), (z2, r2)):
        tracker.update_pose(z, vector_to_body_covariance(r, z[2]))
        x, p = _kalman_update(x, p, z, r)
    assert np.allclose(tracker.pose[:2], x[:2], atol=1e-6)
    assert abs(wrap_angle(tracker.pose[2] - x[2])) < 1e-6
    cov = body_to_vector_covariance(tracker.covariance, tracker.pose[2])
    assert np.allclose(cov, p, rtol=1e-4, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
