"""The anchor of ALIGN's factor (hybridmap.align_anchor, ``slam.align_factor = "anchored"``): the earlier
keyframe whose walls hold the new scan's wall points at ALIGN's pose, on simulated scans of the bundled
apartment; a keyframe whose estimate is a few degrees off is not chosen, the vote does not depend on the
map frame, and its count is the brute-force count of points near the walls."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sim_poses import free_pose_near

from drivers.laser import LaserModel
from drivers.se2 import compose, transform_points
from drivers.world_files import bundled_world
from hybridmap.align_anchor import wall_owner
from hybridmap.local_model import LocalModelParams, build_local_model

LASER = LaserModel(r_max=5.5, n_beams=360, range_sigma=0.01)
APARTMENT = bundled_world("apartment")
PARAMS = LocalModelParams(eps=0.03)
SETTINGS = settings(
    max_examples=15, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


def _scene(seed: int):
    """A keyframe pose, a new pose up to 1 m from it, both local models."""
    rng = np.random.default_rng(seed)
    a = APARTMENT.auto_start_pose(rng, min_clearance=0.6)
    b = free_pose_near(APARTMENT, a, rng, 1.0)
    local = [build_local_model(LASER.scan(APARTMENT, p, rng), LASER.sensor_model(), PARAMS) for p in (a, b)]
    return a, b, local[0], local[1]


def _brute_count(points: np.ndarray, segments: np.ndarray, tol: float) -> int:
    a, b = segments[:, 0], segments[:, 1]
    d = b - a
    t = np.clip(
        np.einsum("pkj,kj->pk", points[:, None, :] - a[None], d) / np.maximum((d * d).sum(axis=1), 1e-12),
        0,
        1,
    )
    closest = a[None] + t[..., None] * d[None]
    return int((np.hypot(*(points[:, None, :] - closest).transpose(2, 0, 1)).min(axis=1) <= tol).sum())


@SETTINGS
@given(seed=st.integers(0, 5_000), off_deg=st.floats(2.0, 5.0), sign=st.sampled_from([-1.0, 1.0]))
def test_the_keyframe_off_by_degrees_is_not_the_anchor(seed: int, off_deg: float, sign: float) -> None:
    """Two earlier keyframes saw the same walls from the same place: one's estimate is right, the
    other's (the later, the predecessor) is 2-5 deg off. The new scan, at its true pose, lies on the
    right one's walls: that one is the anchor, although ties go to the later keyframe."""
    a, b, local_a, local_b = _scene(seed)
    points = transform_points(b, local_b.wall_points())
    off = compose(a, [0.0, 0.0, sign * np.deg2rad(off_deg)])
    owner = wall_owner(points, [(0, a, local_a.wall_segments()), (1, off, local_a.wall_segments())])
    if owner is None:  # the two scans share too little wall
        return
    assert owner[0] == 0, owner
    same = wall_owner(points, [(0, a, local_a.wall_segments()), (1, a, local_a.wall_segments())])
    assert same == (1, owner[1])  # a tie: the later keyframe


@SETTINGS
@given(seed=st.integers(0, 5_000), x=st.floats(-20, 20), y=st.floats(-20, 20), th=st.floats(-np.pi, np.pi))
def test_the_vote_does_not_depend_on_the_map_frame(seed: int, x: float, y: float, th: float) -> None:
    """Moving the scan points and every candidate's pose by one rigid motion changes neither the anchor
    nor its count, and the count is the number of points within ``tol`` of that candidate's walls."""
    a, b, local_a, local_b = _scene(seed)
    g = np.array([x, y, th])
    points = transform_points(b, local_b.wall_points())
    cands = [(0, a, local_a.wall_segments()), (1, compose(a, [0.2, 0.0, 0.05]), local_a.wall_segments())]
    owner = wall_owner(points, cands, min_points=0)
    moved = wall_owner(
        transform_points(g, points), [(k, compose(g, p), s) for k, p, s in cands], min_points=0
    )
    assert owner is not None and moved is not None
    assert moved[0] == owner[0] and abs(moved[1] - owner[1]) <= 1  # a point exactly at tol may flip
    _, pose, segs = cands[owner[0]]
    assert abs(owner[1] - _brute_count(points, transform_points(pose, segs), 0.05)) <= 1


def test_no_anchor_without_enough_points_on_a_candidate() -> None:
    """Points far from every candidate's walls, or no points at all: no anchor."""
    a, _, local_a, _ = _scene(3)
    far = transform_points(a, local_a.wall_points()) + 50.0
    assert wall_owner(far, [(0, a, local_a.wall_segments())]) is None
    assert wall_owner(np.zeros((0, 2)), [(0, a, local_a.wall_segments())]) is None
    assert wall_owner(far - 50.0, [(0, a, np.zeros((0, 2, 2)))]) is None


def test_the_mapper_ties_alignment_to_the_keyframe_whose_walls_it_matched() -> None:
    """``slam.align_factor = "anchored"`` with no scan links: every ALIGN factor carries the heading only
    (no pull on the position) and relates the keyframe to an earlier one, whose estimated heading plus
    the factor's heading change is ALIGN's heading; the last keyframe's anchor holds its walls."""
    from hybridmap.config import load_config
    from hybridmap.explore import explore

    over = ["world.path=apartment", "run.max_views=8", "run.seed=2", "slam.scan_links=0"]
    mapper = explore(load_config(None, overrides=[*over, "slam.align_factor=anchored"])).mapper
    align = [r for r in mapper.graph.factors if r.kind.value == "align"]
    assert len(align) >= 3
    assert all(r.i < r.j and r.covariance[0, 0] >= 1.0 for r in align)
    # the estimates satisfy the heading factors they were optimised with (within a few sigma)
    poses = mapper.poses
    for r in align:
        gap = (poses[r.j, 2] - poses[r.i, 2] - r.measurement[2] + np.pi) % (2 * np.pi) - np.pi
        assert abs(gap) < 4 * np.sqrt(r.covariance[2, 2]) + np.deg2rad(0.5), (r.i, r.j, np.rad2deg(gap))
    j = mapper.n - 1
    anchor = mapper._wall_anchor(j, poses[j])
    assert anchor is not None and anchor < j


def test_config_rejects_a_non_positive_inflation() -> None:
    from hybridmap.config import ConfigError, load_config

    with pytest.raises(ConfigError, match="align_factor_inflation"):
        load_config(None, overrides=["slam.align_factor_inflation=0"])


def test_inflation_scales_the_data_part_of_the_align_factor() -> None:
    """``slam.align_factor_inflation``: the first ALIGN factor of the same run (same scans, same ALIGN
    result) has the floor plus the inflation times ALIGN's own heading variance."""
    from hybridmap.config import load_config
    from hybridmap.explore import explore
    from hybridmap.mapper import MapperSettings

    floor = MapperSettings().align_floor[2, 2]
    over = ["world.path=apartment", "run.max_views=3", "run.seed=2", "slam.scan_links=0"]

    def first(inflation: float):
        cfg = load_config(None, overrides=[*over, f"slam.align_factor_inflation={inflation}"])
        return next(r for r in explore(cfg).mapper.graph.factors if r.kind.value == "align")

    base, inflated = first(1.0), first(25.0)
    assert (base.i, base.j) == (inflated.i, inflated.j)
    assert base.covariance[2, 2] > floor
    assert inflated.covariance[2, 2] - floor == pytest.approx(
        25.0 * (base.covariance[2, 2] - floor), rel=1e-6
    )
