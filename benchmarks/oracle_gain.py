"""An oracle for the exploration benchmark: the NBV planner with the true gain (no robot can run it).

The paper's ``A(q)`` (Section 6.3) is an estimate: rays from ``q`` through the free curves run on to
``r_max``, as if nothing stood behind a frontier. The oracle instead counts what a view at ``q`` would truly
see of the space not yet in the safe region: the visibility star of ``q`` among the world's true walls (up
to ``r_max``), less the safe region. Everything else (candidates, overlap, paths, eq. 1, the exploration
loop) is the planner's own, so the oracle's path to 95 % says how much of the gap to a goal is the gain's
estimate and how much is the greedy rule itself.
"""

from __future__ import annotations

import cv2
import numpy as np
import shapely

from drivers.world import World
from nbv.planner import NBVPlanner
from nbv.raycast import RayHits, cast_rays, ray_directions
from nbv.snapshot import MapSnapshot

Array = np.ndarray

#: the grid (m) the safe region is drawn on to tell which samples along a ray lie outside it
CELL_M = 0.05
#: the step (m) of the samples along every ray
STEP_M = 0.05
#: candidates whose samples are looked up at once
CHUNK = 16


class Raster:
    """A region drawn on a grid: ``inside(points)`` looks points up (outside the grid: outside)."""

    def __init__(self, region: shapely.Geometry, cell: float = CELL_M) -> None:
        x0, y0, x1, y1 = region.bounds if not region.is_empty else (0.0, 0.0, 1.0, 1.0)
        self.origin = np.array([x0 - cell, y0 - cell])
        self.cell = cell
        w, h = int(np.ceil((x1 - x0) / cell)) + 3, int(np.ceil((y1 - y0) / cell)) + 3
        self.grid = np.zeros((h, w), np.uint8)
        for poly in getattr(region, "geoms", [region]):
            if poly.is_empty:
                continue
            cv2.fillPoly(self.grid, [self._pixels(poly.exterior)], 1)
            holes = [self._pixels(r) for r in poly.interiors]
            if holes:
                cv2.fillPoly(self.grid, holes, 0)

    def _pixels(self, ring: shapely.LinearRing) -> Array:
        xy = (np.asarray(ring.coords) - self.origin) / self.cell
        return np.round(xy).astype(np.int32).reshape(-1, 1, 2)

    def inside(self, points: Array) -> Array:
        ij = np.floor((np.asarray(points) - self.origin) / self.cell + 0.5).astype(np.int64)
        h, w = self.grid.shape
        ok = (ij[..., 0] >= 0) & (ij[..., 0] < w) & (ij[..., 1] >= 0) & (ij[..., 1] < h)
        out = np.zeros(ok.shape, bool)
        out[ok] = self.grid[ij[..., 1][ok], ij[..., 0][ok]] > 0
        return out


def true_gain(world: World, region: Raster, points: Array, n_rays: int, r_max: float) -> Array:
    """The area (m^2) each point would see, among the world's walls within ``r_max``, outside ``region``:
    ``sum over rays and samples s of s ds dtheta`` where the sample lies outside."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros(0)
    reach, _ = cast_rays(pts, world.walls, n_rays, r_max, tree=world.wall_tree).first()
    s = (np.arange(int(np.ceil(r_max / STEP_M))) + 0.5) * STEP_M  # sample radii
    u = ray_directions(n_rays)
    out = np.zeros(len(pts))
    for lo in range(0, len(pts), CHUNK):  # (chunk, n_rays, samples) lookups at a time
        xy = pts[lo : lo + CHUNK, None, None, :] + u[None, :, None, :] * s[None, None, :, None]
        seen = s[None, None, :] <= reach[lo : lo + CHUNK, :, None]
        outside = seen & ~region.inside(xy)
        out[lo : lo + CHUNK] = (outside * s).sum(axis=(1, 2)) * STEP_M * (2 * np.pi / n_rays)
    return out


class OracleNBVPlanner(NBVPlanner):
    """:class:`nbv.planner.NBVPlanner` whose ``A(q)`` is the true visible area outside the safe region."""

    def __init__(self, world: World, r_max: float, **kwargs) -> None:
        super().__init__(**kwargs)
        self.world = world
        self.r_max = r_max
        self.name = "nbv"  # the exploration loop treats it as the paper's NBV (overlap and all)

    def gain(self, snapshot: MapSnapshot, pts: Array, hits: RayHits, rows: Array, sensor=None) -> Array:
        raster = snapshot.cached("oracle_raster", lambda: Raster(snapshot.region))
        return true_gain(self.world, raster, pts[rows], self.config.n_rays, self.r_max)
