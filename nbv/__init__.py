"""Next-best-view planning for exploring indoor environments (Gonzalez-Banos & Latombe, IJRR 2002, Sec. 4, 6).

Plans from geometry only (numpy, shapely, scipy): no SLAM, no image processing.

Typical use::

    import nbv
    snap = nbv.MapSnapshot.from_labelled_rings(rings, labels)      # S_g and its solid/free edges
    planner = nbv.make_planner("nbv", nbv.PlannerConfig(seed=0))
    result = planner.plan(snap, (x, y, theta), nbv.SensorModel(8.0, 1.2), robot_radius=0.25)
    result.goal, result.path, result.candidates[:5], result.stop_reason
"""

from nbv.baselines import STRATEGIES, NearestFrontierPlanner, Strategy, make_planner
from nbv.blacklist import Blacklist
from nbv.config import PlannerConfig
from nbv.exhaustion import frontiers_in_sight, unresolved_frontiers
from nbv.frontiers import FreeCurves, exploration_complete, free_curves
from nbv.gain import gain_per_ray, visibility_gain
from nbv.goals import GoalCheck, GoalRefusal, GoalRefused, validate_goal
from nbv.overlap import visible_solid_length
from nbv.paths import FreeSpace, ShortestPathTree, Start, free_space, locate_start, shortest_paths
from nbv.planner import NBVPlanner, overlap_at
from nbv.raycast import FirstHits, RayHits, cast_rays, ray_directions
from nbv.result import Candidate, PlanResult, StopReason
from nbv.sensor import SensorModel
from nbv.snapshot import BoundaryPieces, MapSnapshot
from nbv.visibility import visibility_polygon, visibility_radii

__all__ = [
    "STRATEGIES",
    "Blacklist",
    "BoundaryPieces",
    "Candidate",
    "FirstHits",
    "FreeCurves",
    "FreeSpace",
    "GoalCheck",
    "GoalRefusal",
    "GoalRefused",
    "MapSnapshot",
    "NBVPlanner",
    "NearestFrontierPlanner",
    "PlanResult",
    "PlannerConfig",
    "RayHits",
    "SensorModel",
    "ShortestPathTree",
    "Start",
    "StopReason",
    "Strategy",
    "cast_rays",
    "exploration_complete",
    "free_curves",
    "free_space",
    "frontiers_in_sight",
    "gain_per_ray",
    "locate_start",
    "make_planner",
    "overlap_at",
    "ray_directions",
    "shortest_paths",
    "unresolved_frontiers",
    "validate_goal",
    "visibility_gain",
    "visibility_polygon",
    "visibility_radii",
    "visible_solid_length",
]
