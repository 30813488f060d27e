"""The NEXT-BEST-VIEW exploration loop of Section 4.5, on a simulated robot.

    repeat:
        sense at q_k, build the local model, ALIGN, pose graph, merge      (steps 1-2; ``Mapper.add``)
        stop when no free curve is longer than the threshold               (Section 4.4)
        generate candidates, check overlap and reachability, score g(q)    (steps 3-4; ``nbv``)
        move along the collision-free path to q_{k+1}

It also stops on the limit of sensing operations, on the time budget and when the planner has nothing
left (no reachable candidate with enough overlap: e.g. a robot that starts in a closed room). Goals the
robot fails to reach are blacklisted for the rest of the run.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely

import nbv
from drivers.laser import LaserModel
from drivers.odometry import OdometryModel
from drivers.robot import SimulatedRobot
from drivers.scan import Scan
from drivers.se2 import compose, inverse, transform_points, wrap_angle
from drivers.world import World
from drivers.world_files import bundled_world, bundled_world_names, load_world

from .config import Config, ConfigError
from .global_map import GlobalMap, label_boundary, rings_of
from .legs import confirmed_leg, leg_is_whole_path, leg_length_in_view, path_length, split_path, truncate_path
from .local_model import LocalModelParams
from .map_layers import MapLayers
from .mapper import Mapper, MapperSettings
from .occupancy import OccupancyParams
from .polylines import extract_polylines
from .run_report import run_report
from .safe_region import ring_edges

MAX_REPLANS = 5  # goals at the robot's own position rejected per sensing operation before giving in
BACK_OFF_M = 0.15  # m driven back after a collision
BUMP_RADIUS_M = 0.1  # a contact point is kept out of the planner's free space by this much
COMPLETE = "complete: no free curve longer than the threshold"  # the termination of Section 4.4
UNPRODUCTIVE_M2 = 0.25  # m2: a goal whose sensing operation grew the safe region less is blacklisted
MAX_COLLISIONS_IN_A_ROW = 5  # consecutive moves ending on contact before the run stops as stuck
LEG_SLACK_M = 0.25  # m: a path at most this much longer than [run] max_leg_m is driven in one leg
TRACK_AFTER_TURN = np.deg2rad(10.0)  # pose tracking: a turn larger than this is measured before driving

__all__ = ["ExplorationResult", "ExplorationStep", "explore", "load_config_world", "snapshot_of"]


@dataclass
class ExplorationStep:
    """What happened at one sensing operation (for snapshots and the report)."""

    index: int
    pose: np.ndarray  # estimated sensor pose (map frame)
    true_pose: np.ndarray
    goal: np.ndarray | None = None
    path: np.ndarray | None = None
    stop_reason: str | None = None


@dataclass
class ExplorationResult:
    """The outcome of a run: the model, the trajectory and the report."""

    model: GlobalMap
    layers: MapLayers
    world: World
    timestamps: np.ndarray  # (k,)
    trajectory: np.ndarray  # (k, 3) estimated sensor poses at the sensing operations
    ground_truth: np.ndarray  # (k, 3)
    report: dict
    steps: list[ExplorationStep] = field(default_factory=list)
    mapper: Mapper | None = None


def load_config_world(cfg: Config) -> World:
    """The world named by ``[world] path``: a bundled world's name or a file (relative to the config)."""
    name = cfg.world.path
    if name in bundled_world_names():
        return bundled_world(name)
    p = cfg.resolve(name)
    if not p.exists():
        raise ConfigError(
            f"{cfg.source}: [world] path: no such file '{p}' and no bundled world of that name "
            f"(bundled: {', '.join(bundled_world_names())})"
        )
    if not p.is_file():
        raise ConfigError(f"{cfg.source}: [world] path: '{p}' is a folder, not a world file")
    return load_world(p)


def _start_pose(cfg: Config, world: World) -> np.ndarray:
    s = cfg.world.start
    if s == "auto":
        return world.auto_start_pose(cfg.run.seed, min_clearance=max(0.5, 2 * cfg.robot.radius))
    pose = np.array([s[0], s[1], np.deg2rad(s[2])], dtype=float)
    if not bool(world.contains(pose[:2])) or float(np.min(world.clearance(pose[:2]))) < cfg.robot.radius:
        raise ConfigError(
            f"{cfg.source}: [world] start: {s} is not a free pose for a robot of radius {cfg.robot.radius}"
        )
    return pose


def snapshot_of(
    model: GlobalMap,
    small_clearance: float = 0.05,
    robot_disc: tuple[np.ndarray, float] | None = None,
    bumps: Sequence[np.ndarray] = (),
    exhausted: np.ndarray | None = None,
) -> nbv.MapSnapshot:
    """The planner's view of the map: the safe region with its solid and free edges. Small obstacles
    (Section 5.5) are cut out as holes with solid boundaries, so that no path runs through a chair leg;
    the cut region's boundary is labelled again (solid where it lies on a wall or on a cut).

    ``robot_disc = (xy, radius)`` adds the disc the robot stands on, whose boundary is free where it is not
    a wall: the robot's own footprint is obstacle-free even when the safe region of Theorem 3.1 collapses
    at the sensor (a shrinking spiral across a wide beam gap reaches it), which would leave the robot
    outside the shrunk region with nowhere to go.

    ``bumps``: points (map frame) where the robot touched an obstacle; each is cut out like a small
    obstacle, a disc of ``BUMP_RADIUS_M`` (the bumper's obstacle layer), or of its third value when it
    has one (:func:`guard_bump`).

    ``exhausted``: ``(e, 2, 2)`` frontier segments marked exhausted (``[run] exhaust_frontiers``, and the
    walled free edges of ``[planner] walled_frontier_reach``)."""
    region, solid, free = model.region, model.solid_edges(), model.free_edges()
    if robot_disc is not None:
        xy, r = robot_disc
        grown = shapely.union(region, shapely.Point(xy[0], xy[1]).buffer(r, 16), grid_size=1e-6)
        if isinstance(grown, shapely.Polygon | shapely.MultiPolygon) and grown.is_valid:
            region, (solid, free) = grown, _relabelled(grown, solid)
    if model.small_obstacles or len(bumps):
        blobs = shapely.union_all(
            [shapely.MultiPoint(a).buffer(small_clearance, 8) for a in model.small_obstacles]
            + [shapely.Point(b[0], b[1]).buffer(b[2] if len(b) > 2 else BUMP_RADIUS_M, 8) for b in bumps]
        )
        cut = region.difference(blobs, grid_size=1e-6)
        if isinstance(cut, shapely.Polygon | shapely.MultiPolygon) and not cut.is_empty and cut.is_valid:
            blob_edges = np.concatenate([ring_edges(r) for r in rings_of(blobs)])
            walls = np.concatenate((solid, blob_edges)) if len(solid) else blob_edges
            region, (solid, free) = cut, _relabelled(cut, walls)
    return nbv.MapSnapshot(region, solid, free, tol=2e-3, exhausted=exhausted)


def _relabelled(region, walls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(solid, free) edges of ``region``'s rings: solid where an edge lies on ``walls`` (2 mm)."""
    rings = rings_of(region)
    if len(walls):
        labels = label_boundary(rings, walls, tol=2e-3)
    else:
        labels = [np.zeros(len(q), bool) for q in rings]
    edges = [ring_edges(q) for q in rings]
    solid = np.concatenate([e[lab] for e, lab in zip(edges, labels, strict=True)])
    return solid, np.concatenate([e[~lab] for e, lab in zip(edges, labels, strict=True)])


def planner_config(cfg: Config) -> nbv.PlannerConfig:
    """The planner parameters of a config's [planner] section (and the run's seed)."""
    p = cfg.planner
    return nbv.PlannerConfig(
        sigma=p.sigma,
        rho=p.rho,
        lam=p.lam,
        min_gain=p.min_gain,
        min_overlap=p.min_overlap,
        min_cross_overlap=p.min_cross_overlap,
        min_overlap_angle=float(np.deg2rad(p.min_overlap_angle_deg)),
        relax_overlap=p.relax_overlap,
        blind_view=p.blind_view,
        useful_gain=p.useful_gain,
        wall_continuation=p.wall_continuation,
        score_form=p.score_form,
        tour=p.tour,
        lookahead=p.lookahead,
        corner_clearance=p.corner_clearance,
        frontier_candidates=p.frontier_candidates,
        free_edge_threshold=p.free_edge_threshold,
        n_rays=p.n_rays,
        max_candidates=p.max_candidates,
        seed=cfg.run.seed,
    )


def build_mapper(cfg: Config, laser: LaserModel) -> Mapper:
    """The mapper for a simulated laser."""
    return build_mapper_for(cfg, laser.sensor_model(), laser.noise_bound())


def laser_of(cfg: Config) -> LaserModel:
    """The simulated laser of the config's ``[sensor]``."""
    s = cfg.sensor
    return LaserModel(
        r_max=s.r_max,
        tau=np.deg2rad(s.tau_deg),
        fov=np.deg2rad(s.fov_deg),
        n_beams=s.n_beams,
        range_sigma=s.range_sigma,
    )


def local_model_params(cfg: Config, noise_bound: float) -> LocalModelParams:
    """The config's ``[mapping]`` parameters of one scan's local model (5.1, 5.2, 5.5) for a sensor with
    the given noise bound (m)."""
    return LocalModelParams(
        eps=max(cfg.mapping.eps, noise_bound),
        noise_bound=noise_bound,
        small_obstacle_size=cfg.mapping.small_obstacle_size,
        small_obstacle_jump=cfg.mapping.small_obstacle_jump,
        max_point_gap=cfg.mapping.max_point_gap,
        spiral_bounds_extension=cfg.mapping.spiral_bounds_extension,
    )


def build_mapper_for(cfg: Config, sensor: nbv.SensorModel, noise_bound: float) -> Mapper:
    """The mapper of the config for a sensor with the given noise bound (simulated or real)."""
    local = local_model_params(cfg, noise_bound)
    settings = MapperSettings(
        align=cfg.slam.align,
        pose_graph=cfg.slam.pose_graph,
        loop_closures=cfg.slam.loop_closures and cfg.slam.pose_graph,
        loop_search_radius=cfg.slam.loop_search_radius,
        loop_exclude_recent=cfg.slam.loop_exclude_recent,
        loop_window=cfg.slam.loop_window,
        align_window=cfg.slam.align_window,
        scan_links=cfg.slam.scan_links,
        align_factor=cfg.slam.align_factor,
        align_factor_inflation=cfg.slam.align_factor_inflation,
        relink_from_odometry=cfg.slam.relink_from_odometry,
        align_gate_sigma=cfg.slam.align_gate_sigma,
        signed_normals=cfg.slam.signed_normals,
        reanchor=cfg.slam.reanchor,
        resolution=cfg.mapping.resolution,
    )
    odo = cfg.odometry
    return Mapper(
        sensor,
        local,
        settings,
        OdometryModel(odo.alpha1, odo.alpha2, odo.alpha3, odo.alpha4),
        OccupancyParams(resolution=cfg.occupancy.resolution, l_free=-0.7),
    )


class _Session:
    """The state shared by the NBV exploration and the scripted route: world, robot, mapper, records."""

    def __init__(self, cfg: Config, on_step) -> None:
        self.t_start = time.perf_counter()
        self.cfg = cfg
        self.on_step = on_step
        self.world = load_config_world(cfg)
        self.start = _start_pose(cfg, self.world)
        self.laser = laser_of(cfg)
        odo = cfg.odometry
        self.robot = SimulatedRobot(
            self.world,
            self.start,
            radius=cfg.robot.radius,
            odometry_model=OdometryModel(odo.alpha1, odo.alpha2, odo.alpha3, odo.alpha4),
            laser=self.laser,
            seed=cfg.run.seed,
            sensing="quarters" if cfg.sensor.quarters else "full",
        )
        self.mapper = build_mapper(cfg, self.laser)
        self.steps: list[ExplorationStep] = []
        self.stamps: list[float] = []
        self.truth: list[np.ndarray] = []
        self.travelled = 0.0
        self.collisions = 0
        self.collisions_in_a_row = 0
        # contact points (map frame, by the pose estimate): the bumper's obstacle layer, as ROS
        # navigation's costmaps mark bumper hits, so that no later path is planned through them again
        self.bumps: list[np.ndarray] = []
        self.reason = "limit on sensing operations"
        self.guard_blocks = 0  # paths the leg guard confirmed nothing of ([run] leg_guard)
        self.guard_track_cuts = 0  # legs cut on the way by a tracking scan ([run] guard_on_track)
        self.margin_retries = 0  # goals planned with a smaller disc ([run] retry_without_margin)
        self.frontier_views = 0  # nearest frontier: goals that view a frontier from afar (plan_view)
        self.last_views = range(0)  # keyframes of the last sensing operation
        self.exhausted = np.zeros((0, 2, 2))  # frontiers an unproductive view saw ([run] exhaust_frontiers)

    def _track(self, motion) -> None:
        """Give the mapper's pose tracker the odometry of one motion command (a turn, a leg), carried
        from the robot frame to the sensor frame (``T^-1 u T``, ``T`` the laser offset). Its covariance
        is the motion model's for the whole command: Thrun's model is quadratic in the motion, so summing
        it over the simulator's many small steps would claim a precision the robot does not have (the
        ALIGN window would shrink and alignments fail)."""
        t = self.robot.laser_offset
        u = motion.odom_delta if not np.any(t) else compose(compose(inverse(t), motion.odom_delta), t)
        self.mapper.predict(u)

    def sense(self) -> ExplorationStep:
        """Sensing operation(s) at the current position, integrated into the map (4.5 steps 1-2)."""
        n0 = self.mapper.n
        for reading in self.robot.sense():
            first = self.start if self.mapper.n == 0 else None
            self.mapper.add(reading.scan, reading.odom_pose, reading.true_pose, first_pose=first)
            self.stamps.append(reading.scan.timestamp)
            self.truth.append(reading.true_pose)
        self.last_views = range(n0, self.mapper.n)
        step = ExplorationStep(self.mapper.n - 1, self.mapper.poses[-1], self.truth[-1])
        self.steps.append(step)
        return step

    def latest_walls(self) -> shapely.Geometry:
        """The polylines of the last sensing operation (one 360-degree scan, or the four of
        ``quarters``), in the map frame by their current estimates: the walls the robot sees now."""
        poses = self.mapper.poses
        return shapely.GeometryCollection(
            [g for j in self.last_views for g in _walls(self.mapper.keyframes[j].local.polylines, poses[j])]
        )

    def _guard_rest(self, scan: Scan, pieces: list[np.ndarray], clearance: float | None):
        """``[run] guard_on_track``: the leg guard again on a tracking scan taken on the way. The rest of
        the path (the ends of the straight ``pieces`` still to drive, from the tracker's estimate) is cut
        where the disc would touch a wall this scan sees (:func:`legs.confirmed_leg`): a wall the leg's
        first scan saw at grazing incidence, or not at all, is seen on the way, with no map error between
        the robot and it. Returns the pieces of the part kept, or None when the rest is confirmed whole."""
        params = self.mapper.local_params
        polylines = extract_polylines(
            scan, params.eps, params.noise_bound, self.mapper.sensor.tau, params.max_point_gap
        )
        if not polylines:
            return None
        est = robot_pose_in_map(self.mapper, self.robot)
        walls = shapely.GeometryCollection(_walls(polylines, est))
        rest = np.vstack((est[:2], [p[-1] for p in pieces]))
        near = self.cfg.run.guard_near_start_m or None
        kept = confirmed_leg(rest, walls, guard_radius(self.cfg, clearance), near_start=near)
        if leg_is_whole_path(kept, rest):
            return None
        self.guard_track_cuts += 1
        if path_length(kept) < 1e-3:
            return []
        return self._straight_pieces(kept)

    def _straight_pieces(self, path: np.ndarray) -> list[np.ndarray]:
        """``path`` cut at every vertex and every ``[run] track_every_m`` metres (a tracking scan after
        each piece)."""
        return [
            p
            for seg in split_path(path, np.inf, at_vertices=True)
            for p in split_path(seg, self.cfg.run.track_every_m)
        ]

    def stop(self, step: ExplorationStep, reason: str) -> None:
        self.reason = step.stop_reason = reason
        _notify(self.on_step, step, self.mapper)

    def over_budget(self) -> bool:
        return time.perf_counter() - self.t_start > self.cfg.run.time_budget_s

    def back_off(self, distance: float) -> None:
        """The bumper's recovery (as ROS navigation's back-up behaviour): turn round and drive
        ``distance`` straight back the way the robot came, by odometry."""
        self._track(self.robot.turn(np.pi))
        x, y, th = self.robot.odom_pose
        motion = self.robot.move_along(np.array([[x + distance * np.cos(th), y + distance * np.sin(th)]]))
        self._track(motion)
        self.travelled += motion.distance
        self.collisions += int(motion.collided)

    def move(
        self,
        path_map: np.ndarray,
        sense_after_turn: float | None = None,
        guard: bool = False,
        clearance: float | None = None,
    ):
        """Follow a path given in the map frame: the robot steers by odometry, so the waypoints are carried
        into its odometry frame through the current pose estimate. With ``sense_after_turn`` (rad), a
        first turn larger than that is made on the spot and followed by a sensing operation, so that the
        heading error of a large turn is aligned away before it is multiplied by the distance driven.
        With ``[run] track_every_m`` > 0 the path is driven in straight pieces of at most that length (cut
        at its vertices too); after each piece, and after every turn over ``TRACK_AFTER_TURN``, a scan
        updates the pose tracker (:meth:`Mapper.localise`), and the rest of the path is steered by the
        tracker's estimate: the heading error of a turn (alpha1) is measured before it is driven on.
        With ``guard``, the path is first cut where the robot's disc would touch a wall the last sensing
        operation sees (:func:`legs.confirmed_leg`), keeping ``clearance`` from them (default: the
        planner's radius); ``Moved.cut`` says it was."""
        if sense_after_turn is not None and len(path_map):
            est = robot_pose_in_map(self.mapper, self.robot)
            turn = _turn_towards(est, path_map[0])
            if abs(turn) > sense_after_turn:
                self._track(self.robot.turn(turn))
                step = self.sense()
                _notify(self.on_step, step, self.mapper)
        tracking = self.cfg.run.track_every_m > 0 and self.robot.sensing == "full"
        start = robot_pose_in_map(self.mapper, self.robot)[:2]
        cut = False
        if guard and len(path_map):
            whole = np.vstack((start, path_map))
            walls = self.latest_walls()
            # the polylines lie within eps + noise of the walls and the odometry errs over the leg: the
            # disc keeps the planner's margin from them, as it does from the map's boundary, less a
            # tolerance for the map's union lying a few mm beyond one scan's wall (guard_radius)
            near = self.cfg.run.guard_near_start_m or None
            kept = confirmed_leg(whole, walls, guard_radius(self.cfg, clearance), near_start=near)
            cut = not leg_is_whole_path(kept, whole)
            if cut and path_length(kept) < MIN_GUARDED_LEG_M:
                # the wall in the way, which the map does not hold where the robot sees it, is kept out
                # of the planner's free space like a bump, so that the next path does not run into it
                ahead = shapely.points(split_path(whole, MIN_GUARDED_LEG_M)[0][-1])
                wall = shapely.get_coordinates(shapely.shortest_line(ahead, walls))[1]
                region = self.mapper.global_map().region
                bump = guard_bump(wall, region, self.cfg.run.guard_bump_unmapped_only)
                if bump is not None:
                    self.bumps.append(bump)
                return Moved(False, False, 0.0, cut=True)
            path_map = kept[1:]
        pieces = self._straight_pieces(np.vstack((start, path_map)))
        distance = 0.0
        collided = reached_end = False
        k = 0
        while k < len(pieces):
            if tracking and k:
                scan = self.robot.sense()[0].scan
                self.mapper.localise(scan)
                if guard and self.cfg.run.guard_on_track:
                    rest = self._guard_rest(scan, pieces[k:], clearance)
                    if rest is not None:
                        cut = True
                        pieces = pieces[:k] + rest
                        if k == len(pieces):
                            break
            piece = pieces[k]
            est = robot_pose_in_map(self.mapper, self.robot)
            if tracking and abs(_turn_towards(est, piece[-1])) > TRACK_AFTER_TURN:
                # the heading error of a turn grows with it (alpha1): measured before it is driven on
                self._track(self.robot.turn(_turn_towards(est, piece[-1])))
                self.mapper.localise(self.robot.sense()[0].scan)
                est = robot_pose_in_map(self.mapper, self.robot)
            odom_from_map = compose(self.robot.odom_pose, inverse(est))
            motion = self.robot.move_along(transform_points(odom_from_map, piece[-1:]))
            self._track(motion)
            distance += motion.distance
            collided = motion.collided
            if collided:
                break
            reached_end = k == len(pieces) - 1 and motion.waypoints_reached == 1 and not cut
            k += 1
        self.travelled += distance
        self.collisions += int(collided)
        self.collisions_in_a_row = self.collisions_in_a_row + 1 if collided else 0
        if collided:
            x, y, th = robot_pose_in_map(self.mapper, self.robot)
            r = self.robot.radius
            self.bumps.append(np.array([x + r * np.cos(th), y + r * np.sin(th)]))
        return Moved(collided, reached_end, distance, cut)

    def result(self) -> ExplorationResult:
        mapper = self.mapper
        est = mapper.poses
        model = mapper.global_map()
        layers = mapper.layers()
        truth = np.asarray(self.truth)
        report = run_report(
            self.cfg,
            self.world,
            self.start,
            model,
            mapper,
            est,
            truth,
            self.travelled,
            self.reason,
            self.collisions,
        )
        report["timings_s"]["total"] = time.perf_counter() - self.t_start
        report["exhausted_frontier_m"] = _length(self.exhausted)
        report["walled_frontier_m"] = _length(model.walled_free_edges(self.cfg.planner.walled_frontier_reach))
        report["guard_blocks"] = self.guard_blocks
        report["guard_track_cuts"] = self.guard_track_cuts
        report["margin_retries"] = self.margin_retries
        report["frontier_views"] = self.frontier_views
        return ExplorationResult(
            model, layers, self.world, np.asarray(self.stamps), est, truth, report, self.steps, mapper
        )


def explore(
    cfg: Config,
    on_step: Callable[[ExplorationStep, Mapper], None] | None = None,
    planner: nbv.Strategy | None = None,
) -> ExplorationResult:
    """Run the exploration of Section 4.5 in the configured simulated world (or the scripted route of
    ``[route]`` when ``[run] mode = "route"``). ``planner``: plan with it instead of the configured
    strategy (the benchmark's oracle)."""
    if cfg.run.mode == "route":
        return drive_route(cfg, on_step)
    run = _Session(cfg, on_step)
    mapper = run.mapper
    if planner is None:
        planner = nbv.make_planner(cfg.planner.strategy, planner_config(cfg))
    blacklist = nbv.Blacklist(radius=max(0.4, 2 * cfg.robot.radius))
    plan_radius = cfg.robot.planning_radius
    sensor = run.laser.sensor_model()
    t_plan = 0.0
    reached = None  # (goal, safe area before its sensing operation) when the robot got to its goal
    committed: Commitment | None = None  # the goal of a path driven in legs ([run] commit_to_goal)
    blocked = False  # the leg guard confirmed nothing of the last path: plan again without sensing
    last_clearance = None  # the last path's, when a retry without the full margin planned it
    while mapper.n < cfg.run.max_views:
        if not blocked:
            step = run.sense()
        blocked = False
        model = mapper.global_map()
        # no frontier: what unproductive views looked at ([run] exhaust_frontiers), and free edges along
        # seen walls (a misregistered view's sliver through a wall, GlobalMap.walled_free_edges)
        t0 = time.perf_counter()
        marks = np.concatenate([run.exhausted, model.walled_free_edges(cfg.planner.walled_frontier_reach)])
        t_plan += time.perf_counter() - t0  # part of the decision
        # a goal reached whose view added (almost) nothing is not chosen again: its gain was an artefact
        # (a frontier seen at grazing incidence, or one that only a view from elsewhere resolves), and
        # the planner, whose map did not change, would send the robot back and forth round it forever
        if reached is not None and model.region.area - reached[1] < UNPRODUCTIVE_M2:
            blacklist.add(reached[0])
            if cfg.run.exhaust_frontiers:  # and what it looked at is not looked for again
                snap = snapshot_of(model, bumps=run.bumps, exhausted=marks)
                seen = nbv.unresolved_frontiers(snap, step.pose, sensor.r_max, plan_radius)
                run.exhausted = np.concatenate([run.exhausted, seen])
                marks = np.concatenate([marks, seen])
        reached = None
        if model.region.is_empty:
            run.stop(step, "empty safe region (nothing seen)")
            break
        if model.longest_free_curve() <= cfg.planner.free_edge_threshold:
            run.stop(step, COMPLETE)
            break
        if run.over_budget():
            run.stop(step, "time budget")
            break
        if run.collisions_in_a_row >= MAX_COLLISIONS_IN_A_ROW:
            run.stop(step, f"stuck: {run.collisions_in_a_row} moves in a row ended on contact (robot lost?)")
            break
        t0 = time.perf_counter()
        try:
            snap = snapshot_of(model, bumps=run.bumps, exhausted=marks)
            result, clearance = None, None  # clearance: the leg guard's, None for the planner's radius
            if committed is not None:
                result = committed.keep(snap, step.pose, plan_radius, sensor, planner, blacklist)
                committed = None
            for _ in range(MAX_REPLANS if result is None else 0):
                result = planner.plan(snap, step.pose, sensor, plan_radius, blacklist=blacklist)
                if result.stop_reason == nbv.StopReason.ROBOT_OUTSIDE:  # see snapshot_of(robot_disc)
                    disc = (step.pose[:2], plan_radius + 0.02)
                    snap = snapshot_of(model, robot_disc=disc, bumps=run.bumps, exhausted=marks)
                    result = planner.plan(snap, step.pose, sensor, plan_radius, blacklist=blacklist)
                # a goal where the robot already stands was just sensed from and did not resolve its
                # frontier: it is blacklisted like an unreachable one, and the planner asked again
                if result.stopped or np.hypot(*(np.asarray(result.goal) - step.pose[:2])) > cfg.robot.radius:
                    break
                blacklist.add(result.goal)
            tight_radius = retry_radius(cfg, result, after_retry=last_clearance is not None)
            if tight_radius is not None:
                # the margin closes a door the robot fits through (often the one it stands in): a smaller
                # disc still lies inside the safe region, which lies inside the free space
                tight = planner.plan(snap, step.pose, sensor, tight_radius, blacklist=blacklist)
                if not tight.stopped:
                    result, clearance = tight, tight_radius
                    run.margin_retries += 1
            if result.stop_reason == nbv.StopReason.NO_CANDIDATE and hasattr(planner, "plan_view"):
                # nearest frontier, every point next to a frontier blacklisted or out of reach: the
                # nearest view of one (nbv.baselines.NearestFrontierPlanner.plan_view)
                view = planner.plan_view(snap, step.pose, sensor, plan_radius, blacklist=blacklist)
                if not view.stopped:
                    result, clearance = view, None
                    run.frontier_views += 1
        except ValueError as e:
            run.stop(step, f"planner refused the map: {e}")
            break
        finally:
            t_plan += time.perf_counter() - t0
        if result.stopped:
            # the planner's own test of 4.4 (its free curves fuse collinear pieces) is the same ending
            done = result.stop_reason == nbv.StopReason.NO_FREE_EDGE
            run.stop(step, COMPLETE if done else str(result.stop_reason))
            break
        step.goal, step.path = np.asarray(result.goal), np.asarray(result.path)
        _notify(on_step, step, mapper)
        # a long path is cut into legs of at most max_leg_m with a sensing operation after each: the
        # odometry prior of every alignment stays short, so ALIGN's window stays small (Section 5.3)
        if cfg.run.leg_stops_in_view:
            length = leg_length_in_view(
                result.path,
                lambda xy, snap=snap: nbv.overlap_at(snap, xy, sensor),
                cfg.run.max_leg_m,
                LEG_SLACK_M,
                cfg.planner.min_overlap,
            )
            leg = truncate_path(result.path, length)
        else:
            leg = truncate_path(result.path, cfg.run.max_leg_m, LEG_SLACK_M)
        whole = leg_is_whole_path(leg, result.path)
        turn = np.deg2rad(cfg.run.sense_after_turn_deg)
        motion = run.move(leg[1:], sense_after_turn=turn, guard=cfg.run.leg_guard, clearance=clearance)
        last_clearance = clearance
        whole = whole and not motion.cut
        if motion.blocked:
            # what the robot sees now does not confirm the way the map gives (a misregistered view):
            # that goal is not tried again, and the planner is asked for another from here
            blacklist.add(result.goal)
            blocked = True
            run.guard_blocks += 1
            continue
        if motion.collided or (whole and not motion.reached_end):
            blacklist.add(result.goal)  # a goal that proved unreachable is not tried again
        elif whole:
            reached = (result.goal, model.region.area)
        elif cfg.run.commit_to_goal and motion.reached_end:
            committed = Commitment.of(result)
        if motion.collided:
            run.back_off(BACK_OFF_M)  # a robot left touching a wall would bump into it at every start
    mapper.timings.seconds["plan"] += t_plan
    return run.result()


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


def _walls(polylines, pose) -> list[shapely.Geometry]:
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


def retry_radius(cfg: Config, result: nbv.PlanResult | None, after_retry: bool = False) -> float | None:
    """The radius to ask the planner again with when it found no reachable candidate (``[run]
    retry_without_margin``), or None. A robot standing outside the region its planning disc (radius plus
    safety margin) may occupy, in a spot tighter than the margin (a door it drove into with the margin),
    gets the bare robot radius, to get out; a robot in the open, or one that a retry led into that spot
    (``after_retry``: no ratchet into ever tighter places), gets half the margin, which opens a door the
    conservative safe region draws a little narrower than it is but not one barely wider than the robot
    (measured: a 0.46 m door and a 0.40 m robot, driven through with the bare radius, gave a contact)."""
    if result is None or not cfg.run.retry_without_margin or cfg.robot.safety_margin <= 0:
        return None
    half = cfg.robot.radius + 0.5 * cfg.robot.safety_margin
    snapped = result.start is not None and result.start.snapped
    if result.stop_reason == nbv.StopReason.ROBOT_OUTSIDE or (
        result.stop_reason == nbv.StopReason.NO_CANDIDATE and snapped
    ):
        return half if after_retry else cfg.robot.radius
    if result.stop_reason == nbv.StopReason.NO_CANDIDATE:
        return half
    return None


#: a leg the guard cuts shorter than this (m) is not driven: the goal is given up instead
MIN_GUARDED_LEG_M = 0.05

#: a committed goal is dropped once its gain has fallen below this share of the gain it was chosen for
COMMIT_MIN_GAIN_SHARE = 0.5


@dataclass(frozen=True)
class Commitment:
    """A goal chosen at one sensing operation whose path is driven in legs (``[run] max_leg_m``): at
    the sensing operations between the legs it is kept rather than planned anew (``[run]
    commit_to_goal``), as long as it is still a valid goal of the new map (inside the shrunk region,
    reachable, not blacklisted, the overlap it needs) and keeps ``COMMIT_MIN_GAIN_SHARE`` of its gain.
    Re-deciding at every leg sends the robot back and forth: a far goal (A = 40 m2, L = 35 m) loses to
    any sliver of frontier the leg's view left behind (A = 0.3 m2, L = 2 m), since exp(-lambda L)
    weighs 35 m at 1e-8, and after the sliver the far goal wins again (measured on 7d66e6a53e8a)."""

    goal: tuple[float, float]
    min_gain: float  # COMMIT_MIN_GAIN_SHARE of the gain it was chosen for
    require_overlap: bool

    @classmethod
    def of(cls, result: nbv.PlanResult) -> Commitment | None:
        best = result.candidates[0] if result.candidates else None
        if best is None or not np.isfinite(best.A):
            return None
        share = float(best.A) * COMMIT_MIN_GAIN_SHARE
        return cls(tuple(map(float, result.goal)), share, result.strategy == "nbv")

    def keep(self, snap, pose, radius: float, sensor, planner, blacklist) -> nbv.PlanResult | None:
        """The committed goal's new path as a plan result, or None when it no longer qualifies."""
        if np.hypot(*(np.asarray(self.goal) - np.asarray(pose[:2]))) <= radius:
            return None  # reached: the sensing operation there was its purpose
        try:
            check = nbv.validate_goal(
                snap,
                pose,
                self.goal,
                radius,
                sensor=sensor,
                config=planner.config,
                blacklist=blacklist,
                require_overlap=self.require_overlap,
            )
        except nbv.GoalRefused:
            return None
        gain = check.A
        if gain is None or gain < self.min_gain:
            return None
        best = nbv.Candidate(self.goal, gain, check.zeta or 0.0, check.L, float("nan"))
        return nbv.PlanResult(self.goal, check.path, [best], None, planner.name, notes=["committed goal"])


def drive_route(cfg: Config, on_step=None) -> ExplorationResult:
    """Drive the ``[route]`` waypoints (world frame), sensing every ``sense_every`` metres (Figure 18)."""
    run = _Session(cfg, on_step)
    route = np.vstack((run.start[:2], np.asarray(cfg.route.waypoints, dtype=float)))  # from where it starts
    seg = np.diff(route, axis=0)
    cum = np.concatenate(([0.0], np.cumsum(np.hypot(*seg.T))))
    n_stops = int(np.ceil(cum[-1] / cfg.route.sense_every))
    stops = np.linspace(0.0, cum[-1], n_stops + 1)[1:]
    targets = np.column_stack([np.interp(stops, cum, route[:, k]) for k in range(2)])
    run.reason = "route completed"
    for target in targets:
        step = run.sense()
        if run.mapper.n >= cfg.run.max_views:
            run.stop(step, "limit on sensing operations")
            break
        if run.over_budget():
            run.stop(step, "time budget")
            break
        step.goal, step.path = target, np.vstack((step.pose[:2], target))
        _notify(on_step, step, run.mapper)
        run.move(target[None, :])
    else:
        step = run.sense()
        _notify(on_step, step, run.mapper)
    return run.result()


def _turn_towards(pose: np.ndarray, target: np.ndarray) -> float:
    """The turn on the spot (rad, in [-pi, pi)) that heads ``pose`` at ``target``; 0 when it is there."""
    d = np.asarray(target, dtype=float) - pose[:2]
    if np.hypot(*d) <= 1e-6:
        return 0.0
    return float(wrap_angle(np.arctan2(d[1], d[0]) - pose[2]))


@dataclass(frozen=True)
class Moved:
    """How a path was driven: ``collided`` (stopped on contact), ``reached_end`` (got to its last
    waypoint), the true ``distance`` driven (m) and whether the leg guard ``cut`` it short."""

    collided: bool
    reached_end: bool
    distance: float
    cut: bool = False  # the leg guard cut the path short

    @property
    def blocked(self) -> bool:
        """The leg guard confirmed nothing of the path, and the robot did not move. (A move that ended
        on contact at once is not blocked: it needs the bumper's recovery.)"""
        return self.cut and not self.collided and self.distance == 0.0


def _length(edges: np.ndarray) -> float:
    """Summed length (m) of ``(k, 2, 2)`` edges."""
    return float(np.hypot(*np.diff(edges, axis=1)[:, 0].T).sum()) if len(edges) else 0.0


def robot_pose_in_map(mapper: Mapper, robot: SimulatedRobot) -> np.ndarray:
    """The robot's current pose estimate in the map frame: the pose tracker's (the last keyframe moved by
    the odometry since, corrected by the scans on the way), else the odometry carried through the last
    keyframe."""
    if mapper.tracker is not None:
        return compose(mapper.tracker.pose, inverse(robot.laser_offset))
    kf = mapper.keyframes[-1]
    return compose(mapper.poses[-1], compose(inverse(kf.odom_pose), robot.odom_pose))


def _notify(cb, step, mapper) -> None:
    if cb is not None:
        cb(step, mapper)
