"""The gain's rays bounded by the free curve a view would draw (Theorem 3.1; ``PlannerConfig.spiral_gain``).

The paper's ``A(q)`` (Section 4.3) counts the unexplored area in sight of ``q`` out to ``r_max``. What a
view at ``q`` adds to the map is its local safe region, and where a ray returns nothing that region ends
at the free curve of Theorem 3.1: the lower envelope of ``r_max`` and the spirals
``rho exp(lambda |theta - theta_e|)`` (``lambda = tan(tau)``) grown from the last returns ``(rho, theta_e)``
on either side (``hybridmap.safe_region``). With a strict incidence limit (the paper's Figure 13 sensor,
tau 50 deg, lambda 1.19) a door seen from 1 m lets the region grow past its jambs by a metre or so, not by
``r_max``, and the paper's gain credits views that see through a door at a slant with area no view there
can add.

This module predicts those returns from the map alone: the unexplored space is taken as empty, so a ray
returns at its first solid edge within ``r_max`` whose incidence is within ``tau`` (free edges are
transparent), and every other ray stops at the envelope of the spirals from the nearest such returns on
either side, counted in rays. As the safe region draws it (``_end_continuation``, the appendix's {v}
case), a wall may run on unseen towards the sensor across the first gap after a return, at the steepest
rate a visible surface allows, before the spiral grows: the ray next to a return stops at
``rho exp(-lambda dtheta)``, the m-th at ``rho exp(lambda (m - 2) dtheta)`` (the planner's ray spacing
standing for the scan's beam spacing). Unexplored walls would return too and add bases of their own, so
this is an estimate of the view's new region, not a bound on it: within 15 % of what a simulated view
through a door adds at tau 50, 70 and 85 deg (tests/test_spiral_gain.py). At 40 deg and below it is off
by up to a factor 2 either way: there a door's jamb corners return only to a beam that falls on them
exactly, and whether one does decides the view's region (a jamb hit exactly left 0.3 m^2 beyond a door,
the same view 1.3 cm aside 19 m^2); such a sensor is outside Section 3.2's assumption anyway
(``hybridmap.config.corner_assumption_warnings``).
"""

from __future__ import annotations

import numpy as np

from nbv.overlap import seen_solid
from nbv.raycast import TWO_PI, RayHits

Array = np.ndarray

#: exponents above this are taken as beyond ``r_max`` (``exp(50)`` times any range)
MAX_EXPONENT = 50.0


def predicted_returns(hits: RayHits, is_solid: Array, segments: Array, tau: float) -> tuple[Array, Array]:
    """``(P, n_rays)`` range of the return each ray would give with the unexplored space empty, and whether
    it gives one: its first crossing of a solid piece within ``r_max``, seen within the incidence limit
    ``tau`` (:func:`nbv.overlap.seen_solid`)."""
    dist, piece = hits.first(mask=is_solid[hits.segment])
    return dist, seen_solid(segments, is_solid, dist, piece, hits.r_max, tau)


def spiral_stops(hits: RayHits, is_solid: Array, segments: Array, tau: float) -> Array:
    """``(P * n_rays,)`` where every ray stops: at its predicted return (:func:`predicted_returns`), or
    where no return is predicted, at ``min_e rho_e exp(tan(tau) (m_e - 2) dtheta)`` over the nearest
    predicted returns ``e`` on either side (around the circle), ``m_e`` rays away; ``inf`` for an origin
    with none."""
    n = hits.n_rays
    rng, returns = predicted_returns(hits, is_solid, segments, tau)
    lam_step = float(np.tan(tau)) * TWO_PI / n  # spiral exponent per ray of angular distance
    idx = np.arange(2 * n)
    twice = np.concatenate((returns, returns), axis=1)
    # the last return at or before ray k (tiled index k + n), and the first at or after ray k (index k)
    before = np.maximum.accumulate(np.where(twice, idx, -1), axis=1)[:, n:]
    after = np.minimum.accumulate(np.where(twice, idx, 2 * n)[:, ::-1], axis=1)[:, ::-1][:, :n]
    k = np.arange(n)
    bound = np.full(returns.shape, np.inf)
    rows = np.arange(len(returns))[:, None]
    for near, steps in ((before, k + n - before), (after, after - k)):
        found = (near >= 0) & (near < 2 * n)
        rho = rng[rows, np.where(found, near, 0) % n]
        # across the first ray gap the wall may close in at the steepest rate, then the spiral grows
        grown = rho * np.exp(np.minimum(lam_step * np.where(steps > 0, steps - 2, 0), MAX_EXPONENT))
        bound = np.minimum(bound, np.where(found, grown, np.inf))
    return bound.ravel()
