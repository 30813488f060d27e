"""The objects a run is made of, built from its configuration: the world and the robot's start pose
(``[world]``), the simulated laser (``[sensor]``), the planner's parameters (``[planner]``: the next-best-view
of Sections 4.2 and 6) and the mapper of Section 5 (``[mapping]``: the local models of 5.1, 5.2 and 5.5;
``[slam]``: ALIGN of 5.3 and the pose graph; ``[odometry]``, ``[occupancy]``).
"""

from __future__ import annotations

import numpy as np

import nbv
from drivers.laser import LaserModel
from drivers.odometry import OdometryModel
from drivers.world import World, WorldError
from drivers.world_files import bundled_world, bundled_world_names, load_world

from .config import Config, ConfigError
from .local_model import LocalModelParams
from .mapper import Mapper, MapperSettings
from .occupancy import OccupancyParams

__all__ = [
    "build_mapper",
    "build_mapper_for",
    "laser_of",
    "load_config_world",
    "local_model_params",
    "planner_config",
    "start_pose",
]


def load_config_world(cfg: Config) -> World:
    """The world named by ``[world] path``: a bundled world's name or a file (relative to the config)."""
    name = cfg.world.path
    if name in bundled_world_names():
        return bundled_world(name)
    p = cfg.resolve(name)
    if not p.exists():
        raise ConfigError(
            f"{cfg.where('world', 'path')}: no such file '{p}' and no bundled world of that name "
            f"(bundled: {', '.join(bundled_world_names())})"
        )
    if not p.is_file():
        raise ConfigError(f"{cfg.where('world', 'path')}: '{p}' is a folder, not a world file")
    return load_world(p)


def start_pose(cfg: Config, world: World) -> np.ndarray:
    """The robot's start pose (world frame) of ``[world] start``: a free pose drawn for the run's seed
    (``"auto"``), or the one given, which must be free for the robot's radius."""
    s = cfg.world.start
    if s == "auto":
        need = max(0.5, 2 * cfg.robot.radius)
        try:
            return world.auto_start_pose(cfg.run.seed, min_clearance=need)
        except WorldError as e:  # it names the world file only: the robot's size is the config's
            raise ConfigError(
                f"{cfg.where('robot', 'radius')}: {cfg.robot.radius:g} m: [world] start = 'auto' needs a "
                f"free point {need:g} m from every wall of {world.name}: {e.what}"
            ) from None
    pose = np.array([s[0], s[1], np.deg2rad(s[2])], dtype=float)
    if not bool(world.contains(pose[:2])) or float(np.min(world.clearance(pose[:2]))) < cfg.robot.radius:
        raise ConfigError(
            f"{cfg.where('world', 'start')}: {s} is not a free pose for a robot of radius {cfg.robot.radius}"
        )
    return pose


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
        spiral_gain=p.spiral_gain,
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


#: the [slam] options that ``MapperSettings`` takes as they are
SLAM_AS_IS = (
    "align",
    "pose_graph",
    "loop_search_radius",
    "loop_exclude_recent",
    "loop_window",
    "align_window",
    "scan_links",
    "scan_link_covariance_scale",
    "align_factor",
    "align_factor_inflation",
    "relink_from_odometry",
    "align_gate_sigma",
    "relocalise_gate_sigma",
    "relocalise_position_gate_sigma",
    "signed_normals",
    "reanchor",
)


def build_mapper_for(cfg: Config, sensor: nbv.SensorModel, noise_bound: float) -> Mapper:
    """The mapper of the config for a sensor with the given noise bound (simulated or real)."""
    local = local_model_params(cfg, noise_bound)
    settings = MapperSettings(
        **{name: getattr(cfg.slam, name) for name in SLAM_AS_IS},
        loop_closures=cfg.slam.loop_closures and cfg.slam.pose_graph,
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
