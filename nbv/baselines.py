"""Baseline exploration strategies with the planner's interface, and ``make_planner`` to pick one by name.

* ``"nbv"``: the paper's NEXT-BEST-VIEW (:class:`nbv.planner.NBVPlanner`);
* ``"nbv_no_overlap"``: the same score without the overlap constraint of Section 4.2 step 2;
* ``"nearest_frontier"``: Yamauchi's frontier-based exploration (1997), as in ROS ``explore_lite``: go to
  the reachable point nearest by path length that lies next to a free curve longer than the threshold.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
import shapely

from nbv.blacklist import Blacklist
from nbv.candidates import (
    approach_points,
    generate_candidates,
    points_per_curve,
    prepared_region,
)
from nbv.config import PlannerConfig
from nbv.paths import shortest_paths
from nbv.planner import (
    APPROACH_SPACING_M,
    NBVPlanner,
    PlanResult,
    Timer,
    cast_from,
    finish,
    first_hits,
    gain_of,
    overlap_of,
    prepare,
)
from nbv.sensor import SensorModel
from nbv.snapshot import MapSnapshot

Array = np.ndarray

#: m^2: the least unexplored area a view from afar (``NearestFrontierPlanner.plan_view``) must have in
#: sight: less is a sliver along a seam of the map, and driving across a building for such slivers took
#: one run (7d66e6a53e8a seed 6) 250 m past 99 % coverage and left its map 4 % misregistered
VIEW_MIN_GAIN_M2 = 1.0


class Strategy(Protocol):
    """An exploration strategy: picks the next goal from a map snapshot."""

    name: str
    config: PlannerConfig

    def plan(
        self,
        snapshot: MapSnapshot,
        pose: Sequence[float],
        sensor: SensorModel,
        robot_radius: float,
        blacklist: Blacklist | None = None,
    ) -> PlanResult: ...


class NearestFrontierPlanner:
    """Nearest frontier (Yamauchi 1997; ``explore_lite``).

    Points are spaced ``spacing`` m apart along every free curve longer than the threshold and pulled to
    the nearest point of the robot's component of the shrunk region (at most ``max_pull`` m away, default
    ``2 R``, and in sight of the frontier point); the goal is the one with the shortest path.  Only when
    no such point is reachable (a frontier in a gap narrower than the robot) are frontier points looked at
    from farther, up to ``r_max`` and in sight, as a range-sensor frontier explorer would; without this
    the baseline ended runs at 40 % coverage where the NBV went on.  Candidates are ranked by path length
    (``g = -L``, near ones first); their ``A`` and ``zeta`` are reported for comparison only.

    When every such point is blacklisted or unreachable (all of them pulled to one spot, the mouth of a
    door the robot's disc does not pass, where it already stands and whose view did not resolve the
    frontiers beyond), :meth:`plan_view` gives the nearest *view* of a frontier instead: positions drawn
    in the visibility regions of the frontier points as the NBV draws its candidates (Section 6.1),
    reachable, not blacklisted, from which ``VIEW_MIN_GAIN_M2`` of unexplored area is in sight. The
    exploration loop asks for it once :meth:`plan` and the retry with a smaller disc found nothing.
    Without it, the baseline ended 4 of 6 runs of a 36 m^2 flat at 32-42 % coverage in the door of the
    first room (the union of the views left a crack of unknown space along each jamb's shadow, and the
    disc did not fit between).
    """

    name = "nearest_frontier"

    def __init__(
        self,
        config: PlannerConfig | None = None,
        *,
        spacing: float = APPROACH_SPACING_M,
        max_pull: float | None = None,
    ) -> None:
        if not spacing > 0:
            raise ValueError(f"spacing must be > 0, got {spacing}")
        self.config = config or PlannerConfig()
        self.spacing = float(spacing)
        self.max_pull = max_pull
        self.rng = np.random.default_rng(self.config.seed)  # the fallback's draws only

    def plan(
        self,
        snapshot: MapSnapshot,
        pose: Sequence[float],
        sensor: SensorModel,
        robot_radius: float,
        blacklist: Blacklist | None = None,
    ) -> PlanResult:
        cfg = self.config
        timer = Timer()
        ctx = prepare(snapshot, pose, sensor, robot_radius, cfg, timer, self.name)
        if isinstance(ctx, PlanResult):
            return ctx
        counts = ctx.counts()
        with timer.step("candidates"):
            counts["frontier_points"] = int(points_per_curve(ctx.curves, ctx.qualifying, self.spacing).sum())
            part = ctx.space.parts[ctx.start.part]
            max_pull = 2.0 * robot_radius + 1e-6 if self.max_pull is None else self.max_pull
            pts, far, _ = approach_points(
                snapshot, ctx.curves, ctx.qualifying, part, sensor.r_max, self.spacing, max_pull
            )
            region = prepared_region(snapshot)
            counts["pulled_inside"] = len(pts)
            counts["pulled_near"] = int((~far).sum())
            if blacklist is not None and len(blacklist):
                free = ~blacklist.blocked(pts)
                pts, far = pts[free], far[free]
            counts["not_blacklisted"] = len(pts)
        if len(pts) == 0:
            return ctx.no_candidate(self.name, timer, counts)
        with timer.step("raycast"):
            rows = np.flatnonzero(shapely.contains_xy(region, pts[:, 0], pts[:, 1]))
            hits = cast_from(snapshot, pts[rows], sensor, cfg.n_rays)
            sight = first_hits(snapshot, pts[rows], hits)
        with timer.step("paths"):
            tree = shortest_paths(ctx.space, ctx.start, cfg.corner_clearance)
            L = np.full(len(pts), np.inf)
            via = np.full(len(pts), -1, dtype=np.int64)
            L[rows], via[rows] = tree.connect(pts[rows], sight)
            others = np.setdiff1d(np.arange(len(pts)), rows)
            L[others], via[others] = tree.connect(pts[others])
            ok = np.flatnonzero(np.isfinite(L))
            if (~far[ok]).any():  # a reachable point next to a frontier: the far ones are not needed
                ok = ok[~far[ok]]
            ok = ok[np.argsort(L[ok], kind="stable")][: cfg.max_candidates]
            counts["reachable"] = len(ok)
        if len(ok) == 0:
            return ctx.no_candidate(self.name, timer, counts)
        with timer.step("overlap"):
            zeta = np.full(len(pts), np.nan)
            zeta[rows] = overlap_of(snapshot, sight, sensor, cfg.overlap_step)
        with timer.step("gain"):
            A = np.full(len(pts), np.nan)
            A[rows] = gain_of(snapshot, pts[rows], hits, cfg, sensor)
        pts, A, zeta, L, via = pts[ok], A[ok], zeta[ok], L[ok], via[ok]
        return finish(pts, A, zeta, L, -L, via, tree, ctx, timer, counts, self.name)

    def plan_view(
        self,
        snapshot: MapSnapshot,
        pose: Sequence[float],
        sensor: SensorModel,
        robot_radius: float,
        blacklist: Blacklist | None = None,
    ) -> PlanResult:
        """Where :meth:`plan` finds no reachable point next to a frontier: the nearest reachable, not
        blacklisted position, farther than ``robot_radius`` from the robot (which just sensed there), from
        which at least ``VIEW_MIN_GAIN_M2`` of unexplored area is in sight through a frontier, among
        candidates drawn as the NBV's (Section 6.1); NO_CANDIDATE when there is none. Ranked by path
        length, as :meth:`plan`."""
        cfg = self.config
        timer = Timer()
        ctx = prepare(snapshot, pose, sensor, robot_radius, cfg, timer, self.name)
        if isinstance(ctx, PlanResult):
            return ctx
        counts = ctx.counts()
        with timer.step("candidates"):
            samples = generate_candidates(
                snapshot, ctx.curves, ctx.qualifying, sensor.r_max, cfg.sigma, cfg.rho, cfg.n_rays, self.rng
            )
            pts = samples.points
            if blacklist is not None and len(blacklist):
                pts = pts[~blacklist.blocked(pts)]
            pts = pts[np.hypot(*(pts - np.asarray(pose, dtype=float)[:2]).T) > robot_radius]
            counts["views_drawn"] = len(pts)
        if len(pts) == 0:
            return ctx.no_candidate(self.name, timer, counts)
        with timer.step("paths"):
            tree = shortest_paths(ctx.space, ctx.start, cfg.corner_clearance)
            L, via = tree.connect(pts)
            ok = np.flatnonzero(np.isfinite(L))
        if len(ok) == 0:
            return ctx.no_candidate(self.name, timer, counts)
        ok = ok[np.argsort(L[ok], kind="stable")][: cfg.max_candidates]
        pts, L, via = pts[ok], L[ok], via[ok]
        with timer.step("raycast"):
            hits = cast_from(snapshot, pts, sensor, cfg.n_rays)
            sight = first_hits(snapshot, pts, hits)
        with timer.step("gain"):
            A = gain_of(snapshot, pts, hits, cfg, sensor)
        with timer.step("overlap"):
            zeta = overlap_of(snapshot, sight, sensor, cfg.overlap_step)
        seeing = A >= VIEW_MIN_GAIN_M2
        counts["views_seeing"] = int(seeing.sum())
        if not seeing.any():
            return ctx.no_candidate(self.name, timer, counts)
        ctx.notes.append("no reachable point next to a frontier: the nearest view of one")
        pts, A, zeta, L, via = pts[seeing], A[seeing], zeta[seeing], L[seeing], via[seeing]
        return finish(pts, A, zeta, L, -L, via, tree, ctx, timer, counts, self.name)


STRATEGIES = ("nbv", "nbv_no_overlap", "nearest_frontier")


def make_planner(name: str, config: PlannerConfig | None = None) -> Strategy:
    """A strategy by name: ``"nbv"``, ``"nbv_no_overlap"`` or ``"nearest_frontier"``."""
    if name == "nbv":
        return NBVPlanner(config)
    if name == "nbv_no_overlap":
        return NBVPlanner(config, use_overlap=False)
    if name == "nearest_frontier":
        return NearestFrontierPlanner(config)
    raise ValueError(f"unknown strategy {name!r}; choose one of {', '.join(STRATEGIES)}")
