"""Line-of-sight visibility regions ``V(p)`` inside the safe region, limited by ``r_max`` (Section 6.1).

``V(p)`` is approximated by a star polygon: ``n_rays`` equally spaced rays from ``p``, each cut at its first
crossing with the region boundary (solid *and* free pieces bound the region) and at ``r_max``.  The star is
the fan of triangles between consecutive rays, which gives its area in closed form and lets us draw
uniform samples from it without rejection.
"""

from __future__ import annotations

import numpy as np
import shapely

from nbv.raycast import TWO_PI, cast_rays, ray_directions
from nbv.snapshot import MapSnapshot

Array = np.ndarray


def boundary_tree(snapshot: MapSnapshot) -> shapely.STRtree:
    """STRtree over the snapshot's boundary pieces (cached on the snapshot)."""
    return snapshot.cached(
        "boundary_tree", lambda: shapely.STRtree(shapely.linestrings(snapshot.boundary.segments))
    )


def visibility_radii(snapshot: MapSnapshot, points: Array, n_rays: int, r_max: float) -> Array:
    """``(P, n_rays)`` distance to the first boundary crossing of each ray of each point, capped at ``r_max``.

    Points must lie strictly inside the region.
    """
    hits = cast_rays(points, snapshot.boundary.segments, n_rays, r_max, tree=boundary_tree(snapshot))
    return hits.first()[0]


def star_areas(radii: Array) -> Array:
    """Area of each star polygon of ``(P, n)`` ray radii (sum of the fan triangles)."""
    n = radii.shape[1]
    return 0.5 * np.sin(TWO_PI / n) * (radii * np.roll(radii, -1, axis=1)).sum(axis=1)


def sample_in_stars(
    origins: Array, radii: Array, counts: Array, rng: np.random.Generator
) -> tuple[Array, Array]:
    """Uniform random points in star polygons: ``counts[i]`` points in the star of ``origins[i]``.

    Returns ``(points (N, 2), owner (N,))``.  A fan triangle is picked with probability proportional to its
    area, then a point is drawn uniformly inside it.
    """
    counts = np.asarray(counts, dtype=np.int64)
    n = radii.shape[1]
    owner = np.repeat(np.arange(len(origins)), counts)
    if owner.size == 0:
        return np.zeros((0, 2)), owner
    tri = radii * np.roll(radii, -1, axis=1)
    cum = np.cumsum(tri, axis=1)
    total = cum[:, -1]
    u = rng.random(owner.size) * total[owner]
    offsets = np.r_[0.0, np.cumsum(total)[:-1]]
    k = np.searchsorted((cum + offsets[:, None]).ravel(), u + offsets[owner], side="right") - owner * n
    k = np.clip(k, 0, n - 1)
    dirs = ray_directions(n)
    p1 = dirs[k] * radii[owner, k, None]
    k2 = (k + 1) % n
    p2 = dirs[k2] * radii[owner, k2, None]
    s, r = rng.random(owner.size), rng.random(owner.size)
    flip = s + r > 1
    s[flip], r[flip] = 1 - s[flip], 1 - r[flip]
    pts = origins[owner] + s[:, None] * p1 + r[:, None] * p2
    return pts, owner


def visibility_polygon(
    snapshot: MapSnapshot, point: Array, r_max: float, n_rays: int = 360
) -> shapely.Polygon:
    """The star-polygon approximation of ``V(point)`` as a shapely Polygon (for display and checks)."""
    p = np.asarray(point, dtype=float).reshape(1, 2)
    radii = visibility_radii(snapshot, p, n_rays, r_max)[0]
    return shapely.Polygon(p[0] + ray_directions(n_rays) * radii[:, None])
