"""The NEXT-BEST-VIEW planner of Sections 4.5 and 6.

One decision, given the map ``M_g(q_k)`` and the robot at ``q_k``:

1. termination (4.4): stop when no free curve is longer than ``free_edge_threshold``;
2. candidates (6.1): random points on the free curves, then random points in their visibility regions,
   drawn again more densely while fewer than ``min_candidates`` qualify (the ``m`` of 4.5 step 3);
3. overlap (4.2 step 2): drop candidates that see less than ``min_overlap`` m of solid curve (and,
   with ``min_cross_overlap``, less than that across its least constrained direction);
4. paths (6.2): drop candidates outside the shrunk region or unreachable, get ``L(q)``;
5. gain (6.3): ``A(q)`` by ray casting, free curves transparent;
6. score (4.3, eq. 1): ``g(q) = A(q) exp(-lambda L(q))`` (``config.score_form = "rate"``, not in the
   paper: ``A(q) / (L(q) + 1 m)``); the best candidate is the goal (with ``config.tour``, not in the
   paper: the first stop of a tour through every free curve's best view; with ``config.lookahead``, the
   view of best two-step value).
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import shapely

from nbv.blacklist import Blacklist
from nbv.candidates import VisibilityStars, approach_points, draw_candidates, visibility_stars
from nbv.config import PlannerConfig
from nbv.frontiers import FreeCurves, free_curves
from nbv.gain import visibility_gain
from nbv.lookahead import seen_cells, shared_share, two_step_value
from nbv.overlap import visible_solid_angle, visible_solid_length, visible_solid_scatter, weakest_overlap
from nbv.paths import FreeSpace, ShortestPathTree, Start, free_space, locate_start, shortest_paths
from nbv.raycast import FirstHits, RayHits, cast_rays
from nbv.result import Candidate, PlanResult, StopReason
from nbv.sensor import SensorModel
from nbv.snapshot import MapSnapshot
from nbv.spiral_gain import spiral_stops
from nbv.tour import curve_views, open_tour, view_distances
from nbv.visibility import boundary_tree
from nbv.wall_continuation import continuation_segments, stops_in_unexplored

Array = np.ndarray

#: how many times more densely each further round of candidate sampling draws (Section 4.5 step 3)
RESAMPLE_FACTOR = 4.0
#: m between the spots next to a frontier added with PlannerConfig.frontier_candidates (the baseline's)
APPROACH_SPACING_M = 0.25
#: the overlap thresholds' scales tried in turn when no candidate meets them
OVERLAP_RELAXATION = (1.0, 0.5, 0.25)
#: m added to the path length in the "rate" score ``A / (L + RATE_OFFSET_M)``: a view where the robot
#: stands (L = 0) gets a finite score, comparable with one a leg (2 m) away
RATE_OFFSET_M = 1.0
#: m, side of the grid cells on which the lookahead counts what two views would both see
LOOKAHEAD_CELL_M = 0.25


class Timer:
    """Accumulates wall-clock seconds per named step."""

    def __init__(self) -> None:
        self.timings: dict[str, float] = {}
        self._t0 = time.perf_counter()

    @contextmanager
    def step(self, name: str) -> Iterator[None]:
        t = time.perf_counter()
        try:
            yield
        finally:
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t

    def done(self) -> dict[str, float]:
        self.timings["total"] = time.perf_counter() - self._t0
        return self.timings


def check_pose(pose: Sequence[float]) -> Array:
    """The robot's ``(x, y)`` from a pose ``(x, y, theta)``; ValueError if malformed."""
    p = np.asarray(pose, dtype=float).reshape(-1)
    if p.size not in (2, 3) or not np.isfinite(p).all():
        raise ValueError(f"pose must be a finite (x, y, theta), got {pose!r}")
    return p[:2]


def check_inputs(snapshot: MapSnapshot, sensor: SensorModel, robot_radius: float) -> None:
    if not isinstance(snapshot, MapSnapshot):
        raise ValueError(f"snapshot must be a MapSnapshot, got {type(snapshot).__name__}")
    if not isinstance(sensor, SensorModel):
        raise ValueError(f"sensor must be a SensorModel, got {type(sensor).__name__}")
    if not (np.isfinite(robot_radius) and robot_radius >= 0):
        raise ValueError(f"robot radius must be >= 0, got {robot_radius}")


def cached_free_curves(snapshot: MapSnapshot, angle_tol: float) -> FreeCurves:
    return snapshot.cached(("free_curves", float(angle_tol)), lambda: free_curves(snapshot, angle_tol))


def cast_from(snapshot: MapSnapshot, points: Array, sensor: SensorModel, n_rays: int) -> RayHits:
    """The candidates' rays against all boundary pieces (shared by overlap and gain)."""
    return cast_rays(points, snapshot.boundary.segments, n_rays, sensor.r_max, tree=boundary_tree(snapshot))


def gain_of(
    snapshot: MapSnapshot,
    points: Array,
    hits: RayHits,
    config: PlannerConfig,
    sensor: SensorModel | None = None,
) -> Array:
    """``A(q)`` of every origin of ``hits`` (Section 6.3), with the rays also stopped at the continued
    walls of ``config.wall_continuation`` (:mod:`nbv.wall_continuation`) when it is set, and with
    ``config.spiral_gain`` at the free curve the view would draw (:mod:`nbv.spiral_gain`; needs
    ``sensor``)."""
    stops = None
    if config.spiral_gain:
        if sensor is None:
            raise ValueError("spiral_gain needs the sensor model (its incidence limit tau)")
        b = snapshot.boundary
        stops = spiral_stops(hits, b.is_solid, b.segments, sensor.tau)
    if config.wall_continuation > 0:

        def walls_and_tree() -> tuple[Array, shapely.STRtree]:
            walls = continuation_segments(snapshot.boundary, hits.r_max, config.wall_continuation)
            return walls, shapely.STRtree(shapely.linestrings(walls))

        walls, tree = snapshot.cached(
            ("wall_continuation", float(config.wall_continuation), hits.r_max), walls_and_tree
        )
        walled = stops_in_unexplored(hits, cast_rays(points, walls, hits.n_rays, hits.r_max, tree=tree))
        stops = walled if stops is None else np.minimum(stops, walled)
    return visibility_gain(hits, snapshot.boundary.is_opaque, config.gain_form, stops)


def first_hits_and_distance(snapshot: MapSnapshot, points: Array, hits: RayHits) -> tuple[FirstHits, Array]:
    """The first piece hit by every ray (line of sight) and the ``(P, n_rays)`` distance to it."""
    dist, piece = hits.first()
    return FirstHits(np.asarray(points, dtype=float), piece, snapshot.boundary.segments, hits.r_max), dist


def first_hits(snapshot: MapSnapshot, points: Array, hits: RayHits) -> FirstHits:
    return first_hits_and_distance(snapshot, points, hits)[0]


def overlap_of(snapshot: MapSnapshot, sight: FirstHits, sensor: SensorModel, step: float) -> Array:
    return visible_solid_length(snapshot, sight.origins, sensor.r_max, sensor.tau, sight.piece, step)


def overlap_at(
    snapshot: MapSnapshot, points: Array, sensor: SensorModel, n_rays: int = 360, step: float = 0.05
) -> Array:
    """``zeta`` at each point (Section 4.2 step 2): the length (m) of solid curve in sight within ``r_max``
    and incidence ``tau``, as the planner measures it for a candidate; points must lie strictly inside the
    safe region."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros(0)
    return overlap_of(
        snapshot, first_hits(snapshot, pts, cast_from(snapshot, pts, sensor, n_rays)), sensor, step
    )


@dataclass(frozen=True, eq=False)
class PlanningContext:
    space: FreeSpace
    start: Start
    curves: FreeCurves
    qualifying: Array
    notes: list[str]

    def counts(self) -> dict[str, int]:
        """The candidate counts every strategy's result starts with."""
        return {"free_curves": len(self.curves), "qualifying_curves": int(self.qualifying.size)}

    def no_candidate(
        self, strategy: str, timer: Timer, counts: dict[str, int], notes: list[str] | None = None
    ) -> PlanResult:
        """The result of a plan that found no candidate (``StopReason.NO_CANDIDATE``), with the counts so
        far and the context's notes (or ``notes``)."""
        notes = self.notes if notes is None else notes
        return PlanResult(
            None, None, [], StopReason.NO_CANDIDATE, strategy, timer.done(), counts, self.start, notes
        )


def prepare(
    snapshot: MapSnapshot,
    pose: Sequence[float],
    sensor: SensorModel,
    robot_radius: float,
    config: PlannerConfig,
    timer: Timer,
    strategy: str,
) -> PlanningContext | PlanResult:
    """Termination test, shrunk region and start point; a stopped PlanResult if planning cannot go on."""
    check_inputs(snapshot, sensor, robot_radius)
    robot = check_pose(pose)
    with timer.step("termination"):
        curves = cached_free_curves(snapshot, config.fuse_angle)
        qualifying = curves.longer_than(config.free_edge_threshold)
    if qualifying.size == 0:
        return PlanResult(
            None,
            None,
            [],
            StopReason.NO_FREE_EDGE,
            strategy,
            timer.done(),
            {"free_curves": len(curves), "qualifying_curves": 0},
        )
    with timer.step("free_space"):
        space = free_space(snapshot, robot_radius)
        max_offset = robot_radius if config.max_start_offset is None else config.max_start_offset
        start = locate_start(space, robot, max_offset, snapshot.solid)
    if start is None:
        return PlanResult(
            None,
            None,
            [],
            StopReason.ROBOT_OUTSIDE,
            strategy,
            timer.done(),
            {"free_curves": len(curves), "qualifying_curves": int(qualifying.size)},
            notes=[
                f"the safe region shrunk by the robot radius {robot_radius:.3g} m is empty: no room for the "
                "robot anywhere in the map"
                if space.shrunk.is_empty
                else f"robot at ({robot[0]:.3f}, {robot[1]:.3f}) is farther than "
                f"{max_offset:.3g} m from the shrunk safe region"
            ],
        )
    notes = []
    if start.snapped:
        notes.append(
            f"robot at ({start.robot[0]:.3f}, {start.robot[1]:.3f}) lies {start.offset:.3g} m outside the "
            f"shrunk region; paths start by joining it to ({start.point[0]:.3f}, {start.point[1]:.3f})"
        )
    return PlanningContext(space, start, curves, qualifying, notes)


def finish(
    points: Array,
    A: Array,
    zeta: Array,
    L: Array,
    g: Array,
    via: Array,
    tree: ShortestPathTree,
    ctx: PlanningContext,
    timer: Timer,
    counts: dict[str, int],
    strategy: str,
    first: int | None = None,
) -> PlanResult:
    """Rank by ``g`` (ties: shorter path first), candidate ``first`` (the tour's, ``PlannerConfig.tour``)
    ahead of all; the goal is the best candidate whose path checks out.

    The road map is exact, so the check (GEOS, on the final polyline) should never fail; if it does, the
    candidate is dropped with a note rather than sending the robot along a bad path.
    """
    with timer.step("score"):
        order = np.lexsort((L, -g))
        if first is not None:
            order = np.r_[first, order[order != first]]
        notes = list(ctx.notes)
        goal = path = None
        keep = np.ones(order.size, bool)
        for rank, i in enumerate(order):
            p = tree.path(points[i], int(via[i]))
            if ctx.space.path_inside(p[1:] if ctx.start.snapped else p):
                goal, path = (float(points[i, 0]), float(points[i, 1])), p
                break
            keep[rank] = False
            x, y = points[i]
            notes.append(f"dropped candidate ({x:.3f}, {y:.3f}): its path failed the final check")
        order = order[keep]
        cands = [
            Candidate(
                (float(points[i, 0]), float(points[i, 1])),
                float(A[i]),
                float(zeta[i]),
                float(L[i]),
                float(g[i]),
            )
            for i in order
        ]
    if goal is None:
        return ctx.no_candidate(strategy, timer, counts, notes)
    return PlanResult(
        goal, path, cands, None, strategy, timer.done(), counts, ctx.start, notes, _tree=tree, _via=via[order]
    )


class NBVPlanner:
    """The paper's NEXT-BEST-VIEW strategy (``"nbv"``), or its score without overlap (``"nbv_no_overlap"``).

    Args:
        config: planner parameters.
        use_overlap: apply the ``zeta >= min_overlap`` constraint of Section 4.2 step 2.

    The random draws of all decisions come from one generator seeded with ``config.seed``, so a run is
    reproducible; two planners built with the same seed make the same first decision.  The pose's
    heading is not used: the sensor is taken as omnidirectional at the goal (the robot can turn).
    """

    def __init__(self, config: PlannerConfig | None = None, *, use_overlap: bool = True) -> None:
        self.config = config or PlannerConfig()
        self.use_overlap = use_overlap
        self.name = "nbv" if use_overlap else "nbv_no_overlap"
        self.rng = np.random.default_rng(self.config.seed)

    def plan(
        self,
        snapshot: MapSnapshot,
        pose: Sequence[float],
        sensor: SensorModel,
        robot_radius: float,
        blacklist: Blacklist | None = None,
    ) -> PlanResult:
        """Choose the next sensing position ``q_{k+1}`` (Section 4.2) from the robot at ``pose``.

        Args:
            snapshot: the map (safe region, solid and free edges), map frame, metres.
            pose: the robot's ``(x, y, theta)`` in the map frame (m, m, rad).
            sensor: Definition 2.1's model; the planner rates views all round (see ``SensorModel``).
            robot_radius: the disc the paths keep clear (m), with any safety margin in it.
            blacklist: goals refused before (e.g. legs the robot could not drive).

        Returns:
            A :class:`PlanResult`: ``goal`` and ``path`` (map frame, m) with the ranked ``candidates``
            (the goal is ``candidates[0]``, with its gain ``A``, overlap ``zeta``, path length ``L`` and
            score ``g``), or ``goal`` None and a ``stop_reason`` (exploration complete: no free edge
            longer than ``config.free_edge_threshold``; the robot outside the map; no reachable
            candidate). Malformed input (an empty or invalid region, NaN coordinates, edges off the
            region's boundary) raises ``ValueError`` instead.
        """
        cfg = self.config
        timer = Timer()
        ctx = prepare(snapshot, pose, sensor, robot_radius, cfg, timer, self.name)
        if isinstance(ctx, PlanResult):
            return ctx
        counts = ctx.counts()

        with timer.step("candidates"):
            stars = visibility_stars(
                snapshot, ctx.curves, ctx.qualifying, sensor.r_max, cfg.sigma, cfg.n_rays, self.rng
            )
            counts["free_curve_points"] = len(stars.base)
        tree = None
        # with relax_overlap, when no candidate meets the overlap constraint (or the best of those that
        # do sees less than useful_gain of unexplored area) it is relaxed (halved, then quartered; then,
        # with blind_view, dropped) rather than the exploration ended in the doorway of an unmapped hall
        levels = OVERLAP_RELAXATION if self.use_overlap and cfg.relax_overlap else (1.0,)
        if self.use_overlap and cfg.blind_view:
            levels = (*levels, 0.0)
        chosen: tuple[float, list] | None = None  # (scale, candidates) of the level planned with
        for scale in levels:
            counts["overlap_scale"] = scale
            tree, found = self._rounds(snapshot, ctx, stars, sensor, blacklist, timer, counts, tree, scale)
            if not found:
                continue
            useful = cfg.useful_gain <= 0 or _best_gain(found, cfg) >= cfg.useful_gain
            if chosen is None or useful:
                chosen = (scale, found)
            if useful:
                break
        if chosen is None:
            return ctx.no_candidate(self.name, timer, counts)
        scale, found = chosen
        counts["overlap_scale"] = scale
        if scale == 0.0:
            ctx.notes.append("no candidate has overlap: a blind view, on odometry alone")
        elif scale < 1.0:
            ctx.notes.append(f"overlap constraint relaxed to {scale:g} of its thresholds")
        pts, A, zeta, L, via, curve = (np.concatenate(a) for a in zip(*found, strict=True))
        if cfg.min_gain > 0:
            big = cfg.min_gain <= A
            counts["below_min_gain"] = int((~big).sum())
            if big.any():
                pts, A, zeta, L, via, curve = (a[big] for a in (pts, A, zeta, L, via, curve))
            else:
                ctx.notes.append(f"no candidate sees {cfg.min_gain:g} of unexplored area: all kept")
        g = score(A, L, cfg)
        first = None
        if cfg.tour:
            with timer.step("tour"):
                first = tour_first(ctx, pts, A, L, curve, counts)
        elif cfg.lookahead:
            with timer.step("lookahead"):
                first = lookahead_first(snapshot, ctx, sensor, pts, A, L, g, curve, cfg, counts)
        return finish(pts, A, zeta, L, g, via, tree, ctx, timer, counts, self.name, first)

    def _rounds(
        self,
        snapshot: MapSnapshot,
        ctx: PlanningContext,
        stars: VisibilityStars,
        sensor: SensorModel,
        blacklist: Blacklist | None,
        timer: Timer,
        counts: dict[str, int],
        tree: ShortestPathTree | None,
        scale: float,
    ) -> tuple[ShortestPathTree | None, list[tuple[Array, ...]]]:
        """Section 4.5 step 3: sample "until N_sam contains m candidates"; a round that leaves fewer than
        m qualifying ones is followed by one drawing RESAMPLE_FACTOR times as densely, at most max_rounds.
        Returns the shortest-path tree (built once) and the qualifying candidates of every round."""
        cfg = self.config
        found: list[tuple[Array, ...]] = []
        n_found = 0
        for k in range(cfg.max_rounds + 1):
            counts["rounds"] = counts.get("rounds", 0) + 1
            rho = cfg.rho * RESAMPLE_FACTOR**k
            with timer.step("candidates"):
                drawn = draw_candidates(snapshot, stars, rho, self.rng, max_draws=4 * cfg.max_candidates)
                pts, curve = drawn.points, stars.curve[drawn.parent]
                counts["sampled"] = counts.get("sampled", 0) + len(pts)
                inside = ctx.space.part_of(pts) == ctx.start.part
                pts, curve = pts[inside], curve[inside]
                counts["in_shrunk_region"] = counts.get("in_shrunk_region", 0) + len(pts)
                if blacklist is not None and len(blacklist):
                    free = ~blacklist.blocked(pts)
                    pts, curve = pts[free], curve[free]
                counts["not_blacklisted"] = counts.get("not_blacklisted", 0) + len(pts)
                if len(pts) > cfg.max_candidates:
                    pick = np.sort(self.rng.choice(len(pts), cfg.max_candidates, replace=False))
                    pts, curve = pts[pick], curve[pick]
                if cfg.frontier_candidates and k == 0:
                    near, curve_near = self._approach(snapshot, ctx, sensor, blacklist)
                    counts["frontier_candidates"] = len(near)
                    pts, curve = np.vstack((pts, near)), np.concatenate((curve, curve_near))
                counts["evaluated"] = counts.get("evaluated", 0) + len(pts)
            if len(pts):
                if tree is None:
                    with timer.step("paths"):
                        tree = shortest_paths(ctx.space, ctx.start, cfg.corner_clearance)
                got = self._evaluate(snapshot, pts, curve, sensor, tree, timer, counts, scale)
                if len(got[0]):
                    found.append(got)
                n_found += len(got[0])
            if n_found >= cfg.min_candidates or len(stars.base) == 0:
                break
        return tree, found

    def _approach(
        self, snapshot: MapSnapshot, ctx: PlanningContext, sensor: SensorModel, blacklist: Blacklist | None
    ) -> tuple[Array, Array]:
        """``PlannerConfig.frontier_candidates``: the spots next to the qualifying free curves that
        nearest-frontier exploration would drive to (pulled at most two radii), not blacklisted, and the
        free curve of each."""
        part = ctx.space.parts[ctx.start.part]
        pts, far, curve = approach_points(
            snapshot, ctx.curves, ctx.qualifying, part, sensor.r_max, APPROACH_SPACING_M, 2 * ctx.space.radius
        )
        keep = ~far
        if blacklist is not None and len(blacklist):
            keep &= ~blacklist.blocked(pts)
        return pts[keep], curve[keep]

    def _evaluate(
        self,
        snapshot: MapSnapshot,
        pts: Array,
        curve: Array,
        sensor: SensorModel,
        tree: ShortestPathTree,
        timer: Timer,
        counts: dict[str, int],
        scale: float = 1.0,
    ) -> tuple[Array, Array, Array, Array, Array, Array]:
        """Steps 3(b)-(d) of Section 4.5 for one round of candidates: overlap ``zeta`` (dropped below
        ``min_overlap``, and below ``min_overlap_angle`` of solid view, both times ``scale``), path
        length ``L`` (dropped when unreachable) and gain ``A``.  Returns the qualifying
        ``(points, A, zeta, L, via, curve)`` (``curve``: the free curve each was drawn for)."""
        cfg = self.config
        with timer.step("raycast"):
            hits = cast_from(snapshot, pts, sensor, cfg.n_rays)
        with timer.step("overlap"):
            sight, dist = first_hits_and_distance(snapshot, pts, hits)
            zeta = overlap_of(snapshot, sight, sensor, cfg.overlap_step)
            keep = zeta >= scale * cfg.min_overlap if self.use_overlap else np.ones(len(pts), bool)
            if self.use_overlap and cfg.min_overlap_angle > 0:
                angle = visible_solid_angle(snapshot, dist, sight.piece, sensor.r_max, sensor.tau)
                keep &= angle >= scale * cfg.min_overlap_angle
            if self.use_overlap and cfg.min_cross_overlap > 0:
                scatter = visible_solid_scatter(
                    snapshot, sight.origins, sensor.r_max, sensor.tau, sight.piece, cfg.overlap_step
                )
                keep &= weakest_overlap(scatter) >= scale * cfg.min_cross_overlap
            rows = np.flatnonzero(keep)
            counts["enough_overlap"] = counts.get("enough_overlap", 0) + int(rows.size)
        if rows.size == 0:
            return pts[:0], np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, np.int64), curve[:0]
        with timer.step("paths"):
            L, via = tree.connect(pts[rows], sight.subset(rows))
            ok = np.isfinite(L)
            rows, L, via = rows[ok], L[ok], via[ok]
            counts["reachable"] = counts.get("reachable", 0) + int(rows.size)
        with timer.step("gain"):
            A = self.gain(snapshot, pts, hits, rows, sensor)
        return pts[rows], A, zeta[rows], L, via, curve[rows]

    def gain(
        self, snapshot: MapSnapshot, pts: Array, hits: RayHits, rows: Array, sensor: SensorModel
    ) -> Array:
        """``A(q)`` of the candidates ``pts[rows]`` (Section 6.3), ``hits`` the rays cast from all ``pts``;
        a subclass may estimate it otherwise (the benchmark's oracle counts the true visible area)."""
        return gain_of(snapshot, pts, hits, self.config, sensor)[rows]


def tour_first(ctx: PlanningContext, pts: Array, A: Array, L: Array, curve: Array, counts: dict) -> int:
    """The candidate the open tour through every free curve's best view visits first (``nbv.tour``)."""
    views = curve_views(curve, A)
    counts["tour_views"] = int(views.size)
    if views.size == 1:  # every candidate was drawn for some curve: at least one view
        return int(views[0])
    dist = view_distances(ctx.space, ctx.start.part, pts[views])
    return int(views[open_tour(L[views], dist)[0]])


def lookahead_first(
    snapshot: MapSnapshot,
    ctx: PlanningContext,
    sensor: SensorModel,
    pts: Array,
    A: Array,
    L: Array,
    g: Array,
    curve: Array,
    config: PlannerConfig,
    counts: dict,
) -> int:
    """The candidate of best two-step value (:mod:`nbv.lookahead`) among the ``config.lookahead`` best by
    ``g`` and every free curve's largest-gain view (each also a second step for the others)."""
    views = np.union1d(np.argsort(-g, kind="stable")[: config.lookahead], curve_views(curve, A))
    counts["lookahead_views"] = int(views.size)
    if views.size == 1:
        return int(views[0])
    hits = cast_from(snapshot, pts[views], sensor, config.n_rays)
    seen = seen_cells(pts[views], hits, snapshot.boundary.is_opaque, LOOKAHEAD_CELL_M)
    dist = view_distances(ctx.space, ctx.start.part, pts[views])
    value = two_step_value(A[views], L[views], dist, shared_share(seen), config.lam)
    return int(views[np.argmax(value)])


def score(A: Array, L: Array, config: PlannerConfig) -> Array:
    """The candidates' score: eq. 1, ``A exp(-lambda L)``, or with ``config.score_form = "rate"`` the
    unexplored area per metre of path, ``A / (L + RATE_OFFSET_M)`` (not in the paper)."""
    if config.score_form == "rate":
        return A / (L + RATE_OFFSET_M)
    return A * np.exp(-config.lam * L)


def _best_gain(found: list[tuple[Array, ...]], config: PlannerConfig) -> float:
    """``A`` of the candidate the score ranks first among ``found`` (rounds of ``(points, A, zeta, L,
    via, curve)``)."""
    A = np.concatenate([f[1] for f in found])
    L = np.concatenate([f[3] for f in found])
    return float(A[np.argmax(score(A, L, config))])
