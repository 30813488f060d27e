"""The idealised range sensor of Definition 2.1 (line of sight, range, incidence) plus a field of view.

This is the geometric model the planner and the safe region reason with; a simulated or real laser
(``drivers``) adds beam spacing and noise on top of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorModel:
    """Definition 2.1 with the field of view ``alpha`` of Section 5.

    Attributes:
        r_max: maximum range (m).
        tau: incidence limit (rad): a surface point is seen only when the angle between its normal and
            the line of sight is at most ``tau``.
        fov: field of view (rad), centred on the sensor's x axis; ``2*pi`` for an omnidirectional view.
            The safe region of a scan uses it (``hybridmap.safe_region``); the planner does not: a view
            is a sensing operation all round (Section 4: the paper's robot scans in quarters, Figure 10,
            ``[sensor] quarters = true``), so the gain, the overlap and the visibility of a
            candidate are computed over 360 deg whatever ``fov`` is.
    """

    r_max: float
    tau: float
    fov: float = 2 * np.pi

    def __post_init__(self) -> None:
        if not (np.isfinite(self.r_max) and self.r_max > 0):
            raise ValueError(f"r_max must be > 0, got {self.r_max}")
        if not (0 <= self.tau < np.pi / 2):
            raise ValueError(
                f"tau must be in [0, pi/2) rad, got {self.tau} ({np.rad2deg(self.tau):g} deg; "
                "SensorModel.from_degrees takes degrees)"
            )
        if not (0 < self.fov <= 2 * np.pi + 1e-12):
            raise ValueError(f"fov must be in (0, 2*pi], got {self.fov}")

    @property
    def spiral_rate(self) -> float:
        """``lambda = tan(tau)``, the growth rate of the free-curve spirals ``r = r0 exp(+-lambda theta)``."""
        return float(np.tan(self.tau))

    @classmethod
    def from_degrees(cls, r_max: float, tau_deg: float, fov_deg: float = 360.0) -> SensorModel:
        """The model from the range (m), the incidence limit and the field of view in degrees."""
        return cls(r_max=r_max, tau=np.deg2rad(tau_deg), fov=np.deg2rad(fov_deg))
