"""Pose graph over the sensing positions, optimised with GTSAM (iSAM2, batch LM, GNC).

The paper computes every ALIGN transform locally and never revises it (Section 5.3; Section 7.2, Figure 18:
a 30 cm mismatch after a 25x15 m loop). Here each sensing position q_k is a node ``x_k`` (key
``gtsam.symbol('x', k)``) and every relative pose becomes a ``BetweenFactorPose2`` of one of three kinds:

* ``odometry``: the motion model's relative motion since the previous keyframe and its covariance;
* ``align``: ALIGN's transform between consecutive views, with ALIGN's covariance (a corridor constrains
  little along its axis);
* ``loop``: a verified loop closure between non-consecutive nodes, wrapped in a robust kernel.

A prior on the first node fixes the gauge. Every covariance is in GTSAM's convention: (x, y, theta) in the
tangent space at the measured relative pose (body frame).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import StrEnum

import gtsam
import numpy as np

from drivers.se2 import rotation, wrap_angle

MIN_VARIANCE = 1e-8  # floor on every covariance eigenvalue: sigma >= 1e-4 m (or rad), never a zero sigma
MAX_VARIANCE = 1e6  # ceiling: sigma <= 1 km, "unconstrained" without wrecking the conditioning
DEFAULT_PRIOR_SIGMAS = (1e-3, 1e-3, 1e-3)  # m, m, rad: small but non-zero prior on the first node
HUBER_K = 1.345  # whitened-residual threshold (95% efficiency under Gaussian noise)
CAUCHY_K = 2.0  # whitened-residual scale of the Cauchy kernel (see tests: 10% false closures)
RELINEARIZE_THRESHOLD = 1e-4  # iSAM2 relinearises a variable whose delta exceeds this (m / rad)
SETTLE_ITERATIONS = 50  # at most this many extra iSAM2 steps after an update, until the estimate settles
SETTLE_TOLERANCE = 1e-7  # m / rad


class FactorKind(StrEnum):
    """Where a factor came from."""

    PRIOR = "prior"
    ODOMETRY = "odometry"
    ALIGN = "align"
    LOOP = "loop"
    SCAN = "scan"


class UnderconstrainedGraphError(RuntimeError):
    """The pose graph does not determine some node (GTSAM's indeterminant linear system)."""

    def __init__(self, message: str, nodes: tuple[int, ...] = ()):
        super().__init__(message)
        self.nodes = nodes


@dataclass(frozen=True, eq=False)
class FactorRecord:
    """One factor of the graph: its kind, nodes, measurement and the (floored) covariance it was given."""

    index: int  # position in PoseGraph.factors
    kind: FactorKind
    i: int
    j: int | None  # None for a prior
    measurement: np.ndarray  # relative pose x_i^-1 x_j (or the prior pose)
    covariance: np.ndarray
    kernel: str | None  # robust kernel name, None when Gaussian
    factor: gtsam.NonlinearFactor  # the factor given to the optimisers
    gaussian_factor: gtsam.NonlinearFactor  # the same without its robust kernel (what GNC reweights)


@dataclass(frozen=True)
class GncResult:
    """Outcome of a GNC re-check: the estimate and, per loop-closure factor index, its verdict and weight."""

    estimate: np.ndarray
    loop_inliers: dict[int, bool]
    loop_weights: dict[int, float]


def pose_key(i: int) -> int:
    """GTSAM key of node i."""
    return gtsam.symbol("x", i)


def floor_covariance(
    cov, min_variance: float = MIN_VARIANCE, max_variance: float = MAX_VARIANCE
) -> np.ndarray:
    """Symmetrise a 3x3 covariance and clamp its eigenvalues to [min_variance, max_variance]."""
    cov = np.asarray(cov, dtype=float)
    if cov.shape != (3, 3) or not np.all(np.isfinite(cov)):
        raise ValueError(f"covariance must be a finite 3x3 matrix, got {cov!r}")
    sym = 0.5 * (cov + cov.T)
    eigenvalues, eigenvectors = np.linalg.eigh(sym)
    eigenvalues = np.clip(eigenvalues, min_variance, max_variance)
    return (eigenvectors * eigenvalues) @ eigenvectors.T


def _as_pose(pose) -> np.ndarray:
    pose = np.array(pose, dtype=float)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"pose must be a finite (x, y, theta), got {pose!r}")
    pose[2] = wrap_angle(pose[2])
    return pose


def _pose2(pose) -> gtsam.Pose2:
    return gtsam.Pose2(*_as_pose(pose))


def _values_to_array(values: gtsam.Values, n: int) -> np.ndarray:
    """Poses of nodes 0..n-1 as (n, 3); one C++ call when ``values`` holds exactly those nodes."""
    if values.size() == n:
        # extractPose2 returns the poses in key order, and the keys of x0..x(n-1) sort by index
        return np.asarray(gtsam.utilities.extractPose2(values), dtype=float).reshape(n, 3)
    poses = [values.atPose2(pose_key(i)) for i in range(n)]
    return np.array([[p.x(), p.y(), p.theta()] for p in poses]).reshape(n, 3)


def _array_to_values(poses: np.ndarray, first: int = 0) -> gtsam.Values:
    """Values with node first + k at poses[k]."""
    values = gtsam.Values()
    for k, pose in enumerate(poses):
        values.insert(pose_key(first + k), _pose2(pose))
    return values


def _robust_kernel(kernel: str, threshold: float | None) -> gtsam.noiseModel.mEstimator.Base:
    if kernel == "huber":
        return gtsam.noiseModel.mEstimator.Huber.Create(HUBER_K if threshold is None else threshold)
    if kernel == "cauchy":
        return gtsam.noiseModel.mEstimator.Cauchy.Create(CAUCHY_K if threshold is None else threshold)
    raise ValueError(f"unknown robust kernel {kernel!r} (expected 'huber' or 'cauchy')")


class PoseGraph:
    """Nodes x_0..x_{n-1} (one per sensing position) tied by prior, odometry, align and loop factors.

    Add nodes and factors, then call ``update()`` (iSAM2); ``optimize_batch()`` and ``optimize_gnc()``
    re-solve the whole graph from scratch without touching the incremental solution.
    """

    def __init__(self, prior_covariance=None, min_variance: float = MIN_VARIANCE):
        sigmas = np.asarray(DEFAULT_PRIOR_SIGMAS)
        self.prior_covariance = np.diag(sigmas**2) if prior_covariance is None else prior_covariance
        self.min_variance = min_variance
        self._initial: list[np.ndarray] = []
        self._records: list[FactorRecord] = []
        self._removed: set[int] = set()
        self._pending: list[int] = []  # factor indices not yet given to iSAM2
        self._isam_slot: dict[int, int] = {}  # factor index -> iSAM2 factor slot
        self._n_committed = 0  # nodes already given to iSAM2
        self._neighbours: list[list[int]] = []  # node -> nodes tied to it by active between-factors
        self._reached: set[int] = set()  # nodes linked to x0's prior (kept incrementally)
        self._estimate = gtsam.Values()
        self._isam = _new_isam()
        self.resets = 0  # times iSAM2 failed on a connected graph and was rebuilt (see update())

    # ---------------------------------------------------------------- nodes and factors
    def __len__(self) -> int:
        return len(self._initial)

    @property
    def factors(self) -> tuple[FactorRecord, ...]:
        """Every factor ever added (removed ones included; see ``is_active``)."""
        return tuple(self._records)

    def is_active(self, factor_index: int) -> bool:
        return factor_index not in self._removed

    def add_node(self, initial_pose) -> int:
        """Add a sensing position with its initial guess; the first node also gets the gauge prior."""
        index = len(self._initial)
        initial_pose = _as_pose(initial_pose)
        self._initial.append(initial_pose)
        self._neighbours.append([])
        if index == 0:
            self._reached.add(0)
            cov = self._floor(self.prior_covariance)
            prior_noise = gtsam.noiseModel.Gaussian.Covariance(cov)
            prior = gtsam.PriorFactorPose2(pose_key(0), _pose2(initial_pose), prior_noise)
            self._add(FactorKind.PRIOR, 0, None, initial_pose, cov, None, prior, prior)
        return index

    def add_odometry(self, i: int, j: int, delta, cov) -> int:
        """Motion-model factor x_i^-1 x_j = delta, with the relative-motion covariance; returns its index."""
        cov = self._floor(cov)
        odometry_noise = gtsam.noiseModel.Gaussian.Covariance(cov)
        odometry = gtsam.BetweenFactorPose2(pose_key(i), pose_key(j), _pose2(delta), odometry_noise)
        return self._add(FactorKind.ODOMETRY, i, j, delta, cov, None, odometry, odometry)

    def add_alignment(self, i: int, j: int, delta, cov, robust: bool = False) -> int:
        """ALIGN factor x_i^-1 x_j = delta with ALIGN's covariance (optionally Huber-robust)."""
        cov = self._floor(cov)
        align_noise = gtsam.noiseModel.Gaussian.Covariance(cov)
        align = gtsam.BetweenFactorPose2(pose_key(i), pose_key(j), _pose2(delta), align_noise)
        if not robust:
            return self._add(FactorKind.ALIGN, i, j, delta, cov, None, align, align)
        robust_noise = gtsam.noiseModel.Robust.Create(_robust_kernel("huber", None), align_noise)
        robust_align = gtsam.BetweenFactorPose2(pose_key(i), pose_key(j), _pose2(delta), robust_noise)
        return self._add(FactorKind.ALIGN, i, j, delta, cov, "huber", robust_align, align)

    def add_loop_closure(
        self, i: int, j: int, delta, cov, kernel: str = "cauchy", threshold: float | None = None
    ) -> int:
        """Loop-closure factor x_i^-1 x_j = delta under a robust kernel ('huber' or 'cauchy')."""
        cov = self._floor(cov)
        loop_noise = gtsam.noiseModel.Gaussian.Covariance(cov)
        robust_loop_noise = gtsam.noiseModel.Robust.Create(_robust_kernel(kernel, threshold), loop_noise)
        loop = gtsam.BetweenFactorPose2(pose_key(i), pose_key(j), _pose2(delta), robust_loop_noise)
        gaussian_loop = gtsam.BetweenFactorPose2(pose_key(i), pose_key(j), _pose2(delta), loop_noise)
        return self._add(FactorKind.LOOP, i, j, delta, cov, kernel, loop, gaussian_loop)

    def add_scan_link(self, i: int, j: int, delta, cov) -> int:
        """Scan-to-scan factor x_i^-1 x_j = delta (:mod:`slam.scan_links`) under a Cauchy kernel."""
        cov = self._floor(cov)
        link_noise = gtsam.noiseModel.Gaussian.Covariance(cov)
        robust_noise = gtsam.noiseModel.Robust.Create(_robust_kernel("cauchy", None), link_noise)
        link = gtsam.BetweenFactorPose2(pose_key(i), pose_key(j), _pose2(delta), robust_noise)
        gaussian = gtsam.BetweenFactorPose2(pose_key(i), pose_key(j), _pose2(delta), link_noise)
        return self._add(FactorKind.SCAN, i, j, delta, cov, "cauchy", link, gaussian)

    def remove_factors(self, factor_indices) -> None:
        """Drop factors (e.g. loop closures GNC rejected) from the graph and from iSAM2 at the next update."""
        for index in factor_indices:
            if self._records[index].kind == FactorKind.PRIOR:
                raise ValueError("the gauge prior cannot be removed")
            self._removed.add(int(index))
        self._pending = [k for k in self._pending if k not in self._removed]
        self._rebuild_connectivity()

    def factor_counts(self) -> dict[str, int]:
        """Number of active factors of each kind."""
        counts = {kind.value: 0 for kind in FactorKind}
        for record in self._records:
            if self.is_active(record.index):
                counts[record.kind.value] += 1
        return counts

    # ---------------------------------------------------------------- optimisation
    def update(self) -> np.ndarray:
        """Give the new nodes and factors to iSAM2, iterate until the estimate settles, return it (n, 3)."""
        self._check_constrained()
        new_factors = gtsam.NonlinearFactorGraph()
        for index in self._pending:
            new_factors.add(self._records[index].factor)
        new_poses = np.array(self._initial[self._n_committed :]).reshape(-1, 3)
        new_values = _array_to_values(new_poses, first=self._n_committed)
        removed_slots = [self._isam_slot.pop(k) for k in sorted(self._removed) if k in self._isam_slot]
        try:
            result = self._isam.update(new_factors, new_values, removed_slots)
            for index, slot in zip(self._pending, result.getNewFactorsIndices(), strict=True):
                self._isam_slot[index] = slot
            self._pending = []
            self._n_committed = len(self)
            self._estimate = self._isam.calculateEstimate()
            for _ in range(SETTLE_ITERATIONS):
                previous = self._estimate
                self._isam.update()
                self._estimate = self._isam.calculateEstimate()
                if self._max_change(previous, self._estimate) < SETTLE_TOLERANCE:
                    break
        except RuntimeError as error:
            # every node is linked to the prior (checked above), so the system is determined: iSAM2's
            # incremental factorisation failed numerically (measured: once in 155 benchmark runs, after
            # a robust scan link 8 deg off the odometry). Solve the whole graph again and restart iSAM2
            # from that solution; only if that fails too is the graph reported under-constrained.
            try:
                self._restart_isam()
            except RuntimeError:
                raise _underconstrained(error, "iSAM2 update") from error
            self.resets += 1
        return self.estimate()

    def _restart_isam(self) -> None:
        """A new iSAM2 holding every active factor, linearised at the batch Levenberg-Marquardt solution
        started from the last estimate (the new nodes at their initial guesses)."""
        start = _array_to_values(self.estimate())
        graph = self._graph(gaussian_loops=False)
        solution = gtsam.LevenbergMarquardtOptimizer(graph, start, _lm_parameters()).optimize()
        isam = _new_isam()
        result = isam.update(graph, solution)
        active = [r.index for r in self._records if self.is_active(r.index)]
        self._isam = isam
        self._isam_slot = dict(zip(active, result.getNewFactorsIndices(), strict=True))
        self._pending = []
        self._n_committed = len(self)
        self._estimate = isam.calculateEstimate()

    def estimate(self) -> np.ndarray:
        """Current iSAM2 estimate (n, 3); nodes not yet given to ``update()`` are at their initial guess."""
        optimised = _values_to_array(self._estimate, self._n_committed)
        pending = np.array(self._initial[self._n_committed :]).reshape(-1, 3)
        return np.vstack([optimised, pending])

    def optimize_batch(self, initial: np.ndarray | None = None) -> np.ndarray:
        """Levenberg-Marquardt over the whole graph from ``initial`` (default: the nodes' initial guesses)."""
        self._check_constrained()
        graph = self._graph(gaussian_loops=False)
        initial_values = _array_to_values(self._initial_array(initial))
        try:
            result = gtsam.LevenbergMarquardtOptimizer(graph, initial_values, _lm_parameters()).optimize()
        except RuntimeError as error:
            raise _underconstrained(error, "batch Levenberg-Marquardt") from error
        return _values_to_array(result, len(self))

    def optimize_gnc(
        self, initial: np.ndarray | None = None, inlier_probability: float = 0.99, loss: str = "tls"
    ) -> GncResult:
        """Graduated non-convexity over the whole graph, loop closures as the only suspects.

        The loop closures lose their robust kernel (GNC reweights them itself); prior, odometry and align
        factors are known inliers. A loop closure is an inlier when its final GNC weight exceeds 0.5; its
        cost threshold is set by GTSAM from the ``inlier_probability`` quantile of chi-square(3).
        """
        loss_types = {"tls": gtsam.GncLossType.TLS, "gm": gtsam.GncLossType.GM}
        if loss not in loss_types:
            raise ValueError(f"unknown GNC loss {loss!r} (expected 'tls' or 'gm')")
        self._check_constrained()
        active = [r for r in self._records if self.is_active(r.index)]
        graph = self._graph(gaussian_loops=True)
        parameters = gtsam.GncLMParams(_lm_parameters())
        parameters.setLossType(loss_types[loss])
        parameters.setKnownInliers([k for k, r in enumerate(active) if r.kind != FactorKind.LOOP])
        initial_values = _array_to_values(self._initial_array(initial, default_current=True))
        try:
            optimizer = gtsam.GncLMOptimizer(graph, initial_values, parameters)
            optimizer.setInlierCostThresholdsAtProbability(inlier_probability)
            result = optimizer.optimize()
        except RuntimeError as error:
            raise _underconstrained(error, "GNC") from error
        weights = np.asarray(optimizer.getWeights()).ravel()
        loop_weights = {r.index: float(weights[k]) for k, r in enumerate(active) if r.kind == FactorKind.LOOP}
        loop_inliers = {index: weight > 0.5 for index, weight in loop_weights.items()}
        return GncResult(_values_to_array(result, len(self)), loop_inliers, loop_weights)

    # ---------------------------------------------------------------- uncertainty and change
    def marginal_covariance(self, i: int) -> np.ndarray:
        """iSAM2 marginal covariance of node i (3x3, body frame at its estimate)."""
        self._check_committed(i)
        try:
            return np.asarray(self._isam.marginalCovariance(pose_key(i)))
        except RuntimeError as error:
            raise _underconstrained(error, "marginal covariance") from error

    def relative_position_covariance(self, i: int, j: int) -> np.ndarray:
        """2x2 covariance (map frame) of p_j - p_i from the iSAM2 joint marginal of nodes i and j."""
        self._check_committed(i)
        self._check_committed(j)
        try:
            joint = self._isam.jointMarginalCovariance([pose_key(i), pose_key(j)])
        except RuntimeError as error:
            raise _underconstrained(error, "joint marginal covariance") from error
        cov = np.block([[joint.at(pose_key(a), pose_key(b)) for b in (i, j)] for a in (i, j)])
        estimate = self.estimate()
        jacobian = np.zeros((2, 6))  # d(p_j - p_i) / d(xi_i, xi_j), body-frame perturbations
        jacobian[:, 0:2] = -rotation(estimate[i, 2])
        jacobian[:, 3:5] = rotation(estimate[j, 2])
        return jacobian @ cov @ jacobian.T

    def moved_nodes(
        self, previous_estimate: np.ndarray, tol_xy: float = 0.01, tol_theta: float = 0.005
    ) -> np.ndarray:
        """Indices of nodes that moved by more than tol_xy (m) or tol_theta (rad) since ``previous_estimate``.

        Nodes added after ``previous_estimate`` was taken count as moved (the map has not seen them yet).
        """
        current = self.estimate()
        previous = np.asarray(previous_estimate, dtype=float).reshape(-1, 3)
        n_old = min(len(previous), len(current))
        shift = np.hypot(*(current[:n_old, :2] - previous[:n_old, :2]).T)
        turn = np.abs(wrap_angle(current[:n_old, 2] - previous[:n_old, 2]))
        moved = np.flatnonzero((shift > tol_xy) | (turn > tol_theta))
        return np.concatenate([moved, np.arange(n_old, len(current))]).astype(int)

    # ---------------------------------------------------------------- internals
    def _floor(self, cov) -> np.ndarray:
        return floor_covariance(cov, min_variance=self.min_variance)

    def _add(self, kind, i, j, measurement, cov, kernel, factor, gaussian_factor) -> int:
        for node in (i, j):
            if node is not None and not 0 <= node < len(self):
                raise ValueError(f"{kind.value} factor refers to node {node}; the graph has {len(self)}")
        if i == j:
            raise ValueError(f"{kind.value} factor from node {i} to itself")
        index = len(self._records)
        measurement = np.asarray(measurement, dtype=float).copy()
        record = FactorRecord(index, kind, i, j, measurement, cov, kernel, factor, gaussian_factor)
        self._records.append(record)
        self._pending.append(index)
        if j is not None:
            self._link(i, j)
        return index

    def _link(self, i: int, j: int) -> None:
        self._neighbours[i].append(j)
        self._neighbours[j].append(i)
        if (i in self._reached) != (j in self._reached):
            frontier = [j if i in self._reached else i]
            self._reached.add(frontier[0])
            while frontier:
                for other in self._neighbours[frontier.pop()]:
                    if other not in self._reached:
                        self._reached.add(other)
                        frontier.append(other)

    def _rebuild_connectivity(self) -> None:
        self._neighbours = [[] for _ in self._initial]
        self._reached = {0} if self._initial else set()
        for record in self._records:
            if self.is_active(record.index) and record.j is not None:
                self._link(record.i, record.j)

    def _graph(self, gaussian_loops: bool) -> gtsam.NonlinearFactorGraph:
        graph = gtsam.NonlinearFactorGraph()
        for record in self._records:
            if self.is_active(record.index):
                graph.add(record.gaussian_factor if gaussian_loops else record.factor)
        return graph

    def _initial_array(self, initial, default_current: bool = False) -> np.ndarray:
        if initial is not None:
            initial = np.asarray(initial, dtype=float)
            if initial.shape != (len(self), 3):
                raise ValueError(f"initial must be ({len(self)}, 3), got {initial.shape}")
            return initial
        return self.estimate() if default_current else np.array(self._initial).reshape(-1, 3)

    def _check_constrained(self) -> None:
        """Every node must be linked by active factors to the prior (else GTSAM cannot determine it)."""
        if not self._initial:
            raise UnderconstrainedGraphError("the pose graph has no node")
        if len(self._reached) == len(self):
            return
        loose = tuple(i for i in range(len(self)) if i not in self._reached)
        if loose:
            names = ", ".join(f"x{i}" for i in loose)
            raise UnderconstrainedGraphError(
                f"node(s) {names}: no odometry/align/loop factor links them to x0 (the prior)", loose
            )

    def _check_committed(self, i: int) -> None:
        if not 0 <= i < self._n_committed:
            message = f"node x{i} is not in the iSAM2 solution yet: call update()"
            raise UnderconstrainedGraphError(message, (i,))

    def _max_change(self, before: gtsam.Values, after: gtsam.Values) -> float:
        a = _values_to_array(before, self._n_committed)
        b = _values_to_array(after, self._n_committed)
        shift = np.abs(b[:, :2] - a[:, :2]).max(initial=0.0)
        turn = np.abs(wrap_angle(b[:, 2] - a[:, 2])).max(initial=0.0)
        return float(max(shift, turn))


def _new_isam() -> gtsam.ISAM2:
    parameters = gtsam.ISAM2Params()
    parameters.setRelinearizeThreshold(RELINEARIZE_THRESHOLD)
    parameters.relinearizeSkip = 1
    return gtsam.ISAM2(parameters)


def _lm_parameters() -> gtsam.LevenbergMarquardtParams:
    parameters = gtsam.LevenbergMarquardtParams()
    parameters.setMaxIterations(200)
    parameters.setRelativeErrorTol(1e-12)
    parameters.setAbsoluteErrorTol(1e-12)
    return parameters


def _underconstrained(error: Exception, where: str) -> UnderconstrainedGraphError:
    """Turn GTSAM's IndeterminantLinearSystemException (a RuntimeError) into an error naming the node."""
    match = re.search(r"Symbol: x(\d+)", str(error))
    if match is None:
        return UnderconstrainedGraphError(f"{where} failed: {str(error).strip().splitlines()[0]}")
    node = int(match.group(1))
    return UnderconstrainedGraphError(
        f"{where}: under-constrained pose graph near node x{node} (indeterminant linear system); "
        "check that it has a factor with a finite covariance linking it to the prior",
        (node,),
    )
