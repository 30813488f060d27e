"""Pose tracking between sensing positions: unscented Kalman filters on (x, y, theta).

Odometry increments ``u`` (the motion in the robot's frame at the previous reading, ``x <- x * u`` as in
``drivers.se2.compose``) arrive at odometry rate and are predicted through the UKF; the process noise is the
increment's covariance (``odometry_covariance``) carried into the map frame. An ALIGN result updates the
filter as a direct measurement of the pose with ALIGN's covariance.

Two filters run side by side:

* ``map`` filter: the pose in the map frame; ALIGN updates it and it gives ALIGN its prior (``align_prior``).
* ``relative`` filter: the pose relative to the last keyframe. ``mark_keyframe()`` returns its mean and
  covariance -- the relative motion and its covariance, i.e. the odometry factor between the two keyframes
  -- and restarts it at the identity with zero covariance. It only ever sees odometry (never ALIGN), so the
  pose graph does not count ALIGN's information twice.

Public covariances follow GTSAM's convention (tangent space at the pose, body frame). Inside the filters the
state is the map-frame vector (x, y, theta); the two are related by ``G = blockdiag(R(theta), 1)``:
``cov_vector = G cov_body G^T`` (first order). Angles are wrapped in the sigma points, means, residuals and
state updates, so a robot turning through +-pi never sees a 2 pi error.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from drivers.se2 import compose, wrap_angle

SIGMA_ALPHA, SIGMA_BETA, SIGMA_KAPPA = 0.5, 2.0, 0.0  # Merwe scaled sigma points for n = 3 (weights -3..)


def body_to_vector_covariance(cov, theta: float) -> np.ndarray:
    """Covariance in the body-frame tangent at a pose of heading theta -> covariance of (x, y, theta)."""
    g = _frame_rotation(theta)
    return g @ np.asarray(cov, dtype=float) @ g.T


def vector_to_body_covariance(cov, theta: float) -> np.ndarray:
    """Inverse of ``body_to_vector_covariance``."""
    g = _frame_rotation(theta)
    return g.T @ np.asarray(cov, dtype=float) @ g


def odometry_covariance(increment, alphas) -> np.ndarray:
    """Covariance (GTSAM body-frame convention at ``increment``) of an odometry increment.

    Thrun's odometry motion model (Probabilistic Robotics, Table 5.6): the increment is a first rotation
    ``rot1``, a translation ``trans`` and a second rotation ``rot2`` with independent errors. Here the
    variances are linear in the motion, so the covariance accumulated over a path does not depend on the
    odometry rate:

        var(rot1)  = a1 |rot1| + a2 |trans|         (rad^2)
        var(trans) = a3 |trans| + a4 (|rot1| + |rot2|)  (m^2)
        var(rot2)  = a1 |rot2| + a2 |trans|         (rad^2)

    ``alphas = (a1 [rad^2/rad], a2 [rad^2/m], a3 [m^2/m], a4 [m^2/rad])``. Backward motion uses a negative
    ``trans`` (rot1 within +-pi/2). The (rot1, trans, rot2) covariance is mapped to (dx, dy, dtheta) by the
    Jacobian of ``dx = trans cos(rot1), dy = trans sin(rot1), dtheta = rot1 + rot2``.
    """
    dx, dy, dtheta = np.asarray(increment, dtype=float)
    a1, a2, a3, a4 = alphas
    rot1, trans = np.arctan2(dy, dx), np.hypot(dx, dy)
    if abs(rot1) > np.pi / 2:  # driving backwards
        rot1, trans = float(wrap_angle(rot1 - np.pi)), -trans
    rot2 = float(wrap_angle(dtheta - rot1))
    variances = np.array(
        [
            a1 * abs(rot1) + a2 * abs(trans),
            a3 * abs(trans) + a4 * (abs(rot1) + abs(rot2)),
            a1 * abs(rot2) + a2 * abs(trans),
        ]
    )
    c, s = np.cos(rot1), np.sin(rot1)
    jacobian = np.array([[-trans * s, c, 0.0], [trans * c, s, 0.0], [1.0, 0.0, 1.0]])
    return vector_to_body_covariance(jacobian @ np.diag(variances) @ jacobian.T, dtheta)


class PoseTracker:
    """Map-frame pose between sensing positions, and the odometry since the last keyframe."""

    def __init__(self, initial_pose, initial_covariance):
        """Start at ``initial_pose`` (map frame) with ``initial_covariance`` (GTSAM body-frame convention)."""
        self._map = _se2_ukf(initial_pose, initial_covariance)
        self._relative = _se2_ukf(np.zeros(3), np.zeros((3, 3)))

    @property
    def pose(self) -> np.ndarray:
        """Map-frame pose estimate (x, y, theta)."""
        return self._map.x.copy()

    @property
    def covariance(self) -> np.ndarray:
        """Covariance of ``pose`` (GTSAM body-frame convention)."""
        return vector_to_body_covariance(self._map.P, self._map.x[2])

    def align_prior(self) -> tuple[np.ndarray, np.ndarray]:
        """Prior for ALIGN: (pose, covariance), GTSAM body-frame convention."""
        return self.pose, self.covariance

    def predict(self, increment, covariance) -> None:
        """Odometry increment (robot frame) with its covariance (body-frame at the increment)."""
        increment = np.asarray(increment, dtype=float)
        for ukf in (self._map, self._relative):
            heading_after = ukf.x[2] + increment[2]
            ukf.Q = body_to_vector_covariance(covariance, heading_after)
            ukf.predict(increment=increment)
            ukf.P = _symmetric(ukf.P)

    def update_pose(self, pose, covariance) -> None:
        """ALIGN measurement: sensor pose in the map frame, covariance in the body frame at that pose."""
        pose = np.asarray(pose, dtype=float)
        measurement_noise = body_to_vector_covariance(covariance, pose[2])
        # filterpy's update works on the sigma points of the last predict(): after an update or a
        # reset without a predict since, those no longer describe (x, P), and a second update would
        # fuse against the old distribution (measured: a heading 9 deg off and a negative variance)
        self._map.sigmas_f = self._map.points_fn.sigma_points(self._map.x, self._map.P)
        self._map.update(pose, R=measurement_noise)
        self._map.P = _symmetric(self._map.P)

    def relative_motion(self) -> tuple[np.ndarray, np.ndarray]:
        """Odometry since the last keyframe: (delta, covariance), as a BetweenFactorPose2 wants them."""
        delta = self._relative.x.copy()
        return delta, vector_to_body_covariance(self._relative.P, delta[2])

    def mark_keyframe(self) -> tuple[np.ndarray, np.ndarray]:
        """Close the segment at a sensing position: return ``relative_motion()`` and restart it."""
        delta, covariance = self.relative_motion()
        self._relative.x = np.zeros(3)
        self._relative.P = np.zeros((3, 3))
        return delta, covariance

    def reset(self, pose, covariance) -> None:
        """Re-anchor the map filter, e.g. on the pose graph's estimate and marginal of the newest node."""
        pose = np.asarray(pose, dtype=float)
        self._map.x = np.array([pose[0], pose[1], wrap_angle(pose[2])])
        self._map.P = body_to_vector_covariance(covariance, pose[2])


# ---------------------------------------------------------------- the UKF on SE(2) vectors
def _se2_ukf(pose, covariance) -> UnscentedKalmanFilter:
    """filterpy UKF on (x, y, theta) whose sigma points, means, residuals and additions wrap theta."""
    points = MerweScaledSigmaPoints(
        3, alpha=SIGMA_ALPHA, beta=SIGMA_BETA, kappa=SIGMA_KAPPA, sqrt_method=_psd_sqrt, subtract=_residual
    )
    ukf = UnscentedKalmanFilter(
        dim_x=3,
        dim_z=3,
        dt=1.0,  # unused: the motion is the odometry increment
        hx=_measure_pose,
        fx=_apply_increment,
        points=points,
        x_mean_fn=_pose_mean,
        z_mean_fn=_pose_mean,
        residual_x=_residual,
        residual_z=_residual,
        state_add=_add,
    )
    pose = np.asarray(pose, dtype=float)
    ukf.x = np.array([pose[0], pose[1], wrap_angle(pose[2])])
    ukf.P = body_to_vector_covariance(covariance, pose[2])
    return ukf


def _apply_increment(x, dt, increment):
    """Process model: x * u."""
    return compose(x, increment)


def _measure_pose(x):
    """ALIGN measures the pose itself."""
    return np.asarray(x, dtype=float)


def _residual(a, b):
    """a - b with the angle wrapped (works row-wise on stacks of states)."""
    d = np.subtract(a, b)
    d[..., 2] = wrap_angle(d[..., 2])
    return d


def _add(x, dx):
    out = np.add(x, dx)
    out[..., 2] = wrap_angle(out[..., 2])
    return out


def _pose_mean(sigmas, weights):
    """Weighted mean with the angle averaged as offsets from the first sigma point (negative weights ok)."""
    sigmas = np.asarray(sigmas, dtype=float)
    mean = weights @ sigmas
    reference = sigmas[0, 2]
    mean[2] = wrap_angle(reference + weights @ wrap_angle(sigmas[:, 2] - reference))
    return mean


def _psd_sqrt(p):
    """Symmetric square root (rows usable as sigma offsets) that tolerates a singular or zero covariance."""
    eigenvalues, eigenvectors = np.linalg.eigh(_symmetric(p))
    return (eigenvectors * np.sqrt(np.clip(eigenvalues, 0.0, None))) @ eigenvectors.T


def _symmetric(p):
    return 0.5 * (p + p.T)


def _frame_rotation(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
