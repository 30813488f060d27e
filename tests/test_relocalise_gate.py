"""``slam.relocalise_gate_sigma``: where ALIGN failed, a relocalisation whose correction lies more than n
combined standard deviations (Mahalanobis: the tracker's prior and the match) from the prior is refused
(``Mapper.add``). Traced on 4abce96d9d6f frontier s2, keyframe 87: a prior 1 cm right, the relocalisation
16 cm sideways on 41 points, the map 6.8 % outside the free space in the end.

On simulated scans of the bundled apartment with exact odometry, ALIGN is made to fail at one keyframe and
the relocalisation to answer the truth moved 16 cm sideways (or the truth itself): the gate refuses the
first and keeps the second. (Here the accepted wrong answer does no lasting harm: its scan links fail
the links' gate and the odometry is exact; in the traced run a link from it agreed, matching the same
points, and the graph kept it.)"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from sim_poses import random_walk

from drivers.laser import LaserModel
from drivers.world_files import bundled_world
from hybridmap.config import ConfigError, load_config
from hybridmap.local_model import LocalModelParams
from hybridmap.mapper import Mapper, MapperSettings, within_sigmas

LASER = LaserModel(r_max=5.5, n_beams=360, range_sigma=0.01)
APARTMENT = bundled_world("apartment")
REPO = Path(__file__).resolve().parents[1]
OFF = 3  # the keyframe whose ALIGN fails


def _run(gate: float, shift: float, seed: int = 2, xy_gate: float = 0.0) -> tuple[Mapper, np.ndarray]:
    rng = np.random.default_rng(seed)
    truth = random_walk(APARTMENT, rng, 5)
    settings = MapperSettings(
        scan_links=3, loop_closures=False, relocalise_gate_sigma=gate, relocalise_position_gate_sigma=xy_gate
    )
    mapper = Mapper(LASER.sensor_model(), LocalModelParams(eps=0.03), settings)
    align, relocalise = mapper._align, mapper.linker.relocalise

    def failing_align(local, prior, prior_cov, map_segments=None):
        res = align(local, prior, prior_cov, map_segments)
        return dataclasses.replace(res, ok=False, reason="made to fail") if mapper.n == OFF else res

    def shifted(poses, j, prior, prior_cov):  # the right answer, moved sideways (in the sensor's y)
        res = relocalise(poses, j, prior, prior_cov)
        t = truth[j]
        pose = t + shift * np.array([-np.sin(t[2]), np.cos(t[2]), 0.0])
        return dataclasses.replace(res, ok=True, pose=pose, covariance=np.diag([0.01, 0.01, 0.01]) ** 2)

    mapper._align, mapper.linker.relocalise = failing_align, shifted
    for p in truth:
        mapper.add(LASER.scan(APARTMENT, p, rng), p, true_pose=p, first_pose=p)
    return mapper, np.array(truth)


def test_a_relocalisation_far_from_a_good_prior_is_refused() -> None:
    gated, truth = _run(gate=4.0, shift=0.16)
    assert gated.relocalise_refused == 1 and not gated.keyframes[OFF].align_ok
    open_, _ = _run(gate=0.0, shift=0.16)
    assert open_.relocalise_refused == 0 and open_.keyframes[OFF].align_ok
    # refused, the keyframe is placed by the prior (exact odometry here): right
    assert np.hypot(*(gated.poses[OFF, :2] - truth[OFF, :2])) < 0.02


def test_a_relocalisation_near_the_prior_passes_the_gate() -> None:
    mapper, truth = _run(gate=4.0, shift=0.0)
    assert mapper.relocalise_refused == 0 and mapper.keyframes[OFF].align_ok
    assert np.hypot(*(mapper.poses[OFF, :2] - truth[OFF, :2])) < 0.02


def test_mahalanobis_gate_on_the_traced_corrections() -> None:
    """The two relocalisations of the traced run: keyframe 87's (wrong) and keyframe 85's (right)."""
    wrong = within_sigmas(
        (-0.056, 0.161, 0.016),
        np.diag(np.square([0.01, 0.008, 0.041])) + np.diag(np.square([0.045, 0.014, 0.01])),
        4,
    )
    right = within_sigmas(
        (0.002, 0.003, 0.003),
        np.diag(np.square([0.005, 0.003, 0.014])) + np.diag(np.square([0.009, 0.01, 0.004])),
        4,
    )
    assert not wrong and right
    assert within_sigmas((5.0, 5.0, 3.0), np.eye(3) * 1e-6, 0)  # 0: no gate
    assert within_sigmas((0.0, 0.0, 2 * np.pi - 1e-3), np.eye(3) * 1e-4, 1)  # the heading wraps


def test_a_negative_gate_is_refused_naming_the_field() -> None:
    with pytest.raises(ConfigError, match="relocalise_gate_sigma"):
        load_config(REPO / "configs" / "default.toml", ["slam.relocalise_gate_sigma=-1"])


def test_a_relocalisation_far_in_position_keeps_its_heading_and_the_priors_position() -> None:
    """``slam.relocalise_position_gate_sigma``: the shifted answer's heading (the truth's) is kept, its
    position gives way to the prior's (exact odometry here: the truth's)."""
    mapper, truth = _run(gate=0.0, shift=0.16, xy_gate=3.0)
    assert mapper.relocalise_heading_only == 1 and mapper.keyframes[OFF].align_ok
    assert np.hypot(*(mapper.poses[OFF, :2] - truth[OFF, :2])) < 0.02
    near, _ = _run(gate=0.0, shift=0.0, xy_gate=3.0)
    assert near.relocalise_heading_only == 0
