"""NBV candidate generation (Section 6.1; Section 4.2 step 1).

1. On every qualifying free curve ``e`` pick ``sigma * length[e]`` points uniformly at random (at least
   one): the set ``B``.
2. For every ``p`` in ``B`` compute the visibility region ``V(p)`` inside the safe region, limited by
   ``r_max``, and draw ``rho * area[V(p)]`` uniform random points in it: the set ``N_sam``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from nbv.frontiers import FreeCurves
from nbv.paths import SLACK
from nbv.snapshot import MapSnapshot
from nbv.visibility import sample_in_stars, star_areas, visibility_radii

Array = np.ndarray

#: how far (m) a free-curve point is moved into the region before casting its visibility rays
INWARD_OFFSET = 1e-6


@dataclass(frozen=True, eq=False)
class CandidateSamples:
    """The sets ``B`` and ``N_sam`` of Section 6.1.

    Attributes:
        base: ``(b, 2)`` points picked on the free curves (``B``).
        base_area: ``(b,)`` area (m^2) of each point's visibility region ``V(p)``.
        points: ``(n, 2)`` candidates drawn in the visibility regions, inside the safe region (``N_sam``).
        parent: ``(n,)`` index into ``base`` of the point whose ``V(p)`` each candidate was drawn from.
    """

    base: Array
    base_area: Array
    points: Array
    parent: Array


def prepared_region(snapshot: MapSnapshot) -> shapely.Geometry:
    """The safe region, prepared for fast vectorised point/line predicates (cached)."""

    def make() -> shapely.Geometry:
        g = shapely.from_wkb(shapely.to_wkb(snapshot.region))
        shapely.prepare(g)
        return g

    return snapshot.cached("prepared_region", make)


def points_along_curves(
    snapshot: MapSnapshot, curves: FreeCurves, curve: Array, s: Array
) -> tuple[Array, Array]:
    """The points at arc length ``s[i]`` along free curve ``curve[i]``; returns ``(points, piece)``."""
    seg = snapshot.boundary.segments[curves.pieces]
    length = snapshot.boundary.lengths[curves.pieces]
    cum = np.cumsum(length)
    curve_start = np.r_[0.0, cum][np.searchsorted(curves.curve, np.arange(len(curves)))]
    g = curve_start[curve] + np.clip(s, 0.0, curves.lengths[curve])
    j = np.clip(np.searchsorted(cum, g, side="right"), 0, len(cum) - 1)
    frac = np.clip((g - (cum[j] - length[j])) / length[j], 0.0, 1.0)
    return seg[j, 0] + (seg[j, 1] - seg[j, 0]) * frac[:, None], curves.pieces[j]


def points_on_free_curves(
    snapshot: MapSnapshot, curves: FreeCurves, which: Array, per_metre: float, rng: np.random.Generator
) -> tuple[Array, Array]:
    """``max(1, round(per_metre * length))`` uniform random points on each free curve in ``which``.

    Returns ``(points (b, 2), piece (b,))`` where ``piece`` is the boundary piece each point lies on.
    """
    which = np.asarray(which, dtype=np.int64)
    if which.size == 0:
        return np.zeros((0, 2)), np.zeros(0, np.int64)
    n = np.maximum(1, np.rint(per_metre * curves.lengths[which])).astype(np.int64)
    owner = np.repeat(which, n)
    return points_along_curves(snapshot, curves, owner, rng.random(owner.size) * curves.lengths[owner])


def inward_normals(snapshot: MapSnapshot, piece: Array) -> Array:
    """Unit normals of boundary pieces pointing into the region (the pieces have the region on their left)."""
    seg = snapshot.boundary.segments[piece]
    d = seg[:, 1] - seg[:, 0]
    return np.stack([-d[:, 1], d[:, 0]], axis=1) / np.hypot(d[:, 0], d[:, 1])[:, None]


@dataclass(frozen=True, eq=False)
class VisibilityStars:
    """The set ``B`` of Section 6.1 step 1 with the visibility region ``V(p)`` of each point (step 2).

    Attributes:
        base: ``(b, 2)`` points picked on the free curves.
        origin: ``(b, 2)`` the same points nudged into the region (where their rays start).
        radii: ``(b, n_rays)`` the star-shaped ``V(p)``: free distance along each ray, at most ``r_max``.
        area: ``(b,)`` area (m^2) of each ``V(p)``.
        curve: ``(b,)`` the free curve (index into the ``FreeCurves``) each point lies on.
    """

    base: Array
    origin: Array
    radii: Array
    area: Array
    curve: Array


def visibility_stars(
    snapshot: MapSnapshot,
    curves: FreeCurves,
    which: Array,
    r_max: float,
    sigma: float,
    n_rays: int,
    rng: np.random.Generator,
) -> VisibilityStars:
    """Section 6.1 step 1 and the regions of step 2: ``sigma`` points per metre on the free curves
    ``which`` (at least one per curve) and the visibility region of each inside the safe region."""
    base, piece = points_on_free_curves(snapshot, curves, which, sigma, rng)
    if len(base) == 0:
        return VisibilityStars(base, base, np.zeros((0, n_rays)), np.zeros(0), np.zeros(0, np.int64))
    curve_of = np.full(len(snapshot.boundary), -1, dtype=np.int64)
    curve_of[curves.pieces] = curves.curve
    origin = base + INWARD_OFFSET * inward_normals(snapshot, piece)
    region = prepared_region(snapshot)
    inside = shapely.contains_xy(region, origin[:, 0], origin[:, 1])
    base, origin, curve = base[inside], origin[inside], curve_of[piece[inside]]
    radii = visibility_radii(snapshot, origin, n_rays, r_max)
    return VisibilityStars(base, origin, radii, star_areas(radii), curve)


def draw_candidates(
    snapshot: MapSnapshot,
    stars: VisibilityStars,
    rho: float,
    rng: np.random.Generator,
    max_draws: int | None = None,
) -> CandidateSamples:
    """Section 6.1 step 2: ``rho * area[V(p)]`` uniform random points in every ``V(p)`` (stochastically
    rounded), kept where they lie inside the safe region.

    ``max_draws``: when ``rho * sum(area)`` exceeds it, every ``V(p)`` gets proportionally fewer points,
    which draws a uniform subsample of the same distribution for less work.
    """
    expected = rho * stars.area
    if max_draws is not None and expected.sum() > max_draws:
        expected = expected * (max_draws / expected.sum())
    counts = np.floor(expected + rng.random(len(expected))).astype(np.int64)
    pts, parent = sample_in_stars(stars.origin, stars.radii, counts, rng)
    region = prepared_region(snapshot)
    keep = shapely.contains_xy(region, pts[:, 0], pts[:, 1])
    return CandidateSamples(base=stars.base, base_area=stars.area, points=pts[keep], parent=parent[keep])


def generate_candidates(
    snapshot: MapSnapshot,
    curves: FreeCurves,
    which: Array,
    r_max: float,
    sigma: float,
    rho: float,
    n_rays: int,
    rng: np.random.Generator,
    max_draws: int | None = None,
) -> CandidateSamples:
    """Section 6.1: candidates drawn in the visibility regions of random points on the free curves
    (:func:`visibility_stars` then :func:`draw_candidates`)."""
    stars = visibility_stars(snapshot, curves, which, r_max, sigma, n_rays, rng)
    if len(stars.base) == 0:
        return CandidateSamples(stars.base, np.zeros(0), np.zeros((0, 2)), np.zeros(0, np.int64))
    return draw_candidates(snapshot, stars, rho, rng, max_draws)


def points_per_curve(curves: FreeCurves, which: Array, spacing: float) -> Array:
    """How many points ``spacing`` m apart :func:`approach_points` puts on each free curve of ``which``
    (at least one)."""
    return np.maximum(1, np.ceil(curves.lengths[which] / spacing)).astype(np.int64)


def approach_points(
    snapshot: MapSnapshot,
    curves: FreeCurves,
    which: Array,
    part: shapely.Geometry,
    r_max: float,
    spacing: float,
    max_pull: float,
) -> tuple[Array, Array, Array]:
    """The spots next to a frontier that nearest-frontier exploration drives to (Yamauchi 1997): points
    ``spacing`` m apart along the free curves ``which``, each pulled to the nearest point of ``part`` (the
    robot's component of the shrunk region), kept where the frontier point, nudged off the boundary, is
    in sight of its pulled point (or within ``SLACK`` of it) and at most ``r_max`` from it.

    Returns ``(points (k, 2), far (k,), curve (k,))``: ``far`` marks the points pulled farther than
    ``max_pull``, ``curve`` the free curve each lies next to.
    """
    which = np.asarray(which, dtype=np.int64)
    n = points_per_curve(curves, which, spacing)
    owner = np.repeat(which, n)
    first = np.cumsum(n) - n
    i = np.arange(owner.size) - np.repeat(first, n)
    s = (i + 0.5) * curves.lengths[owner] / np.repeat(n, n)
    frontier, piece = points_along_curves(snapshot, curves, owner, s)
    pulled = shapely.get_coordinates(shapely.shortest_line(part, shapely.points(frontier)))[0::2]
    pull = np.hypot(*(pulled - frontier).T)
    probe = frontier + INWARD_OFFSET * inward_normals(snapshot, piece)
    region = prepared_region(snapshot)
    in_sight = shapely.covers(region, shapely.linestrings(np.stack([pulled, probe], axis=1)))
    keep = (pull <= r_max) & (in_sight | (pull <= SLACK))
    return pulled[keep], pull[keep] > max_pull, owner[keep]
