"""The planner's view of the map: the global model of Section 4.1 (the safe region with its solid and free
edges) as the ``nbv.MapSnapshot`` the next-best-view planner of Sections 4.2-4.4 plans in, with the small
obstacles of Section 5.5 and the points where the robot touched an obstacle cut out of it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely

import nbv

from .global_map import GlobalMap, label_boundary, rings_of
from .safe_region import ring_edges

BUMP_RADIUS_M = 0.1  # a contact point is kept out of the planner's free space by this much

__all__ = ["BUMP_RADIUS_M", "snapshot_of"]


def snapshot_of(
    model: GlobalMap,
    small_clearance: float = 0.05,
    robot_disc: tuple[np.ndarray, float] | None = None,
    bumps: Sequence[np.ndarray] = (),
    exhausted: np.ndarray | None = None,
) -> nbv.MapSnapshot:
    """The planner's view of the map: the safe region with its solid and free edges. Small obstacles
    (Section 5.5) are cut out as holes with solid boundaries, so that no path runs through a chair leg;
    the cut region's boundary is labelled again (solid where it lies on a wall or on a cut).

    ``robot_disc = (xy, radius)`` adds the disc the robot stands on, whose boundary is free where it is not
    a wall: the robot's own footprint is obstacle-free even when the safe region of Theorem 3.1 collapses
    at the sensor (a shrinking spiral across a wide beam gap reaches it), which would leave the robot
    outside the shrunk region with nowhere to go.

    ``bumps``: points (map frame) where the robot touched an obstacle; each is cut out like a small
    obstacle, a disc of ``BUMP_RADIUS_M`` (the bumper's obstacle layer), or of its third value when it
    has one (:func:`legs.guard_bump`).

    ``exhausted``: ``(e, 2, 2)`` frontier segments marked exhausted (``[run] exhaust_frontiers``, and the
    walled free edges of ``[planner] walled_frontier_reach``)."""
    region, solid, free = model.region, model.solid_edges(), model.free_edges()
    if robot_disc is not None:
        xy, r = robot_disc
        grown = shapely.union(region, shapely.Point(xy[0], xy[1]).buffer(r, 16), grid_size=1e-6)
        if isinstance(grown, shapely.Polygon | shapely.MultiPolygon) and grown.is_valid:
            region, (solid, free) = grown, _relabelled(grown, solid)
    if model.small_obstacles or len(bumps):
        blobs = shapely.union_all(
            [shapely.MultiPoint(a).buffer(small_clearance, 8) for a in model.small_obstacles]
            + [shapely.Point(b[0], b[1]).buffer(b[2] if len(b) > 2 else BUMP_RADIUS_M, 8) for b in bumps]
        )
        cut = region.difference(blobs, grid_size=1e-6)
        if isinstance(cut, shapely.Polygon | shapely.MultiPolygon) and not cut.is_empty and cut.is_valid:
            blob_edges = np.concatenate([ring_edges(r) for r in rings_of(blobs)])
            walls = np.concatenate((solid, blob_edges)) if len(solid) else blob_edges
            region, (solid, free) = cut, _relabelled(cut, walls)
    return nbv.MapSnapshot(region, solid, free, tol=2e-3, exhausted=exhausted)


def _relabelled(region, walls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(solid, free) edges of ``region``'s rings: solid where an edge lies on ``walls`` (2 mm)."""
    rings = rings_of(region)
    if len(walls):
        labels = label_boundary(rings, walls, tol=2e-3)
    else:
        labels = [np.zeros(len(q), bool) for q in rings]
    edges = [ring_edges(q) for q in rings]
    solid = np.concatenate([e[lab] for e, lab in zip(edges, labels, strict=True)])
    return solid, np.concatenate([e[~lab] for e, lab in zip(edges, labels, strict=True)])
