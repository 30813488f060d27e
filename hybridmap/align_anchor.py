"""Which earlier keyframe's walls a new scan was aligned on (the anchor of ALIGN's factor, Section 5.3).

ALIGN matches the new scan against the merged model, whose walls near the view were placed by some
earlier keyframes' poses. Its result is a measurement of the new pose *relative to those keyframes*, not
to the predecessor: tied to the predecessor, a factor carries the predecessor's own error (measured: a
keyframe 2.96 deg off at the time made a factor 2.77 deg wrong for the next one, which ALIGN had placed
within 0.2 deg of the truth). The anchor is found by a vote: the keyframe whose own wall segments, at its
current pose, lie within ``tol`` of the most of the new scan's wall points at ALIGN's pose.
"""

from __future__ import annotations

import numpy as np
import shapely

from drivers.se2 import transform_points

__all__ = ["wall_owner"]


def wall_owner(
    points_map: np.ndarray,
    candidates: list[tuple[int, np.ndarray, np.ndarray]],
    tol: float = 0.05,
    min_points: int = 10,
) -> tuple[int, int] | None:
    """The candidate keyframe whose walls hold the most of ``points_map`` (n, 2), within ``tol``.

    Args:
        points_map: the new scan's wall points at ALIGN's pose (map frame).
        candidates: ``(index, pose, segments)`` of earlier keyframes: sensor-frame wall segments (m, 2, 2)
            and the pose that puts them in the map.
        tol: distance (m) within which a point counts as lying on a candidate's wall.
        min_points: fewer points on the best candidate's walls: None (no keyframe holds the view).

    Returns:
        ``(index, points on its walls)`` of the best candidate (ties: the latest), or None.
    """
    pts = np.asarray(points_map, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return None
    geoms = shapely.points(pts)
    best: tuple[int, int] | None = None
    for index, pose, segments in candidates:
        segs = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
        if len(segs) == 0:
            continue
        walls = shapely.multilinestrings(shapely.linestrings(transform_points(pose, segs)))
        count = int(shapely.dwithin(geoms, walls, tol).sum())
        if best is None or count > best[1] or (count == best[1] and index > best[0]):
            best = (int(index), count)
    if best is None or best[1] < min_points:
        return None
    return best
