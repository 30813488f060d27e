"""The odometry model (Thrun et al., Table 5.6) and of the simulated robot's motion
covariance and collision checks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import box

from drivers.odometry import OdometryModel
from drivers.robot import SimulatedRobot
from drivers.se2 import between
from drivers.world import World

OPEN = World.from_geometry("open", box(0, 0, 40, 40))


@pytest.mark.parametrize("angle", [0.5 * np.pi, 1.5 * np.pi, 2.0 * np.pi, -3.0 * np.pi])
def test_turn_covariance_matches_the_turn_made(angle: float) -> None:
    """A turn in place by more than pi: the wheels turn by ``angle`` (alpha1 * angle^2 of heading
    variance, alpha4 * angle^2 of translation), which MotionResult.odom_covariance must say, not the
    covariance of the wrapped increment (zero for a full turn)."""
    m = OdometryModel(min_std=(0.0, 0.0, 0.0))
    xis, cov = [], None
    for seed in range(1500):
        res = SimulatedRobot(OPEN, (20.0, 20.0, 0.0), odometry_model=m, seed=seed).turn(angle)
        xis.append(between(res.odom_delta, between(res.true_start, res.true_end)))
        cov = res.odom_covariance
    emp = np.cov(np.array(xis).T)
    assert cov[2, 2] == pytest.approx(m.alpha1 * angle**2)
    assert np.trace(cov[:2, :2]) == pytest.approx(m.alpha4 * angle**2)
    scale = np.sqrt(np.outer(np.diag(cov), np.diag(cov))) + 1e-9 * np.diag(cov).max()
    assert np.abs((emp - cov) / scale).max() < 0.12, (emp, cov)


def test_table_5_6_variances_in_closed_form() -> None:
    """Straight 2 m: heading variance 2 alpha2 trans^2 (rot1 and rot2 each alpha2 trans^2), along-track
    alpha3 trans^2, cross-track alpha2 trans^2 * trans^2 (rot1's heading error times the distance)."""
    m = OdometryModel(alpha1=0.0, alpha2=0.02**2, alpha3=0.03**2, alpha4=0.0, min_std=(0.0, 0.0, 0.0))
    c = m.covariance(np.array([2.0, 0.0, 0.0]), frame="start")
    np.testing.assert_allclose(np.diag(c), [0.03**2 * 4, 0.02**2 * 4 * 4, 2 * 0.02**2 * 4], rtol=1e-12)
    t = OdometryModel(alpha1=0.05**2, alpha2=0.0, alpha3=0.0, alpha4=0.01**2, min_std=(0.0, 0.0, 0.0))
    c = t.covariance(np.array([0.0, 0.0, 1.0]), frame="start")
    np.testing.assert_allclose(np.diag(c), [0.01**2, 0.0, 0.05**2], rtol=1e-12, atol=1e-18)


def _world_with_obstacles_and_glass(rng: np.random.Generator) -> World:
    free = box(0, 0, 10, 8)
    for _ in range(int(rng.integers(0, 5))):
        c = rng.uniform(1, 9, 2)
        free = free.difference(box(*(c - rng.uniform(0.03, 0.8, 2)), *(c + rng.uniform(0.03, 0.8, 2))))
    x = rng.uniform(2, 8)
    return World.from_geometry("obstacles", free, glass=[[[x, 0.0], [x, 8.0]]])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), radius=st.floats(0.02, 0.4))
def test_straight_leg_never_touches_a_barrier_and_stops_at_contact(seed: int, radius: float) -> None:
    """One waypoint = one turn on the spot then one straight true leg (Table 5.6's rot1, trans): the disc
    swept along it touches no wall, obstacle or glass; on a collision it stopped contact_margin before
    the contact (a little further along the leg it touches)."""
    rng = np.random.default_rng(seed)
    world = _world_with_obstacles_and_glass(rng)
    start = world.sample_free_points(rng, 1, min_clearance=radius + 1e-3, largest_only=False)[0]
    robot = SimulatedRobot(world, (*start, rng.uniform(-np.pi, np.pi)), radius=radius, seed=seed)
    for _ in range(3):
        res = robot.move_along([robot.odom_pose[:2] + rng.uniform(-4, 4, 2)])
        a, b = res.true_start[:2], res.true_end[:2]
        assert world.segment_is_free(a, b, radius)
        assert res.distance == pytest.approx(np.hypot(*(b - a)), abs=1e-12)
        if res.collided:
            d = (b - a) / max(np.hypot(*(b - a)), 1e-300)
            beyond = b + (robot.contact_margin + 1e-6) * d
            assert res.distance < 1e-9 or not world.segment_is_free(a, beyond, radius)


@pytest.mark.parametrize("heading", [0.0, 0.3, -0.4])
def test_a_reversing_robot_has_not_turned_round(heading: float) -> None:
    """A 2 mm move backwards (the Intel log has 8 in 168 increments): its covariance is a forward move's
    of the same length, not that of two turns by about pi (alpha1 pi^2 each, a heading sd of 0.22 rad);
    and sampling it reverses the robot with a spread that covariance describes (Monte-Carlo)."""
    m = OdometryModel(min_std=(0.0, 0.0, 0.0))
    back = np.array([-0.002 * np.cos(heading), -0.002 * np.sin(heading), 0.01])
    fwd = back * np.array([-1.0, -1.0, 1.0])
    rot1, trans, _ = m.decompose(back)
    assert trans < 0 and abs(rot1) <= np.pi / 2
    np.testing.assert_allclose(m.compose_motion(*m.decompose(back)), back, atol=1e-15)
    sd_back = np.sqrt(np.diag(m.covariance(back)))
    sd_fwd = np.sqrt(np.diag(m.covariance(fwd)))
    np.testing.assert_allclose(sd_back, sd_fwd, rtol=1e-9)
    assert sd_back[2] < 0.05
    rng = np.random.default_rng(3)
    xi = np.array([between(back, m.sample(back, rng)) for _ in range(4000)])
    sd_mc = xi.std(axis=0)
    np.testing.assert_allclose(sd_mc[[0, 2]], sd_back[[0, 2]], rtol=0.1)


def test_reversing_drives_backwards_with_a_drives_noise() -> None:
    """SimulatedRobot.reverse: the robot ends about the distance behind where it stood, facing the same
    way; its odometry says so; and the spread of where it ends is what the covariance it reports says
    (Monte-Carlo), a drive's, not a turn's."""
    m = OdometryModel(min_std=(0.0, 0.0, 0.0))
    xis, cov = [], None
    for seed in range(1500):
        res = SimulatedRobot(OPEN, (20.0, 20.0, 0.5), odometry_model=m, seed=seed).reverse(1.0)
        assert not res.collided
        np.testing.assert_allclose(res.odom_delta, [-1.0, 0.0, 0.0], atol=1e-12)
        xis.append(between(res.odom_delta, between(res.true_start, res.true_end)))
        cov = res.odom_covariance
    xis = np.array(xis)
    np.testing.assert_allclose(xis.mean(axis=0), 0.0, atol=4e-3)
    np.testing.assert_allclose(xis.std(axis=0), np.sqrt(np.diag(cov)), rtol=0.1, atol=1e-4)
    assert np.sqrt(cov[2, 2]) < 0.02  # a drive's heading spread (alpha2), not a turn round's
