"""Small vectorised planar-geometry helpers shared by the planner modules.

Everything here works on numpy arrays of points ``(..., 2)`` and segments ``(..., 2, 2)``; nothing loops
in Python over points or segments.
"""

from __future__ import annotations

import itertools

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

Array = np.ndarray


def cross(u: Array, v: Array) -> Array:
    """z component of the 2-D cross product ``u x v`` (broadcasting over leading axes)."""
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def ragged_arange(starts: Array, counts: Array) -> tuple[Array, Array]:
    """Expand ``counts[i]`` consecutive integers from ``starts[i]`` for every ``i``, without a loop.

    Returns ``(owner, value)``: ``owner[j]`` is the ``i`` that produced ``value[j]``.
    """
    counts = np.asarray(counts, dtype=np.int64)
    owner = np.repeat(np.arange(counts.size), counts)
    first = np.cumsum(counts) - counts
    value = np.arange(owner.size)
    value += np.repeat(np.asarray(starts, dtype=np.int64) - first, counts)
    return owner, value


def polygon_parts(geom: BaseGeometry) -> list[shapely.Polygon]:
    """The polygons of a Polygon or MultiPolygon (empty parts dropped)."""
    return [p for p in shapely.get_parts(geom) if isinstance(p, shapely.Polygon) and not p.is_empty]


def oriented_rings(geom: BaseGeometry) -> list[Array]:
    """Vertex arrays (open, ``(p, 2)``) of all rings, oriented so the region lies on their left.

    Exterior rings come out counter-clockwise and holes clockwise (``shapely.orient_polygons``).
    """
    rings: list[Array] = []
    for poly in polygon_parts(shapely.orient_polygons(geom, exterior_cw=False)):
        for ring in shapely.get_rings(poly):
            xy = shapely.get_coordinates(ring)[:-1]
            if len(xy) >= 3:
                rings.append(xy)
    return rings


def ring_segments(xy: Array) -> Array:
    """The closed ring's edges ``(p, 2, 2)`` from its open vertex list ``(p, 2)``."""
    return np.stack([xy, np.roll(xy, -1, axis=0)], axis=1)


def segment_lengths(seg: Array) -> Array:
    return np.hypot(seg[..., 1, 0] - seg[..., 0, 0], seg[..., 1, 1] - seg[..., 0, 1])


def segments_to_lines(seg: Array) -> Array:
    """A numpy array of shapely LineStrings, one per segment."""
    return shapely.linestrings(np.asarray(seg, dtype=float).reshape(-1, 2, 2))


def sight_blocked(q: Array, w: Array, a: Array, b: Array, eps: float = 1e-9) -> Array:
    """Whether segment ``a b`` meets the sight line from ``q`` to ``w`` strictly before ``w``.

    The sight line is ``q + lam (w - q)`` with ``0 < lam < 1 - eps/|w-q|``; the occluder is closed
    (touching one of its end points blocks).  Parallel segments never block.
    """
    d = w - q
    e = b - a
    aq = a - q
    den = cross(d, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = cross(aq, e) / den
        mu = cross(aq, d) / den
    dist = np.hypot(d[..., 0], d[..., 1])
    ok = np.abs(den) > 1e-15 * np.maximum(dist, 1e-300) * np.hypot(e[..., 0], e[..., 1])
    return ok & (lam > 0) & (lam < 1.0 - eps / np.maximum(dist, 1e-300)) & (mu >= 0) & (mu <= 1)


def chunk_bounds(counts: Array, chunk: int) -> list[tuple[int, int]]:
    """Split ``range(len(counts))`` into consecutive slices whose ``counts`` add up to about ``chunk``."""
    counts = np.asarray(counts, dtype=np.int64)
    if counts.size == 0:
        return []
    total = int(counts.sum())
    cuts = np.searchsorted(np.cumsum(counts), np.arange(chunk, total + chunk, chunk), side="right")
    b = np.unique(np.r_[0, np.minimum(cuts, counts.size), counts.size])
    return [(int(lo), int(hi)) for lo, hi in itertools.pairwise(b) if hi > lo]
