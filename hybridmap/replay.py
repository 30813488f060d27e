"""Mapping from a recorded log (no exploration: the log's path is given).

Keyframes are taken by travelled distance and turn (odometry); each goes through the same mapper as
exploration (polylines, local safe region, ALIGN against the map near the estimate, a pose-graph node,
loop closures, the map rebuilt). Every scan of the log gets a pose in ``trajectory.tum``: keyframes from
the graph, the scans between them placed by odometry from their keyframe, with the log's timestamp
exactly as written (6 decimals).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drivers.log_source import open_log
from drivers.se2 import between, compose
from nbv.sensor import SensorModel

from .config import Config, ConfigError
from .explore import ExplorationResult, ExplorationStep, build_mapper_for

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
    reader = open_log(path)
    mapper = None
    kf_of_scan: list[int] = []
    odom_of_scan: list[np.ndarray] = []
    stamps: list[float] = []
    stamp_text: list[str] = []
    last_kf_odom = None
    steps: list[ExplorationStep] = []
    lim = cfg.log
    for rec in reader:
        if mapper is None:
            sensor = SensorModel(
                r_max=min(cfg.sensor.r_max, rec.scan.range_max),
                tau=np.deg2rad(cfg.sensor.tau_deg),
                fov=rec.scan.fov,
            )
            mapper = build_mapper_for(cfg, sensor, noise_bound=3 * cfg.sensor.range_sigma)
        is_kf = last_kf_odom is None
        if not is_kf:
            d = between(last_kf_odom, rec.odom_pose)
            is_kf = np.hypot(d[0], d[1]) >= lim.keyframe_distance or abs(d[2]) >= np.deg2rad(
                lim.keyframe_turn_deg
            )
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
        raise ConfigError(f"{cfg.source}: [log] path: '{path}' holds no scan")
    poses = mapper.poses
    traj = np.array(
        [
            compose(poses[k], between(mapper.keyframes[k].odom_pose, o))
            for k, o in zip(kf_of_scan, odom_of_scan, strict=True)
        ]
    )
    model = mapper.global_map()
    layers = mapper.layers()
    counts = mapper.graph.factor_counts() if mapper.graph is not None else {}
    report = {
        "status": "ok",
        "mode": "log",
        "log": str(path),
        "scans": len(stamps),
        "sensing_operations": mapper.n,
        "keyframes": mapper.n,
        "termination": "end of log" if len(stamps) and mapper.n < cfg.run.max_views else "limit on keyframes",
        "path_length_m": float(np.hypot(*np.diff(poses[:, :2], axis=0).T).sum()),
        "loop_closures": len(mapper.loop_closures),
        "factor_counts": counts,
        "alignments_failed": int(sum(not k.align_ok for k in mapper.keyframes)),
        "safe_area_m2": float(model.region.area),
        "skipped_lines": int(getattr(reader, "skipped", 0) or 0),
        "timings_s": dict(mapper.timings.seconds),
    }
    report["timings_s"]["total"] = time.perf_counter() - t_start
    return ReplayResult(
        model, layers, None, np.asarray(stamps), traj, np.zeros((0, 3)), report, steps, mapper, stamp_text
    )
