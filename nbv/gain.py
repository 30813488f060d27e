"""Visibility gain ``A(q)`` (Section 4.3, discretised as in Section 6.3).

From ``q`` cast ``n_rays`` equally spaced rays.  Each ray is cut at its first *solid* boundary crossing and
at ``r_max``; free curves are transparent.  The ray's portions that lie outside the safe region are the
unexplored space it may see.  Because the boundary pieces are oriented (region on their left), every
crossing is known to be an exit from or an entry into the region, so the outside portions follow from
sums over crossings, without sorting them along the ray::

    outside(ray) = sum_entries f(t) - sum_exits f(t) + [ray ends outside] f(cut)

with ``f(t) = t^2/2 dtheta`` (``gain_form="area"``: the exact area of the sector pieces the ray stands for,
so ``A`` estimates the area of Section 4.3 in m^2) or ``f(t) = t`` (``"length"``: Section 6.3's literal sum
of the lengths ``l``, in m).  Candidates must lie strictly inside the region.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from nbv.raycast import TWO_PI, RayHits

Array = np.ndarray


def ray_cuts(hits: RayHits, is_solid: Array, stops: Array | None = None) -> Array:
    """``(P * n_rays,)`` where every ray stops: its first crossing of a piece that ``is_solid`` (opaque),
    ``r_max``, or ``stops`` (optional, per ray) if nearer."""
    size = hits.n_origins * hits.n_rays
    solid_hit = is_solid[hits.segment]
    cut = np.full(size, hits.r_max) if stops is None else np.minimum(stops, hits.r_max)
    np.minimum.at(cut, hits.key[solid_hit], hits.t[solid_hit])
    return cut


def gain_per_ray(
    hits: RayHits, is_solid: Array, form: Literal["area", "length"] = "area", stops: Array | None = None
) -> Array:
    """``(P, n_rays)`` contribution of every ray to ``A``.

    Args:
        hits: crossings of the candidates' rays with the (oriented) boundary pieces.
        is_solid: per boundary piece, True where a ray stops (solid; the planner passes
            ``BoundaryPieces.is_opaque``, which adds the exhausted free pieces).
        form: ``"area"`` or ``"length"`` (see the module docstring).
        stops: optional ``(P * n_rays,)`` distances at which the rays stop as well (the continued walls
            of :mod:`nbv.wall_continuation`).
    """
    size = hits.n_origins * hits.n_rays
    cut = ray_cuts(hits, is_solid, stops)
    key = hits.key
    before = hits.t < cut[key]
    key, t, leaving = key[before], hits.t[before], hits.leaving[before]
    if form == "area":
        scale = 0.5 * TWO_PI / hits.n_rays
        f_t, f_cut = scale * t * t, scale * cut * cut
    elif form == "length":
        f_t, f_cut = t, cut
    else:
        raise ValueError(f"form must be 'area' or 'length', got {form!r}")
    sign = np.where(leaving, -1.0, 1.0)
    partial = np.bincount(key, weights=sign * f_t, minlength=size)
    ends_outside = np.clip(np.bincount(key, weights=-sign, minlength=size), 0.0, 1.0)
    out = partial + ends_outside * f_cut
    return np.maximum(out, 0.0).reshape(hits.n_origins, hits.n_rays)


def visibility_gain(
    hits: RayHits, is_solid: Array, form: Literal["area", "length"] = "area", stops: Array | None = None
) -> Array:
    """``A(q)`` for every origin of ``hits`` (m^2 for ``"area"``, m for ``"length"``)."""
    return gain_per_ray(hits, is_solid, form, stops).sum(axis=1)
