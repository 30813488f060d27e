"""The pose tracker after a relocalisation that kept the prior's position (``slam.
relocalise_position_gate_sigma``): the position was not measured, so its uncertainty is not reset (the
next alignment's window, Section 5.3, must still cover it)."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.laser import LaserModel
from drivers.se2 import compose
from drivers.world_files import bundled_world
from hybridmap.local_model import LocalModelParams
from hybridmap.mapper import Mapper, MapperSettings

LASER = LaserModel(r_max=5.5, n_beams=360, range_sigma=0.01)
APARTMENT = bundled_world("apartment")


def _relocalised(xy_gate: float) -> tuple[Mapper, np.ndarray, np.ndarray]:
    """Two keyframes 0.3 m apart, the second's odometry 13 cm off; ALIGN fails (a 1 km overlap asked
    of it), so the relocalisation on the first scan's points places the second. Returns the mapper,
    the second's true pose and the tracker's prior covariance for it."""
    rng = np.random.default_rng(0)
    a = APARTMENT.auto_start_pose(rng, min_clearance=0.8)
    b = compose(a, [0.3, 0.0, 0.0])
    settings = MapperSettings(
        scan_links=3, loop_closures=False, min_align_length=1000.0, relocalise_position_gate_sigma=xy_gate
    )
    mapper = Mapper(LASER.sensor_model(), LocalModelParams(eps=0.02), settings)
    mapper.add(LASER.scan(APARTMENT, a, rng), a, true_pose=a, first_pose=a)
    odom = compose(a, [0.42, 0.05, 0.0])
    mapper.predict(compose([0.0, 0.0, 0.0], [0.42, 0.05, 0.0]))
    _, prior_cov = mapper.tracker.align_prior()
    mapper.add(LASER.scan(APARTMENT, b, rng), odom, true_pose=b)
    return mapper, b, prior_cov


def test_a_heading_only_relocalisation_keeps_the_priors_position_uncertainty():
    """Measured before: the position 13 cm off (the prior's, kept), the tracker's covariance zero, as
    after an alignment that measured the whole pose."""
    mapper, truth, prior_cov = _relocalised(xy_gate=1.0)
    assert mapper.relocalise_heading_only == 1 and mapper.keyframes[1].align_ok
    assert np.hypot(*(mapper.poses[1, :2] - truth[:2])) > 0.1  # the prior's position
    cov = mapper.tracker.covariance
    assert cov[:2, :2] == pytest.approx(prior_cov[:2, :2], rel=1e-6)
    assert np.all(np.diag(cov)[:2] > 0) and cov[2, 2] == pytest.approx(0.0, abs=1e-12)


def test_a_whole_relocalisation_leaves_the_tracker_certain():
    mapper, _, _ = _relocalised(xy_gate=0.0)
    assert mapper.relocalise_heading_only == 0 and mapper.keyframes[1].align_ok
    assert mapper.tracker.covariance == pytest.approx(np.zeros((3, 3)), abs=1e-12)
