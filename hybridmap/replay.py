"""Mapping from a recorded log (no exploration: the log's path is given).

Two ways to localise the keyframes (``[slam] matcher``):

* ``"segments"`` (the paper): keyframes are taken by travelled distance and turn (odometry); each goes
  through the same mapper as exploration (polylines, local safe region, ALIGN of its line segments against
  the map near the estimate, a pose-graph node, loop closures, the map rebuilt). The scans between
  keyframes are placed by odometry from their keyframe.
* ``"points"`` (real data): every scan is matched against a submap of the recent keyframes' points and the
  keyframes (by matched motion) form a pose graph with verified loop closures (:mod:`slam.scan_graph`);
  each keyframe's polylines and local safe region are built as above and the map is merged at the
  optimised poses. The scans between keyframes are placed by their matched pose relative to their keyframe
  (better than odometry, which on the Intel log turns by degrees per metre).

Every scan of the log gets a pose in ``trajectory.tum``, with the log's timestamp exactly as written (6
decimals). A log in which no scan has a return within the sensor's range is an error (a
:class:`~drivers.log_source.LogError` naming the log): it would give an empty map. So is a live link
whose server reported that its scan source failed, or that ended on frames it could not read.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from drivers.log_source import LogError, detect_format, open_log
from drivers.se2 import between, compose
from nbv.sensor import SensorModel

from .config import Config, ConfigError, sensor_warnings
from .explore import ExplorationResult, ExplorationStep, build_mapper_for
from .mapper import Mapper

__all__ = ["ReplayResult", "replay_log"]


@dataclass
class ReplayResult(ExplorationResult):
    """An exploration-like result; ``stamp_text`` holds every scan's timestamp as written in the log."""

    stamp_text: list[str] | None = None


def replay_log(cfg: Config, on_step: Callable | None = None) -> ReplayResult:
    """Build the map from ``[log] path`` (CARMEN .clf/.log or a ROS bag)."""
    t_start = time.perf_counter()
    path = cfg.resolve(cfg.log.path)
    if not path.exists():
        raise ConfigError(f"{cfg.source}: [log] path: no such file '{path}'")
    options = {"invalid": cfg.log.invalid_readings} if detect_format(path) == "carmen" else {}
    options["reorder_window"] = cfg.log.reorder_window_s  # inf: the whole log sorted
    return replay_records(cfg, open_log(path, **options), path, on_step, t_start)


def replay_tcp(cfg: Config, on_step: Callable | None = None) -> ReplayResult:
    """Build the map from a live scan link (``[tcp]``, the sensor server of Section 7.1): the client
    receives in the background and never blocks the mapper; the run ends at the stream's END or after
    ``idle_timeout_s`` without a scan."""
    from drivers.tcp_link import ScanClient

    t_start = time.perf_counter()
    c = cfg.tcp
    client = ScanClient(c.host, c.port, maxlen=c.queue)
    try:
        result = replay_records(
            cfg, client.records(idle_timeout=c.idle_timeout_s), f"tcp://{c.host}:{c.port}", on_step, t_start
        )
        broken = client.broken
        if broken is not None and not client.finished and result.report["termination"] == "end of log":
            # the link went quiet after a frame it could not read: the stream is cut, not complete
            raise type(broken)(
                f"{broken}; no scan followed in {c.idle_timeout_s:g} s ({client.received} received)"
            )
        result.report["mode"] = "tcp"
        result.report["tcp"] = {
            "received": client.received,
            "dropped": client.dropped,
            "gaps": client.gaps,
            "stale": client.stale,  # SCANs stamped no later than the last one delivered: not mapped
        }
        return result
    except ConfigError as err:
        if client.received or client.error is None:
            raise
        raise ConfigError(
            f"{err} in {c.idle_timeout_s:g} s (last connection error: {client.error})"
        ) from None
    finally:
        client.close()


def replay_records(cfg: Config, reader, path, on_step: Callable | None, t_start: float) -> ReplayResult:
    """Map from any stream of :class:`~drivers.log_source.LogRecord` (a log reader, a TCP client)."""
    if cfg.slam.matcher == "points":
        return _replay_points(cfg, reader, path, t_start, on_step)
    mapper = None
    kf_of_scan: list[int] = []
    odom_of_scan: list[np.ndarray] = []
    stamps: list[float] = []
    stamp_text: list[str] = []
    last_kf_odom = None
    steps: list[ExplorationStep] = []
    kf_step = (cfg.log.keyframe_distance, float(np.deg2rad(cfg.log.keyframe_turn_deg)))
    returns = _Returns()
    for rec in reader:
        if mapper is None:
            mapper = _mapper_for(cfg, rec)
        returns.count(rec, mapper)
        is_kf = last_kf_odom is None or _far(last_kf_odom, rec.odom_pose, kf_step)
        if is_kf and mapper.n < cfg.run.max_views:
            mapper.add(rec.scan, rec.odom_pose)
            last_kf_odom = rec.odom_pose
            step = ExplorationStep(mapper.n - 1, mapper.poses[-1], np.full(3, np.nan))
            steps.append(step)
            if on_step is not None:
                on_step(step, mapper)
        kf_of_scan.append(mapper.n - 1)
        odom_of_scan.append(rec.odom_pose)
        stamps.append(rec.timestamp)
        stamp_text.append(rec.stamp_text)
        if time.perf_counter() - t_start > cfg.run.time_budget_s:
            break
    if mapper is None:
        raise ConfigError(f"{cfg.source}: {_where(path)}: '{path}' holds no scan")
    returns.refuse_none(path, mapper)
    poses = mapper.poses
    traj = np.array(
        [
            compose(poses[k], between(mapper.keyframes[k].odom_pose, o))
            for k, o in zip(kf_of_scan, odom_of_scan, strict=True)
        ]
    )
    counts = mapper.graph.factor_counts() if mapper.graph is not None else {}
    failed = int(sum(not k.align_ok for k in mapper.keyframes))
    termination = "end of log" if len(stamps) and mapper.n < cfg.run.max_views else "limit on keyframes"
    loops = len(mapper.loop_closures)
    done = _Replayed(mapper, stamps, stamp_text, traj, steps, termination, loops, counts, failed)
    return _result(cfg, reader, path, t_start, done)


@dataclass
class _Replayed:
    """What a replay collected, for the report."""

    mapper: Mapper
    stamps: list
    stamp_text: list
    traj: np.ndarray
    steps: list
    termination: str
    n_loops: int
    counts: dict
    failed: int
    extra_timings: dict = field(default_factory=dict)


def _result(cfg, reader, path, t_start: float, r: _Replayed) -> ReplayResult:
    mapper = r.mapper
    model = mapper.global_map()
    layers = mapper.layers()
    poses = mapper.poses
    report = {
        "status": "ok",
        "mode": "log",
        "matcher": cfg.slam.matcher,
        "log": str(path),
        "sensor_warnings": sensor_warnings(cfg),
        "scans": len(r.stamps),
        "sensing_operations": mapper.n,
        "keyframes": mapper.n,
        "termination": r.termination,
        "path_length_m": float(np.hypot(*np.diff(poses[:, :2], axis=0).T).sum()),
        "loop_closures": r.n_loops,
        "factor_counts": r.counts,
        "alignments_failed": r.failed,
        "safe_area_m2": float(model.region.area),
        "skipped_lines": int(getattr(reader, "skipped", 0) or 0),
        # CARMEN readings zero, negative or NaN read as no return ([log] invalid_readings = "no_return")
        "invalid_readings": int(getattr(reader, "invalid_readings", 0) or 0),
        "timings_s": {**dict(mapper.timings.seconds), **r.extra_timings},
    }
    report["timings_s"]["total"] = time.perf_counter() - t_start
    return ReplayResult(
        model,
        layers,
        None,
        np.asarray(r.stamps),
        r.traj,
        np.zeros((0, 3)),
        report,
        r.steps,
        mapper,
        r.stamp_text,
    )


def _replay_points(cfg: Config, reader, path, t_start: float, on_step) -> ReplayResult:
    """``[slam] matcher = "points"``: track every scan, keyframes into a pose graph, the map at the end."""
    from slam.scan_graph import ScanGraph, ScanGraphParams
    from slam.scan_matcher import scan_points

    params = ScanGraphParams(loop_closures=cfg.slam.loop_closures)
    # the graph takes a keyframe every 0.2 m / 5 deg of matched motion; the map only every [log]
    # keyframe_distance / keyframe_turn_deg of them (a local model costs more than a graph node)
    map_step = (cfg.log.keyframe_distance, float(np.deg2rad(cfg.log.keyframe_turn_deg)))
    map_nodes: list[int] = []
    last_map = None
    graph = None
    mapper = None
    estimates = []
    stamps: list[float] = []
    stamp_text: list[str] = []
    steps: list[ExplorationStep] = []
    termination = "end of log"
    tracking = 0.0
    returns = _Returns()
    for rec in reader:
        if mapper is None:
            mapper = _mapper_for(cfg, rec)
            graph = ScanGraph(params)
        returns.count(rec, mapper)
        t0 = time.perf_counter()
        est = graph.add_scan(scan_points(rec.scan, max_range=mapper.sensor.r_max), rec.odom_pose)
        tracking += time.perf_counter() - t0
        estimates.append(est)
        stamps.append(rec.timestamp)
        stamp_text.append(rec.stamp_text)
        if est.is_keyframe and (last_map is None or _far(last_map, graph.tracked_pose, map_step)):
            map_nodes.append(est.keyframe)
            last_map = graph.tracked_pose
            mapper.add_localised(rec.scan, rec.odom_pose, last_map, est.ok, est.reason)
            step = ExplorationStep(mapper.n - 1, mapper.poses[-1], np.full(3, np.nan))
            steps.append(step)
            if on_step is not None:
                if mapper.n % 50 == 0:  # the graph's revisions reach the progress view now and then
                    mapper.set_poses(graph.keyframe_poses[map_nodes])
                on_step(step, mapper)
            if mapper.n >= cfg.run.max_views:
                termination = "limit on keyframes"
                break
        if time.perf_counter() - t_start > cfg.run.time_budget_s:
            termination = "time budget"
            break
    if mapper is None:
        raise ConfigError(f"{cfg.source}: {_where(path)}: '{path}' holds no scan")
    returns.refuse_none(path, mapper)
    mapper.set_poses(graph.keyframe_poses[map_nodes])
    traj = np.array([graph.scan_pose(e) for e in estimates])
    counts = graph.graph.factor_counts()
    loops, failed = len(graph.loop_closures), graph.failed_matches
    done = _Replayed(mapper, stamps, stamp_text, traj, steps, termination, loops, counts, failed)
    done.extra_timings["tracking_and_graph"] = tracking
    return _result(cfg, reader, path, t_start, done)


class _Returns:
    """Whether any scan had a return the mapper uses (within its ``r_max``): a log without one maps
    nothing, and an empty map must not pass for a result."""

    def __init__(self) -> None:
        self.scans = 0
        self.seen = False
        self.laser_max = 0.0

    def count(self, rec, mapper: Mapper) -> None:
        self.scans += 1
        if not self.seen:
            self.laser_max = max(self.laser_max, float(rec.scan.range_max))
            self.seen = bool(np.any(rec.scan.valid & (rec.scan.ranges <= mapper.sensor.r_max)))

    def refuse_none(self, path, mapper: Mapper) -> None:
        """LogError naming the log when none of the scans read has a return."""
        if not self.seen:
            raise LogError(
                f"none of the {self.scans} scans read has a return within {mapper.sensor.r_max:g} m: every "
                f"reading is at or beyond the laser's maximum range ({self.laser_max:g} m) or [sensor] "
                "r_max, or invalid; the map would be empty",
                path,
            )


def _far(a: np.ndarray, b: np.ndarray, step: tuple[float, float]) -> bool:
    """Whether pose b is at least ``step`` (distance, turn) from pose a."""
    d = between(a, b)
    return bool(np.hypot(d[0], d[1]) >= step[0] or abs(d[2]) >= step[1])


def _where(source) -> str:
    """The config key that named a record source, for error messages."""
    return "[tcp]" if str(source).startswith("tcp://") else "[log] path"


def _mapper_for(cfg: Config, first) -> Mapper:
    """The mapper for the log's laser (its range and field of view from the first record)."""
    sensor = SensorModel(
        r_max=min(cfg.sensor.r_max, first.scan.range_max),
        tau=np.deg2rad(cfg.sensor.tau_deg),
        # n * increment of a full circle exceeds 2 pi when the increment was rounded up (float32 in ROS)
        fov=min(first.scan.fov, 2 * np.pi),
    )
    return build_mapper_for(cfg, sensor, noise_bound=3 * cfg.sensor.range_sigma)
