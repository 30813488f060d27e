"""Point-to-line refinement of a model alignment (Section 5.3, after the segment matcher) and the
information matrix of its least squares.

The segment matcher of Section 5.3 gives a transform from line equations; this module polishes it with the
raw scan points: each point, mapped by the current pose, is paired with the nearest map segment (within
``max_dist``), its residual is its signed distance to that segment's line, and a robust (Cauchy)
Gauss-Newton step updates the pose. Poses are perturbed on the right, ``T <- T * Exp(xi)`` with
``xi = (x, y, theta)`` in the body frame, which is GTSAM's ``Pose2`` convention: the information matrix
returned here is therefore directly the one of a ``Pose2`` factor on the sensor pose.

Directions the points do not constrain (a corridor: the walls are all parallel) are found on the
information matrix made scale-free by a length ``L`` (``theta`` counted as ``L theta`` metres); the steps
are confined to the constrained directions, so the unconstrained one stays where the segment matcher put it
(the prior's value, Section 5.3's "odometric sensing").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from drivers.se2 import compose, transform_points

__all__ = ["IcpResult", "point_to_line_icp", "se2_exp", "split_directions"]


def se2_exp(xi: np.ndarray) -> np.ndarray:
    """``Exp`` of SE(2) for ``xi = (vx, vy, omega)`` (as ``gtsam.Pose2.Expmap``), as a pose (x, y, theta)."""
    vx, vy, w = (float(v) for v in xi)
    if abs(w) < 1e-10:
        return np.array([vx, vy, w])
    s, c = np.sin(w), np.cos(w)
    return np.array([(s * vx - (1 - c) * vy) / w, ((1 - c) * vx + s * vy) / w, w])


def _scale(length: float) -> np.ndarray:
    """``S`` with scale-free coordinates ``xi_n = S^-1 xi = (x, y, L theta)``."""
    return np.diag([1.0, 1.0, 1.0 / length])


def split_directions(info: np.ndarray, length: float, fixed: np.ndarray, ratio: float):
    """Split the scale-free tangent space into constrained and unconstrained directions.

    Args:
        info: (3, 3) information matrix (body-frame tangent, x, y, theta).
        length: the scale ``L`` (m): ``theta`` counts as ``L theta`` metres.
        fixed: (3, k) directions (body-frame tangent) declared unconstrained beforehand (k may be 0).
        ratio: a direction is also unconstrained when its scale-free information is at most ``ratio``
            times the largest.

    Returns:
        (strong (3, s), weak (3, 3 - s)): orthonormal bases in scale-free coordinates, and the scale-free
        information restricted to ``strong``, ``(s,)`` eigenvalues.
    """
    S = _scale(length)
    Hn = S @ info @ S
    Fn = np.linalg.inv(S) @ fixed if fixed.size else np.zeros((3, 0))
    if Fn.shape[1]:
        q, _ = np.linalg.qr(Fn)
        u, _, _ = np.linalg.svd(q)
        W0, B0 = u[:, : Fn.shape[1]], u[:, Fn.shape[1] :]
    else:
        W0, B0 = np.zeros((3, 0)), np.eye(3)
    lam, vec = np.linalg.eigh(B0.T @ Hn @ B0)
    top = max(float(np.linalg.eigvalsh(Hn)[-1]), 0.0)
    weak = lam <= ratio * top
    strong = B0 @ vec[:, ~weak]
    return strong, np.column_stack((W0, B0 @ vec[:, weak])), lam[~weak]


@dataclass(frozen=True)
class IcpResult:
    """Result of :func:`point_to_line_icp`.

    Attributes:
        pose: (3,) refined map-from-scan transform.
        information: (3, 3) ``sum w J^T J`` at ``pose`` (body-frame tangent, x, y, theta; per m^2 of noise).
        sigma: robust-weighted RMS residual (m), the noise estimate.
        residual: plain RMS point-to-line distance of the paired points (m).
        n_pairs: points paired with a map segment.
        length: the scale ``L`` (m) used to compare rotation with translation (RMS range of paired points).
        strong, weak: orthonormal bases (3, s) and (3, 3 - s) of the constrained and unconstrained
            directions in scale-free coordinates ``(x, y, L theta)``; the first ``n_fixed`` columns of
            ``weak`` span the caller's ``fixed_directions``.
        n_fixed: number of caller-fixed directions.
        iterations: Gauss-Newton iterations run.
    """

    pose: np.ndarray
    information: np.ndarray
    sigma: float
    residual: float
    n_pairs: int
    length: float
    strong: np.ndarray
    weak: np.ndarray
    n_fixed: int
    iterations: int


@dataclass(frozen=True)
class _Pairing:
    """How scan points may pair with map segments."""

    max_dist: float  # metres from the point to the segment
    directions: np.ndarray | None  # (k, 2) scan-frame surface direction at each point, or None: any segment
    cos_tol: float  # |cos| of the largest angle between the point's surface and the segment
    oriented: bool  # directions must also point the same way (free space on the same side)
    along: np.ndarray  # (j, 2) map-frame directions fixed by the caller (the walls of a parallel case)
    cross_sin: float  # with ``along``: segments more than asin(cross_sin) from parallel to it are not used
    tree: shapely.STRtree | None = None  # the segments' bounding boxes grown by ``max_dist`` (``_boxes``)


#: the boxes of :func:`_boxes` are grown by this much (m) beyond ``max_dist``, far above the roundoff of a
#: point-to-segment distance, so that no pair within ``max_dist`` is missed
_BOX_PAD = 1e-6


def _boxes(seg: np.ndarray, max_dist: float) -> shapely.STRtree | None:
    """STRtree over the segments' bounding boxes grown by ``max_dist``: a point farther out of a segment's
    box lies farther than ``max_dist`` from it (None when ``max_dist`` is not finite)."""
    if not np.isfinite(max_dist) or len(seg) == 0:
        return None
    grow = max(float(max_dist), 0.0) + _BOX_PAD
    lo, hi = seg.min(axis=1) - grow, seg.max(axis=1) + grow
    return shapely.STRtree(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))


def _pair(points: np.ndarray, pose: np.ndarray, seg: np.ndarray, how: _Pairing):
    """Nearest compatible map segment of each mapped point: (mask, residual to its line, map-frame normal).

    A segment is compatible when it runs along the point's own surface (within the angle tolerance, same
    way when oriented): near a corner a point of one wall is never paired with the other wall, whose line
    would pull the pose along the first wall.

    With ``how.tree`` only the (point, segment) pairs whose grown box holds the point are measured (every
    pair within ``max_dist`` is among them), with the same arithmetic as :func:`_pair_dense`, which measures
    all of them: the pairs, residuals and normals of the points within ``max_dist`` are the same bit for bit
    (the residual and normal of the other points, which the mask drops, may differ).
    """
    if how.tree is None:
        return _pair_dense(points, pose, seg, how)
    q = transform_points(pose, points)
    a, b = seg[:, 0], seg[:, 1]
    ab = b - a
    L2 = np.maximum((ab * ab).sum(-1), 1e-24)
    pi, pj = how.tree.query(shapely.points(q))  # box overlap
    rel = q[pi] - a[pj]
    abj = ab[pj]
    t = np.clip((rel * abj).sum(-1) / L2[pj], 0.0, 1.0)
    gap = rel - t[:, None] * abj
    dist = np.hypot(gap[:, 0], gap[:, 1])
    if np.isnan(dist).any():  # argmin's rule for NaN (the first NaN wins) is the dense one's
        return _pair_dense(points, pose, seg, how)
    if how.directions is not None:
        c, s = np.cos(pose[2]), np.sin(pose[2])
        dp = how.directions @ np.array([[c, s], [-s, c]])  # rows R d
        cos = (dp @ ab.T)[pi, pj] / np.sqrt(L2)[pj]  # the dense product, so the same bits
        compatible = cos >= how.cos_tol if how.oriented else np.abs(cos) >= how.cos_tol
        dist = np.where(compatible, dist, np.inf)
    # per point, the nearest pair, the lowest segment index among equals (as argmin)
    order = np.lexsort((pj, dist, pi))
    head = order[np.r_[True, pi[order[1:]] != pi[order[:-1]]]] if order.size else order
    j = np.zeros(q.shape[0], dtype=np.int64)
    best = np.full(q.shape[0], np.inf)
    j[pi[head]] = pj[head]
    best[pi[head]] = dist[head]
    ok = best <= how.max_dist
    return _residuals(q, a, ab, L2, j, ok, how)


def _pair_dense(points: np.ndarray, pose: np.ndarray, seg: np.ndarray, how: _Pairing):
    """:func:`_pair` over every (point, segment) pair (the reference; O(points x segments))."""
    q = transform_points(pose, points)
    a, b = seg[:, 0], seg[:, 1]
    ab = b - a
    L2 = np.maximum((ab * ab).sum(-1), 1e-24)
    rel = q[:, None, :] - a[None, :, :]
    t = np.clip((rel * ab).sum(-1) / L2, 0.0, 1.0)
    gap = rel - t[..., None] * ab
    dist = np.hypot(gap[..., 0], gap[..., 1])
    if how.directions is not None:
        c, s = np.cos(pose[2]), np.sin(pose[2])
        dp = how.directions @ np.array([[c, s], [-s, c]])  # rows R d
        cos = (dp @ ab.T) / np.sqrt(L2)[None, :]
        compatible = cos >= how.cos_tol if how.oriented else np.abs(cos) >= how.cos_tol
        dist = np.where(compatible, dist, np.inf)
    j = np.argmin(dist, axis=1)
    rows = np.arange(q.shape[0])
    ok = dist[rows, j] <= how.max_dist
    return _residuals(q, a, ab, L2, j, ok, how)


def _residuals(q, a, ab, L2, j, ok, how: _Pairing):
    """For each map-frame point ``q`` paired with segment ``j``: the pair mask ``ok`` (less, in the parallel
    case, the segments across the fixed walls), the signed point-to-line residual and the line's normal."""
    d = ab[j] / np.sqrt(L2[j])[:, None]
    nrm = np.column_stack((-d[:, 1], d[:, 0]))
    r = np.einsum("ij,ij->i", nrm, q - a[j])
    if how.along.size:  # parallel case: only the parallel walls, cross features would pull the rotation
        ok &= (np.abs(nrm @ how.along.T) <= how.cross_sin).all(axis=1)
    return ok, r, nrm


def _system(points, pose, seg, how: _Pairing, scale: float):
    ok, r, nrm = _pair(points, pose, seg, how)
    p, r, nrm = points[ok], r[ok], nrm[ok]
    c, s = np.cos(pose[2]), np.sin(pose[2])
    nb = np.column_stack((c * nrm[:, 0] + s * nrm[:, 1], -s * nrm[:, 0] + c * nrm[:, 1]))  # R^T n
    J = np.column_stack((nb, p[:, 0] * nb[:, 1] - p[:, 1] * nb[:, 0]))
    w = 1.0 / (1.0 + (r / scale) ** 2)  # Cauchy weights
    return J, r, w, p


def point_to_line_icp(
    points: np.ndarray,
    map_segments: np.ndarray,
    init_pose: np.ndarray,
    *,
    directions: np.ndarray | None = None,
    angle_tol: float = float(np.deg2rad(10.0)),
    oriented: bool = True,
    fixed_directions: np.ndarray | None = None,
    parallel_tol: float = float(np.deg2rad(20.0)),
    iterations: int = 10,
    max_dist: float = 0.1,
    robust_scale: float = 0.03,
    degenerate_ratio: float = 1e-3,
    tol: float = 1e-7,
) -> IcpResult:
    """Robust point-to-line ICP of scan-frame ``points`` (k, 2) against ``map_segments`` (m, 2, 2).

    Each iteration re-pairs the points, solves the weighted Gauss-Newton system in the constrained
    directions only, and applies ``pose <- pose * Exp(step)``; it stops after ``iterations`` or when the step
    is below ``tol``. The returned information matrix and residuals are evaluated at the final pose.

    Args:
        points: (k, 2) scan-frame points.
        map_segments: (m, 2, 2) map-frame segments.
        init_pose: (3,) starting map-from-scan pose.
        directions: (k, 2) unit direction of the scan surface at each point (scan frame, oriented like the
            segments); a point pairs only with segments within ``angle_tol`` of it. None: any segment.
        angle_tol, oriented: see ``directions``.
        fixed_directions: (j, 2) MAP-frame translation directions the caller found unconstrained
            (Section 5.3's parallel case): the pose does not move along them, and only map segments
            within ``parallel_tol`` of parallel to them are used (a stray cross feature, too small to
            fix the position along the walls, would otherwise bias the rotation).
        iterations, tol: Gauss-Newton stopping rule.
        max_dist: largest point-to-segment distance of a pair (m).
        robust_scale: Cauchy kernel scale (m).
        degenerate_ratio: see :func:`split_directions`.
    """
    pose = np.asarray(init_pose, dtype=float).copy()
    seg = np.asarray(map_segments, dtype=float).reshape(-1, 2, 2)
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    dirs = None if directions is None else np.asarray(directions, dtype=float).reshape(-1, 2)
    fixed_map = np.zeros((0, 2)) if fixed_directions is None else np.asarray(fixed_directions, float)
    fixed_map = fixed_map.reshape(-1, 2)
    how = _Pairing(
        max_dist,
        dirs,
        float(np.cos(angle_tol)),
        oriented,
        fixed_map,
        float(np.sin(parallel_tol)),
        _boxes(seg, max_dist),
    )

    def fixed_body(theta: float) -> np.ndarray:  # map-frame translation directions -> body tangent (3, k)
        c, s = np.cos(theta), np.sin(theta)
        d = fixed_map @ np.array([[c, -s], [s, c]])  # rows R^T e
        return np.column_stack((d, np.zeros(len(d)))).T

    it = 0
    for it in range(1, iterations + 1):  # noqa: B007 (it is reported)
        J, r, w, p = _system(pts, pose, seg, how, robust_scale)
        if r.size < 3:
            break
        length = max(float(np.sqrt((p * p).sum(1).mean())), 0.1)
        H = (J * w[:, None]).T @ J
        g = -(J * w[:, None]).T @ r
        strong, _, lam = split_directions(H, length, fixed_body(pose[2]), degenerate_ratio)
        S = _scale(length)
        step = S @ (strong @ ((strong.T @ (S @ g)) / lam))
        pose = compose(pose, se2_exp(step))
        if np.abs(step).max() < tol:
            break
    J, r, w, p = _system(pts, pose, seg, how, robust_scale)
    if r.size == 0:
        return IcpResult(
            pose, np.zeros((3, 3)), np.inf, np.inf, 0, 1.0, np.zeros((3, 0)), np.eye(3), len(fixed_map), it
        )
    length = max(float(np.sqrt((p * p).sum(1).mean())), 0.1)
    H = (J * w[:, None]).T @ J
    strong, weak, _ = split_directions(H, length, fixed_body(pose[2]), degenerate_ratio)
    sigma = float(np.sqrt((w * r * r).sum() / w.sum()))
    residual = float(np.sqrt((r * r).mean()))
    return IcpResult(pose, H, sigma, residual, int(r.size), length, strong, weak, len(fixed_map), it)
