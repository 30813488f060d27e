"""Accuracy of a simulated run against ground truth: trajectory error and the loop mismatch of Figure 18.

Both compare sensor poses in the map frame, which in simulation is the world frame (the first pose is
given), so no re-alignment of the trajectories is needed.
"""

from __future__ import annotations

import numpy as np

from drivers.se2 import between, wrap_angle

__all__ = ["loop_mismatch", "trajectory_error"]


def trajectory_error(est: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """Absolute trajectory error: RMSE and maximum of the position error, the last pose's error, and the
    RMSE of the heading error (deg)."""
    est, truth = np.asarray(est, dtype=float), np.asarray(truth, dtype=float)
    d = np.hypot(*(est[:, :2] - truth[:, :2]).T)
    dth = np.abs(wrap_angle(est[:, 2] - truth[:, 2]))
    if not len(d):
        return {"ate_rmse_m": 0.0, "ate_max_m": 0.0, "final_error_m": 0.0, "rot_rmse_deg": 0.0}
    return {
        "ate_rmse_m": float(np.sqrt(np.mean(d**2))),
        "ate_max_m": float(d.max()),
        "final_error_m": float(d[-1]),
        "rot_rmse_deg": float(np.degrees(np.sqrt(np.mean(dth**2)))),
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
