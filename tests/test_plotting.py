"""The plot helper draws a scan, its polylines and its safe region (as Figures 6 to 8)."""

from __future__ import annotations

import numpy as np
from PIL import Image

from drivers.laser import LaserModel
from drivers.world_files import bundled_world
from hybridmap.local_model import LocalModelParams, build_local_model
from hybridmap.plotting import save_local_model_png


def test_local_model_png_shows_region_walls_and_points(tmp_path):
    world = bundled_world("apartment")
    laser = LaserModel(r_max=5.5, tau=np.deg2rad(85), n_beams=360, range_sigma=0.01)
    pose = np.array([*world.sample_free_points(np.random.default_rng(3), 1, min_clearance=0.5)[0], 0.4])
    lm = build_local_model(laser.scan(world, pose, 1), laser.sensor_model(), LocalModelParams(0.03, 0.03))
    out = tmp_path / "local.png"
    save_local_model_png(out, lm.scan, lm.polylines, lm.region, pose, truth=world.free, title="Figure 8(b)")
    img = np.asarray(Image.open(out).convert("RGB")).reshape(-1, 3)
    colours = {tuple(c) for c in img[:: max(1, len(img) // 20000)]}
    # the safe region's yellow, the scan points' red and the solid edges' black are all there
    assert any(r > 230 and g > 200 and b < 150 for r, g, b in colours)
    assert any(r > 180 and g < 80 and b < 80 for r, g, b in colours)
    assert (0, 0, 0) in colours or any(max(c) < 40 for c in colours)
