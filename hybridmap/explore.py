"""The NEXT-BEST-VIEW exploration loop of Section 4.5, on a simulated robot.

    repeat:
        sense at q_k, build the local model, ALIGN, pose graph, merge      (steps 1-2; ``Mapper.add``)
        stop when no free curve is longer than the threshold               (Section 4.4)
        generate candidates, check overlap and reachability, score g(q)    (steps 3-4; ``nbv``)
        move along the collision-free path to q_{k+1}

It also stops on the limit of sensing operations, on the time budget and when the planner has nothing
left (no reachable candidate with enough overlap: e.g. a robot that starts in a closed room). Goals the
robot fails to reach are blacklisted for the rest of the run.

The run's objects are built from the config in ``from_config``, the planner's view of the map is
``planner_view.snapshot_of``, the legs and their guard are in ``legs``, and goal commitment and the retry
with a smaller disc in ``replanning``; this module keeps the loop (and re-exports those names).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import shapely

import nbv
from drivers.odometry import OdometryModel
from drivers.robot import SimulatedRobot
from drivers.scan import Scan
from drivers.se2 import compose, inverse, transform_points, wrap_angle
from drivers.world import World

from .config import Config, ConfigError
from .from_config import (
    build_mapper,
    build_mapper_for,
    laser_of,
    load_config_world,
    local_model_params,
    planner_config,
    start_pose,
)
from .global_map import GlobalMap
from .legs import (
    confirmed_leg,
    guard_bump,
    guard_radius,
    leg_is_whole_path,
    leg_length_in_view,
    path_length,
    split_path,
    truncate_path,
    walls_in_map,
)
from .map_layers import MapLayers
from .mapper import Mapper
from .planner_view import BUMP_RADIUS_M, snapshot_of
from .polylines import extract_polylines
from .replanning import COMMIT_MIN_GAIN_SHARE, Commitment, retry_radius
from .run_report import run_report

MAX_REPLANS = 5  # goals at the robot's own position rejected per sensing operation before giving in
BACK_OFF_M = 0.15  # m driven back after a collision
COMPLETE = "complete: no free curve longer than the threshold"  # the termination of Section 4.4
UNPRODUCTIVE_M2 = 0.25  # m2: a goal whose sensing operation grew the safe region less is blacklisted
MAX_COLLISIONS_IN_A_ROW = 5  # consecutive moves ending on contact before the run stops as stuck
LEG_SLACK_M = 0.25  # m: a path at most this much longer than [run] max_leg_m is driven in one leg
TRACK_AFTER_TURN = np.deg2rad(10.0)  # pose tracking: a turn larger than this is measured before driving

#: a leg the guard cuts shorter than this (m) is not driven: the goal is given up instead
MIN_GUARDED_LEG_M = 0.05

# the loop's names, and those re-exported from where they moved (from_config, planner_view, legs,
# replanning), since other code imports them from here. The loop calls load_config_world and snapshot_of
# through this module's globals: patching them here (benchmarks/bench_stages.py) still reaches it.
__all__ = [
    "BACK_OFF_M",
    "BUMP_RADIUS_M",
    "COMMIT_MIN_GAIN_SHARE",
    "UNPRODUCTIVE_M2",
    "Commitment",
    "ExplorationResult",
    "ExplorationStep",
    "build_mapper",
    "build_mapper_for",
    "drive_route",
    "explore",
    "guard_bump",
    "guard_radius",
    "laser_of",
    "load_config_world",
    "local_model_params",
    "planner_config",
    "retry_radius",
    "robot_pose_in_map",
    "snapshot_of",
]


@dataclass
class ExplorationStep:
    """What happened at one sensing operation (for snapshots and the report)."""

    index: int
    pose: np.ndarray  # estimated sensor pose (map frame)
    true_pose: np.ndarray
    goal: np.ndarray | None = None
    path: np.ndarray | None = None
    stop_reason: str | None = None
    travelled: float = 0.0  # true path driven (m) before this sensing operation (the report's path_length_m)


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


class _Session:
    """The state shared by the NBV exploration and the scripted route: world, robot, mapper, records."""

    def __init__(self, cfg: Config, on_step) -> None:
        self.t_start = time.perf_counter()
        self.cfg = cfg
        self.on_step = on_step
        self.world = load_config_world(cfg)
        self.start = start_pose(cfg, self.world)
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

    @property
    def operations(self) -> int:
        """Sensing operations made: one step each (one scan, or the four of ``[sensor] quarters``)."""
        return len(self.steps)

    @property
    def collisions(self) -> int:
        """Contacts with a wall or glass so far, every one the simulated robot made: on a leg, and on a
        turn on the spot, whose shift (alpha4) touches a wall the robot stands near (the back-off's turn
        after a contact, the turns of ``quarters``), which the legs' count alone left out."""
        return self.robot.collisions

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
        n, pose, truth = self.mapper.n - 1, self.mapper.poses[-1], self.truth[-1]
        step = ExplorationStep(n, pose, truth, travelled=self.travelled)
        self.steps.append(step)
        return step

    def latest_walls(self) -> shapely.Geometry:
        """The polylines of the last sensing operation (one 360-degree scan, or the four of
        ``quarters``), in the map frame by their current estimates: the walls the robot sees now."""
        poses, keyframes = self.mapper.poses, self.mapper.keyframes
        return shapely.GeometryCollection(
            [g for j in self.last_views for g in walls_in_map(keyframes[j].local.polylines, poses[j])]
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
        walls = shapely.GeometryCollection(walls_in_map(polylines, est))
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
        """The bumper's recovery: turn round and drive ``distance`` straight back the way the robot came,
        by odometry; with ``[run] back_off = "reverse"``, drive it backwards without turning (ROS nav2's
        back-up behaviour), so that no turn next to the wall shifts the robot into it again."""
        if self.cfg.run.back_off == "reverse":
            motion = self.robot.reverse(distance)
        else:
            self._track(self.robot.turn(np.pi))
            x, y, th = self.robot.odom_pose
            motion = self.robot.move_along(np.array([[x + distance * np.cos(th), y + distance * np.sin(th)]]))
        self._track(motion)
        self.travelled += motion.distance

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
        heading error of a large turn is aligned away before it is multiplied by the distance driven
        (not where it would leave ``[run] max_views`` no sensing operation for the leg's end).
        With ``[run] track_every_m`` > 0 the path is driven in straight pieces of at most that length (cut
        at its vertices too); after each piece, and after every turn over ``TRACK_AFTER_TURN``, a scan
        updates the pose tracker (:meth:`Mapper.localise`), and the rest of the path is steered by the
        tracker's estimate: the heading error of a turn (alpha1) is measured before it is driven on.
        With ``guard``, the path is first cut where the robot's disc would touch a wall the last sensing
        operation sees (:func:`legs.confirmed_leg`), keeping ``clearance`` from them (default: the
        planner's radius); ``Moved.cut`` says it was."""
        # the turn's sensing operation only where the view limit leaves one for the leg's end
        room = self.operations + 1 < self.cfg.run.max_views
        if sense_after_turn is not None and room and len(path_map):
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
            sensing_operations=self.operations,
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
    while run.operations < cfg.run.max_views:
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
        if run.operations >= cfg.run.max_views:  # no path is driven that no sensing operation would end
            run.stop(step, "limit on sensing operations")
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
            step = run.steps[-1]  # the turn's sensing operation, when the move made one before the guard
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


def drive_route(
    cfg: Config, on_step: Callable[[ExplorationStep, Mapper], None] | None = None
) -> ExplorationResult:
    """Drive the ``[route]`` waypoints (world frame), sensing every ``sense_every`` metres (Figure 18)."""
    run = _Session(cfg, on_step)
    waypoints = np.asarray(cfg.route.waypoints, dtype=float)
    inside = run.world.contains(waypoints)
    if not np.all(inside):
        i = int(np.flatnonzero(~inside)[0])
        raise ConfigError(
            f"{cfg.where('route', 'waypoints')}: waypoint {i} {waypoints[i].tolist()} lies outside the free "
            f"space of {run.world.name}"
        )
    route = np.vstack((run.start[:2], waypoints))  # from where it starts
    seg = np.diff(route, axis=0)
    cum = np.concatenate(([0.0], np.cumsum(np.hypot(*seg.T))))
    n_stops = int(np.ceil(cum[-1] / cfg.route.sense_every))
    # the stops of np.linspace(0, length, n_stops + 1)[1:], only those the view limit lets it reach
    m = min(n_stops, cfg.run.max_views + 1)
    stops = np.arange(1, m + 1) * (cum[-1] / max(n_stops, 1))
    if 0 < m == n_stops:
        stops[-1] = cum[-1]
    targets = np.column_stack([np.interp(stops, cum, route[:, k]) for k in range(2)])
    run.reason = "route completed"
    for target in targets:
        step = run.sense()
        if run.operations >= cfg.run.max_views:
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
