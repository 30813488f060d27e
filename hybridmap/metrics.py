"""Accuracy of a simulated run against ground truth: trajectory error and the loop mismatch of Figure 18.

Both compare sensor poses in the map frame, which in simulation is the world frame (the first pose is
given), so no re-alignment of the trajectories is needed. What the map frame cannot know, though, is the
heading error of the first moves made before any wall is in range (odometry alone): the whole map then
sits rotated about the start, internally consistent. :func:`rigid_alignment` (the SE(2) least-squares fit
of the estimated positions onto the true ones, Horn / Umeyama without scale, as the TUM RGB-D benchmark's
ATE and ``evo --align`` do) separates that offset from the map's misregistration.
"""

from __future__ import annotations

import numpy as np

from drivers.se2 import between, transform_points, wrap_angle

__all__ = ["loop_mismatch", "rigid_alignment", "trajectory_error"]


def rigid_alignment(est_xy: np.ndarray, truth_xy: np.ndarray) -> np.ndarray:
    """The rigid motion ``(x, y, theta)`` that maps the estimated positions ``est_xy`` (n, 2) onto the true
    ones ``truth_xy`` with the least sum of squared distances (Umeyama 1991 without scale). Fewer than two
    positions, or all in one place: the translation between the centroids, no rotation."""
    a, b = np.asarray(est_xy, dtype=float).reshape(-1, 2), np.asarray(truth_xy, dtype=float).reshape(-1, 2)
    if len(a) != len(b):
        raise ValueError(f"{len(a)} estimated positions against {len(b)} true ones")
    if not len(a):
        return np.zeros(3)
    ma, mb = a.mean(axis=0), b.mean(axis=0)
    h = (a - ma).T @ (b - mb)  # 2x2 cross-covariance; the best rotation's angle in closed form
    theta = float(np.arctan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])) if np.abs(h).sum() > 1e-12 else 0.0
    c, s = np.cos(theta), np.sin(theta)
    t = mb - np.array([[c, -s], [s, c]]) @ ma
    return np.array([t[0], t[1], theta])


def trajectory_error(est: np.ndarray, truth: np.ndarray, fit: np.ndarray | None = None) -> dict[str, float]:
    """Absolute trajectory error: RMSE and maximum of the position error, the last pose's error, and the
    RMSE of the heading error (deg), in the map frame; and the RMSE after :func:`rigid_alignment`
    (``ate_aligned_rmse_m``, the misregistration without the frame's offset) with that alignment's
    rotation (``alignment_deg``); ``fit``: that alignment when the caller has it already."""
    est, truth = np.asarray(est, dtype=float), np.asarray(truth, dtype=float)
    d = np.hypot(*(est[:, :2] - truth[:, :2]).T)
    dth = np.abs(wrap_angle(est[:, 2] - truth[:, 2]))
    if not len(d):
        return {
            "ate_rmse_m": 0.0,
            "ate_max_m": 0.0,
            "final_error_m": 0.0,
            "rot_rmse_deg": 0.0,
            "ate_aligned_rmse_m": 0.0,
            "alignment_deg": 0.0,
        }
    fit = rigid_alignment(est[:, :2], truth[:, :2]) if fit is None else fit
    d_aligned = np.hypot(*(transform_points(fit, est[:, :2]) - truth[:, :2]).T)
    return {
        "ate_rmse_m": float(np.sqrt(np.mean(d**2))),
        "ate_max_m": float(d.max()),
        "final_error_m": float(d[-1]),
        "rot_rmse_deg": float(np.degrees(np.sqrt(np.mean(dth**2)))),
        "ate_aligned_rmse_m": float(np.sqrt(np.mean(d_aligned**2))),
        "alignment_deg": float(np.degrees(fit[2])),
    }


def loop_mismatch(
    est: np.ndarray, truth: np.ndarray, min_gap: int = 15, radius: float = 1.0
) -> dict[str, float | int | None]:
    """The mismatch where a loop closes (Section 7.2, Figure 18: the polylines of the last views against
    those sensed early in the tour).

    The revisit is the keyframe, at least ``min_gap`` keyframes after the first one, whose true position
    is nearest to the first keyframe's (within ``radius`` m). The mismatch is the error of the estimated
    relative pose between the two, ``between(est_0, est_j)`` against ``between(true_0, true_j)``: how far
    the walls seen on return are drawn from the same walls seen at the start. Unlike the absolute error
    it does not count drift along a featureless corridor that no map could reveal.

    Returns ``{"revisit": j, "mismatch_m": ..., "mismatch_deg": ...}``, with ``revisit = -1`` and None
    figures (JSON null) when the trajectory never comes back.
    """
    est, truth = np.asarray(est, dtype=float), np.asarray(truth, dtype=float)
    later = np.arange(min_gap, len(truth))
    none = {"revisit": -1, "mismatch_m": None, "mismatch_deg": None}
    if not len(later):
        return none
    d = np.hypot(*(truth[later, :2] - truth[0, :2]).T)
    if d.min() > radius:
        return none
    j = int(later[np.argmin(d)])
    e = between(est[0], est[j]) - between(truth[0], truth[j])
    return {
        "revisit": j,
        "mismatch_m": float(np.hypot(e[0], e[1])),
        "mismatch_deg": float(np.degrees(abs(wrap_angle(e[2])))),
    }
