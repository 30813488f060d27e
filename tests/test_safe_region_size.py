"""The local safe region is not uselessly small: at tau = 85 deg and r_max = 5.5 m (the paper's Figure 8(b)),
its area is on average at least 60% of the true range-limited visibility region (issue acceptance)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from test_safe_region_properties import ROOM_SHARE, make_random_world

from drivers.laser import LaserModel, cast_rays
from drivers.world import World
from drivers.world_files import bundled_world
from hybridmap.local_model import LocalModelParams, build_local_model

DATA = Path(__file__).parent / "data"


def visibility_region(world: World, xy: np.ndarray, r_max: float, n: int = 3600) -> shapely.Polygon:
    """Line-of-sight visibility inside r_max (no incidence limit), from a dense fan of rays."""
    ang = np.linspace(-np.pi, np.pi, n, endpoint=False)
    d = np.minimum(cast_rays(world, xy, ang, r_max).distance, r_max)
    return shapely.Polygon(xy + d[:, None] * np.column_stack((np.cos(ang), np.sin(ang))))


def area_ratios(name: str, n_poses: int, seed: int = 0) -> np.ndarray:
    world = bundled_world(name)
    laser = LaserModel(r_max=5.5, tau=np.deg2rad(85), n_beams=720, range_sigma=0.01)
    params = LocalModelParams(eps=0.03, noise_bound=laser.noise_bound())
    rng = np.random.default_rng(seed)
    pts = world.sample_free_points(rng, n_poses, min_clearance=0.3)
    out = []
    for p in pts:
        pose = np.array([p[0], p[1], rng.uniform(-np.pi, np.pi)])
        lm = build_local_model(laser.scan(world, pose, rng), laser.sensor_model(), params)
        vis = visibility_region(world, pose[:2], laser.r_max)
        out.append(lm.region.transformed(pose).polygon.area / vis.area)
    return np.array(out)


def test_safe_region_covers_most_of_the_visibility_region():
    worlds = ["apartment", "house", "freiburg52"]
    ratios = np.concatenate([area_ratios(n, 15, seed=i) for i, n in enumerate(worlds)])
    assert ratios.mean() >= 0.6, f"mean area ratio {ratios.mean():.3f}"
    assert (ratios <= 1.0 + 1e-6).all()


def _pose_beside_a_wall(world: World, seed: int) -> np.ndarray | None:
    """A pose 0.25-0.6 m from the nearest wall (where the planner's 0.25 m disc drives), or None."""
    rng = np.random.default_rng(seed)
    pts = world.sample_free_points(rng, 200, min_clearance=0.25)
    near = pts[world.clearance(pts) <= 0.6]
    return None if not len(near) else np.array([*near[0], rng.uniform(-np.pi, np.pi)])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(
    world_seed=st.integers(0, 2**32 - 1),
    name=st.sampled_from(["", "apartment", "house", "freiburg52"]),
    seed=st.integers(0, 10**6),
)
def test_a_robot_beside_a_wall_keeps_room_in_its_own_region(world_seed: int, name: str, seed: int) -> None:
    """The benchmark's sensor (360 beams, tau 85 deg, r_max 5.5 m) 0.25-0.6 m from a wall: its region
    holds a disc of ROOM_SHARE times that clearance round the sensor. A gap chord along the wall, seen at
    grazing incidence, used to be bounded by its line moved in by half its length, which passes the
    sensor: the region was pinched to the sensor itself in 5 % of such poses (the robot outside its own
    region). Measured on 270 such poses since: at least 0.54x but for a wall end seen end-on (0.24x)."""
    world = bundled_world(name) if name else make_random_world(world_seed)
    pose = _pose_beside_a_wall(world, seed)
    assume(pose is not None)
    laser = LaserModel(r_max=5.5, tau=np.deg2rad(85), n_beams=360, range_sigma=0.01)
    params = LocalModelParams(eps=0.02, noise_bound=laser.noise_bound())
    for k in range(4):  # several noise draws at the pose
        scan = laser.scan(world, pose, np.random.default_rng(seed + k))
        region = build_local_model(scan, laser.sensor_model(), params).region.polygon
        room = ROOM_SHARE * float(world.clearance(pose[None, :2])[0])
        assert region.contains(shapely.Point(0.0, 0.0).buffer(room, quad_segs=8)), f"noise draw {k}"


@pytest.mark.parametrize("seed", range(5))
def test_a_doorway_beside_a_grazing_wall_does_not_pinch_the_region(seed: int) -> None:
    """HouseExpo 7d66e6a53e8a: a robot in a doorway 0.28 m from the wall beside it (nbv_pg seed 1, view
    53). A piece of that wall seen at grazing incidence became a gap chord whose line passes 0.26 m from
    the sensor, half the chord being 0.29 m long; the region was pinched to the sensor in 20 of these 60
    poses. It keeps 0.15 m round the sensor now, and stays inside the free space (up to eps + noise)."""
    free = shapely.from_wkt((DATA / "houseexpo_7d66e6a53e8a_doorway.wkt").read_text())
    world = World.from_geometry("7d66e6a53e8a-doorway", free, source=str(DATA))
    laser = LaserModel(r_max=5.5, tau=np.deg2rad(85.0), n_beams=360, range_sigma=0.01)
    params = LocalModelParams(eps=0.02, noise_bound=laser.noise_bound())
    for dx in (-0.05, 0.0, 0.05):
        pose = np.array([45.299 + dx, 17.762, -1.574])
        scan = laser.scan(world, pose, np.random.default_rng(seed))
        region = build_local_model(scan, laser.sensor_model(), params).region
        assert region.polygon.contains(shapely.Point(0.0, 0.0).buffer(0.15, quad_segs=8)), f"dx {dx}"
        # inside the free space up to the fit tolerance (the wall beside it is 1 m of grazing face)
        tol = params.eps + params.noise_bound
        assert region.transformed(pose).polygon.difference(world.free.buffer(tol)).area < 1e-7
