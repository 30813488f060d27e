"""Loop closures: which earlier sensing positions to try, and when an alignment against one counts.

The paper aligns each view only with the model built so far and never revisits a transform (Section 5.3;
Section 7.2, Figure 18). A loop closure aligns the current view with the part of the map seen from an
earlier node and, if ALIGN's outcome passes the overlap and residual checks below, adds a robust ``loop``
factor between the two nodes (``PoseGraph.add_loop_closure``). ALIGN itself is injected as a callable, so
this module needs neither the scan matcher nor the map.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from drivers.se2 import between, rotation

CovarianceSource = Sequence[np.ndarray] | np.ndarray | Callable[[int, int], np.ndarray]


@dataclass(frozen=True)
class LoopCandidate:
    """An earlier node worth aligning with: its index, estimated distance and the widened search radius."""

    node: int
    distance: float
    radius: float


def loop_closure_candidates(
    estimate: np.ndarray,
    current: int,
    covariances: CovarianceSource,
    search_radius: float,
    exclude_recent: int = 10,
    n_sigma: float = 3.0,
    max_distance: float | None = None,
    limit: int | None = None,
    max_queries: int | None = None,
) -> list[LoopCandidate]:
    """Earlier nodes whose estimated position may lie within ``search_radius`` of node ``current``.

    The radius is widened by the uncertainty of the relative position: ``search_radius + n_sigma *
    sqrt(largest eigenvalue of cov(p_j - p_i))``. ``covariances`` is either the per-node marginal covariances
    (n, 3, 3) in GTSAM's body-frame convention -- then cov(p_j - p_i) is taken as the sum of the two
    map-frame position blocks, ignoring their correlation (conservative along a chain) -- or a callable
    ``(i, j) -> 2x2`` map-frame covariance of p_j - p_i, such as ``PoseGraph.relative_position_covariance``.
    The ``exclude_recent`` nodes before ``current`` (already tied to it by odometry and ALIGN) are skipped,
    and so are nodes farther than ``max_distance`` (when given), whose covariance is then never queried:
    on a long graph the joint marginals are the expensive part.
    Candidates are sorted by estimated distance. With ``limit``, only the ``limit`` nearest are returned
    and nodes are examined nearest first, so the covariance (the expensive part) is queried only for those
    examined beyond ``search_radius`` (a node within it is a candidate whatever its spread); with
    ``max_queries`` the search gives up after that many covariance queries (the nearest nodes are the
    likeliest candidates: a long graph then costs O(1) queries per step, not O(k)).
    """
    estimate = np.asarray(estimate, dtype=float).reshape(-1, 3)
    if not 0 <= current < len(estimate):
        raise ValueError(f"current node {current} is not in an estimate of {len(estimate)} nodes")
    relative_cov = _relative_position_covariance(estimate, covariances)
    older = np.arange(max(0, current - exclude_recent))
    dist = np.hypot(*(estimate[older, :2] - estimate[current, :2]).T)
    order = np.argsort(dist, kind="stable")
    if max_distance is not None:
        order = order[dist[order] <= max_distance]
    candidates = []
    queries = 0
    for k in order:
        i, distance = int(older[k]), float(dist[k])
        if distance <= search_radius and limit is not None:
            radius = search_radius  # a candidate whatever its spread: no covariance needed
        else:
            if max_queries is not None and queries >= max_queries:
                break
            queries += 1
            spread = float(np.sqrt(max(np.linalg.eigvalsh(relative_cov(i, current)).max(), 0.0)))
            radius = search_radius + n_sigma * spread
        if distance <= radius:
            candidates.append(LoopCandidate(i, distance, radius))
            if limit is not None and len(candidates) >= limit:
                break
    return candidates


def _relative_position_covariance(estimate: np.ndarray, covariances: CovarianceSource):
    if callable(covariances):
        return lambda i, j: np.asarray(covariances(i, j), dtype=float)
    marginals = np.asarray(covariances, dtype=float)
    if marginals.shape != (len(estimate), 3, 3):
        raise ValueError(f"expected ({len(estimate)}, 3, 3) marginal covariances, got {marginals.shape}")

    def map_frame_position(k: int) -> np.ndarray:
        r = rotation(estimate[k, 2])
        return r @ marginals[k, :2, :2] @ r.T

    return lambda i, j: map_frame_position(i) + map_frame_position(j)


class AlignOutcome(Protocol):
    """What the verifier reads from an alignment (``slam.align.AlignResult`` has these fields)."""

    ok: bool
    pose: np.ndarray  # sensor pose of the current node in the map frame
    covariance: np.ndarray  # GTSAM body-frame convention at ``pose``
    matched_length: float
    residual: float


@dataclass(frozen=True)
class LoopClosure:
    """An accepted loop closure: the measurement of x_i^-1 x_j and its covariance."""

    i: int
    j: int
    delta: np.ndarray
    covariance: np.ndarray
    matched_length: float
    residual: float


@dataclass(frozen=True)
class LoopClosureVerifier:
    """Accept or reject an alignment of the current view (node j) against the map seen from node i.

    ``align(i, j)`` is injected; it aligns node j's view with the map around node i, built with node i at
    the pose later passed as ``anchor_pose``, and returns an ``AlignOutcome``. Acceptance (all must hold):

    * ``ok`` -- ALIGN itself found a transform;
    * ``matched_length >= min_matched_length`` -- the overlap (metres of matched solid curve) the paper
      requires of ALIGN (Sections 4.1-4.2, the zeta(q) threshold), stricter here than for consecutive
      views since a false loop closure costs more than a missed one;
    * ``residual <= max_residual`` -- RMS distance (m) between matched segments after alignment;
    * not ``degenerate`` when ``reject_degenerate`` (a corridor alone cannot place a loop along its axis);
    * a finite, symmetric positive-definite covariance.
    """

    align: Callable[[int, int], AlignOutcome]
    min_matched_length: float = 4.0
    max_residual: float = 0.05
    reject_degenerate: bool = True

    def accept(self, outcome: AlignOutcome) -> tuple[bool, str]:
        """(accepted, reason) for an alignment outcome."""
        if not outcome.ok:
            return False, f"alignment failed: {getattr(outcome, 'reason', '') or 'no transform'}"
        if outcome.matched_length < self.min_matched_length:
            return False, f"overlap {outcome.matched_length:.2f} m < {self.min_matched_length:.2f} m"
        if outcome.residual > self.max_residual:
            return False, f"residual {outcome.residual:.3f} m > {self.max_residual:.3f} m"
        if self.reject_degenerate and getattr(outcome, "degenerate", False):
            return False, "degenerate alignment (e.g. a featureless corridor)"
        cov = np.asarray(outcome.covariance, dtype=float)
        if (
            cov.shape != (3, 3)
            or not np.all(np.isfinite(cov))
            or np.linalg.eigvalsh(0.5 * (cov + cov.T)).min() <= 0
        ):
            return False, "covariance is not finite positive-definite"
        return True, "accepted"

    def measurement(self, anchor_pose, outcome: AlignOutcome) -> tuple[np.ndarray, np.ndarray]:
        """Loop-closure factor (delta, covariance) from an aligned pose of node j.

        ``delta = anchor_pose^-1 * outcome.pose`` (node j seen from node i). ALIGN's covariance is on a
        right (body-frame) perturbation of node j's pose, which is the same perturbation of ``delta``, so it
        is passed on unchanged.
        """
        delta = between(np.asarray(anchor_pose, dtype=float), np.asarray(outcome.pose, dtype=float))
        return delta, np.asarray(outcome.covariance, dtype=float).copy()

    def verify(self, i: int, j: int, anchor_pose) -> tuple[LoopClosure | None, str]:
        """Align node j against the map around node i; (the loop closure or None, the reason)."""
        outcome = self.align(i, j)
        accepted, reason = self.accept(outcome)
        if not accepted:
            return None, reason
        delta, covariance = self.measurement(anchor_pose, outcome)
        return LoopClosure(i, j, delta, covariance, outcome.matched_length, outcome.residual), reason
