"""The hybrid map as plain layers: the exchange format between the map model and the exporters.

The polygonal layer follows the paper: the safe region (Section 3), its boundary split into solid edges
(walls) and free edges (frontiers, Section 4), the small-object map (Section 5.5), the robot's path and
its sensing positions. The probabilistic layer is an :class:`~hybridmap.occupancy.OccupancyGrid`.
All coordinates are in the map frame, metres, x forward / y left / theta counter-clockwise (REP 103).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import MultiPolygon, Polygon

from hybridmap.occupancy import OccupancyGrid

Bounds = tuple[float, float, float, float]
"""(xmin, ymin, xmax, ymax) in metres."""


def _as_array(value, shape_tail: tuple[int, ...], name: str) -> np.ndarray:
    """``value`` as a float array ``(n, *shape_tail)``; an empty input becomes ``(0, *shape_tail)``."""
    arr = np.asarray(value, dtype=float)
    if arr.size == 0:
        return np.zeros((0, *shape_tail))
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        want = "(n, " + ", ".join(map(str, shape_tail)) + ")"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def _empty_polygon() -> Polygon:
    return Polygon()


def _empty(*tail: int) -> np.ndarray:
    return np.zeros((0, *tail))


@dataclass
class MapLayers:
    """All layers of the hybrid map, map frame, metres.

    Attributes:
        safe_region: the global safe region (Section 3/4.3); may have holes (pillars) or several parts.
        walls: (n, 2, 2) solid edges, each ``[[x0, y0], [x1, y1]]`` (Section 4.1).
        frontiers: (m, 2, 2) free edges, the boundary of the safe region not backed by an obstacle.
        small_obstacles: apex polylines of small objects, each a (k, 2) array; a single point is (1, 2)
            (the small-object map of Section 5.5).
        path: (p, 2) the path driven, as estimated: the sensing positions and the tracked poses between
            them (``Mapper.driven_path``); (0, 2) when empty.
        views: (v, 3) sensing poses (x, y, theta); the row index is the order of the views.
        occupancy: the probabilistic occupancy layer, or None.
        frame: name of the map frame (REP 105 ``map``).
    """

    safe_region: Polygon | MultiPolygon = field(default_factory=_empty_polygon)
    walls: np.ndarray = field(default_factory=lambda: _empty(2, 2))
    frontiers: np.ndarray = field(default_factory=lambda: _empty(2, 2))
    small_obstacles: list[np.ndarray] = field(default_factory=list)
    path: np.ndarray = field(default_factory=lambda: _empty(2))
    views: np.ndarray = field(default_factory=lambda: _empty(3))
    occupancy: OccupancyGrid | None = None
    frame: str = "map"

    def __post_init__(self) -> None:
        if not isinstance(self.safe_region, Polygon | MultiPolygon):
            kind = type(self.safe_region).__name__
            raise ValueError(f"safe_region must be a shapely Polygon or MultiPolygon, got {kind}")
        self.walls = _as_array(self.walls, (2, 2), "walls")
        self.frontiers = _as_array(self.frontiers, (2, 2), "frontiers")
        self.path = _as_array(self.path, (2,), "path")
        self.views = _as_array(self.views, (3,), "views")
        obstacles = []
        for i, ob in enumerate(self.small_obstacles):
            arr = np.asarray(ob, dtype=float)
            if arr.ndim == 1 and arr.shape == (2,):
                arr = arr[None, :]
            if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
                raise ValueError(f"small_obstacles[{i}] must have shape (k, 2) with k >= 1, got {arr.shape}")
            if not np.isfinite(arr).all():
                raise ValueError(f"small_obstacles[{i}] contains NaN or inf")
            obstacles.append(arr)
        self.small_obstacles = obstacles
        if self.occupancy is not None and not isinstance(self.occupancy, OccupancyGrid):
            kind = type(self.occupancy).__name__
            raise ValueError(f"occupancy must be an OccupancyGrid or None, got {kind}")
        if not isinstance(self.frame, str) or not self.frame:
            raise ValueError("frame must be a non-empty string")

    def vector_bounds(self) -> Bounds | None:
        """Bounding box of the vector layers (safe region, edges, small obstacles, path, views), or None."""
        pts = [self.walls.reshape(-1, 2), self.frontiers.reshape(-1, 2), self.path, self.views[:, :2]]
        pts += self.small_obstacles
        if not self.safe_region.is_empty:
            x0, y0, x1, y1 = self.safe_region.bounds
            pts.append(np.array([[x0, y0], [x1, y1]]))
        allp = np.concatenate(pts, axis=0)
        if allp.size == 0:
            return None
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def bounds(self) -> Bounds:
        """Bounding box of every layer, occupancy grid extent included; (0, 0, 0, 0) for an empty map."""
        grid_box = self.occupancy.extent if self.occupancy is not None else None
        boxes = [b for b in (self.vector_bounds(), grid_box) if b is not None]
        if not boxes:
            return 0.0, 0.0, 0.0, 0.0
        arr = np.array(boxes, dtype=float)
        lo, hi = arr[:, :2].min(axis=0), arr[:, 2:].max(axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def polygons(self) -> list[Polygon]:
        """The non-empty parts of the safe region as a list of Polygons."""
        geoms = self.safe_region.geoms if isinstance(self.safe_region, MultiPolygon) else [self.safe_region]
        return [g for g in geoms if not g.is_empty]


def chain_edges(edges: np.ndarray, tol: float = 1e-9) -> list[np.ndarray]:
    """Fuse consecutive edges into polylines.

    Edge ``i + 1`` continues the chain of edge ``i`` when its start equals the end of edge ``i`` (within
    ``tol``); a chain that ends where an earlier chain begins is joined in front of it (a ring's last
    run of walls going on past the ring's first vertex into its first run: the edges of several rings
    come one ring after another). A closed chain repeats its first vertex at the end.

    Example: ``chain_edges([[[0,0],[1,0]], [[1,0],[1,1]], [[5,5],[6,5]]])`` gives
    ``[[[0,0],[1,0],[1,1]], [[5,5],[6,5]]]``.

    Args:
        edges: (n, 2, 2) segments in order.
        tol: distance below which two endpoints are the same vertex (m).

    Returns:
        list of (k, 2) polylines, k >= 2; their edges are the input edges, in order.
    """
    edges = np.asarray(edges, dtype=float).reshape(-1, 2, 2)
    n = len(edges)
    if n == 0:
        return []
    gap = np.linalg.norm(edges[1:, 0] - edges[:-1, 1], axis=1) if n > 1 else np.zeros(0)
    starts = np.concatenate(([0], np.flatnonzero(gap > tol) + 1))
    stops = np.concatenate((starts[1:], [n]))
    chains = [np.vstack((edges[a:b, 0], edges[b - 1, 1][None])) for a, b in zip(starts, stops, strict=True)]
    heads = edges[starts, 0]
    joined = np.zeros(len(chains), bool)  # a chain another was joined in front of
    for k in range(len(chains) - 1, 0, -1):
        near = np.flatnonzero(np.linalg.norm(heads[:k] - chains[k][-1], axis=1) <= tol)
        near = near[~joined[near]]
        if len(near):
            j = int(near[-1])  # the nearest earlier head: the first run of this chain's ring
            chains[j] = np.vstack((chains[k][:-1], chains[j]))
            joined[j] = True
            chains[k] = None
    return [c for c in chains if c is not None]


def views_by_spot(xy: np.ndarray, tol: float) -> list[list[int]]:
    """The views' indices grouped by spot, in order: a view within ``tol`` of an earlier group's first
    view joins that group (sensing operations at one place, turning between them): the exports label
    each spot once ("3,4")."""
    groups: list[list[int]] = []
    for i, p in enumerate(np.asarray(xy, dtype=float).reshape(-1, 2)):
        near = next((g for g in groups if np.hypot(*(p - xy[g[0]])) < tol), None)
        if near is None:
            groups.append([i])
        else:
            near.append(i)
    return groups
