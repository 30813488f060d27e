"""Simulation worlds: the true workspace ``W`` of Definition 2.1.

A :class:`World` holds the free space ``W`` (an open set: ``contains`` is strict), its boundary ``dW`` as
directed wall segments (free space on the left, so the left normal is the surface normal ``n`` of
Definition 2.1 and Section 3.2), and *glass*: thin barriers that stop the robot but are invisible to the
laser (the glass door of Section 7, Figure 17). Worlds carry no map knowledge; the simulated laser
(:mod:`drivers.laser`) and robot (:mod:`drivers.robot`) use them as ground truth. The files worlds are
read from are :mod:`drivers.world_files`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString, MultiPolygon, Point, Polygon
from shapely.geometry.polygon import orient
from shapely.ops import polylabel

Geometry = Polygon | MultiPolygon

# |x|, |y| (m) a world file may hold: worlds are buildings in local metres. Beyond this, float geometry
# (GEOS, the ray caster) loses the millimetres a map needs, and 1e300 overflows to inf.
MAX_COORD = 1e6


class WorldError(ValueError):
    """A world file that cannot be used; the message names the file and what is wrong."""

    def __init__(self, source: str | Path, what: str) -> None:
        super().__init__(f"{source}: {what}")
        self.source = str(source)
        self.what = what


# --------------------------------------------------------------------------------------------------
# The world
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class World:
    """The true workspace ``W`` of Definition 2.1, ready for ray casting and collision checks.

    Attributes:
        name: short name (file stem).
        free: the free space (valid ``Polygon`` or ``MultiPolygon``; inside = free).
        walls: (m, 2, 2) boundary segments of ``free``, directed with free space on their LEFT
            (exteriors counter-clockwise, holes clockwise). The laser sees these.
        wall_next: (m,) index of the segment that follows segment ``i`` along its ring.
        glass: (g, 2, 2) segments that block motion but are invisible to the laser.
        source: the path the world was loaded from (or a description).
        info: format-specific metadata (HouseExpo id, rooms, map resolution, ...).
    """

    name: str
    free: Geometry
    walls: np.ndarray
    wall_next: np.ndarray
    glass: np.ndarray
    source: str = ""
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = self.source or self.name
        if not isinstance(self.free, Polygon | MultiPolygon) or self.free.is_empty:
            raise WorldError(where, "free space must be a non-empty Polygon or MultiPolygon")
        if not self.free.is_valid:
            why = shapely.is_valid_reason(self.free)
            raise WorldError(where, f"free space is not a valid polygon: {why}")
        walls = np.array(self.walls, dtype=float).reshape(-1, 2, 2)
        nxt = np.array(self.wall_next, dtype=np.intp).reshape(-1)
        glass = np.array(self.glass, dtype=float).reshape(-1, 2, 2)
        if walls.shape[0] < 3 or nxt.shape != (walls.shape[0],):
            raise WorldError(where, "walls must be (m >= 3, 2, 2) with a (m,) wall_next")
        if nxt.min() < 0 or nxt.max() >= walls.shape[0]:
            raise WorldError(where, "wall_next holds an index out of range")
        if not (np.isfinite(walls).all() and np.isfinite(glass).all()):
            raise WorldError(where, "non-finite wall or glass coordinates")
        for name, arr in (("walls", walls), ("wall_next", nxt), ("glass", glass)):
            object.__setattr__(self, name, _read_only(arr))
        object.__setattr__(self, "info", MappingProxyType(dict(self.info)))
        shapely.prepare(self.free)

    # -- construction -------------------------------------------------------------------------------

    @classmethod
    def from_geometry(
        cls,
        name: str,
        free: Geometry,
        glass: Iterable[Any] | np.ndarray = (),
        source: str = "",
        info: Mapping[str, Any] | None = None,
    ) -> World:
        """Build a world from a free-space polygon: walls are its boundary, directed free-on-the-left."""
        where = source or name
        free = _clean_free(free, where)
        walls, nxt = boundary_segments(free)
        g = np.asarray(list(glass) if not isinstance(glass, np.ndarray) else glass, dtype=float)
        return cls(name, free, walls, nxt, g.reshape(-1, 2, 2), source, dict(info or {}))

    # -- derived arrays and indexes (built once, cached on the instance) ----------------------------

    @cached_property
    def wall_prev(self) -> np.ndarray:
        """(m,) index of the segment before segment ``i`` along its ring."""
        prev = np.empty_like(self.wall_next)
        prev[self.wall_next] = np.arange(self.wall_next.size)
        return _read_only(prev)

    @cached_property
    def wall_lengths(self) -> np.ndarray:
        return _read_only(np.hypot(*(self.walls[:, 1] - self.walls[:, 0]).T))

    @cached_property
    def wall_normals(self) -> np.ndarray:
        """(m, 2) unit LEFT normals: the surface normal of Definition 2.1, pointing into free space."""
        d = self.walls[:, 1] - self.walls[:, 0]
        n = np.column_stack((-d[:, 1], d[:, 0]))
        return _read_only(n / self.wall_lengths[:, None])

    @cached_property
    def corner_normals(self) -> np.ndarray:
        """(m, 2) unit normal at the END vertex of segment ``i``: the average of the normals of ``i`` and
        ``wall_next[i]`` (Section 3.2: a corner is seen if the averaged normal meets the incidence limit)."""
        n = self.wall_normals + self.wall_normals[self.wall_next]
        norm = np.hypot(n[:, 0], n[:, 1])
        # a 180-degree spike (normals opposite): fall back to the segment's own normal
        flat = norm < 1e-12
        n[flat] = self.wall_normals[flat]
        norm[flat] = 1.0
        return _read_only(n / norm[:, None])

    @cached_property
    def wall_tree(self) -> shapely.STRtree:
        """STRtree over the wall segments (what the laser can see)."""
        return shapely.STRtree(shapely.linestrings(self.walls))

    @cached_property
    def barriers(self) -> np.ndarray:
        """(m + g, 2, 2): walls then glass, everything that blocks motion."""
        return _read_only(np.concatenate((self.walls, self.glass), axis=0))

    @cached_property
    def barrier_tree(self) -> shapely.STRtree:
        """STRtree over walls and glass (what blocks motion)."""
        return shapely.STRtree(shapely.linestrings(self.barriers))

    @cached_property
    def components(self) -> list[Polygon]:
        """Connected components of the free space, largest first."""
        polys = list(self.free.geoms) if isinstance(self.free, MultiPolygon) else [self.free]
        return sorted(polys, key=lambda p: -p.area)

    @property
    def area(self) -> float:
        return float(self.free.area)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return tuple(float(v) for v in self.free.bounds)  # type: ignore[return-value]

    # -- queries --------------------------------------------------------------------------------------

    def contains(self, xy: Any) -> np.ndarray:
        """Vectorised: which points ``(..., 2)`` lie strictly inside the free space."""
        xy = np.asarray(xy, dtype=float)
        return shapely.contains_xy(self.free, xy[..., 0], xy[..., 1])

    def clearance(self, xy: Any) -> np.ndarray:
        """Vectorised: distance from points ``(..., 2)`` to the nearest wall or glass segment (unsigned)."""
        xy = np.asarray(xy, dtype=float)
        flat = xy.reshape(-1, 2)
        out = np.empty(flat.shape[0])
        if flat.shape[0]:
            idx, dist = self.barrier_tree.query_nearest(shapely.points(flat), return_distance=True)
            out[idx[0]] = dist
        return out.reshape(xy.shape[:-1])

    def segment_is_free(self, a: Any, b: Any, radius: float = 0.0) -> bool:
        """True when a disc of ``radius`` moving from ``a`` to ``b`` stays in free space and touches no wall
        or glass segment (touching counts as a collision)."""
        a = np.asarray(a, dtype=float)[:2]
        b = np.asarray(b, dtype=float)[:2]
        if not bool(self.contains(a)):
            return False
        geom = Point(a) if np.allclose(a, b, rtol=0.0, atol=1e-12) else LineString([a, b])
        if radius > 0:
            hits = self.barrier_tree.query(geom, predicate="dwithin", distance=radius)
        else:
            hits = self.barrier_tree.query(geom, predicate="intersects")
        return hits.size == 0

    def sweep_fraction(self, a: Any, b: Any, radius: float = 0.0) -> float:
        """Largest ``f`` in [0, 1] such that a disc of ``radius`` moving from ``a`` to ``a + f (b - a)``
        does not come closer than ``radius`` to any wall or glass segment (exact, vectorised).

        Returns 0 when the disc at ``a`` already touches a barrier or ``a`` is not in free space."""
        a = np.asarray(a, dtype=float)[:2]
        b = np.asarray(b, dtype=float)[:2]
        if not bool(self.contains(a)):
            return 0.0
        d = b - a
        dd = float(d @ d)
        if dd < 1e-24:
            return 1.0 if float(self.clearance(a)) > radius else 0.0
        idx = self.barrier_tree.query(LineString([a, b]), predicate="dwithin", distance=max(radius, 1e-12))
        if idx.size == 0:
            return 1.0
        seg = self.barriers[idx]
        return float(min(1.0, _first_contact(a, d, seg, radius)))

    def sample_free_points(
        self,
        rng: Any,
        n: int,
        min_clearance: float = 0.0,
        largest_only: bool = True,
    ) -> np.ndarray:
        """``n`` points drawn uniformly in the free space (the largest component by default) whose clearance
        is at least ``min_clearance``; rejection sampling in batches, reproducible from ``rng``."""
        rng = np.random.default_rng(rng)
        region = self.components[0] if largest_only else self.free
        x0, y0, x1, y1 = region.bounds
        out: list[np.ndarray] = []
        have = 0
        for _ in range(200):
            cand = rng.uniform((x0, y0), (x1, y1), size=(max(4 * n, 256), 2))
            cand = cand[shapely.contains_xy(region, cand[:, 0], cand[:, 1])]
            if min_clearance > 0 and cand.size:
                cand = cand[self.clearance(cand) >= min_clearance]
            out.append(cand)
            have += cand.shape[0]
            if have >= n:
                return np.concatenate(out)[:n]
        raise WorldError(
            self.source or self.name, f"could not sample {n} free points with clearance >= {min_clearance} m"
        )

    def auto_start_pose(self, rng_or_seed: Any = 0, min_clearance: float = 0.5) -> np.ndarray:
        """A start pose ``(x, y, theta)`` in the largest free component, at least ``min_clearance`` from any
        wall or glass: drawn uniformly among such points (reproducible from the seed). If no sampled point
        is that far, the pole of inaccessibility (maximum of the distance to walls) is used; if even that is
        closer, a WorldError says so."""
        rng = np.random.default_rng(rng_or_seed)
        try:
            xy = self.sample_free_points(rng, 1, min_clearance=min_clearance)[0]
        except WorldError:
            pole = polylabel(self.components[0], tolerance=1e-3)
            xy = np.array([pole.x, pole.y])
            best = float(self.clearance(xy))
            if best < min_clearance:
                what = f"no free point with clearance >= {min_clearance} m (best {best:.3f} m)"
                raise WorldError(self.source or self.name, what) from None
        theta = float(rng.uniform(-np.pi, np.pi))
        return np.array([xy[0], xy[1], theta])


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _first_contact(a: np.ndarray, d: np.ndarray, seg: np.ndarray, r: float) -> float:
    """Smallest t >= 0 with dist(a + t d, segment) <= r over segments (k, 2, 2); inf if none."""
    p, q = seg[:, 0], seg[:, 1]
    e = q - p
    L = np.hypot(e[:, 0], e[:, 1])
    ok = L > 1e-15
    u = np.where(ok[:, None], e / np.where(ok, L, 1.0)[:, None], 0.0)
    # already in contact at t = 0?
    w0 = a - p
    s0 = np.clip(np.einsum("ij,ij->i", w0, u), 0.0, L)
    dist0 = np.hypot(*(w0 - s0[:, None] * u).T)
    if (dist0 <= r).any():
        return 0.0
    best = np.full(seg.shape[0], np.inf)
    # (1) endpoint discs: |a + t d - c| = r
    A = float(d @ d)
    for c in (p, q):
        w = a - c
        B = 2.0 * (w @ d)
        C = np.einsum("ij,ij->i", w, w) - r * r
        disc = B * B - 4 * A * C
        with np.errstate(invalid="ignore"):
            t = (-B - np.sqrt(disc)) / (2 * A)
        t = np.where((disc >= 0) & (t >= 0), t, np.inf)
        best = np.minimum(best, t)
    # (2) the two lines parallel to the segment at distance r, within the segment's extent
    n = np.column_stack((-u[:, 1], u[:, 0]))
    h0 = np.einsum("ij,ij->i", w0, n)
    hd = n @ d
    along0 = np.einsum("ij,ij->i", w0, u)
    alongd = u @ d
    for side in (r, -r):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (side - h0) / hd
        s = along0 + t * alongd
        valid = ok & (np.abs(hd) > 1e-15) & (t >= 0) & (s >= 0) & (s <= L)
        best = np.minimum(best, np.where(valid, t, np.inf))
    return float(best.min())


# --------------------------------------------------------------------------------------------------
# Geometry helpers
# --------------------------------------------------------------------------------------------------


def boundary_segments(free: Geometry) -> tuple[np.ndarray, np.ndarray]:
    """Directed boundary segments of a polygon (free on the left) and, for each, the next one on its ring."""
    polys = list(free.geoms) if isinstance(free, MultiPolygon) else [free]
    segs: list[np.ndarray] = []
    nexts: list[np.ndarray] = []
    base = 0
    for poly in polys:
        poly = orient(poly, sign=1.0)  # exterior counter-clockwise, holes clockwise: free on the left
        for ring in (poly.exterior, *poly.interiors):
            c = np.asarray(ring.coords, dtype=float)[:-1]
            keep = np.any(np.abs(c - np.roll(c, 1, axis=0)) > 0, axis=1)
            c = c[keep]
            k = c.shape[0]
            if k < 3:
                continue
            segs.append(np.stack((c, np.roll(c, -1, axis=0)), axis=1))
            nexts.append(base + (np.arange(k) + 1) % k)
            base += k
    if not segs:
        return np.zeros((0, 2, 2)), np.zeros(0, dtype=np.intp)
    return np.concatenate(segs), np.concatenate(nexts)


def polygonal_part(g: shapely.Geometry) -> Geometry:
    """The polygons of a geometry (drops points and lines that ``make_valid`` may leave)."""
    parts = [p for p in shapely.get_parts(g) if isinstance(p, Polygon | MultiPolygon) and not p.is_empty]
    polys: list[Polygon] = []
    for p in parts:
        polys.extend(p.geoms if isinstance(p, MultiPolygon) else [p])
    if not polys:
        return Polygon()
    return polys[0] if len(polys) == 1 else MultiPolygon(polys)


def _clean_free(free: shapely.Geometry, where: str) -> Geometry:
    if free is None or free.is_empty:
        raise WorldError(where, "the free space is empty")
    free = polygonal_part(free)
    if not free.is_empty and not free.is_valid:
        free = polygonal_part(shapely.make_valid(free))
        if not free.is_valid:
            raise WorldError(where, "the free space is not a valid polygon and could not be repaired")
    if free.is_empty or free.area <= 0:
        raise WorldError(where, "the free space has zero area")
    reach = max(abs(b) for b in free.bounds)
    if not reach <= MAX_COORD:
        raise WorldError(
            where,
            f"the free space reaches {reach:g} m from the origin, beyond the {MAX_COORD:g} m a world may "
            "span (worlds are in local metres)",
        )
    # exteriors counter-clockwise, holes clockwise (free space on the left of every ring)
    if isinstance(free, MultiPolygon):
        return MultiPolygon([orient(g, sign=1.0) for g in free.geoms])
    return orient(free, sign=1.0)
