"""``Mapper.odometry_only`` (report.json ``odometry_only_keyframes``): the keyframes that neither ALIGN, a
scan link nor a turn measurement placed, whose odometry error stays in the map. On simulated scans of
the bundled apartment every keyframe is held; with a sensor too short to reach any wall, none is."""

from __future__ import annotations

import numpy as np
import pytest
from sim_poses import free_pose_near

from drivers.laser import LaserModel
from drivers.world_files import bundled_world
from hybridmap.local_model import LocalModelParams
from hybridmap.mapper import Mapper, MapperSettings

APARTMENT = bundled_world("apartment")


def _count(r_max: float, pose_graph: bool, seed: int = 4) -> tuple[int, int]:
    laser = LaserModel(r_max=r_max, n_beams=360, range_sigma=0.01)
    rng = np.random.default_rng(seed)
    truth = [APARTMENT.auto_start_pose(rng, min_clearance=0.6)]
    for _ in range(4):
        truth.append(free_pose_near(APARTMENT, truth[-1], rng, 0.4))
    settings = MapperSettings(pose_graph=pose_graph, scan_links=3 if pose_graph else 0, loop_closures=False)
    mapper = Mapper(laser.sensor_model(), LocalModelParams(eps=0.03), settings)
    for p in truth:
        mapper.add(laser.scan(APARTMENT, p, rng), p, true_pose=p, first_pose=p)
    return mapper.odometry_only, len(truth)


@pytest.mark.parametrize("pose_graph", [True, False])
def test_keyframes_in_sight_of_walls_are_held(pose_graph: bool) -> None:
    assert _count(5.5, pose_graph)[0] == 0


@pytest.mark.parametrize("pose_graph", [True, False])
def test_keyframes_out_of_range_of_every_wall_are_odometry_only(pose_graph: bool) -> None:
    """Every pose over 0.3 m from the walls (sim_poses) and a 0.25 m range: no scan holds a return; all
    but the first keyframe (the map's origin) are placed by the odometry."""
    count, n = _count(0.25, pose_graph)
    assert count == n - 1
