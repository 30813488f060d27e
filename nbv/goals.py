"""Validation of an operator's goal (the navigation monitor of Section 7.1).

A goal chosen by hand is checked the way candidates are: it must lie in the safe region, at least ``R``
from its boundary (inside the shrunk region), not be blacklisted, and be reachable from the robot; then
its shortest path is returned.  Optionally its overlap ``zeta`` must satisfy ALIGN's threshold.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import shapely

from nbv.blacklist import Blacklist
from nbv.config import PlannerConfig
from nbv.overlap import visible_solid_angle
from nbv.paths import free_space, locate_start, shortest_paths
from nbv.planner import cast_from, check_pose, first_hits_and_distance, gain_of, overlap_of
from nbv.sensor import SensorModel
from nbv.snapshot import MapSnapshot

Array = np.ndarray


class GoalRefusal(StrEnum):
    """Why a goal was refused (compares equal to its message string)."""

    OUTSIDE_REGION = "goal is outside the safe region"
    IN_MARGIN = "goal is closer than the robot radius to the safe region's boundary"
    BLACKLISTED = "goal is blacklisted"
    UNREACHABLE = "goal is not reachable from the robot"
    ROBOT_OUTSIDE = "robot is not inside the shrunk safe region"
    LOW_OVERLAP = "goal sees too little solid curve for alignment"


class GoalRefused(ValueError):
    """Raised by :func:`validate_goal`; ``reason`` is a :class:`GoalRefusal`."""

    def __init__(self, reason: GoalRefusal, detail: str = "") -> None:
        self.reason = reason
        super().__init__(f"{reason.value}{': ' + detail if detail else ''}")


@dataclass(frozen=True)
class GoalCheck:
    """An accepted goal.

    Attributes:
        goal: ``(x, y)``.
        path: ``(k, 2)`` polyline from the robot to the goal inside the shrunk region (after the optional
            first leg joining the robot to the shrunk region, see ``start_snapped``).
        L: path length (m).
        start_snapped: True when the robot lay slightly outside the shrunk region.
        zeta, A: overlap (m) and gain of the goal when a sensor was given, else None.
    """

    goal: tuple[float, float]
    path: Array
    L: float
    start_snapped: bool
    zeta: float | None = None
    A: float | None = None


def validate_goal(
    snapshot: MapSnapshot,
    pose: Sequence[float],
    goal_xy: Sequence[float],
    robot_radius: float,
    *,
    sensor: SensorModel | None = None,
    config: PlannerConfig | None = None,
    blacklist: Blacklist | None = None,
    require_overlap: bool = False,
) -> GoalCheck:
    """Check an operator's goal and plan its path.

    Raises:
        GoalRefused: with ``reason`` saying why the goal cannot be used.
        ValueError: on malformed input.
    """
    cfg = config or PlannerConfig()
    robot = check_pose(pose)
    goal = np.asarray(goal_xy, dtype=float).reshape(-1)
    if goal.size != 2 or not np.isfinite(goal).all():
        raise ValueError(f"goal must be a finite (x, y), got {goal_xy!r}")
    if require_overlap and sensor is None:
        raise ValueError("require_overlap needs a sensor")
    xy = f"({goal[0]:.3f}, {goal[1]:.3f})"
    space = free_space(snapshot, robot_radius)
    if not shapely.intersects_xy(snapshot.region, goal[0], goal[1]):
        raise GoalRefused(GoalRefusal.OUTSIDE_REGION, xy)
    part = int(space.part_of(goal[None], closed=True)[0])
    if part < 0:
        d = shapely.distance(snapshot.region.boundary, shapely.Point(goal))
        raise GoalRefused(
            GoalRefusal.IN_MARGIN, f"{xy} is {d:.3g} m from the boundary, robot radius {robot_radius:g} m"
        )
    if blacklist is not None and goal in blacklist:
        raise GoalRefused(GoalRefusal.BLACKLISTED, xy)
    max_offset = robot_radius if cfg.max_start_offset is None else cfg.max_start_offset
    start = locate_start(space, robot, max_offset, snapshot.solid)
    if start is None:
        raise GoalRefused(GoalRefusal.ROBOT_OUTSIDE, f"robot at ({robot[0]:.3f}, {robot[1]:.3f})")
    if part != start.part:
        raise GoalRefused(GoalRefusal.UNREACHABLE, f"{xy} is in another connected part of the shrunk region")
    tree = shortest_paths(space, start, cfg.corner_clearance)
    L, via = tree.connect(goal[None])
    if not np.isfinite(L[0]):
        raise GoalRefused(GoalRefusal.UNREACHABLE, xy)
    zeta = A = None
    if sensor is not None and shapely.contains_xy(snapshot.region, goal[0], goal[1]):
        hits = cast_from(snapshot, goal[None], sensor, cfg.n_rays)
        sight, dist = first_hits_and_distance(snapshot, goal[None], hits)
        zeta = float(overlap_of(snapshot, sight, sensor, cfg.overlap_step)[0])
        A = float(gain_of(snapshot, goal[None], hits, cfg, sensor)[0])
        if require_overlap and zeta < cfg.min_overlap:
            raise GoalRefused(GoalRefusal.LOW_OVERLAP, f"{xy} sees {zeta:.3g} m < {cfg.min_overlap:g} m")
        if require_overlap and cfg.min_overlap_angle > 0:
            angle = float(visible_solid_angle(snapshot, dist, sight.piece, sensor.r_max, sensor.tau)[0])
            if angle < cfg.min_overlap_angle:
                seen, need = np.rad2deg(angle), np.rad2deg(cfg.min_overlap_angle)
                raise GoalRefused(
                    GoalRefusal.LOW_OVERLAP, f"{xy} sees known walls over {seen:.3g} < {need:g} deg"
                )
    path = tree.path(goal, int(via[0]))
    return GoalCheck((float(goal[0]), float(goal[1])), path, float(L[0]), start.snapped, zeta, A)
