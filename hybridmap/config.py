"""Typed run configuration, one small dataclass per subsystem, loaded from TOML with defaults.

Errors name the file and the offending key (``config.toml: [sensor] tau_deg: expected a number, got
'abc'``); unknown sections and keys are refused rather than silently ignored. ``--set section.key=value``
overrides go through the same checks.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

from drivers.laser import TRUNCATION
from drivers.world import MAX_COORD  # 1e6 m, as the messages below say

__all__ = ["Config", "ConfigError", "load_config", "parse_override"]


class ConfigError(ValueError):
    """A configuration problem, with the file and key it concerns."""


@dataclass
class RunConfig:
    mode: str = (
        "explore"  # "explore": NBV in a simulated world; "route": drive [route] waypoints; "log"; "tcp"
    )
    seed: int = 1
    max_views: int = 80  # limit on sensing operations
    max_leg_m: float = 2.0  # m: longer paths are driven in legs, sensing after each (short ALIGN priors)
    # a leg ends where its sensing operation sees [planner] min_overlap of mapped wall (shortened, but
    # to no less than 1 m, or lengthened up to the whole path): a stop in the open, no wall in range,
    # places its keyframe by the odometry alone (hybridmap.legs.leg_length_in_view); false: every
    # max_leg_m
    leg_stops_in_view: bool = False
    # m: on the way, a scan every this many metres (and after every turn over 10 deg) updates the pose
    # tracker (no keyframe), which the robot steers by; 0: the paper's robot, blind between its goals
    track_every_m: float = 0.5
    sense_after_turn_deg: float = 45.0  # a larger first turn is made on the spot, then a sensing operation
    # a goal whose path is driven in legs is kept at the sensing operations between them while it stays
    # valid (reachable, overlap, at least half its gain left) instead of being planned anew at each:
    # the paper senses only at the goal (4.5); false: a new NBV decision after every leg
    commit_to_goal: bool = False
    # a goal reached whose sensing operation added almost nothing marks the frontiers then in sight
    # exhausted: no candidates near them, no gain through them, not in the termination test (a gap
    # narrower than the robot, a wall at grazing incidence never close); false: the paper's free curves
    exhaust_frontiers: bool = False
    # a leg is driven only as far as the robot's disc keeps clear of the walls the sensing operation
    # just made sees (hybridmap.legs): a misregistered view in the map cannot lead it into a wall;
    # false: the paper's robot, which trusts the global safe region
    leg_guard: bool = True
    # a leg the guard stops at once leaves a bump (a 0.1 m disc) on the wall in the way; true: only where
    # that wall lies inside the map's safe region (a wall the map does not hold), a disc just covering it,
    # so that a seen door jamb does not close its door for the planner (opt-in: docs/benchmarks.md's
    # nbv_pg_gbump, one run more at 95 % but 3 of 6 building runs ended early)
    guard_bump_unmapped_only: bool = False
    # m: the guard lets a path pass this much nearer to the walls the robot sees than the planner's disc
    # (never nearer than the bare radius). The map's region is a union of views, as far out as the
    # farthest of them put a wall, so a path the planner keeps at its radius from the map passes a few
    # mm nearer to one scan's polyline of the same wall (measured: 4650545388fd, 6-11 mm: the leg refused
    # at once in a door, the goal blacklisted and a bump left on each jamb, the run ended at 23 %).
    # 0: the full disc (the default before session 24; docs/benchmarks.md's _gtol0)
    guard_tolerance: float = 0.025
    # m: a robot that starts a leg nearer than the guard's disc to a wall it sees may drive on no nearer
    # to it only this far, then the whole disc must be clear again (0: along the whole leg; measured: one
    # ran 1.08 m along a wall at 0.19 m and touched it, 61bb855d31b0)
    guard_near_start_m: float = 0.0
    # the guard again on every tracking scan on the way (track_every_m): the rest of the leg is cut where
    # the disc would touch a wall that scan sees; a wall the leg's first scan saw at grazing incidence, or
    # not at all, held in the map a few cm off by drift, was driven into (session 27: over 72 runs each,
    # runs with a contact frontier 6 -> 0, nbv_pg 0 -> 0, paths to 95 % unchanged; false: the leg's first
    # scan only, the default before, docs/benchmarks.md's _notrack)
    guard_on_track: bool = True
    # when no candidate is reachable by the planner's disc (robot radius plus safety margin), it is asked
    # once more with a smaller one before the run ends (hybridmap.replanning.retry_radius: the bare radius
    # for a robot standing in a door the margin closes, half the margin otherwise); false: stop there
    retry_without_margin: bool = True
    # the recovery after a contact: "turn" round on the spot and drive back the way the robot came; or
    # "reverse", drive straight back without turning (ROS nav2's back-up): the turn next to the wall it
    # touched shifts the robot (alpha4) into it again (session 31: 5 of 6 contacts traced were such turns)
    back_off: str = "turn"
    time_budget_s: float = 900.0
    snapshots: bool = False  # snapshots/NNN.png after every sensing operation, and an animated GIF
    progress: bool = True  # progress bar on a terminal


@dataclass
class WorldConfig:
    path: str = "apartment"  # a bundled world's name or a file path (relative to the config file)
    start: str | list[float] = "auto"  # "auto" or [x, y, heading_deg]


@dataclass
class SensorConfig:
    r_max: float = 5.5  # m
    tau_deg: float = 85.0  # incidence limit (Definition 2.1)
    fov_deg: float = 360.0
    n_beams: int = 360
    range_sigma: float = 0.01  # m; the noise is truncated at 3 sigma
    quarters: bool = False  # four 180-degree scans while turning (Figure 10) instead of one 360 scan


@dataclass
class RobotConfig:
    radius: float = 0.2  # m, the disc robot of Section 6.2
    safety_margin: float = 0.05  # m added to the radius when planning (the map is only so accurate)

    @property
    def planning_radius(self) -> float:
        """Radius (m) of the disc the planner moves: the robot's radius plus its safety margin."""
        return self.radius + self.safety_margin


@dataclass
class OdometryConfig:
    """Thrun et al.'s odometry noise (drivers.odometry); defaults: 5 % of each turn, 0.01 rad per metre,
    2 % of the distance and 1 cm per radian, all one standard deviation."""

    alpha1: float = 0.0025  # rad^2 of rotation noise per rad^2 turned
    alpha2: float = 0.0001  # rad^2 per m^2 driven
    alpha3: float = 0.0004  # m^2 of translation noise per m^2 driven
    alpha4: float = 0.0001  # m^2 per rad^2 turned


@dataclass
class MappingConfig:
    eps: float = 0.02  # polyline tolerance (Section 5.1), m
    resolution: float = 0.01  # label / collinear-fusion tolerance (Section 5.4), m
    small_obstacle_size: float = 0.3  # m: isolated polylines smaller than this are small obstacles (5.5)
    small_obstacle_jump: float = 0.25  # m: range jump on both sides that isolates a small obstacle
    max_point_gap: float = 0.5  # m: neighbouring returns farther apart are not joined (a doorway between)
    # a wall's extension into the next beam gap is also bounded by the spiral from its last return
    # (hybridmap.safe_region._line_or_spiral): no pinch at a sensor on a grazed wall's line, but the region
    # then hugs walls that go on unseen, and more robots touched them (docs/benchmarks.md's _spiral)
    spiral_bounds_extension: bool = False


@dataclass
class PlannerConfig:
    strategy: str = "nbv"  # "nbv" | "nbv_no_overlap" | "nearest_frontier"
    sigma: float = 2.0  # candidates per metre of free edge (6.1)
    rho: float = 0.5  # candidates per square metre of visibility region (6.1)
    lam: float = 0.5  # 1/m, the lambda of g(q) = A(q) exp(-lambda L(q)); see docs/benchmarks.md
    # m^2: candidates seeing less unexplored area are dropped while any sees this much (not in the
    # paper: exp(-lambda L) lets a sliver nearby beat a room far off); 0: the paper's eq. 1 (1 m^2 gave no
    # shorter paths in docs/benchmarks.md)
    min_gain: float = 0.0
    min_overlap: float = 1.5  # m of visible solid edge required for alignment (4.2)
    # m of visible solid edge across the least constrained direction (smallest eigenvalue of sum l n n^T):
    # ALIGN pairs non-parallel segments (5.3); a view of parallel walls only lets it slide. 0: off
    min_cross_overlap: float = 0.0
    # deg of the view filled by known solid edge (the scan's beams that fall on mapped walls: ALIGN's
    # point-to-line pairs); 30 was the best of 20 / 25 / 30 / 45 on 36 runs (contacts, outside); 0: off
    min_overlap_angle_deg: float = 30.0
    # no candidate meets the overlap thresholds: try them halved, then quartered, before stopping
    relax_overlap: bool = True
    # no candidate meets even the relaxed overlap (or none that does sees useful_gain): take candidates
    # without overlap (a view on odometry and the pose graph into a hall larger than r_max) instead of
    # stopping there (the paper stops: false)
    blind_view: bool = True
    # m^2: the overlap is relaxed (then, with blind_view, dropped) also while the best candidate meeting
    # it sees less unexplored area than this (a sliver beside the map would keep the robot from the hall
    # beyond a door, nbv.PlannerConfig.useful_gain); 0: only when no candidate meets it
    useful_gain: float = 2.0
    # m: a straight wall at least this long that ends at a free edge is taken to go on, and the gain's
    # rays stop at its line in unexplored space (a room's unseen corner is not credited with the outside
    # of the building; nbv.PlannerConfig.wall_continuation). 0 (the default): the paper's gain; 0.5 made
    # no difference to the path to 95 % over 42 runs and doubled the decision time (docs/benchmarks.md)
    wall_continuation: float = 0.0
    # the gain's rays stop where the view's own safe region would end (the spirals of Theorem 3.1 from
    # the walls the map says it would see, nbv.spiral_gain), not at r_max; false: the paper's gain
    spiral_gain: bool = False
    # "exp": the score of eq. 1, A exp(-lam L); "rate": unexplored area per metre, A / (L + 1 m) (not in
    # the paper: a power of the distance, not an exponential)
    score_form: str = "exp"
    # the goal is the first stop of a short open tour through the best view of every free curve, not the
    # best g (Kulich et al. 2011, FUEL: what a choice leaves behind counts; nbv.tour). false: eq. 1
    tour: bool = False
    # the goal is the best view two steps ahead: its own eq. 1 score plus that of the best second view
    # after it, less what both would see, among this many best by g and every free edge's best view
    # (nbv.lookahead); 0: eq. 1 alone
    lookahead: int = 0
    # m: paths bend round convex corners up to this much farther than the planning radius where there is
    # room (nbv.paths.keep_clear, a costmap's inflation at corners); 0: the shortest paths, which graze
    # every corner they turn round at exactly robot radius plus safety margin
    corner_clearance: float = 0.0
    # the candidates also include the spots next to every frontier that nearest-frontier exploration
    # drives to (nbv.candidates.approach_points), scored by eq. 1 like the drawn ones: a view from a
    # door's mouth sees the room behind it at a wide angle, where those drawn farther back see a sliver
    # through it. false: the paper's candidates (Section 6.1)
    frontier_candidates: bool = False
    free_edge_threshold: float = 0.5  # m (4.4)
    # m: a free edge lying, along its whole length, behind a wall some view saw and within this of it is
    # no frontier (the far side of a misregistered view's sliver through that wall;
    # GlobalMap.walled_free_edges).
    # 0: every free edge is one (the paper)
    walled_frontier_reach: float = 0.15
    n_rays: int = 180
    max_candidates: int = 300


@dataclass
class SlamConfig:
    align: bool = True  # ALIGN (5.3) against the map; False: trust odometry
    pose_graph: bool = True  # GTSAM pose graph; False: the paper's local alignment only
    loop_closures: bool = True
    loop_search_radius: float = 3.0  # m
    loop_exclude_recent: int = 15  # keyframes: a loop closure ties places visited at different times
    loop_window: int = 2  # keyframes either side of the loop candidate whose models it aligns against
    align_window: int = 0  # pose graph: ALIGN matches the last N keyframes first (0: the whole map)
    # pose graph: each new scan is matched (point-to-line ICP, slam.scan_links) against its N nearest
    # earlier scans, one factor each; ALIGN's factor only where no link holds. 0: ALIGN's factors only
    scan_links: int = 3
    # pose graph: factor on the scan links' ICP Gauss-Newton covariance (MapperSettings)
    scan_link_covariance_scale: float = 4.0
    # pose graph, a keyframe no scan link holds: "pose" ALIGN's factor (a match against the whole model,
    # tied to the nearest earlier keyframe), "heading" ALIGN's heading change from the predecessor only,
    # "anchored" ALIGN's heading relative to the earlier keyframe whose walls hold the scan
    # (hybridmap.align_anchor), "none" its odometry factor only (hybridmap/mapper.py MapperSettings)
    align_factor: str = "heading"
    # variance factor on the data part of ALIGN's covariance in that factor (MapperSettings): its points
    # along one wall share the wall's model error
    align_factor_inflation: float = 1.0
    # pose graph: a keyframe no scan link holds from ALIGN's pose is linked again from the odometry's
    # prediction (MapperSettings.relink_from_odometry)
    relink_from_odometry: bool = False
    # pose graph, a keyframe no scan link holds: ALIGN's heading more than this many combined standard
    # deviations from the tracker's prediction gives way to the prediction's (MapperSettings; 0: off)
    align_gate_sigma: float = 0.0
    # pose graph: a relocalisation (where ALIGN failed) whose correction lies more than this many
    # combined standard deviations from the tracker's prior is refused (MapperSettings; 0: off)
    relocalise_gate_sigma: float = 0.0
    # pose graph: a relocalisation whose position lies more than this many combined standard deviations
    # from the tracker's prior keeps its heading only (MapperSettings; 0: off)
    relocalise_position_gate_sigma: float = 0.0
    # pose graph: scan links compare the directions of the normals, each facing its sensor, not their
    # lines (MapperSettings.signed_normals): a wall's face does not pair with its other face
    signed_normals: bool = False
    # pose graph: the walls of keyframes placed by the odometry alone (and of those tied only to such)
    # are no reference for ALIGN where the other walls hold the view; a keyframe tied only to such
    # ones that ALIGN so holds gets its factor from those walls (MapperSettings.reanchor)
    reanchor: bool = False
    # log replay: "segments" (the paper's ALIGN of line segments against the map, in the mapper) or
    # "points" (every scan matched against a submap of recent keyframes, slam.scan_graph; for real data)
    matcher: str = "segments"


@dataclass
class OccupancyConfig:
    resolution: float = 0.05  # m per cell


@dataclass
class OutputConfig:
    datum: list[float] | None = None  # [latitude, longitude, heading_deg] for WGS84 GeoJSON


@dataclass
class LogConfig:
    path: str = ""  # a CARMEN log or a ROS bag (mode = "log"), relative to the config file
    keyframe_distance: float = 0.5  # m travelled (odometry) between keyframes
    keyframe_turn_deg: float = 20.0  # or this much turning
    # a CARMEN reading that is zero, negative or NaN: "error" (the run stops, naming the line) or
    # "no_return" (read as no return, counted in the report)
    invalid_readings: str = "error"
    # s: how far a log's messages may run out of time order (they are sorted through a window this wide);
    # inf: sort the whole log
    reorder_window_s: float = 2.0


@dataclass
class TcpConfig:
    """A live scan link (``[run] mode = "tcp"``): the sensor server of ``drivers.tcp_link``."""

    host: str = "127.0.0.1"
    port: int = 0  # the server's port (required for mode "tcp")
    idle_timeout_s: float = 10.0  # the run ends after this long without a scan (or at the stream's END)
    queue: int = 1000  # scans buffered while the mapper is busy; beyond, the oldest are dropped


@dataclass
class RouteConfig:
    """A scripted drive through the simulated world (``[run] mode = "route"``), e.g. the Figure 18 loop."""

    waypoints: list[list[float]] = field(default_factory=list)  # [[x, y], ...] in the world frame
    sense_every: float = 1.0  # m between sensing operations along the route


@dataclass
class Config:
    run: RunConfig = field(default_factory=RunConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    odometry: OdometryConfig = field(default_factory=OdometryConfig)
    mapping: MappingConfig = field(default_factory=MappingConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    slam: SlamConfig = field(default_factory=SlamConfig)
    occupancy: OccupancyConfig = field(default_factory=OccupancyConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    log: LogConfig = field(default_factory=LogConfig)
    route: RouteConfig = field(default_factory=RouteConfig)
    tcp: TcpConfig = field(default_factory=TcpConfig)
    base_dir: Path = field(default_factory=Path.cwd)  # where relative paths are resolved
    source: str = "<defaults>"
    # (section, key) -> where its value came from: the config file or a "--set ..." override
    origins: dict[tuple[str, str], str] = field(default_factory=dict, repr=False, compare=False)

    def where(self, section: str, key: str) -> str:
        """``"<origin>: [section] key"``, the origin being the ``--set`` that gave the value, or the
        config file: the prefix of an error about that key."""
        return f"{self.origins.get((section, key), self.source)}: [{section}] {key}"

    def resolve(self, p: str) -> Path:
        """A path from the config, relative to the config file's folder."""
        q = Path(p).expanduser()
        return q if q.is_absolute() else self.base_dir / q

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        for name in _INTERNAL:
            d.pop(name)
        return d


#: the Config fields that are no [section] of a config file
_INTERNAL = ("base_dir", "source", "origins")


_CHOICES = {
    ("run", "mode"): ("explore", "route", "log", "tcp"),
    ("run", "back_off"): ("turn", "reverse"),
    ("planner", "strategy"): ("nbv", "nbv_no_overlap", "nearest_frontier"),
    ("planner", "score_form"): ("exp", "rate"),
    ("slam", "matcher"): ("segments", "points"),
    ("slam", "align_factor"): ("pose", "heading", "anchored", "none"),
    ("log", "invalid_readings"): ("error", "no_return"),
}
_POSITIVE = {
    ("slam", "align_factor_inflation"),
    ("slam", "scan_link_covariance_scale"),
    ("sensor", "r_max"),
    ("sensor", "n_beams"),
    ("robot", "radius"),
    ("mapping", "eps"),
    ("mapping", "resolution"),
    ("mapping", "max_point_gap"),
    ("occupancy", "resolution"),
    ("run", "max_views"),
    ("log", "keyframe_distance"),
    ("log", "reorder_window_s"),
    ("run", "time_budget_s"),
    ("run", "max_leg_m"),
    ("tcp", "idle_timeout_s"),
    ("tcp", "queue"),
    ("planner", "n_rays"),
    ("planner", "max_candidates"),
    ("planner", "free_edge_threshold"),
    ("planner", "sigma"),
    ("planner", "rho"),
    ("route", "sense_every"),
}
_NON_NEGATIVE = {
    ("slam", "align_gate_sigma"),
    ("slam", "relocalise_gate_sigma"),
    ("slam", "relocalise_position_gate_sigma"),
    ("planner", "lam"),
    ("planner", "min_gain"),
    ("planner", "min_overlap"),
    ("planner", "min_cross_overlap"),
    ("planner", "min_overlap_angle_deg"),
    ("planner", "walled_frontier_reach"),
    ("planner", "useful_gain"),
    ("planner", "wall_continuation"),
    ("planner", "lookahead"),
    ("planner", "corner_clearance"),
    ("robot", "safety_margin"),
    ("run", "track_every_m"),
    ("run", "guard_tolerance"),
    ("run", "guard_near_start_m"),
    ("slam", "loop_window"),
    ("slam", "loop_search_radius"),
    ("slam", "loop_exclude_recent"),
    ("slam", "align_window"),
    ("slam", "scan_links"),
    ("odometry", "alpha1"),
    ("odometry", "alpha2"),
    ("odometry", "alpha3"),
    ("odometry", "alpha4"),
    ("mapping", "small_obstacle_size"),
    ("mapping", "small_obstacle_jump"),
    ("run", "sense_after_turn_deg"),
    ("log", "keyframe_turn_deg"),
}
# closed ranges beyond which a value is no robot's (and runs away in time or memory, or makes a map that
# is no map: an eps of metres put a "safe" region metres past the walls)
_RANGES = {
    ("run", "seed"): (0, 2**63 - 1),
    ("run", "max_views"): (1, 1_000_000),
    ("run", "max_leg_m"): (0.1, 1000.0),
    ("run", "track_every_m"): (0.0, 1000.0),
    ("sensor", "r_max"): (0.05, 1000.0),
    ("sensor", "n_beams"): (1, 100_000),
    ("sensor", "range_sigma"): (0.0, 1.0),
    ("robot", "radius"): (0.01, 5.0),
    ("robot", "safety_margin"): (0.0, 5.0),
    ("mapping", "eps"): (1e-4, 0.5),
    ("mapping", "resolution"): (1e-4, 0.5),
    ("occupancy", "resolution"): (0.005, 10.0),
    ("planner", "sigma"): (0.01, 100.0),
    ("planner", "rho"): (0.001, 100.0),
    ("planner", "n_rays"): (8, 7200),
    ("planner", "max_candidates"): (1, 100_000),
    ("planner", "min_overlap_angle_deg"): (0.0, 360.0),
    ("route", "sense_every"): (0.05, 1000.0),
    ("tcp", "port"): (0, 65535),
    ("tcp", "queue"): (1, 10_000_000),
}
# floats that may be inf (every other float, and every NaN, is refused): no gap limit, no time limit
_INFINITE_OK = {("mapping", "max_point_gap"), ("run", "time_budget_s"), ("log", "reorder_window_s")}


def _type_name(t) -> str:
    return getattr(t, "__name__", str(t))


def _check_value(where: str, value, annotation, allow_inf: bool = False):
    """Return value converted to the annotated type, or raise ConfigError. NaN is never a number here,
    nor is inf unless allow_inf."""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        errors = []
        for arm in typing.get_args(annotation):
            if arm is type(None):
                if value is None:
                    return None
                continue
            try:
                return _check_value(where, value, arm, allow_inf)
            except ConfigError as e:
                errors.append(str(e).removeprefix(where).removeprefix(": "))
        raise ConfigError(f"{where}: " + " or ".join(errors))
    if origin is list:
        (item,) = typing.get_args(annotation)
        if not isinstance(value, list):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        return [_check_value(f"{where}[{i}]", v, item, allow_inf) for i, v in enumerate(value)]
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        if math.isnan(value) or (math.isinf(value) and not allow_inf):
            raise ConfigError(f"{where}: expected a {'' if allow_inf else 'finite '}number, got {value!r}")
        return float(value)
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    raise ConfigError(f"{where}: unsupported type {_type_name(annotation)}")


def _apply(cfg: Config, section: str, key: str, value, source: str) -> None:
    sections = {f.name: f for f in dataclasses.fields(Config) if f.name not in _INTERNAL}
    if section not in sections:
        raise ConfigError(f"{source}: unknown section [{section}] (known: {', '.join(sections)})")
    obj = getattr(cfg, section)
    hints = typing.get_type_hints(type(obj))
    if key not in hints:
        raise ConfigError(f"{source}: [{section}] unknown key '{key}' (known: {', '.join(hints)})")
    where = f"{source}: [{section}] {key}"
    v = _check_value(where, value, hints[key], (section, key) in _INFINITE_OK)
    if (section, key) in _CHOICES and v not in _CHOICES[(section, key)]:
        raise ConfigError(f"{where}: must be one of {', '.join(_CHOICES[(section, key)])}, got {v!r}")
    if (section, key) in _POSITIVE and v <= 0:
        raise ConfigError(f"{where}: must be > 0, got {v!r}")
    if (section, key) in _NON_NEGATIVE and v < 0:
        raise ConfigError(f"{where}: must be >= 0, got {v!r}")
    if (section, key) in _RANGES:
        lo, hi = _RANGES[(section, key)]
        if not lo <= v <= hi:
            raise ConfigError(f"{where}: must be in [{lo:g}, {hi:g}], got {v!r}")
    setattr(obj, key, v)
    cfg.origins[(section, key)] = source


def corner_assumption_warnings(cfg: Config) -> list[str]:
    """Where the sensor breaks the assumption of Section 3.2 under which the safe region (Theorem 3.1)
    holds: every wall corner is detected. A 90-degree corner seen along its bisector shows its faces at 45
    deg incidence, so with ``tau_deg <= 45`` neither face returns, and a discrete scanner detects the
    corner only if a beam falls within the ``tau - 45`` deg either side in which one face does (measured:
    with tau 30-40 deg the region of a noise-free scan in a room crossed its 10-20 cm walls in 15-25 % of
    60 poses, at its corners; none did with tau 50 deg and 360 beams). One line per problem, naming the
    key; an empty list when the assumption holds."""
    s = cfg.sensor
    if s.tau_deg <= 45:
        return [
            f"{cfg.where('sensor', 'tau_deg')}: {s.tau_deg:g} <= 45: a 90-degree wall corner shows neither "
            "face within tau, and the safe region (Section 3.2, Theorem 3.1) assumes every corner is "
            "detected: it may hold walls"
        ]
    if cfg.run.mode not in ("explore", "route"):  # a recorded or live scanner: its beams are what they are
        return []
    full = s.fov_deg >= 360.0
    spacing = s.fov_deg / (s.n_beams if full else max(s.n_beams - 1, 1))
    need = (s.tau_deg - 45.0) / 2.0
    if spacing <= need:
        return []
    beams = math.ceil(s.fov_deg / need) + (0 if full else 1)
    return [
        f"{cfg.where('sensor', 'n_beams')}: {s.n_beams} beams {spacing:.3g} deg apart can miss a 90-degree "
        f"wall corner at tau {s.tau_deg:g} deg (Section 3.2 needs at most (tau - 45) / 2 = {need:.3g} deg: "
        f"n_beams >= {beams}); the safe region may hold walls"
    ]


def sensor_warnings(cfg: Config) -> list[str]:
    """The lines ``hybridmap run`` warns with (and ``report.json``'s ``sensor_warnings``):
    :func:`corner_assumption_warnings`, and, for an exploration, a field of view under 360 deg sensed in
    one scan: the planner credits every view with what a sensing operation all round would see
    (``nbv.SensorModel``: the paper's robot scans in quarters, ``[sensor] quarters``)."""
    out = corner_assumption_warnings(cfg)
    if cfg.run.mode != "route" and cfg.route.waypoints:  # configs/fig18_loop.toml --set run.mode=explore
        out.append(f"{cfg.where('run', 'mode')}: '{cfg.run.mode}': the [route] waypoints are not driven")
    s = cfg.sensor
    if cfg.run.mode == "explore" and s.fov_deg < 360 and not s.quarters:
        out.append(
            f"{cfg.where('sensor', 'fov_deg')}: {s.fov_deg:g} deg in one scan, but the planner rates each "
            "view by what it would see all round: set [sensor] quarters = true (four scans, turning) or "
            "expect views that add less than planned"
        )
    return out


def _validate(cfg: Config) -> None:
    """Checks across keys (and of values whose type alone says too little); each error names the key and
    where its value came from (``Config.where``)."""
    w = cfg.where
    if not 0 < cfg.sensor.tau_deg < 90:
        raise ConfigError(f"{w('sensor', 'tau_deg')}: must be in (0, 90), got {cfg.sensor.tau_deg}")
    if not 0 < cfg.sensor.fov_deg <= 360:
        raise ConfigError(f"{w('sensor', 'fov_deg')}: must be in (0, 360], got {cfg.sensor.fov_deg}")
    if cfg.sensor.range_sigma < 0:
        raise ConfigError(f"{w('sensor', 'range_sigma')}: must be >= 0")
    noise = TRUNCATION * cfg.sensor.range_sigma  # where the simulated noise is truncated
    if noise >= 0.5 * cfg.sensor.r_max:
        raise ConfigError(
            f"{w('sensor', 'range_sigma')}: {cfg.sensor.range_sigma:g} m: its noise bound (3 sigma) must be "
            f"under half of [sensor] r_max ({cfg.sensor.r_max:g} m)"
        )
    if cfg.mapping.eps > 0.25 * cfg.sensor.r_max:
        raise ConfigError(
            f"{w('mapping', 'eps')}: {cfg.mapping.eps:g} m is more than a quarter of [sensor] r_max "
            f"({cfg.sensor.r_max:g} m): polylines that loose are no walls"
        )
    if 0 < cfg.run.track_every_m < 0.05:
        raise ConfigError(
            f"{w('run', 'track_every_m')}: 0 (off) or at least 0.05 m, got {cfg.run.track_every_m}"
        )
    if cfg.planner.tour and cfg.planner.lookahead:
        raise ConfigError(
            f"{w('planner', 'lookahead')}: {cfg.planner.lookahead} together with tour = true (two ways of "
            "choosing the goal: set one of them)"
        )
    s = cfg.world.start
    if isinstance(s, str) and s != "auto":
        raise ConfigError(f"{w('world', 'start')}: 'auto' or [x, y, heading_deg], got {s!r}")
    if isinstance(s, list) and len(s) != 3:
        raise ConfigError(f"{w('world', 'start')}: expected [x, y, heading_deg], got {len(s)} numbers")
    if isinstance(s, list) and (max(abs(s[0]), abs(s[1])) > MAX_COORD or abs(s[2]) > 360):
        raise ConfigError(f"{w('world', 'start')}: |x|, |y| <= 1e6 m and |heading_deg| <= 360, got {s}")
    d = cfg.output.datum
    if d is not None and (
        len(d) != 3 or not -90 <= d[0] <= 90 or not -180 <= d[1] <= 180 or not -360 <= d[2] <= 360
    ):
        raise ConfigError(
            f"{w('output', 'datum')}: expected [latitude, longitude, heading_deg] (|heading_deg| <= 360), "
            f"got {d}"
        )
    if cfg.run.mode == "route" and len(cfg.route.waypoints) < 2:
        raise ConfigError(f"{w('route', 'waypoints')}: at least two [x, y] points needed for mode 'route'")
    if any(len(p) != 2 for p in cfg.route.waypoints):
        raise ConfigError(f"{w('route', 'waypoints')}: every waypoint is [x, y]")
    if any(abs(c) > MAX_COORD for p in cfg.route.waypoints for c in p):
        raise ConfigError(f"{w('route', 'waypoints')}: coordinates beyond 1e6 m")
    if cfg.run.mode in ("explore", "route") and cfg.log.path:
        raise ConfigError(f"{w('log', 'path')}: given, but [run] mode = '{cfg.run.mode}' (use mode = 'log')")
    if cfg.run.mode == "tcp" and not 0 < cfg.tcp.port < 65536:
        port = cfg.tcp.port
        raise ConfigError(f"{w('tcp', 'port')}: required for [run] mode = 'tcp' (1..65535), got {port}")
    if cfg.run.mode == "log" and not cfg.log.path:
        raise ConfigError(f"{w('log', 'path')}: required when [run] mode = 'log'")


def parse_override(text: str) -> tuple[str, str, object]:
    """``section.key=value`` (value in TOML syntax; a bare word is taken as a string)."""
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise ConfigError(f"--set {text!r}: expected section.key=value")
    lhs, rhs = text.split("=", 1)
    section, key = lhs.strip().split(".", 1)
    try:
        value = tomllib.loads(f"v = {rhs.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = rhs.strip()
    return section, key, value


def load_config(path: str | Path | None = None, overrides: typing.Sequence[str] = ()) -> Config:
    """Load a TOML config (defaults for everything not given), then apply ``--set`` overrides."""
    cfg = Config()
    if path is not None:
        p = Path(path)
        cfg.source = str(p)
        cfg.base_dir = p.resolve().parent
        try:
            data = tomllib.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ConfigError(f"{p}: config file not found") from None
        except tomllib.TOMLDecodeError as e:
            raise ConfigError(f"{p}: not valid TOML: {e}") from None
        except UnicodeDecodeError:
            raise ConfigError(f"{p}: not a UTF-8 text file") from None
        except IsADirectoryError:
            raise ConfigError(f"{p}: a folder, not a config file") from None
        except OSError as e:
            raise ConfigError(f"{p}: cannot read the config: {e.strerror or e}") from None
        for section, table in data.items():
            if not isinstance(table, dict):
                raise ConfigError(f"{p}: '{section}' must be a [section] table")
            for key, value in table.items():
                _apply(cfg, section, key, value, str(p))
    for text in overrides:
        section, key, value = parse_override(text)
        _apply(cfg, section, key, value, f"--set {text}")
    _validate(cfg)
    return cfg
