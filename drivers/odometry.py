"""Odometry motion model: ``sample_motion_model_odometry`` of Thrun, Burgard & Fox, *Probabilistic
Robotics* (2005), Table 5.6.

An increment ``delta = (dx, dy, dtheta)`` in the frame of the start pose is decomposed into a rotation
``rot1``, a translation ``trans`` and a rotation ``rot2``; each part is perturbed by zero-mean Gaussian
noise with variance

    var(rot1)  = alpha1 * rot1^2 + alpha2 * trans^2
    var(trans) = alpha3 * trans^2 + alpha4 * (rot1^2 + rot2^2)
    var(rot2)  = alpha1 * rot2^2 + alpha2 * trans^2

Units: ``alpha1`` rad^2/rad^2, ``alpha2`` rad^2/m^2, ``alpha3`` m^2/m^2, ``alpha4`` m^2/rad^2. The defaults
describe a decent indoor differential drive: 5 % of each rotation (alpha1 = 0.05^2), 0.01 rad of heading
per metre driven (alpha2 = 0.01^2), 2 % of the distance (alpha3 = 0.02^2) and 1 cm per radian turned
(alpha4 = 0.01^2), all as one standard deviation.

This is the motion noise the paper's Section 5.3 alignment (ALIGN) has to correct, and whose first-order
covariance a pose graph uses as the odometry factor's noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.se2 import wrap_angle

_TINY_TRANS = 1e-9  # below this translation, rot1 is undefined and taken as 0


@dataclass(frozen=True)
class OdometryModel:
    """Thrun et al.'s odometry model with noise parameters ``alpha1..alpha4`` (units in the module doc).

    ``min_std`` (m, m, rad) is a floor added to :meth:`covariance` only, so that the covariance of a
    zero or tiny increment stays positive definite when used as a factor's noise model."""

    alpha1: float = 0.05**2
    alpha2: float = 0.01**2
    alpha3: float = 0.02**2
    alpha4: float = 0.01**2
    min_std: tuple[float, float, float] = (1e-3, 1e-3, 1e-3)

    def __post_init__(self) -> None:
        for k in ("alpha1", "alpha2", "alpha3", "alpha4"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{k} must be >= 0, got {v}")
        m = np.asarray(self.min_std, dtype=float)
        if m.shape != (3,) or not (np.isfinite(m).all() and (m >= 0).all()):
            raise ValueError(f"min_std must be three numbers >= 0 (m, m, rad), got {self.min_std}")

    @classmethod
    def noiseless(cls) -> OdometryModel:
        return cls(0.0, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0))

    @property
    def is_noiseless(self) -> bool:
        return self.alpha1 == self.alpha2 == self.alpha3 == self.alpha4 == 0.0

    # -- decomposition --------------------------------------------------------------------------------

    @staticmethod
    def decompose(delta: Any) -> tuple[float, float, float]:
        """``(rot1, trans, rot2)`` of an increment ``(dx, dy, dtheta)`` given in the start frame.

        A motion backwards (its direction more than pi/2 off the heading) is a negative ``trans`` with
        ``rot1`` within +-pi/2, as ROS amcl's odometry model and ``slam.pose_tracker`` take it: a robot
        that reverses 2 mm has not turned by pi and back, whose variance (alpha1 pi^2, twice) would be a
        heading spread of 0.22 rad."""
        dx, dy, dth = (float(v) for v in delta)
        trans = float(np.hypot(dx, dy))
        rot1 = float(np.arctan2(dy, dx)) if trans > _TINY_TRANS else 0.0
        if abs(rot1) > np.pi / 2:
            rot1, trans = float(wrap_angle(rot1 - np.pi)), -trans
        rot2 = float(wrap_angle(dth - rot1))
        return rot1, trans, rot2

    @staticmethod
    def compose_motion(rot1: float, trans: float, rot2: float) -> np.ndarray:
        """The increment ``(dx, dy, dtheta)`` (start frame) of turning ``rot1``, driving ``trans`` (negative:
        backwards), turning ``rot2``."""
        return np.array([trans * np.cos(rot1), trans * np.sin(rot1), float(wrap_angle(rot1 + rot2))])

    def variances(self, rot1: float, trans: float, rot2: float) -> np.ndarray:
        """Variances of (rot1, trans, rot2) (rad^2, m^2, rad^2)."""
        return np.array(
            [
                self.alpha1 * rot1**2 + self.alpha2 * trans**2,
                self.alpha3 * trans**2 + self.alpha4 * (rot1**2 + rot2**2),
                self.alpha1 * rot2**2 + self.alpha2 * trans**2,
            ]
        )

    # -- sampling and covariance ------------------------------------------------------------------------

    def sample_decomposed(self, rot1: float, trans: float, rot2: float, rng: Any) -> np.ndarray:
        """Noisy ``(rot1, trans, rot2)`` (Table 5.6). Always draws three normals, so the random stream
        does not depend on the motion."""
        rng = np.random.default_rng(rng)
        z = rng.standard_normal(3)
        return np.array([rot1, trans, rot2]) + np.sqrt(self.variances(rot1, trans, rot2)) * z

    def sample(self, delta: Any, rng: Any) -> np.ndarray:
        """A noisy version of the commanded increment ``delta`` (start frame): what the robot really did."""
        r1, tr, r2 = self.sample_decomposed(*self.decompose(delta), rng)
        return self.compose_motion(r1, tr, r2)

    def covariance(self, delta: Any, frame: str = "end", floor: bool = True) -> np.ndarray:
        """First-order 3x3 covariance of the increment ``delta`` (plus the ``min_std`` floor if ``floor``).

        ``frame="end"`` (default): of the error ``xi`` in ``noisy = delta * Exp(xi)``, i.e. in the robot
        frame at the END of the increment: the convention of a GTSAM ``BetweenFactorPose2`` noise model
        (``measured = delta``, the odometry; the truth is ``measured * Exp(xi)``).
        ``frame="start"``: of ``(dx, dy, dtheta)`` themselves, in the robot frame at the start."""
        return self.decomposed_covariance(*self.decompose(delta), frame=frame, floor=floor)

    def decomposed_covariance(
        self, rot1: float, trans: float, rot2: float, frame: str = "end", floor: bool = True
    ) -> np.ndarray:
        """:meth:`covariance` of the motion ``(rot1, trans, rot2)`` as made (Table 5.6's variances of the
        turns as commanded: a turn by more than pi is not the wrapped increment's, whose variance it
        would understate; a full turn's is not zero)."""
        J = np.array(
            [
                [-trans * np.sin(rot1), np.cos(rot1), 0.0],
                [trans * np.cos(rot1), np.sin(rot1), 0.0],
                [1.0, 0.0, 1.0],
            ]
        )
        cov = J @ np.diag(self.variances(rot1, trans, rot2)) @ J.T
        if frame == "end":
            th = rot1 + rot2
            c, s = np.cos(th), np.sin(th)
            A = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
            cov = A @ cov @ A.T
        elif frame != "start":
            raise ValueError(f"frame must be 'end' or 'start', got {frame!r}")
        return cov + np.diag(np.square(self.min_std)) if floor else cov


def pose2_adjoint(pose: Any) -> np.ndarray:
    """Adjoint of a planar pose (x, y, theta) acting on tangent vectors (x, y, theta), as GTSAM's
    ``Pose2.AdjointMap``: ``T Exp(xi) T^-1 = Exp(Ad_T xi)``."""
    x, y, th = (float(v) for v in pose)
    c, s = np.cos(th), np.sin(th)
    return np.array([[c, -s, y], [s, c, -x], [0.0, 0.0, 1.0]])


def compose_covariance(cov_a: np.ndarray, delta_b: Any, cov_b: np.ndarray) -> np.ndarray:
    """Covariance (end-frame convention) of the chained increment ``A * B`` from those of ``A`` and ``B``
    (independent errors, first order): ``Ad(B^-1) cov_a Ad(B^-1)^T + cov_b``."""
    bx, by, bt = (float(v) for v in delta_b)
    c, s = np.cos(bt), np.sin(bt)
    inv_b = np.array([-c * bx - s * by, s * bx - c * by, -bt])
    ad = pose2_adjoint(inv_b)
    return ad @ np.asarray(cov_a) @ ad.T + np.asarray(cov_b)
