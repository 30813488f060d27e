"""The global model: union of local safe regions with solid/free boundary labels (Sections 4.1 and 5.4).

``S_g`` is the union of the local safe regions placed at their poses. A piece of its boundary is *solid*
where it lies on a solid edge of some local model and *free* elsewhere; consecutive edges of the same label
that are collinear within the sensor's resolution are fused, but only where that moves the boundary into
the union (never out of it: each local region is conservative, and fusion must not undo that). The model
is rebuilt from a list of (pose, local model) at any time, which is how the map follows the pose graph
when poses are revised.

Free edges come from polygonised arcs and spirals, so the termination test of Section 4.4 ("no free edge
longer than a threshold") is applied to *free curves*: maximal chains of consecutive free edges.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely

from drivers.se2 import transform_points

from .collinear_fusion import OUTWARD_TOL, fuse_collinear
from .safe_region import LocalSafeRegion, ring_edges

GRID = 1e-6  # m: precision grid of the union (far below the sensor's resolution)

__all__ = [
    "OUTWARD_TOL",
    "GlobalMap",
    "edges_along",
    "edges_behind",
    "free_chains",
    "label_boundary",
    "merge_local_models",
    "rings_of",
]


@dataclass(frozen=True)
class GlobalMap:
    """``M_g``: the global safe region and its labelled boundary, in the map frame.

    Attributes:
        region: the union of the local safe regions (Polygon or MultiPolygon).
        rings: boundary rings (k, 2), not closed; exteriors counter-clockwise, holes clockwise.
        solid: per ring, (k,) bool labels of the edges ``ring[i] -> ring[i+1]``.
        small_obstacles: apex polylines of small obstacles (Section 5.5), map frame.
        sources: the solid edges of all the local models it was merged from (map frame), which decide the
            labels when the model is extended.
        exact: the union before collinear fusion (None: ``region``). Extending the model unites this,
            not ``region``: each fusion may move the boundary out of the union by ``OUTWARD_TOL``, and
            fusing the fused region again, view after view, added those moves up.
    """

    region: shapely.Polygon | shapely.MultiPolygon
    rings: tuple[np.ndarray, ...]
    solid: tuple[np.ndarray, ...]
    small_obstacles: tuple[np.ndarray, ...] = field(default=())
    sources: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)), repr=False)
    sources_tree: shapely.STRtree | None = field(default=None, repr=False, compare=False)  # of sources
    exact: shapely.Polygon | shapely.MultiPolygon | None = field(default=None, repr=False, compare=False)

    @property
    def edges(self) -> np.ndarray:
        if not self.rings:
            return np.zeros((0, 2, 2))
        return np.concatenate([ring_edges(r) for r in self.rings])

    @property
    def labels(self) -> np.ndarray:
        return np.concatenate(self.solid) if self.solid else np.zeros(0, dtype=bool)

    def solid_edges(self) -> np.ndarray:
        """``Pi_g``: the walls, (n, 2, 2)."""
        return self.edges[self.labels]

    def free_edges(self) -> np.ndarray:
        """The free edges, (m, 2, 2)."""
        return self.edges[~self.labels]

    def free_curves(self) -> list[np.ndarray]:
        """Maximal chains of consecutive free edges, each a (p, 2) polyline."""
        out: list[np.ndarray] = []
        for ring, lab in zip(self.rings, self.solid, strict=True):
            out.extend(free_chains(ring, lab))
        return out

    def free_curve_lengths(self) -> np.ndarray:
        return np.array([np.hypot(*np.diff(c, axis=0).T).sum() for c in self.free_curves()])

    def longest_free_curve(self) -> float:
        """Section 4.4: the layout is complete when this is below the threshold."""
        lengths = self.free_curve_lengths()
        return float(lengths.max(initial=0.0))

    def walled_free_edges(self, reach: float) -> np.ndarray:
        """Free edges (w, 2, 2) that lie, along their whole length, behind a wall some view saw
        (:attr:`sources`, free space on their left) and within ``reach`` of it: no frontier. The union
        only grows, so a view registered a few centimetres off leaves its sliver through a wall for good,
        and the sliver's far side is a free edge behind a seen wall; the gain's rays pass the wall (inside
        the union it is no boundary) and count the room beyond, which no view from this side will ever
        see (measured on the HouseExpo plan 7d66e6a53e8a: a 2 m sliver 1-6 cm deep held the NBV robot for
        230 sensing operations). Only behind: a doorway's frontier lies beside the jambs, not behind them
        (the first version, any free edge within ``reach`` of a wall, closed 0.54 m doors)."""
        free = self.free_edges()
        if reach <= 0 or len(free) == 0:
            return free[:0]
        return free[edges_behind(free, self.sources, reach, self.sources_tree)]

    def free_curves_longer_than(self, threshold: float) -> list[np.ndarray]:
        return [c for c in self.free_curves() if np.hypot(*np.diff(c, axis=0).T).sum() > threshold]

    @property
    def area(self) -> float:
        return float(self.region.area)


def free_chains(ring: np.ndarray, solid: np.ndarray) -> list[np.ndarray]:
    """Split a closed ring into maximal runs of consecutive free edges (as open polylines)."""
    n = len(ring)
    if n == 0:
        return []
    free = ~np.asarray(solid, dtype=bool)
    if free.all():
        return [np.vstack((ring, ring[:1]))]
    if not free.any():
        return []
    # rotate so that the ring starts right after a solid edge
    first_solid = int(np.flatnonzero(~free)[0])
    shift = first_solid + 1
    r = np.roll(ring, -shift, axis=0)
    f = np.roll(free, -shift)
    out = []
    i = 0
    while i < n:
        if not f[i]:
            i += 1
            continue
        j = i
        while j < n and f[j]:
            j += 1
        idx = np.arange(i, j + 1) % n
        out.append(r[idx])
        i = j
    return out


def rings_of(geom) -> list[np.ndarray]:
    """Exterior (ccw) and hole (cw) rings of a polygonal geometry, not closed."""
    geom = shapely.geometry.polygon.orient(geom, 1.0) if isinstance(geom, shapely.Polygon) else geom
    polys = getattr(geom, "geoms", [geom])
    out = []
    for p in polys:
        if p.is_empty:
            continue
        p = shapely.geometry.polygon.orient(p, 1.0)
        out.append(np.asarray(p.exterior.coords)[:-1])
        out.extend(np.asarray(h.coords)[:-1] for h in p.interiors)
    return out


LABEL_SAMPLE = 0.05  # m: spacing of the points at which a boundary edge is tested against solid edges


def label_boundary(
    rings: Sequence[np.ndarray], solid_segments: np.ndarray, tol: float, tree: shapely.STRtree | None = None
) -> list[np.ndarray]:
    """Label every ring edge solid when it lies on the solid segments (within ``tol``), else free.

    An edge lies on them when points along it, at most ``LABEL_SAMPLE`` apart and its endpoints
    included, are all within ``tol`` of some solid segment: not necessarily the same one, since an edge
    of an extended model may be the fused edge of a base model that spans several local models' views
    of one wall (testing only against single segments labelled 10 m of seen corridor wall free).
    ``tree``: an STRtree of ``solid_segments`` as linestrings, if one was built already.
    """
    if not rings:
        return []
    a = np.concatenate(rings)
    b = np.concatenate([np.roll(r, -1, axis=0) for r in rings])
    solid = edges_along(np.stack((a, b), axis=1), solid_segments, tol, tree)
    return np.split(solid, np.cumsum([len(r) for r in rings])[:-1])


def edges_along(
    edges: np.ndarray, segments: np.ndarray, tol: float, tree: shapely.STRtree | None = None
) -> np.ndarray:
    """``(k,)`` True for each of ``edges`` (k, 2, 2) whose points, sampled at most ``LABEL_SAMPLE``
    apart (end points included), all lie within ``tol`` of some of ``segments`` (n, 2, 2); an edge whose
    ends lie within ``tol`` of the same segment is not sampled (it lies within ``tol`` of it all along).
    ``tree``: an STRtree of ``segments`` as linestrings, if one was built already."""
    if len(segments) == 0:
        return np.zeros(len(np.asarray(edges).reshape(-1, 2, 2)), dtype=bool)
    if tree is None:
        tree = shapely.STRtree(shapely.linestrings(segments))
    edges = np.asarray(edges, dtype=float).reshape(-1, 2, 2)
    out = np.zeros(len(edges), dtype=bool)
    if len(edges) == 0:
        return out
    # the distance to one segment is convex along an edge: an edge whose two ends lie within tol of the
    # same segment lies within tol of it all along (most edges of a wall: no sampling)
    point, seg = tree.query(shapely.points(edges.reshape(-1, 2)), predicate="dwithin", distance=tol)
    end_pass = np.zeros(2 * len(edges), dtype=bool)
    end_pass[point] = True
    key = (point // 2) * len(segments) + seg
    held = np.intersect1d(key[point % 2 == 0], key[point % 2 == 1]) // len(segments)
    out[held] = True
    rest = np.flatnonzero(end_pass.reshape(-1, 2).all(axis=1) & ~out)

    def near(pts: np.ndarray) -> np.ndarray:
        hit = np.zeros(len(pts), dtype=bool)
        hit[tree.query(shapely.points(pts), predicate="dwithin", distance=tol)[0]] = True
        return hit

    out[rest] = _all_samples(edges[rest], near, ends_pass=True)
    return out


#: m: a point this far in front of a wall (on its free side) still counts as behind it (the wall's face)
BEHIND_SLACK = 0.02


def edges_behind(
    edges: np.ndarray, walls: np.ndarray, reach: float, tree: shapely.STRtree | None = None
) -> np.ndarray:
    """``(k,)`` True for each of ``edges`` (k, 2, 2) whose points, sampled at most ``LABEL_SAMPLE``
    apart (end points included), all lie behind some of ``walls`` (n, 2, 2; oriented, free space on
    their left) within ``reach``: on the obstacle side of its line (or at most ``BEHIND_SLACK`` in
    front), projecting onto the segment itself."""
    if len(walls) == 0:
        return np.zeros(len(np.asarray(edges).reshape(-1, 2, 2)), dtype=bool)
    walls = np.asarray(walls, dtype=float)
    if tree is None:
        tree = shapely.STRtree(shapely.linestrings(walls))

    def behind(pts: np.ndarray) -> np.ndarray:
        i, j = tree.query(shapely.points(pts), predicate="dwithin", distance=reach)
        a, d = walls[j, 0], walls[j, 1] - walls[j, 0]
        length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
        q = pts[i] - a
        along = (q[:, 0] * d[:, 0] + q[:, 1] * d[:, 1]) / length
        side = (d[:, 0] * q[:, 1] - d[:, 1] * q[:, 0]) / length  # > 0: the free side
        ok = (along >= -BEHIND_SLACK) & (along <= length + BEHIND_SLACK) & (side <= BEHIND_SLACK)
        hit = np.zeros(len(pts), dtype=bool)
        hit[i[ok]] = True
        return hit

    return _all_samples(edges, behind)


def _all_samples(edges: np.ndarray, passes, ends_pass: bool = False) -> np.ndarray:
    """``(k,)`` True for each of ``edges`` (k, 2, 2) all of whose points, sampled at most ``LABEL_SAMPLE``
    apart (end points included), pass ``passes`` (``(p, 2)`` points -> ``(p,)`` bool, vectorised). The
    end points are tested first (``ends_pass``: the caller has, and both ends of every edge passed); only
    the edges whose both ends pass are sampled."""
    edges = np.asarray(edges, dtype=float).reshape(-1, 2, 2)
    out = np.zeros(len(edges), dtype=bool)
    if len(edges) == 0:
        return out
    if ends_pass:
        both = np.arange(len(edges))
    else:
        both = np.flatnonzero(passes(edges.reshape(-1, 2)).reshape(-1, 2).all(axis=1))
    if both.size == 0:
        return out
    a, b = edges[both, 0], edges[both, 1]
    n_samples = np.maximum(np.ceil(np.hypot(*(b - a).T) / LABEL_SAMPLE).astype(int), 1) + 1
    edge = np.repeat(np.arange(len(a)), n_samples)
    first = np.concatenate(([0], np.cumsum(n_samples)[:-1]))
    t = (np.arange(edge.size) - first[edge]) / (n_samples[edge] - 1)
    out[both] = np.logical_and.reduceat(passes(a[edge] + t[:, None] * (b[edge] - a[edge])), first)
    return out


def merge_local_models(
    items: Sequence[tuple[np.ndarray, LocalSafeRegion]],
    resolution: float = 0.01,
    small_obstacles: Sequence[np.ndarray] = (),
    label_tol: float | None = None,
    base: GlobalMap | Sequence[GlobalMap] | None = None,
) -> GlobalMap:
    """Rebuild ``M_g`` from local models at their poses (Section 5.4).

    Args:
        items: (pose, local model) pairs; pose = sensor pose (x, y, theta) in the map frame.
        resolution: the sensor's resolution (m): the collinear-fusion tolerance.
        small_obstacles: apex polylines of small obstacles, map frame (kept in their own layer).
        label_tol: a boundary edge within this distance of a local model's solid edge is solid (default:
            ``resolution``). Give it the polyline tolerance ``eps``: where two views of the same wall are
            a few millimetres apart, the sliver between them is wall, not a frontier.
        base: a model to extend (the paper's ``S_g(q_k) = s_l(q_k) U S_g(q_k-1)``): ``items`` are then only
            the new local models, which saves re-uniting the old ones when no pose has moved. Several
            models (partial unions of blocks of keyframes) are united with one another and the items
            (their unions before fusion, :attr:`GlobalMap.exact`).
    """
    polys = []
    solid_segs = []
    for pose, local in items:
        if local.is_empty:
            continue
        ring = transform_points(pose, local.ring)
        polys.append(shapely.Polygon(ring))
        edges = ring_edges(ring)
        solid_segs.append(edges[local.solid])
    bases = [] if base is None else [base] if isinstance(base, GlobalMap) else list(base)
    for b in bases:
        if not b.region.is_empty:
            polys.append(b.region if b.exact is None else b.exact)
            solid_segs.append(b.sources)
    if not polys:
        return GlobalMap(shapely.Polygon(), (), (), tuple(small_obstacles))
    polys = [p if p.is_valid else shapely.make_valid(p) for p in polys]
    # snap-rounded overlay (OverlayNG): robust where many local boundaries nearly coincide
    region = shapely.union_all(polys, grid_size=GRID)
    region = _polygonal(region)
    solid_all = np.concatenate(solid_segs) if solid_segs else np.zeros((0, 2, 2))
    parts = [
        shapely.geometry.polygon.orient(g, 1.0) for g in getattr(region, "geoms", [region]) if not g.is_empty
    ]
    groups = [
        [np.asarray(g.exterior.coords)[:-1], *(np.asarray(h.coords)[:-1] for h in g.interiors)] for g in parts
    ]
    rings = [r for grp in groups for r in grp]
    tree = shapely.STRtree(shapely.linestrings(solid_all)) if len(solid_all) else None
    labels = label_boundary(rings, solid_all, tol=resolution if label_tol is None else label_tol, tree=tree)
    holes = [i > 0 for grp in groups for i in range(len(grp))]  # each group: exterior, then its holes
    fusions = fuse_collinear(rings, labels, resolution, holes=holes)
    rings_f: list[np.ndarray] = []
    labels_f: list[np.ndarray] = []
    polys_f = []
    k = 0
    for grp in groups:
        exact = list(zip(grp, labels[k : k + len(grp)], strict=True))
        # fusing runs independently can make a ring touch itself at a spike: keep such a ring as it was
        fused = [
            (fr, fl) if shapely.LinearRing(fr).is_simple else (r, lab)
            for (r, lab), (fr, fl) in zip(exact, fusions[k : k + len(grp)], strict=True)
        ]
        k += len(grp)
        poly = shapely.Polygon(fused[0][0], [f[0] for f in fused[1:]])
        if not poly.is_valid:  # a fused hole crossing or leaving its fused exterior: keep the exact rings
            fused = exact
            poly = shapely.Polygon(grp[0], grp[1:])
        polys_f.append(poly)
        rings_f.extend(f[0] for f in fused)
        labels_f.extend(f[1] for f in fused)
    region_f = polys_f[0] if len(polys_f) == 1 else shapely.MultiPolygon(polys_f)
    if not region_f.is_valid:  # fused polygons overlapping one another: fall back to the exact union
        # (the union itself: rebuilding it from its rings gave a hole to every exterior covering the
        # hole's centroid, an island in a hole too)
        rings_f, labels_f = list(rings), list(labels)
        region_f = region
    return GlobalMap(
        region_f, tuple(rings_f), tuple(labels_f), tuple(small_obstacles), solid_all, tree, region
    )


def _polygonal(geom):
    """Keep only the polygonal part of a GEOS result."""
    if isinstance(geom, shapely.Polygon | shapely.MultiPolygon):
        return geom
    parts = [g for g in getattr(geom, "geoms", []) if isinstance(g, shapely.Polygon | shapely.MultiPolygon)]
    return shapely.union_all(parts) if parts else shapely.Polygon()
