"""How a planned path is driven: cut into legs, and each leg checked against the latest view.

A long path is cut into legs of at most ``[run] max_leg_m`` with a sensing operation after each (the
odometry prior of every alignment stays short, Section 5.3), and driven in straight pieces.

The leg guard (beyond the paper): Section 4.5 drives the robot along a path planned in the global safe
region. That region places every view by its pose estimate, so a misregistered view (a failed or wrong
alignment, drift before a loop closes) can hold a wall inside it, and the path through it ends on
contact. The walls the sensing operation just made sees (its polylines, Section 5.1) are right relative
to the robot whatever the map's error, and the robot steers by the same pose estimate that places them,
so a leg is driven only as far as the robot's disc keeps clear of them; the rest waits for the next
sensing operation. That is the obstacle layer of ROS navigation's local costmap: it marks what the
current scan sees and leaves unknown space to the global plan. (The latest local safe region itself is
too strict a test: a path round a corner leaves it at the corner, where the robot cannot see behind;
measured on the default run: 11 goals given up, 28 sensing operations instead of 15.) Here too: the
guard's disc (:func:`guard_radius`), the walls it tests (:func:`walls_in_map`) and the bump it leaves
where it stops the robot at once (:func:`guard_bump`); the legs are driven by ``hybridmap.explore``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

import numpy as np
import shapely

from drivers.se2 import transform_points

from .config import Config
from .planner_view import BUMP_RADIUS_M
from .polylines import Polyline

__all__ = [
    "confirmed_leg",
    "guard_bump",
    "guard_radius",
    "leg_is_whole_path",
    "path_length",
    "split_path",
    "truncate_path",
    "walls_in_map",
]


def split_path(path: np.ndarray, step: float, at_vertices: bool = False) -> list[np.ndarray]:
    """A polyline cut into consecutive pieces of at most ``step`` metres (each starts where the previous
    ended; the last holds the path's end). ``step <= 0``: the whole path as one piece. ``at_vertices``:
    also cut at every vertex (straight pieces)."""
    path = np.asarray(path, dtype=float).reshape(-1, 2)
    if at_vertices:
        keep = np.r_[True, np.hypot(*np.diff(path, axis=0).T) > 1e-12]
        path = path[keep]
        if len(path) < 2:
            return [path]
        return [q for a, b in itertools.pairwise(path) for q in split_path(np.vstack((a, b)), step)]
    seg = np.hypot(*np.diff(path, axis=0).T)
    cum = np.concatenate(([0.0], np.cumsum(seg)))
    if step <= 0 or cum[-1] <= step:
        return [path]
    cuts = np.arange(step, cum[-1] - 1e-9, step)
    at = np.column_stack([np.interp(cuts, cum, path[:, i]) for i in range(2)])
    # vertices and cut points in order of arc length; a cut that falls on a vertex is kept once
    s_all = np.concatenate((cum, cuts))
    order = np.argsort(s_all, kind="stable")
    pts = np.vstack((path, at))[order]
    is_cut = order >= len(path)
    pieces, start = [], 0
    for i in np.flatnonzero(is_cut):
        pieces.append(pts[start : i + 1])
        start = i
    pieces.append(pts[start:])
    return [p[np.r_[True, np.hypot(*np.diff(p, axis=0).T) > 1e-12]] for p in pieces if len(p) >= 2] or [path]


def truncate_path(path: np.ndarray, max_length: float, slack: float = 0.0) -> np.ndarray:
    """The first ``max_length`` metres of a polyline path; the whole path when it is at most
    ``max_length + slack`` long (a last leg shorter than ``slack`` is not worth a sensing operation of
    its own, and one that ended that short of the goal would not count as reaching it)."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    cum = np.concatenate(([0.0], np.cumsum(seg)))
    if cum[-1] <= max_length + slack:
        return path
    k = int(np.searchsorted(cum, max_length))  # path[k-1] is within reach, path[k] is not
    t = (max_length - cum[k - 1]) / max(seg[k - 1], 1e-12)
    end = path[k - 1] + t * (path[k] - path[k - 1])
    return np.vstack((path[:k], end))


#: m between the points of a path where a leg's end is tried (leg_length_in_view)
LEG_STOP_STEP_M = 0.25


def leg_length_in_view(
    path: np.ndarray,
    overlap: Callable[[np.ndarray], np.ndarray],
    max_length: float,
    slack: float,
    min_overlap: float,
    min_length: float = 1.0,
) -> float:
    """Where along ``path`` (m of arc) the first leg should end so that its sensing operation sees at
    least ``min_overlap`` m of mapped wall (``overlap(points)``: ``zeta``, Section 4.2 step 2, the
    paper's condition for ALIGN, which it asks of the goal only): ``max_length`` when that point sees
    enough (the legs of :func:`truncate_path`); else the farthest point before it, but not nearer than
    ``min_length``, that does; else the nearest beyond it that does; else the whole path (its goal met
    the overlap when it was chosen). A stop in the open, with no wall in range, would place its
    keyframe by the odometry alone and map what the next views see with that error. Points are tried
    every ``LEG_STOP_STEP_M``; a path at most ``max_length + slack`` long is one leg."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    cum = np.concatenate(([0.0], np.cumsum(seg)))
    total = float(cum[-1])
    if total <= max_length + slack:
        return total
    back = np.arange(max_length, min_length - 1e-9, -LEG_STOP_STEP_M)
    ahead = np.arange(max_length + LEG_STOP_STEP_M, total - slack + 1e-9, LEG_STOP_STEP_M)
    s = np.concatenate((back, ahead))
    xy = np.stack([np.interp(s, cum, path[:, 0]), np.interp(s, cum, path[:, 1])], axis=1)
    good = np.asarray(overlap(xy)) >= min_overlap
    if good.any():
        return float(s[np.argmax(good)])  # back (farthest first), then ahead (nearest first)
    return total


def leg_is_whole_path(leg: np.ndarray, path: np.ndarray) -> bool:
    """Whether ``truncate_path`` left ``path`` whole (a cut in its last segment keeps the vertex count,
    so the count alone does not tell: it used to, and a goal was taken as reached after its first leg)."""
    return len(leg) == len(path) and bool(np.array_equal(leg[-1], path[-1]))


#: slack (m) under the start's clearance: the robot already stands there, and may move away from a wall
#: nearer than its radius (the planner's margin is not the odometry's), but not nearer to it
_START_TOLERANCE_M = 1e-3


def confirmed_leg(
    leg: np.ndarray, walls: shapely.Geometry, radius: float, near_start: float | None = None
) -> np.ndarray:
    """The longest first part of ``leg`` ((k, 2), from the robot's position, map frame) along which a
    disc of ``radius`` keeps clear of ``walls`` (what the robot sees now: the last sensing operation's
    polylines, map frame). A robot that already stands nearer than ``radius`` to a wall may drive on as
    long as it comes no nearer to it than it is; with ``near_start`` (m), only for that far along the leg,
    after which the whole disc must be clear again (without it, the robot may run along the wall at the
    smaller clearance for the whole leg). Returns ``leg`` itself when it is confirmed whole, else its first
    part (possibly the start alone)."""
    leg = np.asarray(leg, dtype=float).reshape(-1, 2)
    if len(leg) < 2 or walls.is_empty:
        return leg
    start = shapely.points(leg[0])
    keep = min(radius, float(shapely.distance(start, walls)) - _START_TOLERANCE_M)
    if keep <= 0:
        return leg[:1]
    if near_start is None or keep >= radius or near_start >= path_length(leg):
        return _clear_part(leg, walls, keep)
    head = truncate_path(leg, near_start)
    kept = _clear_part(head, walls, keep)
    if not leg_is_whole_path(kept, head):
        return kept
    after = leg[len(head) - 1 :]  # the vertices beyond the head's end, which lies on the segment before
    rest = after if np.array_equal(after[0], head[-1]) else np.vstack((head[-1], after))
    kept_rest = _clear_part(rest, walls, radius)
    if leg_is_whole_path(kept_rest, rest):
        return leg  # confirmed whole: the leg itself, without the vertex the split added
    return np.vstack((kept, kept_rest[1:]))


def path_length(path: np.ndarray) -> float:
    """The length (m) of a ``(k, 2)`` polyline."""
    return float(np.hypot(*np.diff(path, axis=0).T).sum())


def _clear_part(leg: np.ndarray, walls: shapely.Geometry, keep: float) -> np.ndarray:
    """The longest first part of ``leg`` along which a disc of ``keep`` stays clear of ``walls``."""
    # 32 segments a quarter circle: the polygonal buffer lies within 0.12 % of the radius inside the disc
    zone = shapely.buffer(walls, keep, quad_segs=32)
    a, b = leg[:-1], leg[1:]
    # segment by segment, in order (a path may run back over itself: one intersection of the whole
    # line would lose which crossing comes first)
    hits = shapely.intersection(shapely.linestrings(np.stack((a, b), axis=1)), zone)
    touched = np.flatnonzero(~shapely.is_empty(hits))
    if not len(touched):
        return leg
    i = int(touched[0])
    d = b[i] - a[i]
    dd = float(d @ d)
    pts = shapely.get_coordinates(hits[i])
    t = float(np.min((pts - a[i]) @ d) / dd) if dd > 1e-24 else 0.0
    return leg[: i + 1] if t <= 0.0 else np.vstack((leg[: i + 1], a[i] + t * d))


#: a wall the guard stopped at is "not in the map" only when it lies deeper than this inside the safe region
GUARD_BUMP_MIN_DEPTH_M = 0.01


def guard_bump(wall: np.ndarray, region: shapely.Geometry, unmapped_only: bool) -> np.ndarray | None:
    """The bump left where the leg guard stopped the robot at once, on the point ``wall`` of the walls it
    sees: ``wall`` itself (a disc of ``BUMP_RADIUS_M``), or with ``unmapped_only`` (``[run]
    guard_bump_unmapped_only``) ``(x, y, radius)`` with a radius just covering how deep the point lies inside
    the map's safe ``region``, and None where the map already holds that wall (a door jamb the robot sees
    where the map has it: a 0.1 m disc on each jamb cut a 0.55 m door shut for the planner's 0.5 m disc,
    4650545388fd nbv_pg s4, which then spent 22 of its 30 sensing operations in one room)."""
    if not unmapped_only:
        return np.asarray(wall, dtype=float)
    pt = shapely.Point(wall[0], wall[1])
    depth = float(shapely.distance(pt, region.boundary)) if region.contains(pt) else 0.0
    if depth <= GUARD_BUMP_MIN_DEPTH_M:
        return None
    return np.array([wall[0], wall[1], min(BUMP_RADIUS_M, depth + 0.02)])


def walls_in_map(polylines: Sequence[Polyline], pose: np.ndarray) -> list[shapely.Geometry]:
    """``polylines`` (sensor frame) placed at ``pose`` in the map frame: lines, a lone point as a point."""
    return [
        shapely.linestrings(transform_points(pose, p.vertices))
        if len(p.vertices) > 1
        else shapely.points(transform_points(pose, p.vertices)[0])
        for p in polylines
    ]


def guard_radius(cfg: Config, clearance: float | None = None) -> float:
    """The disc the leg guard keeps clear of the walls the robot sees: the planner's (``clearance``, by
    default the planning radius) less ``[run] guard_tolerance``, never below the bare robot radius."""
    disc = cfg.robot.planning_radius if clearance is None else clearance
    return max(cfg.robot.radius, disc - cfg.run.guard_tolerance)
