"""The coverage denominator (hybridmap.run_report.reachable_free_space): the true free space a disc of the
planner's radius can sweep from the start."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from drivers.world import World
from hybridmap.run_report import reachable_free_space


def _two_rooms(gap: float) -> World:
    """Two 4 x 4 m rooms side by side, joined by a doorway ``gap`` wide in the 0.1 m wall between them."""
    rooms = shapely.union_all([shapely.box(0, 0, 4, 4), shapely.box(4.1, 0, 8.1, 4)])
    door = shapely.box(3.9, 2.0 - gap / 2, 4.2, 2.0 + gap / 2)
    return World.from_geometry(f"two_rooms_{gap}", shapely.union(rooms, door))


@pytest.mark.parametrize(
    ("gap", "radius", "both"), [(0.8, 0.25, True), (0.45, 0.25, False), (0.45, 0.2, True)]
)
def test_a_doorway_narrower_than_the_disc_cuts_off_the_room_behind_it(gap, radius, both):
    world = _two_rooms(gap)
    reach = reachable_free_space(world, (1.0, 1.0), radius)
    component = reachable_free_space(world, (1.0, 1.0))
    assert component.area == pytest.approx(world.free.area)  # one component either way
    assert reach.within(world.free.buffer(1e-9))
    far_room = shapely.box(4.1, 0, 8.1, 4)
    assert (shapely.intersection(reach, far_room).area > 15.0) is both
    # the disc sweeps the start's room up to its corners (a quarter disc-corner lost in each)
    loss = 4 * (1 - np.pi / 4) * radius**2
    assert shapely.intersection(reach, shapely.box(0, 0, 4, 4)).area == pytest.approx(16.0 - loss, abs=0.02)


def test_a_start_closer_to_a_wall_than_the_disc_takes_the_nearest_component():
    world = _two_rooms(0.45)
    reach = reachable_free_space(world, (7.95, 1.0), 0.25)  # 0.15 m from the far room's wall
    assert shapely.intersection(reach, shapely.box(4.1, 0, 8.1, 4)).area > 15.0
    assert shapely.intersection(reach, shapely.box(0, 0, 4, 4)).area < 0.1
