"""Scan-matching SLAM for recorded logs: a tracking front end and a pose-graph back end over keyframes.

Front end: every scan is matched (:func:`slam.scan_matcher.match_scan`: correlative search when needed, then
robust point-to-line ICP) against a sliding :class:`~slam.submap.PointSubmap` of the last keyframes, from
the odometry prediction. A scan becomes a keyframe when its matched pose is far enough (distance or turn)
from the last keyframe's.

Back end (:class:`slam.pose_graph.PoseGraph`, GTSAM iSAM2): a node per keyframe; between consecutive
keyframes the matched relative pose with the matcher's covariance (an ``align`` factor), or the odometry
increment with the motion model's covariance when the match failed; every ``loop_every`` keyframes a loop
closure is tried against the keyframes around the nearest older one (correlative search over
``loop_search_radius``, stricter acceptance), added under a Cauchy kernel. After a graph update the
tracking frame follows the graph, so the front end never fights the back end.

This is the paper's Section 5.3 alignment with a point matcher in place of line segments: on real scans
of cluttered rooms (the Intel lab) segment matching fails too often (the notes of issue #7), and the
paper's own conclusion asks for global optimisation over the transforms.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drivers.odometry import OdometryModel, compose_covariance
from drivers.se2 import between, compose, wrap_angle

from .pose_graph import PoseGraph
from .scan_matcher import MatchParams, match_scan
from .submap import PointSubmap, SubmapParams

__all__ = ["ScanEstimate", "ScanGraph", "ScanGraphParams"]


def _loop_match() -> MatchParams:
    return MatchParams(
        search="always",
        search_xy=2.5,
        search_theta=float(np.deg2rad(10.0)),
        min_inlier_fraction=0.6,
        min_search_score=0.4,
        max_rmse=0.04,
    )


@dataclass(frozen=True)
class ScanGraphParams:
    """Lengths in metres, angles in radians.

    keyframe_distance, keyframe_turn: matched motion since the last keyframe that makes a new one.
    submap_keyframes: keyframes in the front end's sliding submap.
    match: the front end's matcher parameters.
    odometry: motion model giving the covariance of an odometry factor (failed match).
    factor_floor: added to the matcher's covariance (its Hessian estimate is optimistic, Censi 2007).
    loop_closures, loop_every: try a closure every ``loop_every`` keyframes.
    loop_search_radius: older keyframes within this distance of the current estimate are candidates; it
        is also the half-width of the correlative search window.
    loop_exclude_recent: the last keyframes (already tied by the chain) are not candidates.
    loop_submap: keyframes around the candidate that form the submap matched against.
    loop_match: the loop closure's matcher parameters (search always, stricter acceptance).
    loop_max_correction: ``(a, b)``: a closure is refused when it moves keyframe j, relative to keyframe
        i, by more than ``a + b * L`` with ``L`` the path length between them: tracking drifts by about
        1 % of the distance (the Intel front end), so a larger correction is a wrong match (corridors and
        rooms that look alike), which would bend the whole map.
    """

    keyframe_distance: float = 0.2
    keyframe_turn: float = float(np.deg2rad(5.0))
    submap_keyframes: int = 20
    match: MatchParams = field(default_factory=MatchParams)
    submap: SubmapParams = field(default_factory=SubmapParams)
    odometry: OdometryModel = field(default_factory=OdometryModel)
    factor_floor: np.ndarray = field(
        default_factory=lambda: np.diag([0.005**2, 0.005**2, np.deg2rad(0.1) ** 2])
    )
    loop_closures: bool = True
    loop_every: int = 5
    loop_search_radius: float = 2.5
    loop_exclude_recent: int = 50
    loop_submap: int = 20
    loop_match: MatchParams = field(default_factory=_loop_match)
    loop_max_correction: tuple[float, float] = (0.1, 0.03)  # m + fraction of the path between the two


@dataclass(frozen=True)
class ScanEstimate:
    """One scan's outcome: its keyframe (the latest at or before it), the pose relative to that keyframe,
    whether it became a keyframe, and the match's verdict."""

    keyframe: int
    relative: np.ndarray
    is_keyframe: bool
    ok: bool
    reason: str


class ScanGraph:
    """Feed every scan with its odometry pose (:meth:`add_scan`); read the keyframe poses (graph
    estimates) and place every scan with :meth:`scan_pose`."""

    def __init__(self, params: ScanGraphParams | None = None, first_pose: np.ndarray | None = None) -> None:
        self.params = params or ScanGraphParams()
        self.graph = PoseGraph()
        self.keyframe_points: list[np.ndarray] = []
        self.loop_closures: list[tuple[int, int]] = []
        self.loops_tried = 0
        self.loops_refused = 0  # matched, but with a correction the drift cannot explain
        self.loop_corrections: list[float] = []  # accepted closures: m
        self._path = [0.0]  # cumulative path length at each keyframe
        self.failed_matches = 0
        self.searched = 0
        self._first_pose = None if first_pose is None else np.asarray(first_pose, dtype=float)
        self._estimate = np.zeros((0, 3))  # graph estimate of the keyframes (n, 3)
        self._submap = PointSubmap(self.params.submap, max_keyframes=self.params.submap_keyframes)
        self._track: np.ndarray | None = None  # the last scan's pose (tracking frame = graph frame)
        self._odom: np.ndarray | None = None  # its odometry pose
        self._kf_track: np.ndarray | None = None  # the last keyframe's pose in the tracking frame
        self._odom_cov = np.zeros((3, 3))  # odometry covariance since the last keyframe
        self._kf_odom: np.ndarray | None = None
        self._all_ok = True  # every match since the last keyframe held
        self._since_update = 0

    # ------------------------------------------------------------------ results
    @property
    def n_keyframes(self) -> int:
        return len(self.keyframe_points)

    @property
    def keyframe_poses(self) -> np.ndarray:
        """(n, 3) current estimates of the keyframes' sensor poses."""
        self._sync()
        return self._estimate.copy()

    @property
    def tracked_pose(self) -> np.ndarray:
        """The last scan's pose as tracked (the graph frame as of the last optimisation; no update)."""
        return self._track.copy()

    def scan_pose(self, est: ScanEstimate) -> np.ndarray:
        """A scan's pose at the current estimate of its keyframe."""
        self._sync()
        return compose(self._estimate[est.keyframe], est.relative)

    # ------------------------------------------------------------------ the step
    def add_scan(self, points: np.ndarray, odom_pose: np.ndarray) -> ScanEstimate:
        """Track one scan (sensor-frame points (k, 2), odometry pose of the sensor)."""
        p = self.params
        odom_pose = np.asarray(odom_pose, dtype=float)
        if self._track is None:
            pose = odom_pose.copy() if self._first_pose is None else self._first_pose.copy()
            self._new_keyframe(points, pose, odom_pose, None, None)
            self._track, self._odom = pose, odom_pose
            return ScanEstimate(0, np.zeros(3), True, True, "")
        delta = between(self._odom, odom_pose)
        delta_cov = p.odometry.covariance(delta)
        prior = compose(self._track, delta)
        # the match's prior is the odometry since the last keyframe, not this step's: where the walls
        # leave a direction open (a corridor), the match keeps the prior's variance there, and the factor
        # to the keyframe (below) spans every step since (it claimed half the along-wall spread)
        since_kf = compose_covariance(self._odom_cov, delta, delta_cov)
        res = match_scan(points, self._submap, prior, since_kf, p.match)
        self.searched += bool(res.searched)
        pose = res.pose if res.ok else prior
        if not res.ok:
            self.failed_matches += 1
            self._all_ok = False
        self._odom_cov = since_kf
        self._track, self._odom = pose, odom_pose
        d = between(self._kf_track, pose)
        if np.hypot(d[0], d[1]) >= p.keyframe_distance or abs(d[2]) >= p.keyframe_turn:
            self._new_keyframe(points, pose, odom_pose, d, res)
            return ScanEstimate(self.n_keyframes - 1, np.zeros(3), True, bool(res.ok), res.reason)
        return ScanEstimate(self.n_keyframes - 1, d, False, bool(res.ok), res.reason)

    # ------------------------------------------------------------------ internals
    def _new_keyframe(self, points, pose, odom_pose, rel, res) -> None:
        p = self.params
        # the tracking frame is the graph frame (see _sync), so the tracked pose is the node's initial guess
        j = self.graph.add_node(pose)
        if rel is not None:
            if self._all_ok and res is not None and res.ok:
                self.graph.add_alignment(j - 1, j, rel, res.covariance + p.factor_floor)
            else:  # the chain broke since the last keyframe: odometry ties the two
                odo = between(self._kf_odom, odom_pose)
                self.graph.add_odometry(j - 1, j, odo, self._odom_cov + p.factor_floor)
        if rel is not None:
            self._path.append(self._path[-1] + float(np.hypot(rel[0], rel[1])))
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        self.keyframe_points.append(pts[np.isfinite(pts).all(axis=1)])
        self._submap.add_keyframe(pose, pts, key=j)
        self._kf_track, self._kf_odom = pose.copy(), odom_pose.copy()
        self._odom_cov = np.zeros((3, 3))
        self._all_ok = True
        self._since_update += 1
        if j == 0:
            self._sync()
        elif p.loop_closures and j % p.loop_every == 0:
            self._sync()
            self._close_loop(j)

    def _sync(self) -> None:
        """Give pending nodes and factors to iSAM2; if the keyframes moved, move the tracking frame along."""
        if not self._since_update and len(self._estimate) == len(self.graph):
            return
        self._estimate = self.graph.update()
        self._since_update = 0
        if self._track is None:
            return
        off = self._estimate[-1] - self._kf_track
        if max(abs(off[0]), abs(off[1]), abs(wrap_angle(off[2]))) > 1e-4:
            self._retrack()

    def _retrack(self) -> None:
        """Re-express the tracking state in the graph frame and rebuild the sliding submap."""
        last = self._estimate[-1]
        self._track = compose(last, between(self._kf_track, self._track))
        self._kf_track = last.copy()
        k = self.params.submap_keyframes
        first = max(0, self.n_keyframes - k)
        self._submap = PointSubmap(self.params.submap, max_keyframes=k)
        for m in range(first, self.n_keyframes):
            self._submap.add_keyframe(self._estimate[m], self.keyframe_points[m], key=m)

    def _close_loop(self, j: int) -> None:
        p = self.params
        old = j - p.loop_exclude_recent
        if old <= 0:
            return
        d = np.hypot(*(self._estimate[:old, :2] - self._estimate[j, :2]).T)
        i = int(np.argmin(d))
        if d[i] > p.loop_search_radius:
            return
        half = p.loop_submap // 2
        sel = range(max(0, i - half), min(old, i + half + 1))
        sub = PointSubmap.from_keyframes(
            self._estimate[list(sel)], [self.keyframe_points[m] for m in sel], p.submap, keys=list(sel)
        )
        self.loops_tried += 1
        res = match_scan(self.keyframe_points[j], sub, self._estimate[j], None, p.loop_match)
        if not res.ok or res.degenerate:
            return
        correction = float(np.hypot(*(res.pose[:2] - self._estimate[j, :2])))
        a, b = p.loop_max_correction
        if correction > a + b * (self._path[j] - self._path[i]):
            self.loops_refused += 1
            return
        self.loop_corrections.append(correction)
        delta = between(self._estimate[i], res.pose)
        self.graph.add_loop_closure(i, j, delta, res.covariance + p.factor_floor)
        self.loop_closures.append((i, j))
        self._since_update += 1
        self._sync()
