"""Polygonising an occupancy image into free space in world metres (the ROS ``map_server`` convention:
row 0 at the top, ``origin`` the pose of the lower-left pixel's outer corner)."""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import LineString, MultiPolygon, Polygon

from drivers.world import Geometry, WorldError, polygonal_part


def occupancy_to_free_space(
    mask: np.ndarray,
    resolution: float,
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
    source: str = "",
    min_component_area: float | None = None,
    simplify: bool = True,
) -> Geometry:
    """Polygonise a boolean free-space image (row 0 at the top) into world metres.

    The boundary follows pixel edges exactly: OpenCV traces (``findContours``, ``RETR_CCOMP``: exteriors
    and holes) a lattice image with one cell per pixel centre, edge and corner, and the diagonal steps of
    the 8-connected trace are replaced by the two pixel edges they cut. Pixels touching only at a corner
    are repaired with ``buffer(0)``. ``origin`` is the pose of the lower-left pixel's outer corner (ROS
    map_server). The largest free component is kept (and every one of at least ``min_component_area``
    m^2); with ``simplify`` pixel staircases are merged where the boundary moves by at most half a pixel.
    """
    import cv2

    mask = np.asarray(mask, dtype=bool)
    if mask.ndim != 2 or not mask.any():
        raise WorldError(source, "the image has no free pixel")
    h, w = mask.shape
    lattice = np.zeros((2 * h + 1, 2 * w + 1), dtype=np.uint8)
    lattice[1::2, 1::2] = mask
    lattice = cv2.dilate(lattice, np.ones((3, 3), np.uint8))  # closed pixel squares on the lattice
    lattice = np.pad(lattice, 1)  # findContours ignores the outermost image row and column
    contours, hierarchy = cv2.findContours(lattice, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if hierarchy is None:
        raise WorldError(source, "no free region could be traced")
    hier = hierarchy[0]
    ox, oy, yaw = origin
    c, s = math.cos(yaw), math.sin(yaw)

    def to_world(ring: np.ndarray) -> np.ndarray:
        u = (ring[:, 0] - 1) / 2.0  # pixel-corner column
        v = (ring[:, 1] - 1) / 2.0  # pixel-corner row (down)
        x, yy = u * resolution, (h - v) * resolution
        return np.column_stack((ox + c * x - s * yy, oy + s * x + c * yy))

    rings = [to_world(_crack_ring(cn[:, 0, :], lattice)) for cn in contours]
    parts: list[shapely.Geometry] = []
    for i, (_nxt, _prv, child, parent) in enumerate(hier):
        if parent != -1 or rings[i].shape[0] < 3:
            continue
        holes = []
        while child != -1:
            if rings[child].shape[0] >= 3:
                holes.append(rings[child])
            child = hier[child][0]
        poly = Polygon(rings[i], holes)
        if not poly.is_valid:
            poly = poly.buffer(0)
        parts.append(poly)
    free = polygonal_part(shapely.union_all(parts))
    if free.is_empty:
        raise WorldError(source, "no free region could be traced")
    comps = sorted(free.geoms if isinstance(free, MultiPolygon) else [free], key=lambda g: -g.area)
    keep = [comps[0]]
    if min_component_area is not None:
        keep += [g for g in comps[1:] if g.area >= min_component_area]
    keep = [shapely.simplify(g, 0.0) for g in keep]  # drop the collinear lattice vertices (exact)
    if simplify:
        keep = [simplify_within(g, 0.5 * resolution) for g in keep]
    out = keep[0] if len(keep) == 1 else MultiPolygon(keep)
    if not out.is_valid:
        out = polygonal_part(shapely.make_valid(out))
    return out


def simplify_within(poly: Polygon, tol: float) -> Polygon:
    """Merge pixel staircases while moving the boundary by at most ``tol`` (Hausdorff distance).

    Douglas-Peucker runs over the boundary sampled every ``tol`` (pixel corners and edge midpoints, so a
    staircase can become the straight line through its step midpoints), topology preserving (no ring
    crosses another). Each ring is cut into two open lines whose ends, true corners, stay fixed; GEOS's
    own ring simplification may drop a ring's first vertex beyond the tolerance. If the result is not
    a valid polygon, ``poly`` is returned unchanged."""
    rings = [np.asarray(r.coords) for r in (poly.exterior, *poly.interiors)]
    pieces: list[np.ndarray] = []
    for c in rings:
        dense = np.asarray(shapely.segmentize(LineString(c), tol).coords)
        mid = (dense.shape[0] - 1) // 2
        pieces += [dense[: mid + 1], dense[mid:]]
    simple = shapely.simplify(shapely.MultiLineString(pieces), tol, preserve_topology=True)
    parts = [np.asarray(g.coords) for g in shapely.get_parts(simple)]
    if len(parts) != len(pieces):
        return poly
    new = [np.concatenate((parts[2 * i], parts[2 * i + 1][1:])) for i in range(len(rings))]
    if any(r.shape[0] < 4 for r in new):
        return poly
    out = Polygon(new[0], new[1:])
    if not out.is_valid or out.is_empty:
        return poly
    return shapely.simplify(out, 0.0)


def _crack_ring(pts: np.ndarray, lattice: np.ndarray) -> np.ndarray:
    """Replace each diagonal step of an 8-connected lattice contour by the two axis-aligned steps through
    the foreground lattice cell, so the ring runs along pixel edges only."""
    nxt = np.roll(pts, -1, axis=0)
    d = nxt - pts
    diag = (np.abs(d[:, 0]) == 1) & (np.abs(d[:, 1]) == 1)
    if not diag.any():
        return pts.astype(float)
    a = np.column_stack((pts[:, 0] + d[:, 0], pts[:, 1]))  # step in x first
    b = np.column_stack((pts[:, 0], pts[:, 1] + d[:, 1]))  # step in y first
    use_a = lattice[a[:, 1], a[:, 0]] > 0
    mid = np.where(use_a[:, None], a, b)
    out = np.empty((pts.shape[0] + int(diag.sum()), 2), dtype=float)
    pos = np.arange(pts.shape[0]) + np.concatenate(([0], np.cumsum(diag)[:-1]))
    out[pos] = pts
    out[pos[diag] + 1] = mid[diag]
    return out
