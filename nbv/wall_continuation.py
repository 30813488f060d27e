"""Walls assumed to go on past the end of what was seen, for the gain (not in the paper).

The gain ``A(q)`` of Section 4.3 counts all unexplored space a candidate's rays reach through free
curves, out to ``r_max``.  Where a free curve closes a room's corner that the sensor did not reach (an arc
at ``r_max``, or a spiral where the walls were seen at grazing incidence), the rays through it run on
beyond the two walls, outside the building: a view into the corner is credited with 17-42 m^2 where
0.5-1.7 m^2 is truly visible (measured on HouseExpo plan 66629d413160, where nbv_pg drove 33 m for 2 %
of coverage after such corners).  Nearest-frontier exploration, which ignores the gain, is not misled.

The remedy is the simplest prediction of the unknown that indoor maps allow: a straight wall that ends
at a free curve goes on in the same direction.  Every junction of a straight solid chain (at least
``min_wall`` long) with a free curve is continued by a segment of length ``length`` along the chain's
direction, and a ray of the gain stops where it crosses such a segment *in unexplored space* (outside the
safe region).  A ray that crosses the line inside the safe region (a doorway the robot has seen
through, the jamb of a room it looked into) is not stopped there, so a door beyond a jamb keeps its gain:
only space that a ray reaches past a free curve *and* past the line of a known wall is not counted.

Measured (``nbv_pg_cont`` in docs/benchmarks.md, 42 runs over 12 HouseExpo plans and 2 buildings):
the path to 95 % coverage unchanged run by run (0.98x), 21 % more sensing operations to finish, since
the corners, no longer worth a detour while the robot is near, are visited at the end; hence off by
default (``PlannerConfig.wall_continuation`` 0).
"""

from __future__ import annotations

import numpy as np

from nbv.raycast import RayHits
from nbv.snapshot import BoundaryPieces

Array = np.ndarray

#: a continuation starts this far (m) beyond the junction, off the boundary the rays' crossings lie on
OFFSET = 1e-3


def continuation_segments(
    boundary: BoundaryPieces,
    length: float,
    min_wall: float = 0.5,
    straightness: float = 0.05,
    max_pieces: int = 64,
) -> Array:
    """``(c, 2, 2)`` continuations of the straight walls that end at a frontier.

    Args:
        boundary: the snapshot's oriented pieces.
        length: length (m) of every continuation (the sensor's range covers every use).
        min_wall: a junction's solid chain is followed back from the free curve until it is this long (m);
            a chain shorter than that (an obstacle's corner, a stub) is not continued.
        straightness: the chain's vertices must lie within this distance (m) of the chord from its far end
            to the junction; a chain bent within ``min_wall`` (a corner just before the junction) is not
            continued.
        max_pieces: at most this many pieces are followed from a junction.
    """
    seg = boundary.segments
    if len(seg) == 0:
        return np.zeros((0, 2, 2))
    solid, frontier, nxt = boundary.is_solid, boundary.is_frontier, boundary.next
    prev = np.empty_like(nxt)
    prev[nxt] = np.arange(len(nxt))
    out = []
    # the wall arriving at a frontier (solid piece before a free one), followed backwards; and the wall
    # leaving a frontier (solid piece after a free one), followed forwards
    for step, near_end, far_end, joints in (
        (prev, 1, 0, prev[np.flatnonzero(frontier & solid[prev])]),
        (nxt, 0, 1, nxt[np.flatnonzero(frontier & solid[nxt])]),
    ):
        if joints.size == 0:
            continue
        junction = seg[joints, near_end]
        piece = joints.copy()
        far = seg[piece, far_end]
        walked = np.hypot(*(far - junction).T)
        alive = np.ones(joints.size, bool)  # still walking: chain not yet min_wall long
        ok = np.ones(joints.size, bool)  # still a candidate continuation
        vertices = [far.copy()]
        for _ in range(max_pieces):
            alive &= ok & (walked < min_wall)
            if not alive.any():
                break
            piece = np.where(alive, step[piece], piece)
            ok &= ~alive | solid[piece]  # the chain ended (a free piece) before min_wall
            far = np.where(alive[:, None], seg[piece, far_end], far)
            walked = np.where(alive, np.hypot(*(far - junction).T), walked)
            vertices.append(far.copy())
        ok &= walked >= min_wall
        chord = junction - far
        norm = np.hypot(*chord.T)
        u = chord / np.maximum(norm, 1e-12)[:, None]
        # distance of every vertex walked to the chord's line
        dev = np.max(
            [np.abs(u[:, 0] * (v - junction)[:, 1] - u[:, 1] * (v - junction)[:, 0]) for v in vertices],
            axis=0,
        )
        ok &= dev <= straightness
        j, d = junction[ok], u[ok]
        out.append(np.stack([j + OFFSET * d, j + length * d], axis=1))
    return np.concatenate(out) if out else np.zeros((0, 2, 2))


def stops_in_unexplored(hits: RayHits, walls: RayHits) -> Array:
    """``(P * n_rays,)`` distance along every ray to its first crossing of a continuation (``walls``, cast
    from the same origins with the same rays) that lies outside the safe region (``inf`` if none).

    Whether a point at distance ``t`` lies outside follows from the boundary crossings of ``hits`` before
    it, as in :mod:`nbv.gain`: the origin lies inside, every exit counts -1 and every entry +1.
    """
    size = hits.n_origins * hits.n_rays
    stop = np.full(size, np.inf)
    if len(walls) == 0:
        return stop
    crosses = np.isin(hits.key, walls.key)  # only the rays that cross a continuation need their depth
    key = np.concatenate([hits.key[crosses], walls.key])
    t = np.concatenate([hits.t[crosses], walls.t])
    weight = np.concatenate([np.where(hits.leaving[crosses], -1, 1), np.zeros(len(walls), np.int64)])
    order = np.lexsort((t, key))
    key, t, weight = key[order], t[order], weight[order]
    is_wall = order >= int(crosses.sum())
    total = np.cumsum(weight)
    first = np.r_[True, key[1:] != key[:-1]]
    start = np.maximum.accumulate(np.where(first, np.arange(len(key)), 0))  # each ray's first crossing
    depth = total - (total - weight)[start]  # exits and entries of the ray up to and at each crossing
    outside = is_wall & (depth < 0)
    np.minimum.at(stop, key[outside], t[outside])
    return stop
