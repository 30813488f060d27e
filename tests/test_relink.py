"""``slam.relink_from_odometry``: a keyframe that no scan link holds from ALIGN's pose is linked again from
the odometry's prediction (``Mapper.add``). On simulated scans of the bundled apartment with exact
odometry, ALIGN's pose of one keyframe is turned by 2 deg, beyond the links' 1 deg gate: without the
option that keyframe keeps ALIGN's heading factor and its estimate the error; with it, the links from
the prediction hold, ALIGN gives no factor and the estimate is right."""

from __future__ import annotations

import numpy as np
import pytest
from sim_poses import random_walk
from turned_align import OFF, TurnedAlignMapper

from drivers.laser import LaserModel
from drivers.se2 import wrap_angle
from drivers.world_files import bundled_world
from hybridmap.local_model import LocalModelParams
from hybridmap.mapper import Mapper, MapperSettings
from slam.pose_graph import FactorKind

LASER = LaserModel(r_max=5.5, n_beams=360, range_sigma=0.01)
APARTMENT = bundled_world("apartment")


def _run(seed: int, relink: bool) -> tuple[Mapper, np.ndarray]:
    rng = np.random.default_rng(seed)
    truth = random_walk(APARTMENT, rng, 5)
    settings = MapperSettings(scan_links=3, loop_closures=False, relink_from_odometry=relink)
    mapper = TurnedAlignMapper(LASER.sensor_model(), LocalModelParams(eps=0.03), settings)
    for p in truth:
        mapper.add(LASER.scan(APARTMENT, p, rng), p, true_pose=p, first_pose=p)
    return mapper, np.array(truth)


@pytest.mark.parametrize("seed", [0, 2, 3, 4])
def test_links_from_the_odometry_hold_where_align_is_off(seed: int) -> None:
    before, truth = _run(seed, relink=False)
    factors = [f for f in before.graph.factors if f.j == OFF]
    assert not any(f.kind == FactorKind.SCAN for f in factors)  # every link refused by the gate
    assert any(f.kind == FactorKind.ALIGN for f in factors)
    err_before = abs(np.rad2deg(wrap_angle(before.poses[OFF, 2] - truth[OFF, 2])))
    assert err_before > 1.0 and before.relinked == 0

    after, _ = _run(seed, relink=True)
    factors = [f for f in after.graph.factors if f.j == OFF]
    assert after.relinked >= 1
    assert any(f.kind == FactorKind.SCAN for f in factors)
    assert not any(f.kind == FactorKind.ALIGN for f in factors)
    err = np.rad2deg(wrap_angle(after.poses[:, 2] - truth[:, 2]))
    assert np.abs(err).max() < 0.3, err
    assert np.hypot(*(after.poses[:, :2] - truth[:, :2]).T).max() < 0.02


def test_the_option_changes_nothing_where_align_is_right() -> None:
    """Without the turned ALIGN pose every keyframe is linked from ALIGN's pose: the same estimates."""

    rng = np.random.default_rng(4)
    truth = random_walk(APARTMENT, rng, 4)
    scans = [LASER.scan(APARTMENT, p, rng) for p in truth]
    out = []
    for relink in (False, True):
        settings = MapperSettings(scan_links=3, loop_closures=False, relink_from_odometry=relink)
        m = Mapper(LASER.sensor_model(), LocalModelParams(eps=0.03), settings)
        for p, s in zip(truth, scans, strict=True):
            m.add(s, p, true_pose=p, first_pose=p)
        out.append(m)
    assert out[1].relinked == 0
    assert sum(f.kind == FactorKind.SCAN for f in out[1].graph.factors) >= 4  # every keyframe linked
    np.testing.assert_array_equal(out[0].poses, out[1].poses)
