"""What a simulated exploration run reports against ground truth (``report.json``; Section 7's figures:
coverage, the safe region's error, the trajectory error)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from numpy.typing import ArrayLike

from drivers.se2 import transform_points
from drivers.world import World

from .config import sensor_warnings
from .metrics import loop_mismatch, rigid_alignment, trajectory_error

if TYPE_CHECKING:
    from .config import Config
    from .global_map import GlobalMap
    from .mapper import Mapper


def reachable_free_space(world: World, start_xy: ArrayLike, radius: float = 0.0) -> shapely.Geometry:
    """The true free space a disc of ``radius`` (m) can sweep from the start: the component of the
    configuration space (free space eroded by ``radius``) that holds the start, dilated back by
    ``radius`` (0: the component of the free space that holds the start). A gap narrower than the disc
    thus cuts off what lies behind it, as it does for the planner (robot radius plus safety margin);
    a start closer to a wall than ``radius`` takes the nearest component."""
    pt = shapely.Point(start_xy)
    if radius <= 0.0:
        for comp in world.components:
            if comp.covers(pt):
                return comp
        return world.free
    parts = shapely.get_parts(shapely.buffer(world.free, -radius, quad_segs=16))
    if parts.size == 0:
        return shapely.Polygon()
    comp = parts[int(np.argmin(shapely.distance(parts, pt)))]
    return shapely.intersection(shapely.buffer(comp, radius, quad_segs=16), world.free)


def outside_after(region: shapely.Geometry, world: World, pose: ArrayLike) -> float:
    """Area (m^2) of the safe ``region`` lying outside the true free space once moved by the rigid motion
    ``pose = (x, y, theta)`` (the trajectory's rigid fit onto the truth, :func:`metrics.rigid_alignment`)."""
    if region.is_empty:
        return 0.0
    moved = shapely.transform(region, lambda xy: transform_points(pose, xy))
    return float(moved.difference(world.free).area)


def run_report(
    cfg: Config,
    world: World,
    start: np.ndarray,
    model: GlobalMap,
    mapper: Mapper,
    est: np.ndarray,
    truth: np.ndarray,
    travelled: float,
    reason: str,
    collisions: int,
    sensing_operations: int | None = None,
) -> dict[str, Any]:
    """The figures of a finished simulated run (``report.json``): coverage of the true free space a disc
    of the planner's radius can sweep from the start, the safe area outside the true free space, the
    trajectory error and loop mismatch (Figure 18), the termination and the per-stage times.
    ``sensing_operations``: how many were made (default: one a scan; four scans each with ``[sensor]
    quarters``, Figure 10); ``scans`` counts the scans."""
    reach = reachable_free_space(world, start[:2], cfg.robot.planning_radius)
    component = reachable_free_space(world, start[:2])
    region = model.region
    covered = region.intersection(reach).area if not region.is_empty else 0.0
    covered_component = region.intersection(component).area if not region.is_empty else 0.0
    outside = region.difference(world.free).area if not region.is_empty else 0.0
    fit = rigid_alignment(est[:, :2], truth[:, :2])
    te = trajectory_error(est, truth, fit)
    outside_aligned = outside_after(region, world, fit) / region.area if region.area > 0 else 0.0
    counts = mapper.graph.factor_counts() if mapper.graph is not None else {}
    return {
        "status": "ok",
        "world": world.name,
        "world_source": world.source,
        "seed": cfg.run.seed,
        "strategy": cfg.planner.strategy,
        "pose_graph": cfg.slam.pose_graph,
        # where the sensor breaks Section 3.2's assumption, so the safe region is not guaranteed
        "sensor_warnings": sensor_warnings(cfg),
        "sensing_operations": mapper.n if sensing_operations is None else int(sensing_operations),
        "scans": mapper.n,
        "path_length_m": float(travelled),
        "termination": reason,
        "collisions": int(collisions),
        "loop_closures": len(mapper.loop_closures),
        "turns_measured": mapper.turns_measured,
        "track_turns_measured": mapper.track_turns_measured,
        "relinked_from_odometry": mapper.relinked,
        "relocalisations_refused": mapper.relocalise_refused,
        "relocalisations_heading_only": mapper.relocalise_heading_only,
        "odometry_only_keyframes": mapper.odometry_only,
        "factor_counts": counts,
        "pose_graph_restarts": 0 if mapper.graph is None else mapper.graph.resets,
        "alignments_failed": int(sum(not k.align_ok for k in mapper.keyframes)),
        "coverage": float(covered / reach.area) if reach.area > 0 else 0.0,
        "coverage_of_component": float(covered_component / component.area) if component.area > 0 else 0.0,
        "safe_area_m2": float(region.area),
        "reachable_free_area_m2": float(reach.area),
        "component_free_area_m2": float(component.area),
        "outside_free_space_m2": float(outside),
        "outside_free_space_fraction": float(outside / region.area) if region.area > 0 else 0.0,
        # the same once the map is moved by the rigid fit of the trajectory onto the truth: what is left
        # is the map's misregistration, not the frame's offset (hybridmap.metrics.rigid_alignment)
        "outside_free_space_fraction_aligned": float(outside_aligned),
        "longest_free_curve_m": model.longest_free_curve(),
        "small_obstacles": len(model.small_obstacles),
        "trajectory_error": te,
        "loop_mismatch": loop_mismatch(est, truth, min_gap=cfg.slam.loop_exclude_recent),
        "timings_s": dict(mapper.timings.seconds),
    }
