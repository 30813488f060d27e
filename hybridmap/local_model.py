"""The local model ``m_l(q) = <Pi_l(q), s_l(q)>`` of one sensing operation (Section 4.1).

Steps executed at each sensing position (Section 5): polyline generation (5.1), safe region computation
(5.2) and detection of small obstacles (5.5). Everything is in the sensor frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drivers.scan import Scan
from nbv.sensor import SensorModel

from .polylines import Polyline, extract_polylines
from .safe_region import SOLID_CONFIDENCE, LocalSafeRegion, local_safe_region
from .small_obstacles import detect_small_obstacles, without_small_obstacles

__all__ = ["LocalModel", "LocalModelParams", "build_local_model"]


@dataclass(frozen=True)
class LocalModelParams:
    eps: float = 0.02  # polyline tolerance (m)
    noise_bound: float = 0.03  # bound on the range noise (m)
    small_obstacle_size: float = 0.3  # m
    small_obstacle_jump: float = 0.25  # m
    solid_confidence: float = SOLID_CONFIDENCE  # inset of solid edges, in fit standard errors (5.2)
    max_point_gap: float = 0.5  # m: neighbouring returns farther apart are not one wall (a doorway between)
    spiral_bounds_extension: bool = False  # safe_region.local_safe_region's option (opt-in)


@dataclass(frozen=True)
class LocalModel:
    """Polylines, safe region and small-obstacle apexes of one scan (sensor frame)."""

    scan: Scan
    polylines: tuple[Polyline, ...]
    region: LocalSafeRegion
    small: tuple[Polyline, ...]

    def wall_segments(self) -> np.ndarray:
        """Supported polyline segments that are not small obstacles: what ALIGN matches (5.3)."""
        small_ids = {id(p) for p in self.small}
        segs = [
            p.segments[p.supported] for p in self.polylines if id(p) not in small_ids and len(p.vertices) > 1
        ]
        return np.concatenate(segs) if segs else np.zeros((0, 2, 2))

    def wall_points(self) -> np.ndarray:
        """Scan points on walls (not on small obstacles), for ICP refinement."""
        small_ids = {id(p) for p in self.small}
        pts = [p.points for p in self.polylines if id(p) not in small_ids]
        return np.concatenate(pts) if pts else np.zeros((0, 2))

    def apexes(self) -> list[np.ndarray]:
        return [p.vertices for p in self.small]


def build_local_model(scan: Scan, sensor: SensorModel, params: LocalModelParams) -> LocalModel:
    """Sections 5.1, 5.2 and 5.5 for one scan."""
    polylines = extract_polylines(scan, params.eps, params.noise_bound, sensor.tau, params.max_point_gap)
    region = local_safe_region(
        scan,
        polylines,
        sensor,
        params.eps,
        params.noise_bound,
        confidence=params.solid_confidence,
        spiral_bounds_extension=params.spiral_bounds_extension,
    )
    small_idx = detect_small_obstacles(
        scan, polylines, params.small_obstacle_size, params.small_obstacle_jump
    )
    small = tuple(polylines[i] for i in small_idx)
    # the region's ring carries the inset polylines (Section 5.2): relabel the apexes found there
    spans = {(p.first_beam, p.last_beam) for p in small}
    region = without_small_obstacles(
        region, [q for q in region.polylines if (q.first_beam, q.last_beam) in spans]
    )
    return LocalModel(scan, tuple(polylines), region, small)
