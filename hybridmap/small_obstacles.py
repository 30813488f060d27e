"""Small obstacles (Section 5.5): narrow inward spikes of a local safe region become a small-object map.

A small obstacle (a chair leg, a tripod leg, a narrow bar) is seen as a short, isolated polyline: the
beams on both sides of it reach much farther (or return nothing), so the local safe region has a narrow
spike pointing at it. Its polyline, the spike's *apex*, is kept in a separate small-object map and its
edges are not walls of the main layout: the local region keeps the spike (it stays safe), but the apex
edges are relabelled free, so the union of safe regions is free to close over the object, as the paper
describes, and the layout shows walls only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from drivers.scan import Scan

from .polylines import Polyline
from .safe_region import LocalSafeRegion

__all__ = ["detect_small_obstacles", "fuse_small_obstacles", "without_small_obstacles"]


def detect_small_obstacles(
    scan: Scan, polylines: Sequence[Polyline], max_size: float, min_jump: float
) -> list[int]:
    """Indices of the polylines that are small obstacles.

    A polyline is a small obstacle when all its points fit in a disc of diameter ``max_size`` and the beam
    just before its first beam and the beam just after its last beam each either return nothing or reach
    at least ``min_jump`` farther than the polyline's end next to them.
    """
    r = scan.ranges
    n = scan.n
    out = []
    for k, pl in enumerate(polylines):
        pts = pl.points
        extent = np.hypot(*(pts.max(axis=0) - pts.min(axis=0)))
        if extent > max_size:
            continue
        before, after = pl.first_beam - 1, pl.last_beam + 1
        if scan.is_full_circle:
            before, after = before % n, after % n
        elif before < 0 or after >= n:
            continue  # at the edge of the field of view: cannot tell
        r_first = np.hypot(*pts[0])
        r_last = np.hypot(*pts[-1])
        if r[before] >= r_first + min_jump and r[after] >= r_last + min_jump:
            out.append(k)
    return out


def without_small_obstacles(region: LocalSafeRegion, small: Sequence[Polyline], tol: float = 1e-6):
    """The same region with the apex edges of the given small obstacles relabelled free."""
    if not small or region.is_empty:
        return region
    verts = np.concatenate([p.vertices for p in small])
    tree = cKDTree(verts)
    a = region.ring
    b = np.roll(region.ring, -1, axis=0)
    da, _ = tree.query(a)
    db, _ = tree.query(b)
    apex = (da <= tol) & (db <= tol)
    solid = region.solid & ~apex
    return LocalSafeRegion(region.ring, solid, region.polylines)


def fuse_small_obstacles(apexes: Sequence[np.ndarray], radius: float = 0.15) -> list[np.ndarray]:
    """One apex per object: apexes (map frame) whose centroids are within ``radius`` are merged
    (their points pooled), as the same chair leg is seen from several sensing positions."""
    if not apexes:
        return []
    cent = np.array([a.mean(axis=0) for a in apexes])
    tree = cKDTree(cent)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    parent = np.arange(len(apexes))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in pairs:
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[rj] = ri
    roots = np.array([find(i) for i in range(len(apexes))])
    out = []
    for root in np.unique(roots):
        members = np.flatnonzero(roots == root)
        if len(members) == 1:
            out.append(np.asarray(apexes[members[0]]))
        else:
            out.append(np.concatenate([apexes[m] for m in members]))
    return out
