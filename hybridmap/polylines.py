"""Polyline generation from one scan (Section 5.1).

Two steps, as in the paper: (1) cluster the scan's points at range discontinuities, (2) fit each cluster
with a polyline so that every point lies within ``eps`` of it, with few vertices.

(1) Two successive returns belong to the same surface when their range difference is no larger than what a
flat surface seen at the incidence limit ``tau`` can produce over one beam spacing (Definition 2.1: a
visible surface satisfies ``|d ln r / d theta| <= tan(tau)``; ``join_limit``), plus the noise bound. A
cluster therefore never splits a flat surface the sensor could see; a jump it cannot explain is a
discontinuity (occlusion, or a surface turning away).

(2) Split-and-merge (iterative end-point fit), which guarantees ``eps`` for every point, then a refit of
every piece by total least squares with its vertex moved to the intersection of neighbouring lines when
that intersection falls inside the beam gap between the two pieces (this recovers a corner that lies
between two beams instead of cutting it with a chord). Where no such intersection exists, the two pieces
are joined by a *gap chord* across one beam gap; it is marked ``supported = False`` because no data lie on
it (the local safe region treats it conservatively). Points that no fitted piece owns (the two-point
pieces split-and-merge leaves at a cluster's end, e.g. a lone return on a wall end) stay as measured
vertices joined by unsupported chords. The final polyline is checked against ``eps``; should the refit
violate it, the plain split-and-merge polyline is returned instead.

Every segment end also carries the standard error of the fitted wall position there, perpendicular to the
segment, in units of the range noise sigma (``Polyline.fit_se``): for a TLS piece of ``n`` points it is
``sqrt(sum_i w_i(t)^2 cos^2 phi_i)`` with ``w_i(t) = 1/n + (t - t_mean)(t_i - t_mean) / S_tt`` the weight
of point ``i`` in the fitted offset at abscissa ``t`` and ``phi_i`` its incidence (a radial error of sigma
is ``sigma cos phi`` across the wall). It grows towards the piece's ends and beyond them (a recovered
corner). ``Polyline.inset`` moves the vertices towards the sensor by a multiple of it, which turns the
polyline into a lower confidence bound on the wall (used by the local safe region, Section 5.2).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from drivers.scan import Scan

MIN_SUPPORT = 4  # points a fitted piece needs to count as a seen wall (see fit_polyline)
_MIN_COS = 0.05  # floor of |cos| between a ray and a segment normal in Polyline.inset (grazing segments)

__all__ = [
    "MIN_SUPPORT",
    "Polyline",
    "cluster_beams",
    "extract_polylines",
    "fit_polyline",
    "join_limit",
    "point_polyline_distance",
]


@dataclass(frozen=True)
class Polyline:
    """A polyline fitted to one cluster of scan points (sensor frame).

    Attributes:
        vertices: (k, 2), ordered counter-clockwise as seen from the sensor (increasing beam angle).
            k == 1 for an isolated point.
        supported: (k-1,) bool; False for a gap chord across one beam gap between two fitted pieces, and
            for a piece fitted to fewer than ``MIN_SUPPORT`` points.
        beams: (n,) beam indices of the cluster's points (consecutive).
        points: (n, 2) the cluster's points.
        fit_se: (k-1, 2) standard error of the fitted wall position at the start and end of each segment,
            perpendicular to it, in units of the range noise sigma; 0 for a gap chord (no data on it).
            None: unknown (``inset`` then treats every vertex as a single range reading).
    """

    vertices: np.ndarray
    supported: np.ndarray
    beams: np.ndarray
    points: np.ndarray
    fit_se: np.ndarray | None = None

    @property
    def first_beam(self) -> int:
        return int(self.beams[0])

    @property
    def last_beam(self) -> int:
        return int(self.beams[-1])

    @property
    def segments(self) -> np.ndarray:
        """(k-1, 2, 2) segments ``vertices[i] -> vertices[i+1]``."""
        return np.stack((self.vertices[:-1], self.vertices[1:]), axis=1)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.vertices, axis=0), axis=1).sum())

    def inset(self, margin: float) -> Polyline:
        """The polyline with every vertex moved towards the sensor (along its ray) so that each segment
        lies at least ``margin * fit_se`` inside its fitted position (Section 5.2, noise).

        ``margin`` is in metres per unit of ``fit_se`` (k times the range noise sigma for a k-sigma bound).
        A vertex shared by two segments moves by the larger of their needs. Since ``fit_se`` is convex
        along a segment, the straight segment between the moved ends stays inside the bound everywhere.
        """
        k = len(self.vertices)
        if margin <= 0 or k < 2:
            return self
        v = self.vertices
        rng = np.hypot(*v.T)
        u = v / np.maximum(rng, 1e-12)[:, None]
        if self.fit_se is None:  # single measurements: sigma along the ray
            return replace(self, vertices=u * np.maximum(rng - margin, np.minimum(rng, 1e-6))[:, None])
        seg = np.diff(v, axis=0)
        nrm = np.column_stack((seg[:, 1], -seg[:, 0])) / np.maximum(np.hypot(*seg.T), 1e-12)[:, None]
        se = self.fit_se
        # moving a vertex by dr along its ray moves it by dr |cos psi| across a segment through it
        cos_a = np.maximum(np.abs((nrm * u[:-1]).sum(axis=1)), _MIN_COS)
        cos_b = np.maximum(np.abs((nrm * u[1:]).sum(axis=1)), _MIN_COS)
        need = np.zeros(k)
        need[:-1] = np.maximum(need[:-1], margin * se[:, 0] / cos_a)
        need[1:] = np.maximum(need[1:], margin * se[:, 1] / cos_b)
        new_r = np.maximum(rng - need, np.minimum(rng, 1e-6))
        return replace(self, vertices=u * new_r[:, None])


def join_limit(r_near: float | np.ndarray, d: float, noise_bound: float, tau: float) -> float | np.ndarray:
    """Largest range difference two neighbouring beams ``d`` apart can show on one visible flat wall.

    On a flat wall the incidence ``phi`` changes by exactly ``d`` from beam to beam and ``r = p / cos phi``,
    so with both returns seen (``phi <= tau``, Definition 2.1) the far one is at most
    ``k = cos(tau - d) / cos(tau)`` times the near one; with range errors bounded by ``noise_bound`` the
    measured ranges differ by at most ``(k - 1) r_near + (k + 1) noise_bound``. (Taking the far beam at
    ``tau + d``, or scaling by the far range, admits jumps the model cannot explain: 1.33x instead of
    1.20x at 85 deg and 1 deg beams, which joined a wall 5.3 m away to one 4 m away across a corner.)
    """
    phi = min(tau, np.pi / 2 - d)
    k = np.cos(phi - d) / np.cos(phi)
    return (k - 1.0) * r_near + (k + 1.0) * noise_bound


def cluster_beams(scan: Scan, noise_bound: float, tau: float, max_gap: float = np.inf) -> list[np.ndarray]:
    """Split the scan's returns into clusters of consecutive beams (Section 5.1, step 1).

    Args:
        scan: the scan.
        noise_bound: bound on the range noise (m).
        tau: incidence limit (rad) of Definition 2.1.
        max_gap: two neighbouring returns farther apart than this (m) are never joined, even on one line:
            a wall seen at grazing incidence is sampled sparsely (``r d / cos phi``: 1 m between returns
            at 5 m and 85 deg with 1-deg beams), and a doorway narrower than that falls between two
            beams; joined, the polyline would close it with a solid edge. Cut, the gap is a free curve
            that a closer view resolves.

    Returns:
        List of arrays of beam indices, in counter-clockwise order. For a full-circle scan, a cluster
        crossing the seam between the last and first beam is joined (its indices then wrap).
    """
    r = scan.ranges
    n = r.size
    valid = np.isfinite(r)
    r_next = np.roll(r, -1)
    both = valid & np.roll(valid, -1)
    with np.errstate(invalid="ignore"):
        limit = join_limit(np.fmin(r, r_next), scan.angle_increment, noise_bound, tau)
        # (1e-9: a return at exactly the incidence limit, as the simulator's tolerance admits it)
        joined = both & (np.abs(r_next - r) <= limit * (1.0 + 1e-9))
        if np.isfinite(max_gap):  # chord between neighbouring returns (law of cosines)
            d = scan.angle_increment
            gap2 = r**2 + r_next**2 - 2.0 * r * r_next * np.cos(d)
            joined &= gap2 <= max_gap**2
    if not scan.is_full_circle:
        joined[-1] = False
    idx = np.flatnonzero(valid)
    if idx.size == 0:
        return []
    # A new cluster starts at a valid beam whose predecessor is not joined to it.
    starts = valid & ~np.roll(joined, 1)
    if not scan.is_full_circle:
        starts[0] = valid[0]
    start_idx = np.flatnonzero(starts)
    if start_idx.size == 0:  # full circle, every beam joined: one closed cluster; cut it at the largest jump
        cut = int(np.argmax(np.abs(r_next - r))) + 1
        return [np.arange(cut, cut + n) % n]
    clusters = []
    for k, s in enumerate(start_idx):
        e = start_idx[k + 1] if k + 1 < start_idx.size else start_idx[0] + n
        seg = np.arange(s, e) % n
        seg = seg[valid[seg]]
        # keep only the leading run of joined beams
        run = np.concatenate(([True], joined[seg[:-1]]))
        stop = np.argmin(run) if not run.all() else run.size
        clusters.append(seg[:stop])
    return clusters


def _segment_distance(pts: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points to the segment a-b (not the infinite line: the eps guarantee is for segments)."""
    ab = b - a
    t = np.clip(((pts - a) @ ab) / max(float(ab @ ab), 1e-24), 0.0, 1.0)
    return np.hypot(*(pts - (a + t[:, None] * ab)).T)


def _split(points: np.ndarray, eps: float) -> list[int]:
    """Iterative end-point fit: indices of the vertices (data points) of a polyline within ``eps``."""
    n = len(points)
    if n <= 2:
        return list(range(n))
    keep = [0, n - 1]
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        dist = _segment_distance(points[i + 1 : j], points[i], points[j])
        k = int(np.argmax(dist))
        if dist[k] > eps:
            m = i + 1 + k
            keep.append(m)
            stack.append((i, m))
            stack.append((m, j))
    return sorted(keep)


def _merge(points: np.ndarray, verts: list[int], eps: float) -> list[int]:
    """Drop a vertex wherever the chord joining its neighbours still holds every point within ``eps``."""
    changed = True
    verts = list(verts)
    while changed and len(verts) > 2:
        changed = False
        k = 1
        while k < len(verts) - 1:
            i, j = verts[k - 1], verts[k + 1]
            dist = _segment_distance(points[i + 1 : j], points[i], points[j])
            if dist.max(initial=0.0) <= eps:
                del verts[k]
                changed = True
            else:
                k += 1
    return verts


def _tls_line(pts: np.ndarray) -> tuple[np.ndarray, float]:
    """Total-least-squares line ``n . x = c`` with unit normal n, oriented so that c >= 0."""
    mu = pts.mean(axis=0)
    q = pts - mu
    cov = q.T @ q
    _, v = np.linalg.eigh(cov)
    nrm = v[:, 0]
    c = float(nrm @ mu)
    if c < 0:
        nrm, c = -nrm, -c
    return nrm, c


def _ray_line(theta: float, nrm: np.ndarray, c: float) -> np.ndarray | None:
    """Point where the ray at angle theta from the origin meets the line n.x = c (None if it does not)."""
    den = nrm[0] * np.cos(theta) + nrm[1] * np.sin(theta)
    if den <= 1e-9:
        return None
    r = c / den
    return np.array([r * np.cos(theta), r * np.sin(theta)])


def point_polyline_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest segment of a polyline (vectorised)."""
    points = np.asarray(points, dtype=float)
    if len(vertices) == 1:
        return np.hypot(*(points - vertices[0]).T)
    a = vertices[:-1][None, :, :]
    b = vertices[1:][None, :, :]
    p = points[:, None, :]
    ab = b - a
    denom = np.maximum((ab * ab).sum(-1), 1e-24)
    t = np.clip(((p - a) * ab).sum(-1) / denom, 0.0, 1.0)
    proj = a + t[..., None] * ab
    return np.sqrt(((p - proj) ** 2).sum(-1)).min(axis=1)


def fit_polyline(
    points: np.ndarray, angles: np.ndarray, eps: float, min_support: int = MIN_SUPPORT
) -> tuple[np.ndarray, np.ndarray]:
    """Fit one cluster (Section 5.1, step 2).

    Args:
        points: (n, 2) points ordered by beam angle.
        angles: (n,) their beam angles (rad), increasing.
        eps: the fitting tolerance (m).
        min_support: a piece fitted to fewer points than this is marked unsupported (it may cut an unseen
            corner between its few points).

    Returns:
        (vertices (k, 2), supported (k-1,) bool). Every point lies within ``eps`` of the polyline.
    """
    verts, sup, _ = _fit(points, angles, eps, min_support)
    return verts, sup


def _fit(
    points: np.ndarray, angles: np.ndarray, eps: float, min_support: int = MIN_SUPPORT
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``fit_polyline`` plus the standard errors ``fit_se`` (k-1, 2) of its segment ends."""
    n = len(points)
    if n == 1:
        return points.copy(), np.zeros(0, dtype=bool), np.zeros((0, 2))
    verts = _merge(points, _split(points, eps), eps)
    refined = _refine(points, angles, verts, eps, min_support)
    if refined is not None:
        return refined
    # the plain polyline's vertices are single measurements: a radial error of sigma is sigma cos(phi)
    # across the segment
    v = points[verts]
    seg = np.diff(v, axis=0)
    nrm = np.column_stack((seg[:, 1], -seg[:, 0])) / np.maximum(np.hypot(*seg.T), 1e-12)[:, None]
    u = np.column_stack((np.cos(angles[verts]), np.sin(angles[verts])))
    se = np.column_stack((np.abs((nrm * u[:-1]).sum(1)), np.abs((nrm * u[1:]).sum(1))))
    return v, np.diff(verts) + 1 >= min_support, se


def _offset_se(pts: np.ndarray, angles: np.ndarray, nrm: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Standard error (units of the range sigma) of a TLS line's position across itself at points ``at``.

    Linearised: the fitted offset at abscissa t is ``sum_i w_i(t) y_i`` with ``w_i(t) = 1/n + (t - tm)
    (t_i - tm) / S_tt``, and a radial error of sigma moves point i by ``sigma cos(phi_i)`` across the line.
    """
    d = np.array([-nrm[1], nrm[0]])
    t = pts @ d
    tm = t.mean()
    stt = max(float(((t - tm) ** 2).sum()), 1e-24)
    cos2 = (np.cos(angles) * nrm[0] + np.sin(angles) * nrm[1]) ** 2
    w = 1.0 / len(t) + np.outer(np.atleast_2d(at) @ d - tm, t - tm) / stt
    return np.sqrt((w**2 * cos2).sum(axis=1))


def _refine(points: np.ndarray, angles: np.ndarray, verts: list[int], eps: float, min_support: int):
    """TLS refit of each piece and corner recovery; None when the result would break ``eps``."""
    pieces = [(verts[k], verts[k + 1]) for k in range(len(verts) - 1)]
    if len(pieces) == 1:
        own = [pieces[0]]
    else:
        # Each piece owns a disjoint run of points; two-point pieces own none (they become gap chords).
        own = []
        for i, j in pieces:
            own.append([i, j] if j - i >= 2 else None)
        for k in range(len(pieces) - 1):
            left, right = own[k], own[k + 1]
            if left is None or right is None:
                continue
            s = pieces[k][1]  # shared vertex
            # give the shared point to the piece whose chord it continues best
            nl, cl = _tls_line(points[left[0] : s])
            nr, cr = _tls_line(points[s + 1 : right[1] + 1])
            if abs(nl @ points[s] - cl) <= abs(nr @ points[s] - cr):
                right[0] = s + 1
            else:
                left[1] = s - 1
        own = [tuple(o) if o is not None and o[1] - o[0] >= 1 else None for o in own]
    fitted = [(o, *_tls_line(points[o[0] : o[1] + 1])) for o in own if o is not None]
    if not fitted:
        return None
    out_v: list[np.ndarray] = []
    out_s: list[bool] = []
    out_k: list[int] = []  # index into ``fitted`` of each segment, -1 for a chord without a fit
    raw: list[bool] = []  # per vertex: a data point kept as it was measured
    prev_end = -1  # last point owned so far
    for k, ((i0, i1), nrm, c) in enumerate(fitted):
        pts = points[i0 : i1 + 1]
        if np.abs(pts @ nrm - c).max() > eps:
            return None
        start = _ray_line(angles[i0], nrm, c)
        end = _ray_line(angles[i1], nrm, c)
        if start is None or end is None:
            return None
        # at grazing incidence the ray meets the line far from the point: keep the plain fit instead
        if np.hypot(*(start - pts[0])) > eps or np.hypot(*(end - pts[-1])) > eps:
            return None
        # points no piece owns (two-point pieces, e.g. a lone return on a wall end next to the cluster's
        # end) are kept as measured vertices, joined by chords that no fit supports
        for m in range(prev_end + 1, i0):
            if out_v:
                out_s.append(False)
                out_k.append(-1)
            out_v.append(points[m])
            raw.append(True)
        if not out_v:
            out_v.append(start)
            raw.append(False)
        elif prev_end == i0 - 1 and k > 0:
            # join with the previous piece: at the corner if the two lines meet inside the beam gap,
            # otherwise by a gap chord (no data on it)
            _, pn, pc = fitted[k - 1]
            corner = _line_intersection(pn, pc, nrm, c)
            if corner is not None and _plausible_corner(
                corner, points, fitted[k - 1][0], (i0, i1), angles, eps
            ):
                out_v[-1] = corner
            else:
                out_v.append(start)
                raw.append(False)
                out_s.append(False)
                out_k.append(-1)
        else:
            out_v.append(start)
            raw.append(False)
            out_s.append(False)
            out_k.append(-1)
        out_v.append(end)
        raw.append(False)
        out_s.append(i1 - i0 + 1 >= min_support)
        out_k.append(k)
        prev_end = i1
    for m in range(prev_end + 1, len(points)):
        out_v.append(points[m])
        raw.append(True)
        out_s.append(False)
        out_k.append(-1)
    vertices = np.array(out_v)
    supported = np.array(out_s, dtype=bool)
    if len(vertices) != len(supported) + 1:
        return None
    if point_polyline_distance(points, vertices).max() > eps * (1 + 1e-9):
        return None
    se = np.zeros((len(supported), 2))
    is_raw = np.array(raw, dtype=bool)
    for m, k in enumerate(out_k):
        if k >= 0:
            (i0, i1), nrm, _ = fitted[k]
            se[m] = _offset_se(points[i0 : i1 + 1], angles[i0 : i1 + 1], nrm, vertices[m : m + 2])
        else:  # a measured vertex is one range reading: sigma radially, sigma |cos psi| across the chord
            seg = vertices[m + 1] - vertices[m]
            nrm = np.array([seg[1], -seg[0]]) / max(float(np.hypot(*seg)), 1e-12)
            for e in (0, 1):
                if is_raw[m + e]:
                    v = vertices[m + e]
                    se[m, e] = abs(float(nrm @ v)) / max(float(np.hypot(*v)), 1e-12)
    lengths = np.hypot(*np.diff(vertices, axis=0).T)
    if np.any(lengths < 1e-12):
        keep = lengths >= 1e-12
        vertices = vertices[np.concatenate(([True], keep))]
        supported = supported[keep]
        se = se[keep]
    return vertices, supported, se


def _plausible_corner(corner, points, left: tuple[int, int], right: tuple[int, int], angles, eps) -> bool:
    """A corner between two fitted pieces is accepted when it lies inside the beam gap between them, both
    pieces are long enough for their directions to be trusted, and it is near the two gap points (two
    nearly parallel, noisy lines would otherwise meet far inside the wall)."""
    (l0, l1), (r0, r1) = left, right
    if not _in_gap(corner, angles[l1], angles[r0]):
        return False
    if min(np.hypot(*(points[l1] - points[l0])), np.hypot(*(points[r1] - points[r0]))) < 4 * eps:
        return False
    gap = np.hypot(*(points[r0] - points[l1]))
    reach = 2 * gap + eps
    return bool(np.hypot(*(corner - points[l1])) <= reach and np.hypot(*(corner - points[r0])) <= reach)


def _in_gap(p: np.ndarray, lo: float, hi: float) -> bool:
    """True when point p lies strictly between the beam angles lo < hi (as seen from the sensor)."""
    ang = lo + (np.arctan2(p[1], p[0]) - lo) % (2 * np.pi)
    return bool(lo < ang < hi and np.hypot(*p) > 0)


def _line_intersection(n1, c1, n2, c2) -> np.ndarray | None:
    det = n1[0] * n2[1] - n1[1] * n2[0]
    if abs(det) < np.sin(np.deg2rad(2.0)):
        return None
    x = (c1 * n2[1] - c2 * n1[1]) / det
    y = (n1[0] * c2 - n2[0] * c1) / det
    return np.array([x, y])


def extract_polylines(
    scan: Scan, eps: float, noise_bound: float, tau: float, max_gap: float = np.inf
) -> list[Polyline]:
    """Section 5.1: the polyline set ``Pi_l`` of one scan, counter-clockwise.

    Args:
        scan: the scan (sensor frame).
        eps: maximum distance from every point to its polyline (m).
        noise_bound: bound on range noise (m), used by the clustering threshold.
        tau: incidence limit (rad).
        max_gap: neighbouring returns farther apart than this (m) start a new cluster (``cluster_beams``).
    """
    if not (np.isfinite(eps) and eps > 0):
        raise ValueError(f"eps must be > 0, got {eps}")
    if not (np.isfinite(noise_bound) and noise_bound >= 0):
        raise ValueError(f"noise_bound must be >= 0, got {noise_bound}")
    if not 0 <= tau < np.pi / 2:
        raise ValueError(f"tau must be in [0, pi/2), got {tau}")
    if not max_gap > 0:
        raise ValueError(f"max_gap must be > 0, got {max_gap}")
    clusters = cluster_beams(scan, noise_bound, tau, max_gap)
    angles_all = scan.angles
    out = []
    for beams in clusters:
        # unwrap angles of a cluster that crosses the seam of a full-circle scan
        ang = angles_all[beams] + 2 * np.pi * (beams < beams[0])
        r = scan.ranges[beams]
        pts = np.column_stack((r * np.cos(ang), r * np.sin(ang)))
        verts, sup, se = _fit(pts, ang, eps)
        out.append(Polyline(vertices=verts, supported=sup, beams=beams, points=pts, fit_se=se))
    return out
