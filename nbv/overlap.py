"""Overlap ``zeta(q)``: length of solid curves visible from a candidate under Definition 2.1 (4.2 step 2).

Every solid boundary piece is sampled at a fine step (the midpoints of sub-segments no longer than
``step``, each weighted by its sub-segment length).  A sample ``w`` is visible from ``q`` when

* range: ``|w - q| <= r_max``;
* incidence: the angle between the piece's normal facing ``q`` and ``q - w`` is at most ``tau``, which
  also requires ``q`` on the region side of the piece;
* line of sight: the open segment ``q w`` does not meet the region boundary (solid and free pieces both
  bound the region).  The field of view is not applied: the robot can turn.

Range and incidence are exact (closed form per sample run).  Line of sight is resolved with the candidate's
ray cast (``n_rays`` rays, first boundary piece hit by each): a sample lies in the angular cell between
two consecutive rays, and only samples of a solid piece hit first by one of the cell's two rays can be
visible.  When both rays hit the same piece, its samples in the cell are visible; when they hit different
pieces (an occlusion boundary), each sample is tested exactly against the other ray's piece, the only
possible occluder found by the cast.  Work is proportional to the candidates' cells plus the samples at
occlusion boundaries, not to all the solid length in range.  What can be missed: an occluder, or a
visible sliver, narrower than the ray spacing at that range (the discretisation error of this estimate).
"""

from __future__ import annotations

import numpy as np

from nbv.geometry import chunk_bounds, ragged_arange, sight_blocked
from nbv.snapshot import MapSnapshot

Array = np.ndarray


def _runs(first_piece: Array, solid: Array) -> tuple[Array, Array, Array, Array]:
    """Maximal runs of consecutive rays that hit the same solid piece first.

    Returns ``(candidate, first ray, last ray, piece)`` per run; the last ray may equal ``n_rays`` (ray 0
    again).  Runs are split at ray 0, which only splits a run's samples in two disjoint sets.
    """
    n = first_piece.shape[1]
    nxt = np.roll(first_piece, -1, axis=1)
    inside = (first_piece == nxt) & solid[first_piece]  # cell k (rays k, k+1) lies inside a run
    before = np.roll(inside, 1, axis=1)
    before[:, 0] = False
    after = np.roll(inside, -1, axis=1)
    after[:, -1] = False
    starts = np.flatnonzero(inside & ~before)
    ends = np.flatnonzero(inside & ~after)
    c, k_s = np.divmod(starts, n)
    return c, k_s, ends % n + 1, first_piece.ravel()[starts]


def _sample_range(
    snapshot: MapSnapshot,
    q: Array,
    piece: Array,
    k_from: Array,
    k_to: Array,
    n_rays: int,
    r_max: float,
    tau: float,
    step: float,
) -> tuple[Array, Array, Array]:
    """The samples of ``piece`` seen between rays ``k_from`` and ``k_to`` (counter-clockwise) from ``q``
    that satisfy the range and incidence constraints.

    Returns ``(first sample index, count, sample weight)``; samples are the midpoints of the piece's
    ``ceil(length / step)`` equal sub-segments.
    """
    segs = snapshot.boundary.segments
    ax, ay = segs[piece, 0, 0], segs[piece, 0, 1]
    ex, ey = segs[piece, 1, 0] - ax, segs[piece, 1, 1] - ay
    length = np.hypot(ex, ey)
    ux, uy = ex / length, ey / length
    qx, qy = q[:, 0] - ax, q[:, 1] - ay
    foot = qx * ux + qy * uy
    dist = ux * qy - uy * qx  # > 0: q on the region side of the piece
    half = np.minimum(np.sqrt(np.maximum(r_max**2 - dist**2, 0.0)), dist * np.tan(tau))
    # along the piece, the point hit by a ray moves towards +u as the ray turns counter-clockwise; a ray
    # that does not meet the piece's line in front of q bounds nothing
    ang = np.arange(2 * n_rays) * (2 * np.pi / n_rays)
    cos, sin = np.cos(ang), np.sin(ang)
    d0x, d0y, d1x, d1y = cos[k_from], sin[k_from], cos[k_to], sin[k_to]
    den0 = d0x * uy - d0y * ux
    den1 = d1x * uy - d1y * ux
    with np.errstate(divide="ignore", invalid="ignore"):
        s0 = np.where(den0 > 0, (d0x * qy - d0y * qx) / den0, -np.inf)
        s1 = np.where(den1 > 0, (d1x * qy - d1y * qx) / den1, np.inf)
    s_a = np.maximum(np.maximum(s0, foot - half), 0.0)
    s_b = np.minimum(np.minimum(s1, foot + half), length)
    n_sub = np.maximum(1.0, np.ceil(length / step))
    scale = n_sub / length
    with np.errstate(invalid="ignore"):
        i_a = np.maximum(np.ceil(s_a * scale - 0.5), 0.0)
        i_b = np.minimum(np.ceil(s_b * scale - 0.5) - 1.0, n_sub - 1.0)
    count = np.where((dist > 0) & (s_b > s_a), np.maximum(i_b - i_a + 1.0, 0.0), 0.0)
    return i_a.astype(np.int64), count.astype(np.int64), length / n_sub


def _visible_pieces(
    snapshot: MapSnapshot,
    q_all: Array,
    r_max: float,
    tau: float,
    first_piece: Array,
    step: float,
    chunk: int,
) -> tuple[Array, Array, Array]:
    """The visible solid length as ``(candidate, piece, length)`` contributions (several per pair)."""
    b = snapshot.boundary
    segs = b.segments
    n_rays = first_piece.shape[1]
    solid = np.r_[b.is_solid, False]  # index -1 (no hit) -> not solid
    args = (n_rays, r_max, tau, step)
    out_c, out_p, out_w = [], [], []

    # runs of rays hitting the same solid piece first: all its samples between them are visible
    c, k_s, k_e, piece = _runs(first_piece, solid)
    _, count, weight = _sample_range(snapshot, q_all[c], piece, k_s, k_e, *args)
    out_c.append(c), out_p.append(piece), out_w.append(count * weight)

    # occlusion boundaries: cells whose two rays hit different pieces P, O first; the samples of a solid P
    # in the cell are visible unless O (the only occluder the cast found there) blocks them
    nxt = np.roll(first_piece, -1, axis=1)
    cell = np.flatnonzero(first_piece != nxt)
    f0, f1 = first_piece.ravel()[cell], nxt.ravel()[cell]
    c, k = np.divmod(cell, n_rays)
    sel0, sel1 = solid[f0], solid[f1]
    c = np.r_[c[sel0], c[sel1]]
    k = np.r_[k[sel0], k[sel1]]
    piece = np.r_[f0[sel0], f1[sel1]]
    other = np.r_[f1[sel0], f0[sel1]]
    i_a, count, weight = _sample_range(snapshot, q_all[c], piece, k, k + 1, *args)
    clear = other < 0
    out_c.append(c[clear]), out_p.append(piece[clear]), out_w.append((count * weight)[clear])
    edge = np.flatnonzero(~clear & (count > 0))
    for lo, hi in chunk_bounds(count[edge], chunk):
        own, i = ragged_arange(i_a[edge[lo:hi]], count[edge[lo:hi]])
        t = edge[lo:hi][own]
        p = piece[t]
        f = ((i + 0.5) / np.maximum(1.0, np.ceil(b.lengths[p] / step)))[:, None]
        w = segs[p, 0] + (segs[p, 1] - segs[p, 0]) * f
        o = other[t]
        vis = ~sight_blocked(q_all[c[t]], w, segs[o, 0], segs[o, 1])
        out_c.append(c[t][vis]), out_p.append(p[vis]), out_w.append(weight[t][vis])
    return np.concatenate(out_c), np.concatenate(out_p), np.concatenate(out_w)


def visible_solid_length(
    snapshot: MapSnapshot,
    candidates: Array,
    r_max: float,
    tau: float,
    first_piece: Array,
    step: float = 0.05,
    chunk: int = 1 << 16,
) -> Array:
    """``zeta(q)`` (m) for every candidate.

    Args:
        snapshot: the map.
        candidates: ``(C, 2)`` positions strictly inside the region.
        r_max, tau: Definition 2.1's range and incidence limits.
        first_piece: ``(C, n_rays)`` index of the first boundary piece hit by each ray of each candidate
            (-1 for none), from :meth:`nbv.raycast.RayHits.first`.
        step: sampling step along the solid pieces (m).
        chunk: maximum number of samples tested at once.
    """
    q_all = np.asarray(candidates, dtype=float).reshape(-1, 2)
    if len(q_all) == 0:
        return np.zeros(0)
    c, _, w = _visible_pieces(snapshot, q_all, r_max, tau, first_piece, step, chunk)
    return np.bincount(c, weights=w, minlength=len(q_all)).astype(float)


def visible_solid_scatter(
    snapshot: MapSnapshot,
    candidates: Array,
    r_max: float,
    tau: float,
    first_piece: Array,
    step: float = 0.05,
    chunk: int = 1 << 16,
) -> Array:
    """``(C, 3)``: ``(Sxx, Sxy, Syy)`` of ``S(q) = sum l n n^T`` over the visible solid length ``l`` with
    unit normal ``n`` (arguments as :func:`visible_solid_length`).

    ``trace S = zeta``.  ``S`` is the translational information of a point-to-line alignment against the
    visible walls (per unit of point density), so its smallest eigenvalue (:func:`weakest_overlap`) is
    the wall length that constrains the least constrained direction: zero for one straight wall or a
    corridor's two parallel walls, where an alignment slides.
    """
    q_all = np.asarray(candidates, dtype=float).reshape(-1, 2)
    out = np.zeros((len(q_all), 3))
    if len(q_all) == 0:
        return out
    c, p, w = _visible_pieces(snapshot, q_all, r_max, tau, first_piece, step, chunk)
    d = snapshot.boundary.segments[:, 1] - snapshot.boundary.segments[:, 0]
    u = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-300)[:, None]  # n = (-u_y, u_x): n n^T from u
    ux, uy = u[p, 0], u[p, 1]
    for k, f in enumerate((uy * uy, -ux * uy, ux * ux)):
        out[:, k] = np.bincount(c, weights=w * f, minlength=len(q_all))
    return out


def weakest_overlap(scatter: Array) -> Array:
    """Smallest eigenvalue (m) of each ``S`` of :func:`visible_solid_scatter`."""
    a, b, c = np.asarray(scatter, dtype=float).reshape(-1, 3).T
    return np.maximum(0.5 * (a + c) - np.hypot(0.5 * (a - c), b), 0.0)


def visible_solid_angle(
    snapshot: MapSnapshot, distance: Array, first_piece: Array, r_max: float, tau: float
) -> Array:
    """The angle (rad) of each candidate's view filled by known solid curve: the share of its ray cast
    whose first hit is a solid piece within ``r_max`` seen at an incidence of at most ``tau``
    (Definition 2.1), times ``2 pi``.

    A beam of the real scan falls on a known wall in that angle, so with a beam every ``delta`` radians
    the scan puts about ``angle / delta`` points on the map's walls: the point-to-line pairs ALIGN (5.3)
    needs. ``zeta`` (a length) does not tell them apart: 1.5 m of wall seen at 5 m and 80 deg of
    incidence fills 3 deg of the view, the same length at 1 m facing the sensor 70 deg.
    ``distance``, ``first_piece``: ``(P, n_rays)`` first crossing of each ray (``RayHits.first``).
    """
    b = snapshot.boundary
    seen = seen_solid(b.segments, b.is_solid, distance, first_piece, r_max, tau)
    return seen.sum(axis=1) * (2 * np.pi / seen.shape[1])


def seen_solid(
    segments: Array, is_solid: Array, distance: Array, piece: Array, r_max: float, tau: float
) -> Array:
    """``(P, n_rays)`` True where ray ``k`` (at angle ``2 pi k / n_rays``) crosses a solid piece at
    ``distance`` within ``r_max`` that it meets at an incidence of at most ``tau`` (Definition 2.1).
    ``distance``, ``piece``: ``(P, n_rays)`` one crossing per ray, such as ``RayHits.first`` gives
    (``piece`` -1: none)."""
    dist = np.asarray(distance, dtype=float)
    piece = np.asarray(piece, dtype=np.int64)
    n_rays = piece.shape[1]
    segs = np.concatenate([segments, np.zeros((1, 2, 2))])
    solid = np.r_[is_solid, False]
    d = segs[piece, 1] - segs[piece, 0]
    length = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1e-12)
    ang = np.arange(n_rays) * (2 * np.pi / n_rays)
    # |cos| of the angle between the ray and the piece's normal: |ray x piece direction| / |piece|
    cos_inc = np.abs(np.cos(ang) * d[..., 1] - np.sin(ang) * d[..., 0]) / length
    return solid[piece] & (dist <= r_max) & (cos_inc >= np.cos(tau))
