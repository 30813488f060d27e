"""The mapping front end: sense, local model, ALIGN, pose graph, merge (Sections 4.1, 4.5 steps 1-2, 5).

``Mapper.add`` takes one scan with the odometry pose of the sensor and

1. builds the local model ``m_l(q_k)`` (polylines, safe region, small obstacles; Section 5.1-5.2, 5.5);
2. predicts its pose from the previous estimate and the odometry increment (the paper's pre-alignment);
3. aligns it against the solid edges of the global model near that prediction (ALIGN, Section 5.3);
4. records the result: in the paper's scheme (``pose_graph = False``) the aligned pose is final and never
   revised; with the pose graph every odometry increment is a GTSAM factor, each new scan is matched
   against its nearest earlier scans (scan links, one factor each), a keyframe no link holds gets
   ALIGN's heading (``MapperSettings.align_factor``), loop closures are searched and verified, and all
   poses are re-estimated (``slam.pose_graph``);
5. rebuilds the global model ``M_g`` from all local models at the current poses (Section 5.4), so the map
   follows every revision of the poses.

Poses are sensor poses in the map frame (the world frame in simulation, where the first pose is given).
"""

from __future__ import annotations

import time
from collections import defaultdict
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import shapely

from drivers.laser import first_crossings
from drivers.odometry import OdometryModel
from drivers.scan import Scan
from drivers.se2 import between, compose, transform_points, wrap_angle
from nbv.sensor import SensorModel
from slam.pose_tracker import PoseTracker  # filterpy, no GTSAM
from slam.scan_links import nearest_poses
from slam.scan_matcher import scan_points

from .align_anchor import wall_owner
from .global_map import GlobalMap, merge_local_models
from .local_model import LocalModel, LocalModelParams, build_local_model
from .map_layers import MapLayers
from .occupancy import OccupancyGrid, OccupancyParams, build_occupancy
from .small_obstacles import fuse_small_obstacles

__all__ = ["Keyframe", "Mapper", "MapperSettings"]

MERGE_BLOCK = 16  # keyframes per cached partial union of the map rebuild
ALIGN_FACTORS = ("pose", "heading", "anchored", "none")  # MapperSettings.align_factor


@dataclass(frozen=True)
class MapperSettings:
    """What the mapper does besides building local models (see ``hybridmap.config.SlamConfig``)."""

    align: bool = True
    pose_graph: bool = True
    loop_closures: bool = True
    loop_search_radius: float = 3.0
    loop_exclude_recent: int = 5
    # a loop closure aligns the new view against the models of the candidate keyframe and of this many
    # keyframes either side, each at its current estimate, and ties the factor to the candidate: where
    # the neighbours are misregistered against it, the factor carries that (7d66e6a53e8a nbv_pg s1: two
    # loops to keyframe 145 0.9 deg off, its neighbours 1 deg apart across an ALIGN-only joint). 0 (its
    # own model alone), measured over 41 nbv_pg runs against 2: 1052 loops instead of 1147, median d2
    # 2.20 instead of 1.29 (chi2 median 2.37), beyond the 99.99 % bound 0.67 instead of 1.05 %, and the
    # maps worse (ATE after the fit 2.6 against 2.1 cm mean, outside 0.65 against 0.43 % mean, runs over
    # 0.5 % 12 and 12; 4abce96d9d6f s2 ended at 0.89 coverage instead of 0.99): kept 2
    loop_window: int = 2
    # 0 (the paper): ALIGN matches the whole global model near the prediction; with the pose graph its
    # factor ties the keyframe to the earlier keyframe nearest to it. N > 0 (pose graph only): ALIGN first
    # matches the models of the last N keyframes and its factor is relative to the predecessor, so older
    # parts of the map enter only as verified, robust loop closures; where the window does not overlap
    # the view, the whole model is matched as with 0. Measured (benchmarks/bench_fig18.py): N = 10 lowers
    # the ATE of the Figure 18 tour, but loses the robot more often in NBV exploration, which revisits.
    align_window: int = 0
    scan_links: int = 0  # pose graph: ICP links of each new scan to this many nearby earlier scans
    # factor on the links' ICP Gauss-Newton covariance (slam.scan_links.ScanLinkParams.covariance_scale;
    # ICP's own is optimistic, Censi 2007). At 4 the links' bulk is conservative (median d2 0.45 against
    # the chi-square 2.37, docs/factor_calibration.md); at 1 it is 0.94, its tail heavier (0.56 % beyond
    # the 99.99 % bound, against 0.09 %). Measured at 1, on one machine (session 30): 42 calibration runs,
    # 20 maps better after the fit, 22 worse; 78 nbv_pg runs, path to 95 % 1.04x, over 0.5 % after the
    # fit 12 -> 9; 78 frontier runs 1.00x, 17 -> 19 (docs/benchmarks.md): no measured effect, kept 4
    scan_link_covariance_scale: float = 4.0
    # pose graph, a keyframe that no scan link holds: "pose" gives it ALIGN's factor relative to the
    # nearest earlier keyframe; but ALIGN matched the whole model, whose walls near the view may come from
    # other keyframes (the far side of a loop), so that factor carries their misregistration as if it
    # were a measurement of the motion. "heading": ALIGN's heading change from the predecessor only, the
    # odometry's translation (the walls of the model agree in direction better than in position), which
    # carries the predecessor's own error; "anchored": ALIGN's heading relative to the earlier keyframe
    # whose walls hold the scan at ALIGN's pose (hybridmap.align_anchor; the predecessor if none); "none":
    # the odometry factor alone. Measured (loop lab, seeds 1-6, outside the free space): "pose" 1.48 /
    # 0.28 / 0.56 / 0.19 / 0.27 / 0.30 %, "heading" 0.34 / 0.28 / 0.26 / 0.20 / 0.27 / 0.10 %, "none" lost
    # the robot on seed 6 (a 3 deg heading error from an unlinked keyframe)
    align_factor: str = "heading"
    # variance factor on the data part of ALIGN's covariance in its pose-graph factor: ALIGN's covariance
    # treats the scan points as independent, but the points along one wall share that wall's model error
    # (measured over 42 nbv_pg explorations, 235 ALIGN factors against the truth: heading errors 0.3 deg
    # RMS at residuals under 1 cm, 1.0-1.3 deg above 1.5 cm, against a claimed 0.21-0.24 deg; the mean
    # squared normalised error 4.4, the ideal 1; with the data part times 25 it is 1.04 on those factors,
    # but a run made with 25 has the bulk over-conservative, median 0.08 against 0.45: the error grows
    # with the residual, one constant does not model it; left at 1, see the session 17 note)
    align_factor_inflation: float = 1.0
    # pose graph: a keyframe no scan link holds from ALIGN's pose is linked again from the odometry's
    # prediction; where links hold from there, ALIGN (off by more than the links' gate) gives no factor
    # (7d66e6a53e8a nbv_pg s1: ALIGN 1.18 deg off at keyframe 145, the odometry 0.65 deg, the link gate
    # 1 deg; ALIGN's heading factor turned a whole wing of the map by 1 deg). Measured: ALIGN heading
    # factors beyond the 99.99 % bound 6.1 -> 0.97 % (42 runs, docs/factor_calibration.md); over 78 runs
    # paired with nbv_pg (docs/benchmarks.md) path to 95 % 1.00x, 10 runs changed, 5 with less outside
    # after the fit (7d66e6a53e8a s1 1.24 -> 0.60 %) and 4 with more (s5 0.22 -> 1.31 %), runs over
    # 0.5 % after the fit 7 -> 9, with contact 0 -> 2: left off
    relink_from_odometry: bool = False
    # pose graph, a keyframe no scan link holds: ALIGN's heading more than this many standard deviations
    # (ALIGN's and the tracker's prediction's, combined) from the prediction is not trusted; its factor
    # takes the prediction's heading and variance (an innovation gate; 0: off). ALIGN's heading factor
    # is where the map's misregistration lives: with the true heading in that factor the runs over 0.5 %
    # after the fit on the three largest plans fell 7 -> 3 of 18; heavy-tailed (6 % beyond the 99.99 %
    # bound, docs/factor_calibration.md), yet needed: a Cauchy kernel on it gave 13, no factor 10.
    # Sparse views in halls wider than 2 r_max (20 returns) and views matched on walls another part of
    # the map placed are the ones off by 1-2.3 deg. The gate at 2 sigma took 13 of 181 such factors in
    # those 18 runs; over 78 runs paired with nbv_pg (docs/benchmarks.md): 10 runs changed, after the
    # fit 7 -> 6 runs over 0.5 % (66629d413160 s6 0.91 -> 0.24 %, 7d66e6a53e8a s1 1.24 -> 0.61 %), mean
    # 0.22 -> 0.20 %, path to 95 % 0.99x, but contacts 0 -> 1 (4abce96d9d6f s2: the robot's estimate
    # 15 cm off there); frontier 17 -> 16, contacts 7 -> 7. Left off
    align_gate_sigma: float = 0.0
    # pose graph: where ALIGN failed, the relocalisation (correlative search and ICP on the nearest
    # keyframes' points, slam.scan_links) is refused when its correction lies more than this many
    # standard deviations (Mahalanobis, the tracker's prior and the match's covariance combined) from
    # the prior (0: off). Traced on 4abce96d9d6f frontier s2, keyframe 87: after a 156 deg turn in open
    # space the prior was 1 cm / 0.8 deg right, the relocalisation matched 41 points and moved the pose
    # 16 cm sideways (16.6 combined sigma); the scan link from there agreed, the heading ended 8.4 deg
    # off and the map 6.8 % outside the free space. The tracker's prior grows with every step since the
    # last alignment that held, so a prior that drifted still leaves room for a real correction.
    # Measured at 4 over 78 runs each (docs/benchmarks.md): nbv_pg path to 95 % 1.02x, runs over 0.5 %
    # 23 -> 22, after the fit 10 -> 9; frontier 1.01x, reached 95 % 74 -> 76 (the three 4abce96d9d6f
    # runs that had failed complete), but over 0.5 % 20 -> 22, and two 7d66e6a53e8a maps 31-36 % outside
    # (a needed correction refused, the robot lost). Left off
    relocalise_gate_sigma: float = 0.0
    # pose graph: a relocalisation's position correction more than this many combined standard deviations
    # (Mahalanobis in x, y) from the prior keeps the prior's position and variance, the relocalisation's
    # heading (0: off). Its heading is what a relocalisation gets right (audited on 4abce96d9d6f and
    # 7d66e6a53e8a frontier: 0.0-0.2 deg where the priors were 2-11 deg off), its position is where it
    # is weak (5-60 cm off, on 24-100 points). Measured at 3 over 78 runs each (docs/benchmarks.md):
    # nbv_pg path to 95 % 1.00x, runs over 0.5 % 23 -> 24, after the fit 10 -> 9; frontier 1.02x, reached
    # 95 % 74 -> 75, over 0.5 % 20 -> 21, after the fit 15 -> 13 (4abce96d9d6f s2, s4, s5 complete with
    # 0.6-3.1 % outside instead of 5.9-8.9 %, but s3 8.4 % instead of 3.1 %). Left off
    relocalise_position_gate_sigma: float = 0.0
    # scan links compare the directions of the points' normals, each facing its scan's sensor, not their
    # lines (slam.scan_links.ScanLinkParams.signed_normals): with lines, a scan in one room matched the
    # other face of the wall seen from the next (4abce96d9d6f nbv_pg s2: 6 links 24-33 cm off, each
    # between keyframes 1.2-1.5 m apart with a wall between them). Measured over 42 nbv_pg runs
    # (docs/factor_calibration.md): 8720 links instead of 8219, beyond the 99.99 % bound 0.06 instead of
    # 0.11 %, but ALIGN heading factors 13 of 114 instead of 7 of 115 (one 7.8 deg off, 7d66e6a53e8a s3
    # keyframe 40) and the maps no better (runs over 0.5 % after the fit 7 against 4, ATE after the fit
    # 2.6 against 2.1 cm mean; 34 of 42 runs changed). Over 78 runs paired with nbv_pg
    # (docs/benchmarks.md): path to 95 % 1.00x, reached 95 % 74 -> 77, median outside after the fit
    # 0.11 -> 0.08 %, but runs over 0.5 % after it 7 -> 11 and runs with contact 0 -> 5: left off
    signed_normals: bool = False
    # pose graph: a keyframe that nothing ties to the map (ALIGN failed, no scan link, no measured turn:
    # a view in a hall wider than 2 r_max) and those tied to such ones only are *unanchored*; ALIGN
    # first matches the walls of the anchored keyframes alone where unanchored ones lie near (the whole
    # model where that fails), and a keyframe it so holds while its links and predecessor are
    # unanchored gets ALIGN's factor (Huber) relative to the keyframe whose walls hold it (7d66e6a53e8a
    # nbv_pg s2: two blind views put a 2.7 deg error into the next keyframe's map, ALIGN matched the
    # next view on it, its scan link held it there: the rest of the building 3.7 deg off). An
    # unanchored keyframe stays so: a later anchored one does not correct its pose, only interpolates it.
    # Measured over 78 runs each (docs/benchmarks.md), only runs with a keyframe placed by the odometry
    # alone can change: nbv_pg 10 runs changed, runs over 0.5 % 23 -> 21, after the fit 12 -> 11, with
    # contact 0 -> 1, odometry-only keyframes 58 -> 51; frontier 22 changed, over 0.5 % 22 -> 22, after the
    # fit 13 -> 13 (mean 0.52 -> 0.32 %, ATE after the fit 6.6 -> 3.7 cm mean, one run 9.9 % before), with
    # contact 6 -> 10. That 7d66e6a53e8a s2 itself is unchanged: after its blind views the anchored walls
    # overlap the next view by 0.91 m, under ALIGN's 1 m, and the robot never comes back. A factor tied to
    # one keyframe while ALIGN matched several carries their misregistration (4abce96d9d6f s3: 1.9 deg
    # off at a claimed 0.21 deg, ATE 0.10 -> 0.60 m). Left off
    reanchor: bool = False
    resolution: float = 0.01  # merge tolerance (Section 5.4)
    min_align_length: float = 1.0  # m of matched wall needed to accept an alignment
    rebuild_tol: float = 0.005  # m: poses that moved less keep their old place in the map (rad: /5)
    align_floor: np.ndarray = field(
        default_factory=lambda: np.diag([0.005**2, 0.005**2, np.deg2rad(0.2) ** 2])
    )  # added to ALIGN's covariance (m^2, m^2, rad^2); measured: 5 mm / 0.2 deg gives the apartment a
    # median 0.40 % outside the free space (1 cm / 0.5 deg: 0.48 %), the office ATE 2.1 cm (7.2 cm)

    def __post_init__(self) -> None:
        if self.align_factor not in ALIGN_FACTORS:
            kinds = ", ".join(ALIGN_FACTORS)
            raise ValueError(f"align_factor must be one of {kinds}, got {self.align_factor!r}")
        if not self.align_gate_sigma >= 0:
            raise ValueError(f"align_gate_sigma must be >= 0, got {self.align_gate_sigma}")
        if not self.relocalise_gate_sigma >= 0:
            raise ValueError(f"relocalise_gate_sigma must be >= 0, got {self.relocalise_gate_sigma}")
        if not self.relocalise_position_gate_sigma >= 0:
            raise ValueError(
                f"relocalise_position_gate_sigma must be >= 0, got {self.relocalise_position_gate_sigma}"
            )


def safe_beam_lengths(local: LocalModel) -> np.ndarray:
    """(n_beams,) how far each beam of the scan runs inside its local safe region (Theorem 3.1: the
    space the scan proves free) before it first meets the region's boundary; 0 where the region is
    empty. The occupancy layer traces a no-return beam free no farther (a beam grazing a wall stub
    returns nothing). Every beam against every boundary edge at once (the simulated laser's
    ``first_crossings``)."""
    scan = local.scan
    ring = local.region.ring
    if local.region.is_empty or len(scan.ranges) == 0:
        return np.zeros(len(scan.ranges))
    beams = np.column_stack((np.cos(scan.angles), np.sin(scan.angles)))
    t, _, _ = first_crossings(np.zeros(2), beams, ring, np.roll(ring, -1, axis=0) - ring, ring)
    return np.where(np.isfinite(t), t, 0.0)


@dataclass
class Keyframe:
    """One sensing operation: its scan, local model and poses."""

    index: int
    scan: Scan
    local: LocalModel
    odom_pose: np.ndarray
    true_pose: np.ndarray | None = None
    align_ok: bool = False
    align_reason: str = ""

    @cached_property
    def safe_beam_lengths(self) -> np.ndarray:
        """:func:`safe_beam_lengths` of its local model (sensor frame: the graph does not change it)."""
        return safe_beam_lengths(self.local)


@dataclass
class _Timings:
    seconds: dict[str, float] = field(default_factory=lambda: defaultdict(float))

    @contextmanager
    def stage(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - t0


#: pose tracking: the widest correction (m, rad) point-to-line ICP refines from its guess; beyond, a search
TRACK_ICP_BASIN = (0.15, float(np.deg2rad(6.0)))


def _free_standing(apexes, layout: GlobalMap, clearance: float = 0.1) -> list[np.ndarray]:
    """Small obstacles stand free (Section 5.5): an isolated short polyline within ``clearance`` of a wall
    of the layout is the end of that wall (a door jamb seen end-on), not a chair leg."""
    walls = layout.solid_edges()
    if not apexes or len(walls) == 0:
        return list(apexes)
    tree = shapely.STRtree(shapely.linestrings(walls))
    return [
        a
        for a in apexes
        if tree.query(shapely.multipoints(a), predicate="dwithin", distance=clearance).size == 0
    ]


#: a keyframe after a turn on the spot (moved at most this far, turned at least TURN_MIN_DEG) gets its
#: heading change measured from its scan and the previous one (slam.turn_match)
TURN_MAX_SHIFT_M = 0.05
TURN_MIN_DEG = 2.0
#: the turn factor's position variance (m^2): it carries the rotation only
TURN_XY_VARIANCE = 1.0


def heading_only_covariance(heading_variance: float) -> np.ndarray:
    """Covariance of a measurement of the heading alone (a measured turn, ALIGN's heading): the
    position gets variance ``TURN_XY_VARIANCE``, no pull on it."""
    return np.diag([TURN_XY_VARIANCE, TURN_XY_VARIANCE, float(heading_variance)])


def gate_heading(
    pose,
    cov: np.ndarray,
    predicted,
    predicted_cov: np.ndarray,
    n_sigma: float,
    floor_variance: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """An innovation gate on a measured heading: ``(pose, cov, False)`` when ``pose``'s heading lies
    within ``n_sigma`` combined standard deviations of ``predicted``'s (or ``n_sigma`` is 0), else
    ``pose`` with the prediction's heading and ``cov`` with the prediction's heading variance plus
    ``floor_variance``, and True."""
    pose, cov = np.asarray(pose, dtype=float), np.asarray(cov, dtype=float)
    innovation = float(wrap_angle(pose[2] - predicted[2]))
    if n_sigma <= 0 or abs(innovation) <= n_sigma * np.sqrt(cov[2, 2] + predicted_cov[2, 2]):
        return pose, cov, False
    gated, gated_cov = pose.copy(), cov.copy()
    gated[2] = float(predicted[2])
    gated_cov[2, 2] = float(predicted_cov[2, 2]) + floor_variance
    return gated, gated_cov, True


def within_sigmas(correction, cov: np.ndarray, n_sigma: float) -> bool:
    """Whether ``correction`` (x, y, theta with the heading wrapped; or x, y alone) has a Mahalanobis
    distance of at most ``n_sigma`` under ``cov`` (True when ``n_sigma`` is 0: no gate)."""
    if n_sigma <= 0:
        return True
    d = np.array(correction, dtype=float)
    if d.size == 3:
        d[2] = float(wrap_angle(d[2]))
    return float(d @ np.linalg.solve(cov, d)) <= n_sigma**2


class Mapper:
    """Builds the hybrid map from a stream of (scan, odometry pose)."""

    def __init__(
        self,
        sensor: SensorModel,
        local_params: LocalModelParams,
        settings: MapperSettings = MapperSettings(),
        odometry: OdometryModel | None = None,
        occupancy: OccupancyParams | None = None,
    ) -> None:
        self.sensor = sensor
        self.local_params = local_params
        self.settings = settings
        self.odometry = odometry or OdometryModel()
        self.occupancy_params = occupancy or OccupancyParams()
        self.keyframes: list[Keyframe] = []
        self._poses = np.zeros((0, 3))
        self._map: GlobalMap | None = None
        self._layout: GlobalMap | None = None  # the last merged layout and the poses it used
        self._merged_poses = np.zeros((0, 3))
        self._blocks: dict[int, tuple[np.ndarray, GlobalMap]] = {}  # block -> (poses used, its union)
        self.tracker: PoseTracker | None = None  # the pose between sensing operations (slam.pose_tracker)
        # the tracker's poses on the way from keyframe k, each relative to k's estimate when it was
        # taken (so the driven path follows k when the graph moves it): :meth:`driven_path`
        self._tracked: dict[int, list[np.ndarray]] = {}
        self._occ: OccupancyGrid | None = None
        self.timings = _Timings()
        self.loop_closures: list[tuple[int, int]] = []
        self.turns_measured = 0  # keyframes whose turn on the spot was measured (slam.turn_match)
        self.relinked = 0  # keyframes linked from the odometry's prediction (relink_from_odometry)
        self.align_gated = 0  # ALIGN heading factors that took the prediction's heading (align_gate_sigma)
        self.relocalise_refused = 0  # relocalisations too far from the prior (relocalise_gate_sigma)
        self.relocalise_heading_only = 0  # relocalisations whose position gave way to the prior's
        # keyframes placed by the odometry alone: neither ALIGN, a scan link nor a turn measurement held
        # (their heading error stays in the map until a loop closure reaches back past them)
        self.odometry_only = 0
        # keyframes tied to the map (MapperSettings.reanchor): neither placed by the odometry alone nor
        # tied only to keyframes that were
        self._anchored: list[bool] = []
        self.reanchored = 0  # keyframes given ALIGN's factor on anchored walls (reanchor)
        self.track_turns_measured = 0  # the same for the tracking scans between keyframes (localise)
        self._track_ref: tuple[Scan, np.ndarray, np.ndarray] | None = None  # last scan the tracker saw
        self.graph = None
        if settings.pose_graph:
            from slam.pose_graph import PoseGraph  # the only place GTSAM enters hybridmap

            self.graph = PoseGraph()
        self.linker = None
        if settings.pose_graph and settings.scan_links > 0:
            from slam.scan_links import ScanLinker, ScanLinkParams

            self.linker = ScanLinker(
                ScanLinkParams(
                    neighbours=settings.scan_links,
                    signed_normals=settings.signed_normals,
                    covariance_scale=settings.scan_link_covariance_scale,
                )
            )

    # ------------------------------------------------------------------ state
    @property
    def poses(self) -> np.ndarray:
        """(n, 3) current estimates of the keyframes' sensor poses (map frame)."""
        return self._poses.copy()

    @property
    def n(self) -> int:
        return len(self.keyframes)

    def global_map(self) -> GlobalMap:
        if self._map is None:
            with self.timings.stage("merge"):
                self._map = self._merge()
        return self._map

    def layers(self, with_occupancy: bool = True) -> MapLayers:
        """The current map as export layers: safe region, walls, frontiers, small obstacles, path, views."""
        model = self.global_map()
        return MapLayers(
            safe_region=model.region,
            walls=model.solid_edges(),
            frontiers=model.free_edges(),
            small_obstacles=list(model.small_obstacles),
            path=self.driven_path(),
            views=self._poses,
            occupancy=self.occupancy() if with_occupancy else None,
        )

    def occupancy(self) -> OccupancyGrid:
        if self._occ is None:
            with self.timings.stage("occupancy"):
                self._occ = build_occupancy(
                    [k.scan for k in self.keyframes],
                    self._poses,
                    self.occupancy_params,
                    free_limits=[k.safe_beam_lengths for k in self.keyframes],
                )
        return self._occ

    # ------------------------------------------------------------------ the step
    def add(self, scan: Scan, odom_pose, true_pose=None, first_pose=None) -> Keyframe:
        """Integrate one sensing operation (Section 4.5, steps 1-2)."""
        odom_pose = np.asarray(odom_pose, dtype=float)
        with self.timings.stage("local_model"):
            local = build_local_model(scan, self.sensor, self.local_params)
        kf = Keyframe(
            len(self.keyframes), scan, local, odom_pose, None if true_pose is None else np.asarray(true_pose)
        )
        if self.linker is not None:
            self.linker.add(scan_points(scan))
        if not self.keyframes:
            pose = odom_pose if first_pose is None else np.asarray(first_pose, dtype=float)
            kf.align_ok = True
            self.keyframes.append(kf)
            self._poses = pose[None, :].copy()
            self._anchored = [True]
            self.tracker = PoseTracker(pose, np.zeros((3, 3)))
            self._mark_tracked(scan)
            if self.graph is not None:
                self.graph.add_node(pose)
                self.graph.update()
            self._settle()
            return kf

        prev = self.keyframes[-1]
        self._catch_up(between(prev.odom_pose, odom_pose))
        # the tracker's prior: the last estimate moved by the odometry since (its uncertainty includes all
        # the steps since the last alignment that held: after a failed ALIGN the next one must search a
        # wider window, not trust a drifted prior); its odometry since the last keyframe: the factor
        prior, prior_cov = self.tracker.align_prior()
        delta, delta_cov = self.tracker.mark_keyframe()
        pose, cov = prior, delta_cov
        on_anchored = False
        held_cov = np.zeros((3, 3))  # the tracker's after an alignment that held: what it measured is certain
        if self.settings.align:
            with self.timings.stage("align"):
                # ALIGN against the solid edges of the global model near the prediction (Section 5.3), or
                # with the pose graph against the recent keyframes' models only
                recent = self._recent_segments(prior[:2])
                anchored_ref = None
                if recent is None and self.settings.reanchor:
                    # None: no unanchored keyframe's walls near, the global model is anchored there
                    anchored_ref = self._anchored_segments_near(prior[:2])
                    if anchored_ref is not None:
                        res = self._align(local, prior, prior_cov, anchored_ref)
                        on_anchored = bool(res.ok)
                    # else: the global model, anchored near the prediction
                if not on_anchored:
                    res = self._align(local, prior, prior_cov, recent)
                    on_anchored = self.settings.reanchor and anchored_ref is None and bool(res.ok)
                anchor_recent = recent is not None and res.ok
                if recent is not None and not res.ok:  # the window does not overlap: the whole map
                    res = self._align(local, prior, prior_cov)
            if not res.ok and self.linker is not None:  # relocalise on the earlier scans' points
                with self.timings.stage("relocalise"):
                    reloc = self.linker.relocalise(self._poses, len(self._poses), prior, prior_cov)
                if reloc.ok and not self._relocalisation_agrees(reloc, prior, prior_cov):
                    self.relocalise_refused += 1
                elif reloc.ok:
                    pose_r, cov_r, heading_only = self._relocalised(reloc, prior, prior_cov)
                    res = replace(res, ok=True, pose=pose_r, covariance=cov_r, reason="")
                    if heading_only:  # the prior's position, not measured: its uncertainty stays
                        held_cov[:2, :2] = prior_cov[:2, :2]
            kf.align_ok, kf.align_reason = bool(res.ok), res.reason
            if res.ok:
                # ALIGN's covariance models the range noise of hundreds of points; the polyline fit and
                # the map itself add errors of their own, so the factor is never trusted beyond a floor;
                # and the points along one wall share that wall's error (align_factor_inflation)
                pose = res.pose
                cov = self.settings.align_floor + self.settings.align_factor_inflation * res.covariance
        # a turn on the spot since the last keyframe: its heading change measured from the two scans
        turn = self._measure_turn(prev.scan, scan, delta, delta_cov) if self.settings.align else None
        self.turns_measured += int(turn is not None)
        if turn is not None and not kf.align_ok:
            pose = compose(self._poses[-1], (delta[0], delta[1], turn.dtheta))
        self.keyframes.append(kf)
        links = []
        if self.graph is None:  # the paper: the aligned pose is final
            self._poses = np.vstack((self._poses, pose))
            self._anchored.append(True)
        else:
            # scan links from ALIGN's pose; ALIGN's own factor only where none holds: it matched the whole
            # model, and tying it to one keyframe (the nearest) makes a factor that carries the errors of
            # other keyframes' walls (measured: an office room held 6 cm off by one such factor)
            self._poses = np.vstack((self._poses, pose))
            j = len(self._poses) - 1
            if self.linker is not None:
                with self.timings.stage("scan_links"):
                    links = self.linker.link(self._poses, j)
                    if not links and kf.align_ok and self.settings.relink_from_odometry:
                        # no link holds from ALIGN's pose: from the odometry's prediction, ALIGN may be
                        # the one that is off by more than the links' gate (slam.scan_links)
                        start = self._poses.copy()
                        start[j] = prior
                        links = self.linker.link(start, j)
                        if links:
                            self._poses, pose = start, prior
                            self.relinked += 1
            with self.timings.stage("graph"):
                self.graph.add_node(pose)
                self.graph.add_odometry(j - 1, j, delta, delta_cov)
                for link in links:
                    self.graph.add_scan_link(link.i, link.j, link.delta, link.covariance)
                if turn is not None and not any(link.i == j - 1 for link in links):
                    # the rotation only: the odometry factor already carries the few cm moved
                    cov_turn = heading_only_covariance(turn.sigma**2)
                    self.graph.add_scan_link(j - 1, j, (delta[0], delta[1], turn.dtheta), cov_turn)
                tied = any(self._anchored[link.i] for link in links)
                if on_anchored and not tied and not self._anchored[j - 1]:
                    # links and predecessor unanchored: ALIGN's pose on the anchored walls is what ties
                    # the keyframe to the map (ALIGN's reference held no unanchored walls)
                    tied = self._add_anchored_factor(j, pose, cov)
                if kf.align_ok and not links and not tied:
                    self._add_align_factor(
                        j, pose, cov, anchor_recent, delta, turn is not None, prior, prior_cov
                    )
                self._poses = self.graph.update()
            closed = len(self.loop_closures)
            if self.settings.loop_closures:
                with self.timings.stage("loop_closure"):
                    self._close_loops(j)
            anchored = (
                tied
                or (kf.align_ok and self._anchored[j - 1] and (on_anchored or not self.settings.reanchor))
                or (turn is not None and self._anchored[j - 1])
                or any(self._anchored[i] for i, _ in self.loop_closures[closed:])
            )
            self._anchored.append(bool(anchored))
        self.odometry_only += int(not kf.align_ok and not links and turn is None)
        # the tracker restarts at the estimate: certain after an alignment that held (the map, not the
        # odometry, now carries the error), but for the position of a relocalisation that kept the
        # prior's, with the prior's uncertainty after one that failed
        after_cov = prior_cov.copy()
        if turn is not None:  # the heading is measured, the position is the odometry's
            after_cov[2, :] = after_cov[:, 2] = 0.0
            after_cov[2, 2] = turn.sigma**2
        self.tracker.reset(self._poses[-1], held_cov if kf.align_ok else after_cov)
        self._mark_tracked(scan)
        self._end_tracked_leg()
        self._settle()
        return kf

    def _end_tracked_leg(self) -> None:
        """The new keyframe is where the tracker's last pose of the leg was: that prediction leaves the
        driven path (the keyframe's estimate takes its place; it left a spike of up to 6 cm there)."""
        points = self._tracked.get(len(self._poses) - 2)
        if points:
            points.pop()

    def _relocalisation_agrees(self, reloc, prior, prior_cov: np.ndarray) -> bool:
        """Whether a relocalisation's correction of ``prior`` lies within ``relocalise_gate_sigma``
        combined standard deviations (Mahalanobis, both covariances in the body frame; always when 0)."""
        return within_sigmas(
            between(prior, reloc.pose), prior_cov + reloc.covariance, self.settings.relocalise_gate_sigma
        )

    def _relocalised(self, reloc, prior, prior_cov: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """A relocalisation's pose and covariance, or, when its position correction lies beyond
        ``relocalise_position_gate_sigma`` (x, y), its heading with the prior's position and variance;
        and whether it was the latter."""
        corr = between(prior, reloc.pose)[:2]
        both = (prior_cov + reloc.covariance)[:2, :2]
        if within_sigmas(corr, both, self.settings.relocalise_position_gate_sigma):
            return reloc.pose, reloc.covariance, False
        self.relocalise_heading_only += 1
        cov = np.zeros((3, 3))
        cov[:2, :2] = prior_cov[:2, :2]
        cov[2, 2] = reloc.covariance[2, 2]
        return np.array([prior[0], prior[1], reloc.pose[2]]), cov, True

    def _measure_turn(self, a: Scan, scan: Scan, delta: np.ndarray, delta_cov: np.ndarray):
        """The heading change between scan ``a`` and ``scan`` (odometry ``delta``, ``delta_cov``)
        measured from the two (:func:`slam.turn_match.match_turn`) when the robot only turned on the spot
        (moved less than ``TURN_MAX_SHIFT_M``, turned more than ``TURN_MIN_DEG``) and both are full-circle
        scans of one layout; None otherwise."""
        from slam.turn_match import is_full_circle, match_turn

        if np.hypot(delta[0], delta[1]) > TURN_MAX_SHIFT_M or abs(delta[2]) < np.deg2rad(TURN_MIN_DEG):
            return None
        same = a.ranges.size == scan.ranges.size and np.isclose(a.angle_increment, scan.angle_increment)
        same = same and np.isclose(a.angle_min, scan.angle_min)
        if not (same and is_full_circle(a.ranges.size, a.angle_increment)):
            return None
        shift_sd = float(np.sqrt(max(delta_cov[0, 0] + delta_cov[1, 1], 0.0)))
        shift = shift_sd + float(np.hypot(delta[0], delta[1]))
        return match_turn(a.ranges, scan.ranges, a.angle_increment, float(delta[2]), shift)

    def localise(self, scan: Scan) -> bool:
        """Pose tracking between sensing operations: a scan taken on the way, matched against the map, is
        a measurement of the pose tracker (slam.pose_tracker); no keyframe, the map is unchanged. With
        the pose graph, point-to-line ICP against the nearest keyframe's scan (the scan links' matcher,
        a few ms); without it, ALIGN (5.3) against the map. After a turn on the spot since the previous
        tracking scan, the turn is measured from the two scans first (:meth:`_track_turn`). Returns
        whether the match or the turn measurement held (the tracker keeps its odometry prediction
        otherwise)."""
        if self.tracker is None or not self.settings.align:
            return False
        with self.timings.stage("track"):
            turned = self._track_turn(scan)
            held = self._track_match(scan)
            self._mark_tracked(scan)
        if turned or held:
            self._record_tracked(correction=True)
        self.track_turns_measured += int(turned)
        return held or turned

    def _mark_tracked(self, scan: Scan) -> None:
        """Remember ``scan`` and the tracker's estimate once the scan is in it: the reference of the next
        tracking scan's turn measurement (:meth:`_track_turn`)."""
        self._track_ref = (scan, self.tracker.pose, self.tracker.covariance)

    def _track_turn(self, scan: Scan) -> bool:
        """Pose tracking after a turn on the spot: the heading change since the previous scan given to
        the tracker (a keyframe's or a tracking scan, taken where the turn began) measured from the two
        scans (slam.turn_match) updates the tracker's heading, so that the scan matcher that follows
        starts inside its basin and, where it finds too few pairs (a hall wider than r_max), the turn's
        heading error (alpha1) is still not driven on. Returns whether the turn was measured."""
        if self._track_ref is None:
            return False
        ref_scan, ref_pose, ref_cov = self._track_ref
        now, now_cov = self.tracker.align_prior()
        delta = between(ref_pose, now)  # odometry only: the tracker saw no measurement since
        delta_cov = np.clip(now_cov - ref_cov, 0.0, None) * np.eye(3)
        turn = self._measure_turn(ref_scan, scan, delta, delta_cov)
        if turn is None:
            return False
        theta = wrap_angle(ref_pose[2] + turn.dtheta)
        # the heading only: the position keeps the prediction (variance TURN_XY_VARIANCE: no pull on it)
        cov = heading_only_covariance(ref_cov[2, 2] + turn.sigma**2)
        self.tracker.update_pose((now[0], now[1], theta), cov)
        return True

    def _track_match(self, scan: Scan) -> bool:
        """The tracking scan matched against the map (see :meth:`localise`); whether the match held."""
        prior, prior_cov = self.tracker.align_prior()
        if self.linker is not None:
            pts = scan_points(scan)
            sd = np.sqrt(np.clip(np.diag(prior_cov), 0.0, None))
            p = self.linker.params
            # the refinement's gate, widened to 3 sigma of the prior (a turn's heading error, alpha1)
            gate = (max(p.gate_xy, 3 * max(sd[0], sd[1])), max(p.gate_theta, 3 * sd[2]))
            if gate[0] > TRACK_ICP_BASIN[0] or gate[1] > TRACK_ICP_BASIN[1]:
                # beyond ICP's basin: correlative search, its answer kept only within 3 sigma
                found = self.linker.relocalise_points(self._poses, pts, prior, prior_cov)
                corr = between(prior, found.pose)
                if found.ok and np.hypot(corr[0], corr[1]) <= gate[0] and abs(corr[2]) <= gate[1]:
                    self.tracker.update_pose(found.pose, found.covariance + self.settings.align_floor)
                    return True
                return False
            i = int(np.argmin(np.hypot(*(self._poses[:, :2] - prior[:2]).T)))
            link = self.linker.match_points(pts, i, between(self._poses[i], prior), gate)
            if link is None:
                return False
            self.tracker.update_pose(
                compose(self._poses[i], link.delta), link.covariance + self.settings.align_floor
            )
            return True
        local = build_local_model(scan, self.sensor, self.local_params)
        res = self._align(local, prior, prior_cov)
        if res.ok:
            self.tracker.update_pose(res.pose, res.covariance + self.settings.align_floor)
        return bool(res.ok)

    def predict(self, increment, covariance=None) -> None:
        """An odometry reading between sensing operations (sensor frame increment ``x <- x * u`` and its
        covariance, default the motion model's): the pose tracker follows at odometry rate (issue: pose
        tracking). Odometry not given here is caught up from the keyframes' odometry poses in :meth:`add`."""
        if self.tracker is None:
            return
        u = np.asarray(increment, dtype=float)
        cov = self.odometry.covariance(u) if covariance is None else covariance
        self.tracker.predict(u, cov)
        self._record_tracked()

    def _record_tracked(self, correction: bool = False) -> None:
        """Keep the tracker's pose, relative to the last keyframe, as a point of the driven path; a
        ``correction`` (a tracking scan that held) replaces the prediction made where it was taken."""
        k = len(self._poses) - 1
        points = self._tracked.setdefault(k, [])
        if correction and points:
            points.pop()
        points.append(between(self._poses[k], self.tracker.pose))

    def driven_path(self) -> np.ndarray:
        """(p, 2) the sensor's path in the map frame: each keyframe's position, then the poses the
        tracker followed on the way to the next (odometry, corrected by the tracking scans), each carried
        by its keyframe's current estimate; consecutive repeats dropped. Without tracking between the
        sensing operations, the keyframes alone."""
        parts = []
        for k, pose in enumerate(self._poses):
            parts.append(pose[None, :2])
            if self._tracked.get(k):
                parts.append(transform_points(pose, np.asarray(self._tracked[k])[:, :2]))
        if not parts:
            return np.zeros((0, 2))
        xy = np.vstack(parts)
        keep = np.ones(len(xy), dtype=bool)
        keep[1:] = np.hypot(*np.diff(xy, axis=0).T) > 1e-9
        return xy[keep]

    def _catch_up(self, delta: np.ndarray) -> None:
        """Predict whatever part of the odometry ``delta`` since the last keyframe was not fed by
        :meth:`predict` (all of it for a log or a caller that never calls ``predict``)."""
        fed, _ = self.tracker.relative_motion()
        rest = between(fed, delta)
        if np.abs(rest).max() > 1e-9:
            self.predict(rest)

    def add_localised(self, scan: Scan, odom_pose, pose, align_ok: bool = True, reason: str = "") -> Keyframe:
        """Integrate a keyframe whose pose an outside estimator gives (log replay with the point matcher,
        ``slam.scan_graph``): its local model is built and enters the map at ``pose``; no ALIGN, no graph
        here. Move the poses later with :meth:`set_poses`."""
        with self.timings.stage("local_model"):
            local = build_local_model(scan, self.sensor, self.local_params)
        odom = np.asarray(odom_pose, dtype=float)
        kf = Keyframe(len(self.keyframes), scan, local, odom, None, align_ok, reason)
        self.keyframes.append(kf)
        self._anchored.append(True)  # the outside estimator's pose
        self._poses = np.vstack((self._poses, np.asarray(pose, dtype=float)))
        self._end_tracked_leg()
        self._invalidate()
        return kf

    def set_poses(self, poses) -> None:
        """Move the keyframes to new estimates (n, 3); the map follows at the next :meth:`global_map`."""
        poses = np.asarray(poses, dtype=float)
        if poses.shape != self._poses.shape:
            raise ValueError(f"expected poses of shape {self._poses.shape}, got {poses.shape}")
        self._poses = poses.copy()
        self._invalidate()

    # ------------------------------------------------------------------ helpers
    def _invalidate(self) -> None:
        self._map = None
        self._occ = None

    def _settle(self) -> None:
        """After a keyframe: the global model merged at once. The merge is incremental (poses that moved
        under ``settings.rebuild_tol`` keep their old place), so a model merged only when someone asks
        for it would depend on when they ask (a plot, a callback): merged after every keyframe, the map
        is a function of the scans and odometry alone."""
        self._invalidate()
        self.global_map()

    def _merge(self) -> GlobalMap:
        """Extend the last model with the new local models when no pose it used has moved (by more than
        ``settings.rebuild_tol``); otherwise re-unite everything at the current poses."""
        n_old = len(self._merged_poses)
        reuse = self._layout is not None and n_old > 0 and n_old <= len(self._poses)
        if reuse:
            d = self._poses[:n_old] - self._merged_poses
            moved = (np.hypot(d[:, 0], d[:, 1]) > self.settings.rebuild_tol) | (
                np.abs((d[:, 2] + np.pi) % (2 * np.pi) - np.pi) > self.settings.rebuild_tol / 5.0
            )
            reuse = not moved.any()
        eps = self.local_params.eps
        if reuse:
            new = [(self._poses[m], self.keyframes[m].local.region) for m in range(n_old, len(self._poses))]
            layout = merge_local_models(new, self.settings.resolution, label_tol=eps, base=self._layout)
            self._merged_poses = np.vstack((self._merged_poses, self._poses[n_old:]))
        else:
            blocks = self._block_unions()
            layout = merge_local_models([], self.settings.resolution, label_tol=eps, base=blocks)
            self._merged_poses = self._poses.copy()
        self._layout = layout
        apexes = [
            transform_points(p, a)
            for p, k in zip(self._poses, self.keyframes, strict=True)
            for a in k.local.apexes()
        ]
        return replace(layout, small_obstacles=tuple(_free_standing(fuse_small_obstacles(apexes), layout)))

    def _block_unions(self) -> list[GlobalMap]:
        """Unions of blocks of ``MERGE_BLOCK`` consecutive keyframes at the current poses, each re-united
        only when one of its poses moved (by more than ``settings.rebuild_tol``): after a loop closure
        that moves a few poses, the rebuild costs the moved blocks plus one union of the blocks, instead
        of re-uniting every local model (the merge grew as k per step, benchmarks/bench_stages.py)."""
        out = []
        tol = self.settings.rebuild_tol
        for b, start in enumerate(range(0, len(self._poses), MERGE_BLOCK)):
            poses = self._poses[start : start + MERGE_BLOCK]
            cached = self._blocks.get(b)
            if cached is not None and cached[0].shape == poses.shape:
                d = poses - cached[0]
                turn = np.abs((d[:, 2] + np.pi) % (2 * np.pi) - np.pi)
                if not ((np.hypot(d[:, 0], d[:, 1]) > tol) | (turn > tol / 5.0)).any():
                    out.append(cached[1])
                    continue
            items = [(p, self.keyframes[start + m].local.region) for m, p in enumerate(poses)]
            block = merge_local_models(items, self.settings.resolution, label_tol=self.local_params.eps)
            self._blocks[b] = (poses.copy(), block)
            out.append(block)
        return out

    def _window(self) -> range:
        """The earlier keyframes ALIGN matches with the pose graph on (empty: the whole global model);
        valid while the new keyframe's pose is not yet in ``self._poses``."""
        w, n = self.settings.align_window, len(self._poses)
        if self.graph is None or w <= 0:
            return range(0)
        return range(max(0, n - w), n)

    def _recent_segments(self, xy) -> np.ndarray | None:
        """Solid edges of the union of the recent keyframes' local models near ``xy`` (None: use the
        global model)."""
        win = self._window()
        if not win:
            return None
        return self._solid_edges_near(win, xy)

    def _solid_edges_near(self, keyframes, xy) -> np.ndarray:
        """Solid edges of the union of ``keyframes``' local models (at their current estimates) within
        ``r_max`` + 1 m of ``xy``: what ALIGN matches against."""
        items = [(self._poses[m], self.keyframes[m].local.region) for m in keyframes]
        if not items:
            return np.zeros((0, 2, 2))
        model = merge_local_models(items, self.settings.resolution, label_tol=self.local_params.eps)
        solid = model.solid_edges()
        if len(solid) == 0:
            return solid
        return solid[shapely.dwithin(shapely.linestrings(solid), shapely.Point(xy), self.sensor.r_max + 1.0)]

    def _add_align_factor(
        self, j: int, pose, cov, matched_recent: bool, delta, turn_measured: bool, prior, prior_cov
    ) -> None:
        """ALIGN's factor for keyframe ``j``, which no scan link holds (``MapperSettings.align_factor``),
        its heading gated against the tracker's ``prior`` (``MapperSettings.align_gate_sigma``)."""
        kind = self.settings.align_factor
        if kind == "none" or (kind in ("heading", "anchored") and turn_measured):
            return  # no factor (a measured turn already gives the heading)
        # in the factor the prediction's heading variance is floored like ALIGN's
        floor = float(self.settings.align_floor[2, 2])
        pose, cov, gated = gate_heading(pose, cov, prior, prior_cov, self.settings.align_gate_sigma, floor)
        self.align_gated += int(gated)
        if kind == "pose":
            anchor = self._align_anchor(j, pose, matched_recent)
            self.graph.add_alignment(anchor, j, between(self._poses[anchor], pose), cov)
        else:  # "heading", "anchored"
            anchor = self._wall_anchor(j, pose) if kind == "anchored" else None
            anchor = j - 1 if anchor is None else anchor
            if anchor == j - 1:  # the odometry's translation, ALIGN's heading change
                meas = (delta[0], delta[1], float(wrap_angle(pose[2] - self._poses[j - 1][2])))
            else:
                meas = between(self._poses[anchor], pose)
            self.graph.add_alignment(anchor, j, meas, heading_only_covariance(cov[2, 2]))

    def _anchored_segments_near(self, xy) -> np.ndarray | None:
        """ALIGN's reference near ``xy`` without the walls of unanchored keyframes: the solid edges of
        the anchored keyframes' models whose views reach within ``r_max`` + 1 m of ``xy`` (at most 40,
        the nearest), or None (the global model) when no unanchored keyframe with walls is that near."""
        reach = 2 * self.sensor.r_max + 1.0
        anchored = np.asarray(self._anchored, dtype=bool)
        loose = np.flatnonzero(~anchored)
        loose = loose[np.hypot(*(self._poses[loose, :2] - xy).T) <= reach]
        if not any(len(self.keyframes[k].local.wall_segments()) for k in loose):
            return None
        held = np.flatnonzero(anchored)
        near = held[nearest_poses(self._poses[held], np.asarray(xy), 40, reach)]
        return self._solid_edges_near(sorted(near), xy)

    def _add_anchored_factor(self, j: int, pose, cov) -> bool:
        """ALIGN's factor (Huber) for keyframe ``j`` relative to the anchored keyframe whose walls hold
        its scan at ALIGN's ``pose``; False when none holds it."""
        anchor = self._wall_anchor(j, pose, anchored_only=True)
        if anchor is None:
            return False
        self.graph.add_alignment(anchor, j, between(self._poses[anchor], pose), cov, robust=True)
        self.reanchored += 1
        return True

    def _wall_anchor(self, j: int, pose, anchored_only: bool = False) -> int | None:
        """The earlier keyframe whose walls hold the most of keyframe ``j``'s wall points at ALIGN's
        ``pose`` (:func:`hybridmap.align_anchor.wall_owner` over the 30 nearest within ``r_max`` + 1 m);
        None when none holds enough."""
        pool = np.arange(j)
        if anchored_only:
            pool = pool[np.asarray(self._anchored[:j], dtype=bool)]
        near = pool[nearest_poses(self._poses[pool], np.asarray(pose[:2]), 30, self.sensor.r_max + 1.0)]
        cands = [(int(k), self._poses[k], self.keyframes[k].local.wall_segments()) for k in near]
        points = transform_points(pose, self.keyframes[j].local.wall_points())
        owner = wall_owner(points, cands)
        return None if owner is None else owner[0]

    def _align_anchor(self, j: int, pose, matched_recent: bool) -> int:
        """The node keyframe ``j``'s ALIGN factor is relative to: the predecessor when ALIGN matched the
        recent window, else the earlier keyframe nearest to the aligned pose (the whole-map match of the
        paper)."""
        if matched_recent:
            return j - 1
        return int(np.argmin(np.hypot(*(self._poses[:j, :2] - pose[:2]).T)))

    def _map_segments_near(self, xy, radius: float) -> np.ndarray:
        """Solid edges of the global model within ``radius`` of ``xy`` (what ALIGN matches against)."""
        solid = self.global_map().solid_edges()
        if len(solid) == 0:
            return solid
        lines = shapely.linestrings(solid)
        near = shapely.dwithin(lines, shapely.Point(xy), radius)
        return solid[near]

    def _align(self, local: LocalModel, prior, prior_cov, map_segments=None):
        from slam.align import AlignParams, align

        segs = local.wall_segments()
        if map_segments is None:
            map_segments = self._map_segments_near(prior[:2], self.sensor.r_max + 1.0)
        params = AlignParams(min_overlap=self.settings.min_align_length)
        return align(segs, map_segments, prior, prior_cov, local.wall_points(), params)

    def _loop_measurement(self, i: int, j: int, end: int) -> tuple[np.ndarray, np.ndarray] | None:
        """Keyframe ``j``'s view aligned (ALIGN, Section 5.3) against the merged models of keyframe ``i``
        and of ``settings.loop_window`` keyframes either side of it (those before ``end``), each at its
        current estimate: the measurement of ``between(pose_i, pose_j)`` and its covariance, or None when
        the alignment fails, overlaps less than twice ``min_align_length`` or is degenerate. The factor is
        tied to ``i`` alone, so the neighbours' own misregistration relative to ``i`` enters it as error."""
        s = self.settings
        lo, hi = max(0, i - s.loop_window), min(end, i + s.loop_window + 1)
        items = [(self._poses[m], self.keyframes[m].local.region) for m in range(lo, max(hi, i + 1))]
        segs = merge_local_models(items, s.resolution).solid_edges()
        res = self._align(self.keyframes[j].local, self._poses[j], np.diag([0.3, 0.3, 0.1]) ** 2, segs)
        if not res.ok or res.matched_length < 2 * s.min_align_length or res.degenerate:
            return None
        return between(self._poses[i], res.pose), res.covariance + s.align_floor

    def _close_loops(self, j: int) -> None:
        """Search earlier keyframes near node j, align j against their neighbourhood, add robust factors."""
        from slam.loop_closure import loop_closure_candidates

        s = self.settings
        recent = max(s.loop_exclude_recent, s.align_window)  # those are ALIGN's already
        if j <= recent:
            return
        cands = loop_closure_candidates(
            self._poses,
            j,
            self.graph.relative_position_covariance,
            s.loop_search_radius,
            recent,
            max_distance=3 * s.loop_search_radius,
            limit=1,
            max_queries=10,
        )
        for cand in cands[:1]:
            i = cand.node
            measured = self._loop_measurement(i, j, j - recent)
            if measured is None:
                continue
            delta, cov = measured
            self.graph.add_loop_closure(i, j, delta, cov)
            self._poses = self.graph.update()
            self.loop_closures.append((i, j))
