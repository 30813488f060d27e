"""``slam.reanchor`` (``MapperSettings.reanchor``): the walls of a keyframe placed by the odometry alone
are no reference for ALIGN where anchored walls hold the view, and the next keyframe, tied by its scan
links only to that one, gets ALIGN's factor from the walls that hold it.

Simulated scans of the bundled apartment with exact odometry except at keyframe ``LOOSE``, whose
odometry turns by 3 deg and whose ALIGN is made to fail (a view in a hall wider than the range, in
the benchmark's largest plan): beyond the links' 1 deg gate, nothing ties it. The next keyframes lie
near it: without the option the next one's ALIGN, on a model that holds the loose walls, and its one
scan link (to the loose keyframe) carry the error on; with it, that keyframe is held on the others."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from sim_poses import free_pose_near

from drivers.laser import LaserModel
from drivers.se2 import between, compose, wrap_angle
from drivers.world_files import bundled_world
from hybridmap.local_model import LocalModelParams
from hybridmap.mapper import Mapper, MapperSettings
from slam.pose_graph import FactorKind

LASER = LaserModel(r_max=5.5, n_beams=360, range_sigma=0.01)
APARTMENT = bundled_world("apartment")
LOOSE = 3  # the keyframe placed by the odometry alone
TURN_DEG = 3.0  # its odometry's heading error


class LooseMapper(Mapper):
    """ALIGN and the relocaliser fail for keyframe ``LOOSE`` (the view that saw too little)."""

    def _align(self, local, prior, prior_cov, map_segments=None):
        res = super()._align(local, prior, prior_cov, map_segments)
        if len(self.keyframes) == LOOSE:
            res = replace(res, ok=False, reason="made to fail")
        return res

    def add(self, scan, odom_pose, true_pose=None, first_pose=None):
        if len(self.keyframes) != LOOSE:
            return super().add(scan, odom_pose, true_pose, first_pose)
        relocalise = self.linker.relocalise
        self.linker.relocalise = lambda *args, **kwargs: SimpleNamespace(ok=False)
        try:
            return super().add(scan, odom_pose, true_pose, first_pose)
        finally:
            self.linker.relocalise = relocalise


def _run(seed: int, reanchor: bool, turn_deg: float = TURN_DEG) -> tuple[Mapper, np.ndarray]:
    rng = np.random.default_rng(seed)
    truth = [APARTMENT.auto_start_pose(rng, min_clearance=0.6)]
    for _ in range(LOOSE):
        truth.append(free_pose_near(APARTMENT, truth[-1], rng, 0.6))
    # the keyframes after the loose one close to it: their one scan link each (scan_links 1) is to it
    for _ in range(2):
        truth.append(free_pose_near(APARTMENT, truth[LOOSE], rng, 0.15))
    # odometry: exact but for a heading error that enters at LOOSE and stays (exact increments after)
    err = np.array([0.0, 0.0, np.deg2rad(turn_deg)])
    odom = [
        p if k < LOOSE else compose(compose(truth[LOOSE], err), between(truth[LOOSE], p))
        for k, p in enumerate(truth)
    ]
    settings = MapperSettings(scan_links=1, loop_closures=False, reanchor=reanchor)
    mapper = LooseMapper(LASER.sensor_model(), LocalModelParams(eps=0.03), settings)
    for k, p in enumerate(truth):
        mapper.add(LASER.scan(APARTMENT, p, rng), odom[k], true_pose=p, first_pose=truth[0])
    return mapper, np.array(truth)


def _heading_errors(mapper: Mapper, truth: np.ndarray) -> np.ndarray:
    return np.abs(np.rad2deg(wrap_angle(mapper.poses[:, 2] - truth[:, 2])))


@pytest.mark.parametrize("seed", [3, 4, 8, 12, 18])
def test_the_keyframe_after_a_loose_one_comes_back_to_the_map(seed: int) -> None:
    before, truth = _run(seed, reanchor=False)
    assert before.odometry_only == 1 and not before.keyframes[LOOSE].align_ok
    err_before = _heading_errors(before, truth)
    assert err_before[LOOSE] > 2.0 and err_before[LOOSE + 1] > 0.5, err_before  # carried on

    after, _ = _run(seed, reanchor=True)
    assert after.odometry_only == 1 and after.reanchored >= 1
    factors = [f for f in after.graph.factors if f.j == LOOSE + 1 and f.kind == FactorKind.ALIGN]
    assert factors and all(f.i < LOOSE and f.kernel == "huber" for f in factors)  # tied to held walls
    err = _heading_errors(after, truth)
    assert err[LOOSE + 1] < 0.2 and err[LOOSE + 1 :].max() < 0.5, err
    assert np.hypot(*(after.poses[LOOSE + 1 :, :2] - truth[LOOSE + 1 :, :2]).T).max() < 0.05
    assert not after._anchored[LOOSE] and all(after._anchored[LOOSE + 1 :])


def test_the_option_changes_nothing_where_every_keyframe_is_held() -> None:
    a, _ = _run(4, reanchor=False, turn_deg=0.0)
    b, _ = _run(4, reanchor=True, turn_deg=0.0)
    assert b.reanchored == 0
    np.testing.assert_allclose(a.poses, b.poses, atol=1e-9)
