"""The local safe region of one scan (Section 3, Theorem 3.1 and its proof in the appendix; Section 5.2).

The region is star-shaped around the sensor, so its boundary is a polar function ``r(theta)`` with radial
jumps. It is bounded by solid edges (the polylines of Section 5.1) and, between two successive polylines
``r1`` (ending at ``p1 = (rho1, b1)``) and ``r2`` (starting at ``p2 = (rho2, a2)``), by the free curve of
Theorem 3.1. Every endpoint case of the appendix ({v,v}, {v,o}, {v,e}, {e,e}; {o,o} and {e,o} cannot occur)
is the lower envelope, over ``b1 < theta < a2``, of

    s1+(theta) = rho1 * exp(+lambda * (theta - b1))    spiral growing counter-clockwise from p1
    s2-(theta) = rho2 * exp(+lambda * (a2 - theta))    spiral growing clockwise from p2
    r_max                                              the range circle

with ``lambda = tan(tau)``: the case analysis of the appendix (situations (a), (b), (c) and the
occlusion/range cases) picks exactly this envelope, and reading an ambiguous endpoint as {v} never gives a
larger region, which is how the ambiguity of discrete, noisy data is resolved (the smaller reading wins).

Discrete beams add one more unknown: a surface seen up to the last beam of a polyline may continue into
the beam gap before it turns away or is occluded. The free curve therefore first follows the extension of
the polyline's end segment across that gap (as far as its incidence stays within ``tau``) and only then
grows its spiral, from the extension's end (opt-in ``spiral_bounds_extension``: the extension is also
bounded by the spiral from the wall's last return, see ``_line_or_spiral``). Inside a polyline, a *gap
chord* (a chord across one beam gap without data, see ``polylines``) is capped by the extensions of its
two neighbouring segments, which keeps an occluding edge hidden between two beams out of the region.

Noise: spiral bases and line extensions are pulled towards the sensor by ``eps + noise_bound`` and the
range circle by ``noise_bound``, so measurement error cannot push a free curve into an obstacle. Solid
edges are the polylines pulled towards the sensor by ``confidence`` standard errors of their line fits
(``Polyline.inset``, with the range sigma taken as ``noise_bound / 3``): a solid edge is a lower
confidence bound on the wall, not the fit itself, which lies past the wall half of the time. The union of
many views (Section 5.4) keeps the outermost edge of each wall, so without the inset it would collect the
largest fit error of all the views of every wall.

All pieces are polygonised from the inside: spirals and arcs curve towards the sensor, so their chords lie
inside them, and the crossings of pieces are inserted exactly (bisection), so the polygon never exceeds
the true lower envelope.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from drivers.scan import Scan
from drivers.se2 import transform_points
from nbv.sensor import SensorModel

from .polylines import Polyline

__all__ = ["LocalSafeRegion", "local_safe_region", "ring_edges"]

_FREE, _SOLID = False, True
NOISE_SIGMAS = 3.0  # the noise bound is this many range sigmas (drivers.laser truncates its noise there)
SOLID_CONFIDENCE = 2.0  # default inset of the solid edges, in standard errors of their line fits


def ring_edges(ring: np.ndarray) -> np.ndarray:
    """(k, 2, 2) edges ``ring[i] -> ring[i+1]`` of a closed ring given without its repeated first vertex."""
    return np.stack((ring, np.roll(ring, -1, axis=0)), axis=1)


@dataclass(frozen=True)
class LocalSafeRegion:
    """A local safe region ``s_l(q)`` with its boundary labels.

    Attributes:
        ring: (k, 2) boundary vertices, counter-clockwise, not closed (``ring[0]`` is not repeated).
        solid: (k,) bool; edge ``i`` joins ``ring[i]`` to ``ring[(i+1) % k]`` and is solid (a polyline
            edge: a wall seen by the sensor) or free (a free curve: the frontier to unexplored space).
        polylines: the polylines it was built from.
    """

    ring: np.ndarray
    solid: np.ndarray
    polylines: tuple[Polyline, ...] = ()

    @property
    def polygon(self) -> shapely.Polygon:
        if len(self.ring) < 3:
            return shapely.Polygon()
        return shapely.Polygon(self.ring)

    @property
    def is_empty(self) -> bool:
        return len(self.ring) < 3

    @property
    def edges(self) -> np.ndarray:
        """(k, 2, 2) all boundary edges in ring order."""
        return ring_edges(self.ring)

    def solid_edges(self) -> np.ndarray:
        return self.edges[self.solid]

    def free_edges(self) -> np.ndarray:
        return self.edges[~self.solid]

    def transformed(self, pose) -> LocalSafeRegion:
        """The same region expressed in the parent frame of ``pose`` (x, y, theta)."""
        return LocalSafeRegion(transform_points(pose, self.ring), self.solid.copy(), self.polylines)


# --------------------------------------------------------------------------------------------------------
# Polar primitives. Every piece of a free curve is  ln r(theta) = A + k*theta - L*ln cos(theta - tn)
# on a closed angular domain [lo, hi]: a line (L=1, k=0, A=ln c, tn = direction of its foot point), a log
# spiral (L=0, k=+-lambda) or a circle (L=0, k=0).
# --------------------------------------------------------------------------------------------------------


@dataclass
class _Prims:
    A: list
    k: list
    L: list
    tn: list
    lo: list
    hi: list
    sector: list
    solid: list

    @classmethod
    def empty(cls) -> _Prims:
        return cls([], [], [], [], [], [], [], [])

    def add(self, A, k, L, tn, lo, hi, sector, solid=_FREE) -> None:
        if hi < lo:
            return
        for name, v in zip(
            ("A", "k", "L", "tn", "lo", "hi", "sector", "solid"),
            (A, k, L, tn, lo, hi, sector, solid),
            strict=True,
        ):
            getattr(self, name).append(v)

    def arrays(self) -> dict[str, np.ndarray]:
        out = {
            name: np.asarray(getattr(self, name), dtype=float) for name in ("A", "k", "L", "tn", "lo", "hi")
        }
        out["sector"] = np.asarray(self.sector, dtype=int)
        out["solid"] = np.asarray(self.solid, dtype=bool)
        return out


def _line_polar(p: np.ndarray, q: np.ndarray) -> tuple[float, float] | None:
    """(c, tn) of the line through p and q: r(theta) = c / cos(theta - tn). None if it passes the origin."""
    d = q - p
    nrm = np.array([d[1], -d[0]])
    L = np.hypot(*nrm)
    if L < 1e-12:
        return None
    nrm /= L
    c = float(nrm @ p)
    if c < 0:
        nrm, c = -nrm, -c
    if c < 1e-9:
        return None
    return c, float(np.arctan2(nrm[1], nrm[0]))


def _near(tn: float, theta: float) -> float:
    """``tn`` shifted by a multiple of 2 pi to lie within pi of ``theta``."""
    return theta + (tn - theta + np.pi) % (2 * np.pi) - np.pi


def _log_eval(P: dict[str, np.ndarray], idx: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """ln r of primitives ``idx`` at angles ``theta`` (broadcast), +inf outside their domains."""
    A, k, L, tn, lo, hi = (P[n][idx] for n in ("A", "k", "L", "tn", "lo", "hi"))
    tol = 1e-12
    inside = (theta >= lo - tol) & (theta <= hi + tol)
    cosv = np.cos(theta - tn)
    with np.errstate(divide="ignore", invalid="ignore"):
        val = A + k * theta - L * np.log(np.where(L > 0, cosv, 1.0))
    bad = (L > 0) & (cosv <= 1e-12)
    return np.where(inside & ~bad & (idx >= 0), val, np.inf)


def _eval_gathered(g: dict[str, np.ndarray], theta: np.ndarray) -> np.ndarray:
    """``_log_eval`` for parameters already gathered per evaluation point."""
    inside = (theta >= g["lo"] - 1e-12) & (theta <= g["hi"] + 1e-12) & g["ok"]
    cosv = np.cos(theta - g["tn"])
    line = g["L"] > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        val = g["A"] + g["k"] * theta - np.where(line, np.log(np.where(line, cosv, 1.0)), 0.0)
    return np.where(inside & ~(line & (cosv <= 1e-12)), val, np.inf)


def _envelope(P: dict[str, np.ndarray], sec_lo: np.ndarray, sec_hi: np.ndarray, step: float):
    """Lower envelope of the primitives of every sector, polygonised from the inside.

    Returns (theta, ln_r, sector, solid_of_following_edge) as flat arrays ordered by sector then angle.
    """
    n_sec = len(sec_lo)
    if n_sec == 0:
        empty = np.zeros(0)
        return empty, empty, np.zeros(0, dtype=int), np.zeros(0, dtype=bool)
    sec_of = P["sector"]
    order = np.argsort(sec_of, kind="stable")
    counts = np.bincount(sec_of, minlength=n_sec)
    width = int(counts.max(initial=1))
    table = -np.ones((n_sec, width), dtype=int)
    start = np.concatenate(([0], np.cumsum(counts)[:-1]))
    pos = np.arange(len(order)) - np.repeat(start, counts)
    table[sec_of[order], pos] = order

    # samples: a uniform grid per sector plus every domain end (kinks) inside the sector
    nseg = np.maximum(1, np.ceil((sec_hi - sec_lo) / step).astype(int))
    sid = np.repeat(np.arange(n_sec), nseg + 1)
    frac = np.concatenate([np.linspace(0.0, 1.0, m + 1) for m in nseg]) if n_sec else np.zeros(0)
    th = sec_lo[sid] + frac * (sec_hi - sec_lo)[sid]
    kinks = np.concatenate((P["lo"], P["hi"]))
    ksec = np.concatenate((sec_of, sec_of))
    keep = (kinks > sec_lo[ksec]) & (kinks < sec_hi[ksec])
    th = np.concatenate((th, kinks[keep]))
    sid = np.concatenate((sid, ksec[keep]))

    for _ in range(3):
        o = np.lexsort((th, sid))
        th, sid = th[o], sid[o]
        idx = table[sid]  # (n, width)
        vals = _log_eval(P, idx, th[:, None])
        arg = np.argmin(vals, axis=1)
        act = idx[np.arange(len(th)), arg]
        same_sec = sid[:-1] == sid[1:]
        change = np.flatnonzero(same_sec & (act[:-1] != act[1:]) & (th[1:] - th[:-1] > 1e-12))
        if change.size == 0:
            break
        # bisection on ln r_i - ln r_j between the two samples (the left piece is lower on the left);
        # 26 halvings of a gap of at most a few degrees locate the crossing to ~1e-9 rad
        i_p, j_p = act[change], act[change + 1]
        a, b = th[change].copy(), th[change + 1].copy()
        both = np.concatenate((i_p, j_p))
        params = {n: P[n][both] for n in ("A", "k", "L", "tn", "lo", "hi")}
        params["ok"] = both >= 0
        m_cnt = len(change)
        for _ in range(26):
            m = 0.5 * (a + b)
            f = _eval_gathered(params, np.concatenate((m, m)))
            left = f[:m_cnt] <= f[m_cnt:]
            a = np.where(left, m, a)
            b = np.where(left, b, m)
        new = np.concatenate((a, b))
        newsid = np.concatenate((sid[change], sid[change]))
        th = np.concatenate((th, new))
        sid = np.concatenate((sid, newsid))

    o = np.lexsort((th, sid))
    th, sid = th[o], sid[o]
    idx = table[sid]
    lnr = _log_eval(P, idx, th[:, None]).min(axis=1)
    # the label of the edge from sample i to i+1: the primitive that is lowest at the midpoint
    mid = 0.5 * (th[:-1] + th[1:])
    vm = _log_eval(P, table[sid[:-1]], mid[:, None])
    act_mid = table[sid[:-1]][np.arange(len(mid)), np.argmin(vm, axis=1)]
    solid = np.concatenate((P["solid"][act_mid], [False])).astype(bool)
    return th, lnr, sid, solid


def local_safe_region(
    scan: Scan,
    polylines: list[Polyline],
    sensor: SensorModel,
    eps: float,
    noise_bound: float = 0.0,
    chord_tol: float = 0.005,
    confidence: float = SOLID_CONFIDENCE,
    spiral_bounds_extension: bool = False,
) -> LocalSafeRegion:
    """Compute ``s_l(q)`` in the sensor frame (Theorem 3.1, Section 5.2).

    Args:
        scan: the scan the polylines came from (gives beam spacing, field of view and r_max).
        polylines: ``extract_polylines(scan, ...)``.
        sensor: Definition 2.1's model (``tau``; ``r_max`` is taken as the smaller of the sensor's and the
            scan's ``range_max``).
        eps: the polyline tolerance (m).
        noise_bound: bound on the range noise (m).
        chord_tol: maximum sagitta of the chords approximating spirals and arcs (m).
        confidence: solid edges are moved towards the sensor by this many standard errors of their line
            fits (``Polyline.fit_se`` times the range sigma ``noise_bound / 3``); 0 keeps them as fitted.
        spiral_bounds_extension: a wall's extension into the next beam gap is bounded by the larger of
            its line moved in by eps + noise and the spiral from its point on the last ray
            (``_line_or_spiral``), not by the moved line alone (opt-in; see ``_line_or_spiral``).

    Returns:
        The region; its ``polylines`` are the inset polylines that lie on its ring, in angular order.
    """
    if not (np.isfinite(eps) and eps > 0):
        raise ValueError(f"eps must be > 0, got {eps}")
    if not (np.isfinite(noise_bound) and noise_bound >= 0):
        raise ValueError(f"noise_bound must be >= 0, got {noise_bound}")
    lam = sensor.spiral_rate
    r_max = min(sensor.r_max, scan.range_max)
    r_cap = r_max - noise_bound
    if r_cap <= 0:
        raise ValueError(f"noise bound {noise_bound} leaves no range below r_max {r_max}")
    margin = eps + noise_bound
    d_beam = scan.angle_increment
    curve = _CurveConstants(lam, sensor.tau, margin, d_beam, r_cap, spiral_bounds_extension)
    full = scan.is_full_circle
    step = min(np.sqrt(8 * chord_tol / r_max), np.deg2rad(2.0))
    angles = scan.angles

    inset = confidence * noise_bound / NOISE_SIGMAS
    polys = [p.inset(inset) for p in polylines if len(p.beams)]
    if not polys:
        if not full:
            return LocalSafeRegion(np.zeros((0, 2)), np.zeros(0, dtype=bool), ())
        th = np.linspace(0, 2 * np.pi, int(np.ceil(2 * np.pi / step)), endpoint=False)
        ring = np.column_stack((r_cap * np.cos(th), r_cap * np.sin(th)))
        return LocalSafeRegion(ring, np.zeros(len(ring), dtype=bool), ())

    # unwrapped angular span of each polyline
    spans = []
    for p in polys:
        a0 = angles[p.first_beam]
        a1 = a0 + d_beam * ((p.last_beam - p.first_beam) % scan.n)
        spans.append((a0, a1))
    order = np.argsort([s[0] for s in spans])
    polys = [polys[i] for i in order]
    spans = [spans[i] for i in order]

    P = _Prims.empty()
    sec_lo: list[float] = []
    sec_hi: list[float] = []
    # the ring is assembled as a list of items: ("poly", k) vertex runs and ("sec", s) envelope chains
    layout: list[tuple[str, int, int, int]] = []

    def vertex_angle(v: np.ndarray, ref: float) -> float:
        return ref + (np.arctan2(v[1], v[0]) - ref + np.pi) % (2 * np.pi) - np.pi

    def new_sector(lo: float, hi: float) -> int:
        sec_lo.append(lo)
        sec_hi.append(hi)
        return len(sec_lo) - 1

    for k, p in enumerate(polys):
        verts = p.vertices
        a0, _ = spans[k]
        th_v = np.array([vertex_angle(v, a0) for v in verts])
        if len(verts) > 1:
            th_v = a0 + np.unwrap(th_v - a0)
        # runs of unsupported segments (gap chords, thinly supported pieces) become small sectors, capped
        # by the extensions of the nearest supported segments on either side
        sup = p.supported
        nseg = len(sup)
        run_start = 0
        i = 0
        while i < nseg:
            if sup[i]:
                i += 1
                continue
            j = i
            while j < nseg and not sup[j]:
                j += 1
            # segments i..j-1 are unsupported: vertices i..j
            layout.append(("poly", k, run_start, i + 1))
            lo, hi = th_v[i], th_v[j]
            s = new_sector(lo, hi)
            for q in range(i, j):
                chord = _line_polar(verts[q], verts[q + 1])
                if chord is not None:
                    P.add(
                        np.log(chord[0]), 0.0, 1.0, _near(chord[1], th_v[q]), th_v[q], th_v[q + 1], s, _SOLID
                    )
                else:  # a chord along a ray: keep the nearer end
                    r_near = min(np.hypot(*verts[q]), np.hypot(*verts[q + 1]))
                    P.add(np.log(r_near), 0.0, 0.0, 0.0, th_v[q], th_v[q + 1], s, _SOLID)
                # an unseen corner inside this gap lies on the extension of a neighbouring segment, and in
                # the disc on the chord as diameter (Thales: a corner of inner angle >= 90 deg, Section 3.2's
                # assumption), which lies beyond the chord moved in by half its length and beyond the
                # circle through the disc's nearest point (_thales_bound keeps the larger of the two)
                lo_q, hi_q = th_v[q], th_v[q + 1]
                neighbours = [e0 for e0 in (q - 1, q + 1) if e0 >= 0 and e0 + 1 < len(verts)]
                for e0 in neighbours:
                    ext = _line_polar(verts[e0], verts[e0 + 1])
                    if ext is not None:
                        P.add(np.log(ext[0]), 0.0, 1.0, _near(ext[1], lo_q), lo_q, hi_q, s, _FREE)
                if chord is not None:
                    _thales_bound(P, verts[q], verts[q + 1], chord, lo_q, hi_q, s)
            for e0, e1 in ((i - 1, i), (j, j + 1)):
                if e0 >= 0 and e1 < len(verts):
                    ext = _line_polar(verts[e0], verts[e1])
                    if ext is not None:
                        P.add(np.log(ext[0]), 0.0, 1.0, _near(ext[1], lo), lo, hi, s, _FREE)
            layout.append(("sec", s, 0, 0))
            run_start = j
            i = j
        if len(verts) > 1:  # an isolated point is not put on the ring (it would make a zero-width spike)
            layout.append(("poly", k, run_start, len(verts)))
        p_angles = th_v

        # the free curve to the next polyline
        if k + 1 < len(polys):
            nxt, nxt_a0 = polys[k + 1], spans[k + 1][0]
        elif full:
            nxt, nxt_a0 = polys[0], spans[0][0] + 2 * np.pi
        else:
            break
        b1 = p_angles[-1]
        a2 = nxt_a0
        s = new_sector(b1, a2)
        _free_curve(P, s, b1, a2, p, nxt, curve)
        layout.append(("sec", s, 0, 0))

    Pa = P.arrays()
    th, lnr, sid, solid_sec = _envelope(Pa, np.asarray(sec_lo), np.asarray(sec_hi), step)
    r = np.exp(lnr)
    sec_pts = np.column_stack((r * np.cos(th), r * np.sin(th)))
    bounds = np.searchsorted(sid, np.arange(len(sec_lo) + 1))

    pts: list[np.ndarray] = []
    lab: list[np.ndarray] = []
    if not full:
        pts.append(np.zeros((1, 2)))
        lab.append(np.array([_FREE]))
    for kind, a, i0, i1 in layout:
        if kind == "poly":
            v = polys[a].vertices[i0:i1]
            sup = polys[a].supported[i0 : i1 - 1] if i1 - i0 > 1 else np.zeros(0, dtype=bool)
            pts.append(v)
            # the edge after the run's last vertex leads into a free curve or a gap sector: free
            lab.append(np.concatenate((sup, [_FREE])))
        else:
            j0, j1 = bounds[a], bounds[a + 1]
            pts.append(sec_pts[j0:j1])
            ls = solid_sec[j0:j1].copy()
            ls[-1] = _FREE  # radial jump from the chain's end to the next polyline vertex
            lab.append(ls)
    ring = np.concatenate(pts)
    solid = np.concatenate(lab).astype(bool)
    ring, solid = _clean_ring(ring, solid)
    return LocalSafeRegion(ring, solid, tuple(polys))


def _clean_ring(ring: np.ndarray, solid: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Drop repeated vertices and zero-width spikes (a vertex where the boundary runs out along a ray and
    straight back). Neither changes the enclosed area; both would make the polygon invalid."""
    for _ in range(len(ring)):
        nxt = np.roll(ring, -1, axis=0)
        keep = np.hypot(*(nxt - ring).T) > tol
        ring, solid = ring[keep], solid[keep]
        if len(ring) < 3:
            break
        prv = np.roll(ring, 1, axis=0)
        nxt = np.roll(ring, -1, axis=0)
        d0 = ring - prv
        d1 = nxt - ring
        cross = d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0]
        dot = (d0 * d1).sum(axis=1)
        n0 = np.hypot(*d0.T)
        n1 = np.hypot(*d1.T)
        spike = (np.abs(cross) <= 1e-9 * n0 * n1) & (dot < 0)
        if not spike.any():
            break
        # remove one vertex of each run of spikes per pass; the joined edge is free
        idx = np.flatnonzero(spike)
        idx = idx[np.concatenate(([True], np.diff(idx) > 1))]
        prev_idx = (idx - 1) % len(ring)
        solid = solid.copy()
        solid[prev_idx] = _FREE
        keep = np.ones(len(ring), dtype=bool)
        keep[idx] = False
        ring, solid = ring[keep], solid[keep]
    return ring, solid


def _thales_bound(P, p: np.ndarray, q: np.ndarray, chord, lo: float, hi: float, s: int) -> None:
    """Keep the disc on the chord ``p q`` as diameter (where an unseen corner in a beam gap may lie)
    out of the sector ``[lo, hi]``. The disc lies beyond the chord's line moved in by half the chord's
    length ``h`` and beyond the circle through its nearest point, ``r = |m| - h``; both are valid bounds,
    so the larger of the two at each angle is too. For a chord seen head-on the line is the larger; for
    one along a wall seen at grazing incidence the line passes within ``h`` of the sensor, and alone it
    pinched the region to the sensor itself (measured: a robot 0.25 m from a corridor wall whose own
    position lay on its region's boundary)."""
    h = 0.5 * float(np.hypot(*(q - p)))
    c, tn = chord[0] - h, _near(chord[1], lo)
    arc = max(float(np.hypot(*(0.5 * (p + q)))) - h, 1e-6)
    if c >= arc:  # the line is the larger everywhere (r_line >= c)
        P.add(np.log(c), 0.0, 1.0, tn, lo, hi, s, _FREE)
        return
    # the circle is the larger where cos(theta - tn) > c / arc
    half = np.arccos(max(c, 0.0) / arc)
    a, b = max(lo, tn - half), min(hi, tn + half)
    if a < b:
        P.add(np.log(arc), 0.0, 0.0, 0.0, a, b, s, _FREE)
    if c > 1e-6:
        for x, y in ((lo, min(a, hi)), (max(b, lo), hi)):
            if x < y:
                P.add(np.log(c), 0.0, 1.0, tn, x, y, s, _FREE)
    elif not a < b:  # cannot happen for c <= 0 (half >= pi / 2 covers the sector)
        P.add(np.log(arc), 0.0, 0.0, 0.0, lo, hi, s, _FREE)


@dataclass(frozen=True)
class _CurveConstants:
    """What every free curve of one scan shares: the spiral rate ``lam = tan(tau)`` (appendix), the
    incidence bound ``tau``, the inset ``margin`` (eps + noise bound), the beam spacing ``d_beam`` and
    the range circle's radius ``r_cap`` (r_max less the noise bound)."""

    lam: float
    tau: float
    margin: float
    d_beam: float
    r_cap: float
    spiral_ext: bool = False  # local_safe_region's spiral_bounds_extension


def _free_curve(P, s, b1, a2, r1: Polyline, r2: Polyline, k: _CurveConstants) -> None:
    """Add the primitives of the free curve between two successive polylines (appendix, all cases):
    the continuation of ``r1`` counter-clockwise from ``b1``, that of ``r2`` clockwise from ``a2``, and the
    range circle; their lower envelope is the free curve.

    Only a supported end segment (a wall seen, Section 5.1) gives ``_end_continuation`` a direction to
    extend: an unsupported one is a chord to a lone return, and across a concave corner it points into the
    wall that return lies on (extended, it put the region past a 0.2 m step seen near r_max)."""
    verts, nv = r1.vertices, r2.vertices
    q1 = verts[-2] if len(verts) >= 2 and r1.supported[-1] else None
    q2 = nv[1] if len(nv) >= 2 and r2.supported[0] else None
    _end_continuation(P, s, verts[-1], q1, b1, +1, (b1, a2), k)
    _end_continuation(P, s, nv[0], q2, a2, -1, (b1, a2), k)
    P.add(np.log(k.r_cap), 0.0, 0.0, 0.0, b1, a2, s)


def _end_continuation(P, s, p, q, th_e, d, sector: tuple[float, float], k: _CurveConstants) -> None:
    """Worst-case continuation of a polyline past its end point ``p`` (at angle ``th_e``, ``q`` the
    vertex before it or None), going in direction ``d`` (+1 counter-clockwise, -1 clockwise) over the
    ``sector`` [lo, hi].

    Across the first beam gap the surface may still continue unseen: along the extension of the end
    segment ``q -> p`` when that segment is supported (a wall seen, ``_free_curve``; None otherwise) and
    long enough to trust its direction (and only while its incidence stays within tau), otherwise along
    the spiral that shrinks at the steepest rate a visible surface allows. From the end of that gap on,
    the boundary grows along the spiral ``r0 exp(lambda |theta - theta0|)`` (the {v} case of the
    appendix). Bases are pulled in by ``margin`` (eps + noise).
    """
    lo, hi = sector
    lam, tau, margin = k.lam, k.tau, k.margin
    gap = min(k.d_beam, hi - lo)
    base = np.log(max(float(np.hypot(*p)) - margin, 1e-6))
    t = th_e + d * gap
    ext = None
    if q is not None and np.hypot(*(p - q)) >= 4 * margin:
        ext = _line_polar(q, p)
        if ext is not None and ext[0] - margin <= 1e-6:
            ext = None
    if ext is not None:
        c, tn = ext[0] - margin, _near(ext[1], th_e)
        reach = min(gap, max(0.0, d * (tn + d * tau - th_e)))
        t = th_e + d * reach
        if k.spiral_ext:
            base_t = _line_or_spiral(P, s, np.log(c), tn, base, th_e, t, d, lam)
        else:
            if reach > 0:
                P.add(np.log(c), 0.0, 1.0, tn, min(th_e, t), max(th_e, t), s)
            base_t = np.log(c) - np.log(max(np.cos(t - tn), 1e-9))
    else:
        P.add(base + lam * d * th_e, -lam * d, 0.0, 0.0, min(th_e, t), max(th_e, t), s)
        base_t = base - lam * gap
    if d > 0:
        P.add(base_t - lam * t, lam, 0.0, 0.0, t, hi, s)
    else:
        P.add(base_t + lam * t, -lam, 0.0, 0.0, lo, t, s)


def _line_or_spiral(P, s, ln_c, tn, base, th_e, t, d, lam) -> float:
    """The larger of two lower bounds on a wall's extension over ``[th_e, t]`` (a part of one beam gap):
    its line ``ln r = ln_c - ln cos(theta - tn)``, moved in by the margin across the line, and the spiral
    ``ln r = base - lam * d * (theta - th_e)`` from its point on the ray ``th_e``, which lies at least
    ``exp(base)`` out (within the margin of the end vertex) and from which a surface whose incidence stays
    within tau cannot shrink faster. At grazing incidence the moved line alone passes the sensor closer
    by margin / cos(incidence) along the ray: it pinched the region to the sensor (hypothesis: freiburg52,
    a sensor 4.6 cm below the line of a wall seen at 87 deg). Along ``d`` the line shrinks no faster than
    the spiral (its incidence is within tau over the reach), so they cross at most once and the line is
    the larger past the crossing. Adds the pieces; returns ln r at ``t``.

    Opt-in (``[mapping] spiral_bounds_extension``): both bounds hold in the sensor's model, but the moved
    line keeps the region eps + noise off the line of a wall where it goes on unseen past its last return
    (beyond tau, so that no scan on the way shows it either), and that margin kept robots off walls the
    drifted map held a few cm off: with the spiral, 20 of 144 benchmark runs of nbv_pg and frontier on
    the HouseExpo plans touched a wall against 6 (docs/benchmarks.md, ``_spiral``)."""

    def gap_between(th):  # ln r_line - ln r_spiral, increasing along d
        return ln_c - np.log(max(np.cos(th - tn), 1e-9)) - (base - lam * d * (th - th_e))

    f0, f1 = gap_between(th_e), gap_between(t)
    if f0 >= 0:
        cross = th_e
    elif f1 <= 0:
        cross = t
    else:
        a, b = th_e, t
        for _ in range(40):
            m = 0.5 * (a + b)
            a, b = (a, m) if gap_between(m) > 0 else (m, b)
        cross = 0.5 * (a + b)
    if cross != th_e:  # the spiral is the larger from th_e to the crossing
        P.add(base + lam * d * th_e, -lam * d, 0.0, 0.0, min(th_e, cross), max(th_e, cross), s)
    if cross != t:  # the line from the crossing on
        P.add(ln_c, 0.0, 1.0, tn, min(cross, t), max(cross, t), s)
    return float(max(ln_c - np.log(max(np.cos(t - tn), 1e-9)), base - lam * d * (t - th_e)))
