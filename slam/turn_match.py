"""The heading change of a turn on the spot, measured from the two omnidirectional scans around it.

Seen from the same position, a 360-degree scan after a turn of ``d`` is the scan before it shifted by
``d`` in bearing: ``after[k] = before[k + d / increment]``. The shift is found by circular correlation
of the two range profiles (every shift of the window tried at once with numpy, then a parabola through
the best cost and its two neighbours for the sub-beam part). It needs no lines and no map: a few wall
pieces in range pin the rotation where ALIGN (5.3) finds too few point-to-line pairs, as in the middle of
a hall larger than the sensor's range, where an unmeasured turn leaves a heading error of several degrees
(alpha1 of the odometry model: about 5 % of the turn) that every later view inherits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

Array = np.ndarray


@dataclass(frozen=True)
class TurnParams:
    """Acceptance of a turn measurement.

    Attributes:
        window: half-width (rad) of the searched shifts around the odometry's turn.
        clip: range difference (m) beyond which a beam pair counts as a mismatch (the robust cost's cap);
            it also absorbs the few centimetres the robot moves while turning.
        min_beams: beams with a return in both scans at the best shift, at least.
        min_contrast: the best shift's cost must be lower than that of every shift more than ``3``
            beams away by at least this share of ``clip`` (a distinct minimum: no circular symmetry).
        sigma_beams: standard deviation of the measured turn, in beams.
    """

    window: float = np.deg2rad(30.0)
    clip: float = 0.15
    min_beams: int = 5
    min_contrast: float = 0.15
    sigma_beams: float = 0.5


@dataclass(frozen=True)
class TurnMatch:
    """The measured turn ``dtheta`` (rad, counter-clockwise) and its standard deviation (rad)."""

    dtheta: float
    sigma: float
    beams: int


def is_full_circle(n_beams: int, angle_increment: float) -> bool:
    """Whether ``n_beams`` beams ``angle_increment`` apart cover the circle (a shift wraps round)."""
    return abs(n_beams * angle_increment - 2 * np.pi) < 0.5 * angle_increment


def match_turn(
    before: Array,
    after: Array,
    angle_increment: float,
    odometry_turn: float,
    translation_sigma: float = 0.0,
    params: TurnParams | None = None,
) -> TurnMatch | None:
    """The turn between two omnidirectional scans taken at the same position (ranges, ``inf`` for no
    return, the same beam layout), searched within ``params.window`` of ``odometry_turn``; None when the
    scans do not pin it (too few common returns, or no distinct minimum). ``translation_sigma`` (m): how
    far the robot may have moved while turning; a shift ``t`` moves the bearing of a wall at range ``r``
    by up to ``t / r``, which widens the returned sigma (at the median range of the common returns)."""
    p = params or TurnParams()
    a = np.asarray(before, dtype=float)
    b = np.asarray(after, dtype=float)
    n = a.size
    if b.size != n or not is_full_circle(n, angle_increment):
        raise ValueError(f"match_turn needs two full-circle scans of one layout: {a.size}, {b.size} beams")
    centre = odometry_turn / angle_increment
    half = int(np.ceil(p.window / angle_increment))
    shifts = np.round(centre).astype(int) + np.arange(-half, half + 1)
    idx = (np.arange(n)[None, :] + shifts[:, None]) % n  # after[k] against before[k + s]
    ra, rb = a[idx], b[None, :]
    va, vb = np.isfinite(ra), np.isfinite(rb)
    both = va & vb
    gap = np.abs(np.where(va, ra, 0.0) - np.where(vb, rb, 0.0))
    diff = np.where(both, np.minimum(gap, p.clip), p.clip)
    # a return in one scan and none in the other is a mismatch; no return in either says nothing
    cost_sum = np.where(va | vb, diff, 0.0).sum(axis=1)
    counted = (va | vb).sum(axis=1)
    cost = np.where(counted > 0, cost_sum / np.maximum(counted, 1), np.inf)
    best = int(np.argmin(cost))
    if both[best].sum() < p.min_beams or not np.isfinite(cost[best]):
        return None
    far = np.abs(np.arange(len(shifts)) - best) > 3
    if far.any() and cost[far].min() - cost[best] < p.min_contrast * p.clip:
        return None
    frac = 0.0
    if 0 < best < len(shifts) - 1:
        c0, c1, c2 = cost[best - 1], cost[best], cost[best + 1]
        den = c0 - 2 * c1 + c2
        if den > 1e-12:
            frac = float(np.clip(0.5 * (c0 - c2) / den, -0.5, 0.5))
    dtheta = (shifts[best] + frac) * angle_increment
    dtheta = float(np.arctan2(np.sin(dtheta), np.cos(dtheta)))
    r_med = float(np.median(b[both[best]]))
    sigma = float(np.hypot(p.sigma_beams * angle_increment, translation_sigma / max(r_med, 0.1)))
    return TurnMatch(dtheta, sigma, int(both[best].sum()))
