"""Collinear fusion of the merged model's boundary (Section 5.4), vectorised over every ring at once.

Consecutive same-label edges that are collinear within a tolerance are fused: every ring is cut where the
label changes and every run of same-label edges is simplified by a one-sided Douglas-Peucker, in which a
chord replaces a sub-chain only when no dropped vertex lies more than ``tol`` inside the region or more
than ``tol_out`` outside it. Fusion thus never pushes the boundary out of the safe region by more than
``tol_out`` (a plain tolerance would let the union's bumps where views of one wall disagree be smoothed
outward). Run ends are kept, so labels stay where they were and no vertex moves.

The Douglas-Peucker recursion splits every chain independently, so all chains of all rings are split
together, one level of the recursion at a time (numpy over the points of every open sub-chain): the same
vertices are kept as by the recursion chain by chain, in a few dozen array operations a level instead of
a Python loop per chain and split.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from nbv.geometry import ragged_arange

__all__ = ["OUTWARD_TOL", "fuse_collinear", "one_sided_dp"]

OUTWARD_TOL = 1e-4  # m: how far collinear fusion may move the boundary out of the union


def signed_area(ring: np.ndarray) -> float:
    """Shoelace area of a closed ring ``(n, 2)`` (last vertex not repeated); > 0 counter-clockwise."""
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def fuse_collinear(
    rings: Sequence[np.ndarray],
    solids: Sequence[np.ndarray],
    tol: float,
    tol_out: float = OUTWARD_TOL,
    holes: Sequence[bool] | None = None,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Every ``(ring, solid)`` with consecutive same-label edges fused where collinear within ``tol``.

    ``solid[i]`` labels the edge from vertex ``i`` to ``i + 1``; a ring that would keep fewer than three
    vertices or be turned over (a sliver thinner than ``tol``), and one of three or fewer, comes back
    unchanged (the same arrays). The region lies inside
    a ring, or outside it where ``holes[k]`` (a hole of a polygon: the obstacle is inside), whichever way
    the ring runs."""
    rings = [np.asarray(r, dtype=float) for r in rings]
    solids = [np.asarray(s, dtype=bool) for s in solids]
    sizes = np.array([len(r) for r in rings], dtype=np.int64)
    offsets = np.concatenate(([0], np.cumsum(sizes)[:-1])) if len(rings) else np.zeros(0, np.int64)
    holes = [False] * len(rings) if holes is None else list(holes)
    if len(holes) != len(rings):
        raise ValueError(f"{len(rings)} rings but {len(holes)} hole flags")
    run_lo, run_hi, run_orient = [], [], []  # runs as ranges of ring-local indices, end inclusive
    for k, (ring, solid) in enumerate(zip(rings, solids, strict=True)):
        n = len(ring)
        if n <= 3:
            continue
        change = np.flatnonzero(solid != np.roll(solid, 1))
        if change.size == 0:  # one label all round: cut the ring in two runs
            change = np.array([0, n // 2])
        run_lo.append(offsets[k] + change)
        run_hi.append(offsets[k] + np.append(change[1:], change[0] + n))
        # the region is on the left of a ccw ring round it, on the right of a ccw ring round a hole
        orient = (1.0 if signed_area(ring) > 0 else -1.0) * (-1.0 if holes[k] else 1.0)
        run_orient.append(np.full(change.size, orient))
    if not run_lo:
        return list(zip(rings, solids, strict=True))
    lo, hi = np.concatenate(run_lo), np.concatenate(run_hi)
    # the runs' points laid end to end; a run wrapping past its ring's end continues at the ring's start
    ring_of = np.repeat(np.arange(len(rings)), sizes)
    owner, flat = ragged_arange(lo, hi - lo + 1)
    base = offsets[ring_of[lo]]
    flat = base[owner] + (flat - base[owner]) % sizes[ring_of[lo]][owner]
    points = np.concatenate(rings)[flat]
    first = np.concatenate(([0], np.cumsum(hi - lo + 1)[:-1]))
    kept = one_sided_dp(points, first, first + hi - lo, np.concatenate(run_orient), tol, tol_out)
    keep = np.zeros(int(sizes.sum()), dtype=bool)
    keep[flat[kept]] = True
    out = []
    for k, (ring, solid) in enumerate(zip(rings, solids, strict=True)):
        mine = keep[offsets[k] : offsets[k] + sizes[k]]
        # a chord may cut up to tol into the region: across a sliver thinner than that, the chords can
        # turn the ring over, and the region left of them is then outside the old one
        flips = len(ring) > 3 and mine.sum() >= 3 and signed_area(ring[mine]) * signed_area(ring) <= 0
        out.append((ring, solid) if len(ring) <= 3 or mine.sum() < 3 or flips else (ring[mine], solid[mine]))
    return out


def one_sided_dp(
    points: np.ndarray, lo: np.ndarray, hi: np.ndarray, orient: np.ndarray, tol: float, tol_out: float
) -> np.ndarray:
    """Mask of the ``points`` kept by the one-sided Douglas-Peucker of every chain ``points[lo_i..hi_i]``
    (inclusive; end points always kept); ``orient_i`` is +1 where the region lies on the chain's left,
    -1 where it lies on its right."""
    keep = np.zeros(len(points), dtype=bool)
    keep[lo] = keep[hi] = True
    lo, hi, orient = (np.asarray(a) for a in (lo, hi, orient))
    while True:
        open_ = hi - lo >= 2
        lo, hi, orient = lo[open_], hi[open_], orient[open_]
        if lo.size == 0:
            return keep
        owner, idx = ragged_arange(lo + 1, hi - lo - 1)
        a = points[lo]
        ab = points[hi] - a
        length = np.hypot(ab[:, 0], ab[:, 1])
        q = points[idx] - a[owner]
        # signed distance, positive on the region's side of the chord: there the boundary bulges into the
        # region, so the chord passes outside it and dropping the vertex grows the region
        with np.errstate(divide="ignore", invalid="ignore"):  # a point chord's d is not used
            d = orient[owner] * (ab[owner, 0] * q[:, 1] - ab[owner, 1] * q[:, 0]) / length[owner]
        point_chord = (length < 1e-12)[owner]  # a closed sub-chain: its points' distance from the chord's end
        dist = np.hypot(q[:, 0], q[:, 1])
        inside = np.where(point_chord, dist, -d)  # how far the chord cuts into the region
        outside = np.where(point_chord, dist, d)  # how far it passes out of it
        bad = np.maximum(inside - tol, outside - tol_out)
        starts = np.concatenate(([0], np.cumsum(hi - lo - 1)[:-1]))
        worst = np.maximum.reduceat(bad, starts)
        # the first point of each sub-chain where its worst value is reached (argmax's choice)
        split = worst > 0
        at = np.where(bad == worst[owner], np.arange(bad.size), bad.size)
        m = idx[np.minimum.reduceat(at, starts)[split]]
        keep[m] = True
        lo, hi, orient = np.r_[lo[split], m], np.r_[m, hi[split]], np.r_[orient[split], orient[split]]
