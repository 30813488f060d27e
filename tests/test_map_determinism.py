"""The global model does not depend on when it is looked at (``Mapper._settle``).

The merge is incremental: poses that moved less than ``rebuild_tol`` since the last merge keep their old
place in the map. Merged only on demand, the model after a run depended on who had asked for it on the
way (a plot, a callback; ALIGN, which reads the model, hid it in the default). Here, on simulated scans
of the bundled apartment with noisy odometry, ALIGN off (so that nothing but the caller merges) and the
pose graph moving the poses by millimetres at every scan link: a mapper asked after every keyframe and one
asked only at the end hold the same map."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from sim_poses import free_pose_near

from drivers.laser import LaserModel
from drivers.se2 import compose
from drivers.world_files import bundled_world
from hybridmap.local_model import LocalModelParams
from hybridmap.mapper import Mapper, MapperSettings

APARTMENT = bundled_world("apartment")
LASER = LaserModel(r_max=5.5, n_beams=360, range_sigma=0.01)


def _final_region(seed: int, ask_every_keyframe: bool) -> shapely.Geometry:
    rng = np.random.default_rng(seed)
    truth = [APARTMENT.auto_start_pose(rng, min_clearance=0.6)]
    for _ in range(11):
        truth.append(free_pose_near(APARTMENT, truth[-1], rng, 0.5))
    noise = np.random.default_rng(seed + 100)
    settings = MapperSettings(align=False, scan_links=3, loop_closures=False)
    mapper = Mapper(LASER.sensor_model(), LocalModelParams(eps=0.03), settings)
    for k, p in enumerate(truth):
        odom = p if k == 0 else compose(p, noise.normal(0.0, [0.02, 0.02, 0.01]))
        mapper.add(LASER.scan(APARTMENT, p, rng), odom, true_pose=p, first_pose=truth[0])
        if ask_every_keyframe:
            mapper.global_map()
    return mapper.global_map().region


@pytest.mark.parametrize("seed", [0, 3, 4])
def test_the_map_is_the_same_whoever_asked_for_it_on_the_way(seed: int) -> None:
    asked = _final_region(seed, ask_every_keyframe=True)
    not_asked = _final_region(seed, ask_every_keyframe=False)
    assert asked.area > 10.0  # a real map of the apartment's rooms
    assert shapely.equals_exact(asked, not_asked, 0.0)
