"""A 2-D laser scan, laid out like ROS ``sensor_msgs/LaserScan``.

Conventions (REP 103 / REP 117): angles in radians, counter-clockwise, 0 along the sensor's x axis;
``ranges`` in metres; ``+inf`` means "no return" (nothing detected within ``range_max``, Section 5 of
the paper: surfaces out of range or seen at grazing incidence give no reading). NaN and ``-inf`` (REP
117's "too close") are never stored: drivers turn invalid readings into ``inf`` or a return, or refuse
the input with an error naming the source.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# |angle_min| beyond a turn either way is no beam angle (ROS drivers report [-pi, pi] or [0, 2 pi]): an
# unset field or garbage, whose wrapped direction means nothing (float32 steps are ~1e11 rad at 1e18). The
# 0.01 rad of slack covers float32 rounding of 2 pi and angles summed beam by beam in float32.
MAX_ANGLE = 2 * math.pi + 0.01


class ScanError(ValueError):
    """A scan that cannot be used (empty, NaN ranges, inconsistent sizes, beams spanning more than a turn,
    an ``angle_min`` beyond a turn)."""


@dataclass(frozen=True)
class Scan:
    """One sweep of a polar range sensor, in the sensor frame.

    Attributes:
        ranges: (n,) metres; ``inf`` for no return.
        angle_min: angle of ``ranges[0]`` (rad).
        angle_increment: angle between successive beams (rad, > 0: counter-clockwise order).
        range_max: the sensor's maximum range ``r_max`` (m).
        timestamp: seconds (simulation time or the log's timestamp).
        source: where the scan came from, for error messages (file:line, "simulator", ...).
    """

    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_max: float
    timestamp: float = 0.0
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        r = np.asarray(self.ranges, dtype=float)
        where = f" ({self.source})" if self.source else ""
        if r.ndim != 1 or r.size == 0:
            raise ScanError(f"empty scan{where}: a scan needs at least one beam")
        if np.isnan(r).any():
            bad = int(np.flatnonzero(np.isnan(r))[0])
            raise ScanError(f"NaN range at beam {bad}{where}: use inf for 'no return'")
        if not (np.isfinite(self.angle_increment) and self.angle_increment > 0):
            raise ScanError(f"angle_increment must be > 0{where}, got {self.angle_increment}")
        span = (r.size - 1) * self.angle_increment  # first to last beam; a full circle: 2 pi - increment
        if span > 2 * np.pi + 0.5 * self.angle_increment:
            raise ScanError(
                f"{r.size} beams {self.angle_increment} rad apart span {span:.4f} rad, more than a full "
                f"turn{where}"
            )
        if not np.isfinite(self.angle_min):
            raise ScanError(f"angle_min must be finite{where}, got {self.angle_min}")
        if not abs(self.angle_min) <= MAX_ANGLE:
            raise ScanError(
                f"angle_min must be within a turn of 0 (|angle_min| <= 2 pi + 0.01 rad){where}, got "
                f"{self.angle_min:g}"
            )
        if not np.isfinite(self.timestamp):
            raise ScanError(f"timestamp must be finite{where}, got {self.timestamp}")
        if not (np.isfinite(self.range_max) and self.range_max > 0):
            raise ScanError(f"range_max must be > 0{where}, got {self.range_max}")
        if (r == -np.inf).any():  # REP 117: an object too close to measure, not "no return"
            bad = int(np.flatnonzero(r == -np.inf)[0])
            raise ScanError(
                f"-inf range at beam {bad}{where}: an object closer than the sensor's minimum range; a "
                "driver must map it to a return at range_min or refuse it"
            )
        if (r[np.isfinite(r)] <= 0).any():
            raise ScanError(f"non-positive range{where}")
        r = r.copy()
        r[r > self.range_max] = np.inf
        r.setflags(write=False)
        object.__setattr__(self, "ranges", r)

    @property
    def n(self) -> int:
        return int(self.ranges.size)

    @property
    def angles(self) -> np.ndarray:
        """Beam angles (rad), ``angle_min + i * angle_increment``."""
        return self.angle_min + self.angle_increment * np.arange(self.n)

    @property
    def fov(self) -> float:
        """Angular span covered by the beams (rad): ``n * angle_increment``."""
        return self.n * self.angle_increment

    @property
    def is_full_circle(self) -> bool:
        """True when the beams cover 360 degrees (the last beam is one increment before the first), up to
        1e-4 of an increment: a ROS LaserScan's float32 increment of a 360-beam scanner falls 4.9e-8 rad
        short of a full circle (it was read as a 359-degree scan with a gap at its ends)."""
        return bool(self.fov >= 2 * np.pi - 1e-4 * self.angle_increment)

    @property
    def valid(self) -> np.ndarray:
        """Boolean mask of beams with a return."""
        return np.isfinite(self.ranges)

    def points(self) -> np.ndarray:
        """(k, 2) Cartesian points of the beams with a return, sensor frame."""
        v = self.valid
        a = self.angles[v]
        r = self.ranges[v]
        return np.column_stack((r * np.cos(a), r * np.sin(a)))
