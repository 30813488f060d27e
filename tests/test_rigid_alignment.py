"""The rigid fit of an estimated trajectory onto the truth (hybridmap.metrics.rigid_alignment) and the
safe area outside the free space once the map is moved by it (run_report.outside_after): a map rotated
about its start as a whole (the heading of the first, blind moves) is not misregistered."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import shapely.affinity
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.se2 import transform_points
from drivers.world_files import bundled_world
from hybridmap.metrics import rigid_alignment, trajectory_error
from hybridmap.run_report import outside_after

poses = st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(-np.pi + 1e-3, np.pi - 1e-3)).map(
    np.array
)


@settings(max_examples=60, deadline=None)
@given(motion=poses, seed=st.integers(0, 10_000), n=st.integers(2, 60))
def test_recovers_a_known_rigid_motion(motion, seed, n):
    """Positions moved by a rigid motion: the fit returns that motion, and moving the estimate by it
    leaves no error (whatever the spread and the number of positions)."""
    rng = np.random.default_rng(seed)
    truth = rng.uniform(-15, 15, (n, 2))
    if np.ptp(truth, axis=0).max() < 0.1:
        return
    # est is the truth seen from the frame `motion`: transform_points(motion, est) == truth
    c, s = np.cos(motion[2]), np.sin(motion[2])
    est = (truth - motion[:2]) @ np.array([[c, -s], [s, c]])
    fit = rigid_alignment(est, truth)
    assert np.allclose(transform_points(fit, est), truth, atol=1e-8)
    assert fit[:2] == pytest.approx(motion[:2], abs=1e-7)
    assert np.cos(fit[2] - motion[2]) == pytest.approx(1.0, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_fit_is_least_squares(seed):
    """With noise no rigid motion near the fit does better (the fit is the least-squares optimum)."""
    rng = np.random.default_rng(seed)
    truth = rng.uniform(-10, 10, (30, 2))
    est = truth + rng.normal(0, 0.2, truth.shape)
    fit = rigid_alignment(est, truth)

    def cost(p):
        return float(np.sum((transform_points(p, est) - truth) ** 2))

    best = cost(fit)
    for d in rng.normal(0, [0.05, 0.05, 0.01], (50, 3)):
        assert cost(fit + d) >= best - 1e-9


def test_degenerate_inputs():
    """One position: the translation onto it; none: identity; mismatched lengths: a clear error."""
    assert rigid_alignment(np.array([[1.0, 2.0]]), np.array([[3.0, -1.0]])) == pytest.approx([2.0, -3.0, 0.0])
    assert rigid_alignment(np.zeros((0, 2)), np.zeros((0, 2))) == pytest.approx(np.zeros(3))
    with pytest.raises(ValueError, match="3 estimated positions against 2"):
        rigid_alignment(np.zeros((3, 2)), np.zeros((2, 2)))


def test_rotated_trajectory_error_is_the_frame_not_the_map():
    """A square tour rotated 1 deg about its start: tens of cm of ATE in the map frame, none after the
    fit, which reports the 1 deg."""
    side = np.linspace(0, 20, 21)
    xy = np.concatenate([np.c_[side, 0 * side], np.c_[20 + 0 * side, side], np.c_[side[::-1], 20 + 0 * side]])
    truth = np.c_[xy, np.zeros(len(xy))]
    rot = np.deg2rad(1.0)
    c, s = np.cos(rot), np.sin(rot)
    est = np.c_[xy @ np.array([[c, s], [-s, c]]), np.full(len(xy), rot)]
    te = trajectory_error(est, truth)
    assert te["ate_rmse_m"] > 0.2
    assert te["ate_aligned_rmse_m"] == pytest.approx(0.0, abs=1e-9)
    assert te["alignment_deg"] == pytest.approx(-1.0, abs=1e-9)


def test_outside_after_moves_the_region_back():
    """The free space of a bundled world, rotated 1.5 deg about a point and shifted: outside the true free
    space in the world frame, not once moved back by the rigid fit of points moved the same way."""
    world = bundled_world("apartment")
    free = world.free
    motion = np.array([0.3, -0.2, np.deg2rad(1.5)])  # map frame -> world frame is its inverse
    c, s = np.cos(motion[2]), np.sin(motion[2])
    # the map: the world seen in a frame off by `motion` (map = inverse(motion) applied to world)
    mapped = shapely.affinity.affine_transform(
        shapely.affinity.translate(free, -motion[0], -motion[1]), [c, s, -s, c, 0.0, 0.0]
    )
    truth_xy = np.array(world.sample_free_points(np.random.default_rng(1), 40, min_clearance=0.3))
    est_xy = (truth_xy - motion[:2]) @ np.array([[c, -s], [s, c]])
    fit = rigid_alignment(est_xy, truth_xy)
    raw = mapped.difference(free).area / mapped.area
    aligned = outside_after(mapped, world, fit) / mapped.area
    assert raw > 0.01
    assert aligned < 1e-6
    assert outside_after(shapely.Polygon(), world, fit) == 0.0
