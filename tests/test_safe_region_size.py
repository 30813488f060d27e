"""The local safe region is not uselessly small: at tau = 85 deg and r_max = 5.5 m (the paper's Figure 8(b)),
its area is on average at least 60% of the true range-limited visibility region (issue acceptance)."""

from __future__ import annotations

import numpy as np
import shapely

from drivers.laser import LaserModel, cast_rays
from drivers.world import World, bundled_world
from hybridmap.local_model import LocalModelParams, build_local_model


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
