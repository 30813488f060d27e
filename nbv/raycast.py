"""Vectorised ray casting: ``n_rays`` equally spaced rays from many origins against many segments.

This is the discretised ray sweep used by Sections 4.3 and 6.3.  Work is proportional to the number of
(ray, segment) crossings, not to ``origins x rays x segments``: for every (origin, segment) pair closer than
``r_max`` (found with a shapely STRtree) only the rays inside the segment's angular span are expanded,
with ``np.repeat``, and tested.  There is no Python loop over rays or origins (only over memory chunks).

A ray crosses a segment when its end points lie strictly on different sides of the ray's line (a point on
the line counts as being on the right).  With this rule a ray through a shared vertex of two boundary
segments is counted once when the boundary crosses the ray there and zero or two times when it only
touches it, so inside/outside parities along a ray stay exact.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely

from nbv.geometry import chunk_bounds, ragged_arange, segments_to_lines

Array = np.ndarray
TWO_PI = 2.0 * np.pi


def ray_directions(n_rays: int) -> Array:
    """Unit directions ``(n_rays, 2)`` of the rays ``k`` at angle ``2 pi k / n_rays``."""
    ang = np.arange(n_rays) * (TWO_PI / n_rays)
    return np.stack([np.cos(ang), np.sin(ang)], axis=1)


@dataclass(frozen=True, eq=False)
class RayHits:
    """Every crossing of a ray with a segment at distance ``0 < t <= r_max`` (and possibly a few beyond).

    Attributes:
        n_origins, n_rays, r_max: the cast's shape and range.
        key: ``(h,)`` flat index ``origin * n_rays + ray`` of each crossing's ray.
        t: ``(h,)`` distance from the origin.
        segment: ``(h,)`` index of the segment crossed.
        leaving: ``(h,)`` True when the ray passes from the segment's left to its right (for boundary
            pieces oriented with the region on the left: the ray leaves the region there).
    """

    n_origins: int
    n_rays: int
    r_max: float
    key: Array
    t: Array
    segment: Array
    leaving: Array

    @cached_property
    def origin(self) -> Array:
        """``(h,)`` index of each crossing's origin."""
        return self.key // self.n_rays

    @cached_property
    def ray(self) -> Array:
        """``(h,)`` index of each crossing's ray."""
        return self.key % self.n_rays

    def __len__(self) -> int:
        return len(self.t)

    def subset(self, origins: Array) -> RayHits:
        """The crossings of the given origins only, re-indexed ``0 .. len(origins) - 1``."""
        origins = np.asarray(origins, dtype=np.int64)
        new = np.full(self.n_origins, -1, dtype=np.int64)
        new[origins] = np.arange(origins.size)
        m = new[self.origin] >= 0
        return RayHits(
            origins.size,
            self.n_rays,
            self.r_max,
            new[self.origin[m]] * self.n_rays + self.ray[m],
            self.t[m],
            self.segment[m],
            self.leaving[m],
        )

    def first(self, mask: Array | None = None) -> tuple[Array, Array]:
        """Distance ``(P, n_rays)`` to the first crossing (``r_max`` if none) and its segment (-1 if none).

        ``mask`` (per crossing) restricts the crossings considered, e.g. to solid segments.
        """
        size = self.n_origins * self.n_rays
        key, t, seg = self.key, self.t, self.segment
        if mask is not None:
            key, t, seg = key[mask], t[mask], seg[mask]
        dist = np.full(size, self.r_max)
        np.minimum.at(dist, key, t)
        first_seg = np.full(size, -1, dtype=np.int64)
        at_min = t == dist[key]
        first_seg[key[at_min]] = seg[at_min]
        return dist.reshape(self.n_origins, self.n_rays), first_seg.reshape(self.n_origins, self.n_rays)


def cast_rays(
    origins: Array,
    segments: Array,
    n_rays: int,
    r_max: float,
    *,
    tree: shapely.STRtree | None = None,
    chunk: int = 1 << 17,
) -> RayHits:
    """All crossings of ``n_rays`` rays from every origin with ``segments`` within ``r_max``.

    Args:
        origins: ``(P, 2)`` ray origins (must not lie on a segment).
        segments: ``(S, 2, 2)`` segments.
        n_rays: rays per origin; ray ``k`` points at angle ``2 pi k / n_rays``.
        r_max: ray length (m).  A few crossings slightly beyond it may be reported (consumers cap at
            ``r_max``); none nearer is missed.
        tree: optional prebuilt ``STRtree`` over ``segments`` (as LineStrings, same order).
        chunk: maximum number of (ray, segment) tests held in memory at once.
    """
    origins = np.asarray(origins, dtype=float).reshape(-1, 2)
    segments = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    empty = RayHits(
        len(origins),
        n_rays,
        float(r_max),
        np.zeros(0, np.int64),
        np.zeros(0),
        np.zeros(0, np.int64),
        np.zeros(0, bool),
    )
    if len(origins) == 0 or len(segments) == 0:
        return empty
    if tree is None:
        tree = shapely.STRtree(segments_to_lines(segments))
    x, y = origins[:, 0], origins[:, 1]
    oi, si = tree.query(shapely.box(x - r_max, y - r_max, x + r_max, y + r_max))  # bounding-box overlap
    ax, ay = segments[si, 0, 0] - x[oi], segments[si, 0, 1] - y[oi]
    bx, by = segments[si, 1, 0] - x[oi], segments[si, 1, 1] - y[oi]
    ex, ey = bx - ax, by - ay
    # keep the (origin, segment) pairs closer than r_max
    f = np.clip(-(ax * ex + ay * ey) / np.maximum(ex * ex + ey * ey, 1e-300), 0.0, 1.0)
    near = np.flatnonzero(np.hypot(ax + f * ex, ay + f * ey) <= r_max)
    if near.size == 0:
        return empty
    oi, si, ax, ay, bx, by, ex, ey = (v[near] for v in (oi, si, ax, ay, bx, by, ex, ey))
    w = ax * by - ay * bx
    dth = TWO_PI / n_rays
    ang_a, ang_b = np.arctan2(ay, ax), np.arctan2(by, bx)
    delta = (ang_b - ang_a + np.pi) % TWO_PI - np.pi
    lo = np.where(delta >= 0, ang_a, ang_b)
    k_lo = np.floor(lo / dth).astype(np.int64)
    k0 = k_lo % n_rays  # first and last ray of the span: k0 in [0, n), k1 < 2 n (a span is below pi)
    k1 = k0 + (np.ceil((lo + np.abs(delta)) / dth).astype(np.int64) - k_lo)
    cos2 = np.tile(np.cos(np.arange(n_rays) * dth), 2)  # indexable by k in [0, 2 n) without a modulo
    sin2 = np.tile(np.sin(np.arange(n_rays) * dth), 2)

    # the (up to) four rays at either end of the span get the exact sign test
    kb = np.stack([k0, k0 + 1, k1 - 1, k1], axis=1)
    valid = np.ones(kb.shape, bool)
    valid[:, 1] = k0 + 1 < k1
    valid[:, 2] = k1 - 1 > k0 + 1
    valid[:, 3] = k1 > k0
    dx, dy = cos2[kb], sin2[kb]
    pa = dx * ay[:, None] - dy * ax[:, None]
    pb = dx * by[:, None] - dy * bx[:, None]
    den = pb - pa
    with np.errstate(divide="ignore", invalid="ignore"):
        t = w[:, None] / den
    band, j = np.nonzero(valid & ((pa > 0) != (pb > 0)) & (t > 0) & (t <= r_max))
    kk = kb[band, j]
    kk[kk >= n_rays] -= n_rays

    # rays k0 + 2 .. k1 - 2 lie inside the segment's angular span by at least one ray spacing: they
    # certainly cross it, in front of the origin, at t = (a x b) / (d x (b - a)); results are written
    # straight into the output arrays
    inner = np.maximum(k1 - k0 - 3, 0)
    n_in = int(inner.sum())
    size = n_in + band.size
    key = np.empty(size, np.int64)
    t_out = np.empty(size)
    seg = np.empty(size, np.int64)
    leaving = np.empty(size, bool)
    key[n_in:] = oi[band] * n_rays + kk
    t_out[n_in:] = t[band, j]
    seg[n_in:] = si[band]
    leaving[n_in:] = den[band, j] > 0
    at = 0
    for lo_i, hi_i in chunk_bounds(inner, chunk):
        own, k = ragged_arange(k0[lo_i:hi_i] + 2, inner[lo_i:hi_i])
        own += lo_i
        out = slice(at, at + own.size)
        at += own.size
        d = cos2.take(k) * ey.take(own)
        d -= sin2.take(k) * ex.take(own)
        np.divide(w.take(own), d, out=t_out[out])
        np.greater(d, 0, out=leaving[out])
        k[k >= n_rays] -= n_rays
        np.multiply(oi.take(own), n_rays, out=key[out])
        key[out] += k
        np.take(si, own, out=seg[out])
    return RayHits(len(origins), n_rays, float(r_max), key, t_out, seg, leaving)


@dataclass(frozen=True, eq=False)
class FirstHits:
    """The first boundary piece hit by every ray of every origin (within ``r_max``): a cheap, sound
    line-of-sight rejection.

    A segment from an origin to a point is certainly blocked when one of the first pieces hit by the two
    rays bracketing its direction crosses it (those pieces are boundary); otherwise nothing is known.
    """

    origins: Array
    piece: Array
    segments: Array
    r_max: float | None = None

    @cached_property
    def _coords(self) -> tuple[Array, Array, Array, Array]:
        """Piece start and direction as 1-D arrays, with a degenerate piece at index -1 (no hit)."""
        seg = np.concatenate([self.segments, np.zeros((1, 2, 2))])
        return seg[:, 0, 0], seg[:, 0, 1], seg[:, 1, 0] - seg[:, 0, 0], seg[:, 1, 1] - seg[:, 0, 1]

    def blocked(self, rows: Array, points: Array, chunk: int = 1 << 15) -> Array:
        """Whether the segment ``origins[rows[i]] -> points[i]`` certainly crosses a boundary piece.

        Sound whichever rays are consulted, so the bracketing rays need no exact arithmetic.  Works in
        chunks that keep the temporaries in cache.
        """
        rows = np.asarray(rows, dtype=np.int64)
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        if len(rows) > chunk:
            idx = range(0, len(rows), chunk)
            return np.concatenate([self._blocked(rows[i : i + chunk], pts[i : i + chunk]) for i in idx])
        return self._blocked(rows, pts)

    def _blocked(self, rows: Array, pts: Array) -> Array:
        qx, qy = self.origins[rows, 0], self.origins[rows, 1]
        dx, dy = pts[:, 0] - qx, pts[:, 1] - qy
        n = self.piece.shape[1]
        k = (np.arctan2(dy, dx) * (n / TWO_PI) + n).astype(np.int64)  # floor (the argument is > 0)
        k %= n
        base = rows * n
        flat = self.piece.ravel()
        ax, ay, ex, ey = self._coords
        out = np.zeros(len(rows), bool)
        for kk in (k, np.where(k == n - 1, 0, k + 1)):
            occ = flat[base + kk]
            aqx, aqy, px, py = ax[occ] - qx, ay[occ] - qy, ex[occ], ey[occ]
            den = dx * py - dy * px  # d x e
            lam = aqx * py - aqy * px  # (a - q) x e: crossing at q + (lam / den) d
            mu = aqx * dy - aqy * dx  # (a - q) x d: crossing at a + (mu / den) e
            neg = den < 0
            den, lam, mu = np.abs(den), np.where(neg, -lam, lam), np.where(neg, -mu, mu)
            out |= (den > 0) & (lam > 0) & (lam < den) & (mu >= 0) & (mu <= den)
        return out

    def subset(self, rows: Array) -> FirstHits:
        rows = np.asarray(rows, dtype=np.int64)
        return FirstHits(self.origins[rows], self.piece[rows], self.segments, self.r_max)
