"""Segment matching for model alignment (Section 5.3): hypothesise a transform from pairs of segments, verify
it against every segment, refit it by least squares and keep the best.

The paper's matcher, after geometric hashing of molecular substructures [13]: pick pairs of segments
``(u1, u2)`` of the local polylines ``Pi_l`` at random; for each, find the pairs ``(v1, v2)`` of the global
polylines ``Pi_g`` with the same relative angle; the correspondence ``u1 -> v1, u2 -> v2`` gives a transform
``T(x, y, theta)`` by least squares; collect every ``u_i -> v_i`` that matches under ``T``, recompute ``T``
from this larger correspondence and score it; keep the best. When all segments are nearly parallel the
missing parameter comes from odometry (the prior).

Conventions. By default segments are *directed* with free space on their left: Section 5.1's polylines run
counter-clockwise as seen from the sensor, and the solid edges of a safe region's boundary (Section 5.2,
counter-clockwise ring) too, so a wall can only match a wall that faces the same free space (the left wall
of a corridor never matches its right wall). With ``oriented=False`` segments are undirected lines (angles
modulo pi) and the prior decides between ``theta`` and ``theta + pi``; rotation windows stay below 90
degrees for that reason. A pose ``T = (x, y, theta)`` maps scan (sensor) coordinates to map coordinates,
``map = R(theta) scan + t``.

Least squares, as the paper says, works on the line equations, not on endpoints (segments are seen only in
part): the rotation is the weighted circular mean of the direction differences ``phi(v) - phi(u)`` (in the
doubled-angle space when directions are modulo pi) and the translation solves the point-on-line
constraints ``n_v . (R p + t) = c_v`` for points ``p`` of ``u`` that overlap ``v``.

Everything that touches all hypotheses at once is array code: relative angles are precomputed in sorted
arrays and searched with ``searchsorted`` (map pairs for the hypotheses, segment pairs for the
verification), the tests then run on the candidate triples ``(hypothesis, scan segment, map segment)``
only, and per-hypothesis sums use ``bincount``; no Python loop runs over segments or hypotheses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drivers.se2 import wrap_angle

__all__ = [
    "Lines",
    "MatchScore",
    "SegmentAlignment",
    "SegmentHypotheses",
    "Window",
    "best_transform",
    "cross_constraint",
    "hypotheses",
    "lines_of",
    "refit_poses",
    "score_poses",
]


@dataclass(frozen=True)
class Lines:
    """Segments with their line parameters (all arrays have one row per segment).

    Attributes:
        a, b: (n, 2) endpoints.
        d: (n, 2) unit direction ``(b - a) / |b - a|``.
        n: (n, 2) unit normal (``d`` turned by +90 degrees).
        c: (n,) line offset: the line is ``n . x = c``.
        length: (n,) metres.
        phi: (n,) direction angle, in [0, 2 pi).
    """

    a: np.ndarray
    b: np.ndarray
    d: np.ndarray
    n: np.ndarray
    c: np.ndarray
    length: np.ndarray
    phi: np.ndarray

    @property
    def size(self) -> int:
        return int(self.length.size)


def lines_of(segments: np.ndarray, min_length: float = 1e-6) -> Lines:
    """Line parameters of ``(n, 2, 2)`` segments; segments shorter than ``min_length`` are dropped."""
    s = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    v = s[:, 1] - s[:, 0]
    length = np.hypot(v[:, 0], v[:, 1])
    keep = length >= min_length
    s, v, length = s[keep], v[keep], length[keep]
    d = v / length[:, None]
    n = np.column_stack((-d[:, 1], d[:, 0]))
    c = np.einsum("ij,ij->i", n, s[:, 0])
    phi = np.mod(np.arctan2(d[:, 1], d[:, 0]), 2 * np.pi)
    return Lines(s[:, 0], s[:, 1], d, n, c, length, phi)


# --------------------------------------------------------------------------------------------------
# The prior's window
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Window:
    """Where a transform may lie: ``prior`` with covariance ``cov`` (body-frame tangent, x, y, theta).

    A pose passes when its rotation is within ``sigmas`` standard deviations of the prior's and its
    translation, in the prior's body frame, within Mahalanobis distance ``sigmas``.
    """

    prior: np.ndarray
    cov: np.ndarray
    sigmas: float

    @property
    def rotation(self) -> float:
        """Half-width (rad) of the rotation window, below 90 degrees (so that theta and theta + pi never
        both fit when lines are undirected)."""
        return float(min(self.sigmas * np.sqrt(self.cov[2, 2]), np.deg2rad(85.0)))

    def contains(self, poses: np.ndarray) -> np.ndarray:
        """(K,) bool for ``(K, 3)`` poses."""
        poses = np.atleast_2d(poses)
        x0, y0, t0 = self.prior
        c, s = np.cos(t0), np.sin(t0)
        dx, dy = poses[:, 0] - x0, poses[:, 1] - y0
        bx, by = c * dx + s * dy, -s * dx + c * dy
        info = np.linalg.inv(self.cov[:2, :2])
        m2 = info[0, 0] * bx * bx + 2 * info[0, 1] * bx * by + info[1, 1] * by * by
        dt = np.abs(wrap_angle(poses[:, 2] - t0))
        return (m2 <= self.sigmas**2) & (dt <= self.rotation)


def _period(p) -> float:
    """Period of segment directions: 2 pi for directed segments, pi for undirected lines."""
    return 2 * np.pi if p.oriented else np.pi


def _branch(theta: np.ndarray, near: np.ndarray | float, period: float) -> np.ndarray:
    """The angle ``theta + k period`` closest to ``near``, wrapped to [-pi, pi)."""
    k = np.round((np.asarray(near) - theta) / period)
    return wrap_angle(theta + k * period)


def _circular_mean(diff: np.ndarray, w: np.ndarray, period: float, axis: int = -1) -> np.ndarray:
    """Weighted mean of angles defined modulo ``period`` (multiplied-angle average)."""
    m = 2 * np.pi / period
    cs = (w * np.cos(m * diff)).sum(axis=axis)
    sn = (w * np.sin(m * diff)).sum(axis=axis)
    return np.arctan2(sn, cs) / m


# --------------------------------------------------------------------------------------------------
# Hypotheses
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SegmentHypotheses:
    """Candidate transforms and how many came from each source.

    Attributes:
        poses: (K, 3) distinct candidate poses inside the window.
        n_pair: candidates from segment pairs with the same relative angle (before de-duplication).
        n_single: candidates from one segment plus the prior (the parallel case).
        n_scan_pairs: scan pairs sampled.
    """

    poses: np.ndarray
    n_pair: int
    n_single: int
    n_scan_pairs: int


def _ragged_ranges(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For ranges ``[lo_i, hi_i)``: (owner i of each element, element value), vectorised."""
    cnt = np.maximum(hi - lo, 0)
    owner = np.repeat(np.arange(lo.size), cnt)
    start = np.repeat(lo - np.concatenate(([0], np.cumsum(cnt)[:-1])), cnt)
    return owner, start + np.arange(owner.size)


def _pair_hypotheses(scan: Lines, mp: Lines, win: Window, p, rng: np.random.Generator):
    """Section 5.3: sampled scan pairs -> map pairs with the same relative angle -> transforms.

    The first segment of a pair is long (``min_segment_length``: a reliable direction); the second may be
    as short as ``min_cross_segment`` (a door frame across a corridor is what fixes the position along
    it), with the relative-angle tolerance widened in proportion to its shortness.
    """
    P = _period(p)
    su_long = np.flatnonzero(scan.length >= p.min_segment_length)
    su_any = np.flatnonzero(scan.length >= p.min_cross_segment)
    mv_long = np.flatnonzero(mp.length >= p.min_segment_length)
    mv_any = np.flatnonzero(mp.length >= p.min_cross_segment)
    if su_long.size < 1 or su_any.size < 2 or mv_long.size < 1 or mv_any.size < 2:
        return np.zeros((0, 3)), 0

    def tolerance(len2):  # relative-angle tolerance for a pair whose second segment has length len2
        return p.pair_angle_tol * np.maximum(1.0, p.min_segment_length / len2)

    # ordered scan pairs (long i, any j), sufficiently non-parallel; a long-long pair is taken once
    i, j = (g.ravel() for g in np.meshgrid(su_long, su_any, indexing="ij"))
    keep = (i != j) & ~((scan.length[j] >= p.min_segment_length) & (j < i))
    i, j = i[keep], j[keep]
    rel_s = np.mod(scan.phi[j] - scan.phi[i], P)
    good = np.abs(np.sin(rel_s)) >= np.sin(p.min_pair_angle)
    i, j, rel_s = i[good], j[good], rel_s[good]
    if i.size == 0:
        return np.zeros((0, 3)), 0
    if i.size > p.max_pairs:  # sample, favouring long segments (their directions are the most reliable)
        w = scan.length[i] * scan.length[j]
        pick = rng.choice(i.size, size=p.max_pairs, replace=False, p=w / w.sum())
        i, j, rel_s = i[pick], j[pick], rel_s[pick]
    n_scan_pairs = int(i.size)
    # ordered map pairs (long a, any b), sorted by relative angle; tripled by -P, 0, +P for the wrap-around
    a, b = (g.ravel() for g in np.meshgrid(mv_long, mv_any, indexing="ij"))
    off = a != b
    a, b = a[off], b[off]
    rel_m = np.mod(mp.phi[b] - mp.phi[a], P)
    order = np.argsort(rel_m)
    rel_sorted = rel_m[order]
    ext = np.concatenate((rel_sorted - P, rel_sorted, rel_sorted + P))
    ext_idx = np.concatenate((order, order, order))
    wide = tolerance(np.minimum(scan.length[j], p.min_cross_segment))  # widest any map partner allows
    tol_s = tolerance(scan.length[j])
    lo = np.searchsorted(ext, rel_s - np.maximum(tol_s, wide), side="left")
    hi = np.searchsorted(ext, rel_s + np.maximum(tol_s, wide), side="right")
    owner, k = _ragged_ranges(lo, hi)
    u1, u2 = i[owner], j[owner]
    v1, v2 = a[ext_idx[k]], b[ext_idx[k]]
    d_rel = np.abs(wrap_angle(ext[k] - rel_s[owner]))
    fit = d_rel <= tolerance(np.minimum(scan.length[u2], mp.length[v2]))
    u1, u2, v1, v2 = u1[fit], u2[fit], v1[fit], v2[fit]
    # rotation: weighted mean of the two direction differences, on the branch nearest the prior
    diff = np.stack((mp.phi[v1] - scan.phi[u1], mp.phi[v2] - scan.phi[u2]), axis=1)
    w = np.stack((np.minimum(scan.length[u1], mp.length[v1]), np.minimum(scan.length[u2], mp.length[v2])), 1)
    theta = _branch(_circular_mean(diff, w, P), win.prior[2], P)
    ok = np.abs(wrap_angle(theta - win.prior[2])) <= win.rotation
    u1, u2, v1, v2, theta = u1[ok], u2[ok], v1[ok], v2[ok], theta[ok]
    # translation: the two line equations n_v . (R m_u + t) = c_v, m_u the scan segment's midpoint
    c, s = np.cos(theta), np.sin(theta)

    def rhs(u, v):
        m = 0.5 * (scan.a[u] + scan.b[u])
        rm = np.column_stack((c * m[:, 0] - s * m[:, 1], s * m[:, 0] + c * m[:, 1]))
        return mp.c[v] - np.einsum("ij,ij->i", mp.n[v], rm)

    n1, n2 = mp.n[v1], mp.n[v2]
    r1, r2 = rhs(u1, v1), rhs(u2, v2)
    det = n1[:, 0] * n2[:, 1] - n1[:, 1] * n2[:, 0]
    tx = (r1 * n2[:, 1] - r2 * n1[:, 1]) / det
    ty = (n1[:, 0] * r2 - n2[:, 0] * r1) / det
    poses = np.column_stack((tx, ty, theta))
    return poses[win.contains(poses)], n_scan_pairs


def _single_hypotheses(scan: Lines, mp: Lines, win: Window, p) -> np.ndarray:
    """One segment correspondence u -> v: rotation and offset across v from the lines, the offset along v
    from the prior (Section 5.3: "uses ... odometric sensing to approximate the missing parameter")."""
    su = np.flatnonzero(scan.length >= p.min_segment_length)
    mv = np.flatnonzero(mp.length >= p.min_segment_length)
    if su.size == 0 or mv.size == 0:
        return np.zeros((0, 3))
    u, v = (g.ravel() for g in np.meshgrid(su, mv, indexing="ij"))
    theta = _branch(mp.phi[v] - scan.phi[u], win.prior[2], _period(p))
    ok = np.abs(wrap_angle(theta - win.prior[2])) <= win.rotation
    u, v, theta = u[ok], v[ok], theta[ok]
    c, s = np.cos(theta), np.sin(theta)
    m = 0.5 * (scan.a[u] + scan.b[u])
    rm = np.column_stack((c * m[:, 0] - s * m[:, 1], s * m[:, 0] + c * m[:, 1]))
    t0 = win.prior[:2][None, :]
    nv = mp.n[v]
    gap = mp.c[v] - np.einsum("ij,ij->i", nv, rm + t0)
    t = t0 + gap[:, None] * nv
    poses = np.column_stack((t, theta))
    return poses[win.contains(poses)]


def hypotheses(scan: Lines, mp: Lines, win: Window, p) -> SegmentHypotheses:
    """All candidate transforms (pairs and single segments), de-duplicated and capped at
    ``p.max_hypotheses`` (a random subset, reproducible from ``p.seed``)."""
    rng = np.random.default_rng(p.seed)
    pair, n_scan_pairs = _pair_hypotheses(scan, mp, win, p, rng)
    single = _single_hypotheses(scan, mp, win, p)
    poses = np.concatenate((pair, single))
    if poses.shape[0]:
        key = np.round(poses / np.array([0.03, 0.03, 0.005])).astype(np.int64)
        _, first = np.unique(key, axis=0, return_index=True)
        poses = poses[np.sort(first)]
    if poses.shape[0] > p.max_hypotheses:
        poses = poses[np.sort(rng.choice(poses.shape[0], size=p.max_hypotheses, replace=False))]
    return SegmentHypotheses(poses, int(pair.shape[0]), int(single.shape[0]), n_scan_pairs)


# --------------------------------------------------------------------------------------------------
# Verification: which scan segments match which map segments under a transform
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Matches:
    """The matching (hypothesis k, scan segment u, map segment v) triples of K hypotheses (sparse)."""

    K: int
    k: np.ndarray  # (r,) hypothesis index
    u: np.ndarray  # (r,) scan segment index
    v: np.ndarray  # (r,) map segment index
    overlap: np.ndarray  # (r,) metres of u overlapping v along v's line
    quality: np.ndarray  # (r,) 1 - (rms distance / tolerance)^2 over the overlap, in (0, 1]
    mid: np.ndarray  # (r, 2) scan-frame midpoint of the overlapping part of u


def match_angle_tolerance(length: np.ndarray, p) -> np.ndarray:
    """Direction tolerance of a match whose shorter segment has ``length``: ``match_angle_tol`` for
    segments of ``min_segment_length`` or more, widened in proportion below (a short piece of a noisy
    polyline has a poor direction), at most ``max_match_angle_tol``."""
    return np.minimum(
        p.match_angle_tol * np.maximum(1.0, p.min_segment_length / np.maximum(length, 1e-9)),
        p.max_match_angle_tol,
    )


def _compatible(poses: np.ndarray, scan: Lines, mp: Lines, p) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(k, u, v) whose directions agree under pose k (same way if oriented), within
    :func:`match_angle_tolerance` of the shorter of u and v.

    The rotation that makes u parallel to v is ``phi_v - phi_u``; those of all (u, v) are sorted once and
    each hypothesis' window is found by ``searchsorted``, so the cost is the output size, not K n m.
    """
    P = _period(p)
    m = mp.size
    dphi = np.mod(mp.phi[None, :] - scan.phi[:, None], P).ravel()
    order = np.argsort(dphi)
    srt = dphi[order]
    ext = np.concatenate((srt - P, srt, srt + P))
    ext_idx = np.concatenate((order, order, order))
    th = np.mod(poses[:, 2], P)
    widest = float(match_angle_tolerance(np.minimum(scan.length.min(), mp.length.min()), p))
    lo = np.searchsorted(ext, th - widest, side="left")
    hi = np.searchsorted(ext, th + widest, side="right")
    k, idx = _ragged_ranges(lo, hi)
    flat = ext_idx[idx]
    u, v = flat // m, flat % m
    tol = match_angle_tolerance(np.minimum(scan.length[u], mp.length[v]), p)
    keep = np.abs(ext[idx] - th[k]) <= tol
    return k[keep], u[keep], v[keep]


def _match(poses: np.ndarray, scan: Lines, mp: Lines, p) -> _Matches:
    """Segment correspondences under each pose: parallel (:func:`match_angle_tolerance`), within
    ``match_dist_tol`` of the map line over the whole overlap, and overlapping along the line."""
    poses = np.atleast_2d(poses)
    k, u, v = _compatible(poses, scan, mp, p)
    th = poses[:, 2].copy()
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]

    def tf(q):  # scan-frame points (n, 2) -> map frame under every pose, (K, n, 2)
        x = c * q[None, :, 0] - s * q[None, :, 1] + poses[:, 0, None]
        return np.stack((x, s * q[None, :, 0] + c * q[None, :, 1] + poses[:, 1, None]), axis=-1)

    A, B = tf(scan.a)[k, u], tf(scan.b)[k, u]
    n = mp.n[v]
    dA = np.einsum("ij,ij->i", A, n) - mp.c[v]
    dB = np.einsum("ij,ij->i", B, n) - mp.c[v]
    # both ends farther than the tolerance on one side of the map line: so is every point between (the
    # interpolated distances below lie between dA and dB but for roundoff, far below the margin)
    far = p.match_dist_tol + 1e-9 * (1.0 + np.abs(dA) + np.abs(dB))
    near = np.flatnonzero(~(((dA > far) & (dB > far)) | ((dA < -far) & (dB < -far))))
    k, u, v, A, B, dA, dB = k[near], u[near], v[near], A[near], B[near], dA[near], dB[near]
    return _overlaps(poses.shape[0], k, u, v, A, B, dA, dB, scan, mp, p)


def _overlaps(n_poses: int, k, u, v, A, B, dA, dB, scan: Lines, mp: Lines, p) -> _Matches:
    """The triples (pose k, scan segment u, map segment v) whose map-frame scan segment ``A``-``B`` (signed
    distances ``dA``, ``dB`` from the map line) overlaps the map segment along its line and stays within
    ``match_dist_tol`` of it over the overlap, with their overlap length and fit quality."""
    d, a0 = mp.d[v], mp.a[v]
    sA = np.einsum("ij,ij->i", A - a0, d)
    sB = np.einsum("ij,ij->i", B - a0, d)
    lo = np.maximum(np.minimum(sA, sB), 0.0)
    hi = np.minimum(np.maximum(sA, sB), mp.length[v])
    span = sB - sA
    safe = np.where(np.abs(span) > 1e-12, span, 1.0)
    lam_lo = np.clip((lo - sA) / safe, 0.0, 1.0)
    lam_hi = np.clip((hi - sA) / safe, 0.0, 1.0)
    d_lo = dA + (dB - dA) * lam_lo
    d_hi = dA + (dB - dA) * lam_hi
    ok = (hi > lo) & (np.maximum(np.abs(d_lo), np.abs(d_hi)) <= p.match_dist_tol)
    ms2 = (d_lo * d_lo + d_lo * d_hi + d_hi * d_hi)[ok] / 3.0  # mean square of a linear function
    lam = 0.5 * (lam_lo + lam_hi)[ok]
    uu = u[ok]
    mid = scan.a[uu] + lam[:, None] * (scan.b[uu] - scan.a[uu])
    return _Matches(n_poses, k[ok], uu, v[ok], (hi - lo)[ok], 1.0 - ms2 / p.match_dist_tol**2, mid)


@dataclass(frozen=True)
class MatchScore:
    """How well a pose explains the scan segments (arrays (K,)).

    Attributes:
        score: sum over scan segments of their matched length weighted by the fit quality (metres).
        matched_length: sum over scan segments of their length that overlaps a matching map segment (m).
        n_matches: number of matching (scan segment, map segment) pairs.
    """

    score: np.ndarray
    matched_length: np.ndarray
    n_matches: np.ndarray


def _per_hypothesis(m: _Matches, weights: np.ndarray) -> np.ndarray:
    """Sum of ``weights`` over the matches of each hypothesis, (K,)."""
    return np.bincount(m.k, weights=weights, minlength=m.K)


def _score(m: _Matches, scan: Lines) -> MatchScore:
    n = scan.size
    cell = m.k * n + m.u

    def capped(wts):  # per (hypothesis, scan segment), never more than the segment's own length
        per = np.bincount(cell, weights=wts, minlength=m.K * n).reshape(m.K, n)
        return np.minimum(per, scan.length[None, :]).sum(axis=1)

    return MatchScore(capped(m.overlap * m.quality), capped(m.overlap), np.bincount(m.k, minlength=m.K))


def _refit(poses: np.ndarray, m: _Matches, mp: Lines, scan: Lines, t_prior: np.ndarray, p):
    """Least squares from all matches of each pose (Section 5.3): rotation from the line directions,
    translation from the point-on-line equations. Where the matched lines are all nearly parallel (the
    smaller eigenvalue of ``sum overlap n n^T`` below ``p.min_cross_length`` metres, or below
    ``p.degenerate_ratio`` times the larger) the translation along them is kept at the prior's
    (odometry). Returns (poses, degenerate (K,))."""
    P = _period(p)
    f = 2 * np.pi / P
    w = m.overlap * m.quality
    has = _per_hypothesis(m, w) > 0
    diff = mp.phi[m.v] - scan.phi[m.u]
    mean = np.arctan2(_per_hypothesis(m, w * np.sin(f * diff)), _per_hypothesis(m, w * np.cos(f * diff))) / f
    theta = _branch(mean, poses[:, 2], P)
    c, s = np.cos(theta[m.k]), np.sin(theta[m.k])
    n = mp.n[m.v]
    rx = c * m.mid[:, 0] - s * m.mid[:, 1]
    ry = s * m.mid[:, 0] + c * m.mid[:, 1]
    resid = mp.c[m.v] - (rx * n[:, 0] + ry * n[:, 1])  # n_v . t must equal this

    def sym(wts):  # (K, 2, 2) sum of wts n n^T
        xx, xy, yy = (_per_hypothesis(m, wts * q) for q in (n[:, 0] ** 2, n[:, 0] * n[:, 1], n[:, 1] ** 2))
        return np.stack((np.stack((xx, xy), -1), np.stack((xy, yy), -1)), -2)

    A = sym(w)
    b = np.stack((_per_hypothesis(m, w * resid * n[:, 0]), _per_hypothesis(m, w * resid * n[:, 1])), -1)
    lam = np.linalg.eigvalsh(A)  # ascending
    cross, along = _cross(m, mp, p)
    weak = (lam[:, 0] <= p.degenerate_ratio * lam[:, 1]) | (cross < p.min_cross_length)
    t = np.zeros((poses.shape[0], 2))
    strong = has & ~weak
    if strong.any():
        t[strong] = np.linalg.solve(A[strong], b[strong][..., None])[..., 0]
    deg = has & weak
    if deg.any():  # only across the walls (normal e) from the data, along them from the prior
        e = np.column_stack((-along[deg][:, 1], along[deg][:, 0]))
        t0 = np.broadcast_to(t_prior, (int(deg.sum()), 2))
        g = np.einsum("ki,ki->k", e, b[deg] - np.einsum("kij,kj->ki", A[deg], t0))
        h = np.einsum("ki,kij,kj->k", e, A[deg], e)
        t[deg] = t0 + (g / h)[:, None] * e
    out = poses.copy()
    out[has] = np.column_stack((t[has], theta[has]))
    return out, deg


def score_poses(poses: np.ndarray, scan: Lines, mp: Lines, p) -> MatchScore:
    """Verify ``(K, 3)`` poses (no refit): their matched length and fit quality."""
    return _score(_match(np.atleast_2d(poses), scan, mp, p), scan)


def refit_poses(poses: np.ndarray, scan: Lines, mp: Lines, p, t_prior: np.ndarray):
    """One verify-and-refit round for ``(K, 3)`` poses: (refitted poses, degenerate flags)."""
    poses = np.atleast_2d(poses)
    return _refit(poses, _match(poses, scan, mp, p), mp, scan, t_prior, p)


def _cross(m: _Matches, mp: Lines, p) -> tuple[np.ndarray, np.ndarray]:
    """Section 5.3's "all segments approximately parallel" test, per hypothesis.

    The dominant wall normal ``e`` is the principal axis of ``sum overlap n n^T``. Matched segments within
    ``min_pair_angle`` (plus their own direction tolerance, :func:`match_angle_tolerance`) of parallel to
    the dominant walls count as parallel: the short, noisy pieces of a fine polyline tilt by several
    degrees and must not pass for cross walls, nor may overlaps shorter than ``min_cross_segment``. The
    others contribute ``overlap sin^2`` of their angle.
    Returns (cross length (K,) in metres, unit direction along the
    dominant walls (K, 2)).
    """
    n = mp.n[m.v]
    xx, xy, yy = (_per_hypothesis(m, m.overlap * q) for q in (n[:, 0] ** 2, n[:, 0] * n[:, 1], n[:, 1] ** 2))
    S = np.stack((np.stack((xx, xy), -1), np.stack((xy, yy), -1)), -2)
    _, vec = np.linalg.eigh(S)
    e = vec[:, :, 1]  # dominant normal
    s2 = 1.0 - np.einsum("ri,ri->r", n, e[m.k]) ** 2
    # a match counts as a cross wall only beyond min_pair_angle plus its own direction uncertainty
    slack = match_angle_tolerance(np.minimum(mp.length[m.v], m.overlap), p)
    counted = np.arcsin(np.sqrt(np.clip(s2, 0.0, 1.0))) >= p.min_pair_angle + slack
    counted &= m.overlap >= p.min_cross_segment  # crumbs of a noisy polyline point anywhere
    cross = _per_hypothesis(m, m.overlap * s2 * counted)
    return cross, np.column_stack((e[:, 1], -e[:, 0]))


def cross_constraint(pose: np.ndarray, scan: Lines, mp: Lines, p) -> tuple[float, np.ndarray]:
    """At ``pose``: metres of matched segments across the dominant walls, and the (map-frame) unit
    direction along them (see :func:`_cross`); the parallel case when the first is small."""
    m = _match(np.atleast_2d(pose), scan, mp, p)
    cross, along = _cross(m, mp, p)
    return float(cross[0]), along[0]


@dataclass(frozen=True)
class SegmentAlignment:
    """The best segment-level transform.

    Attributes:
        pose: (3,) map-from-scan transform.
        score, matched_length: see :class:`MatchScore`.
        degenerate: its matched lines were all nearly parallel (translation along them from the prior).
        n_hypotheses: distinct candidate transforms evaluated.
        n_scan_pairs: scan segment pairs sampled.
    """

    pose: np.ndarray
    score: float
    matched_length: float
    degenerate: bool
    n_hypotheses: int
    n_scan_pairs: int


def best_transform(scan: Lines, mp: Lines, win: Window, p) -> SegmentAlignment | None:
    """Section 5.3's matcher: hypothesise, verify, refit, score, keep the best. None without candidates.

    Every hypothesis is verified (its matched length and fit under its own transform); the
    ``p.refine_top`` best are then refitted by least squares on their matches until the match sets settle
    (the paper refits every hypothesis; verifying first and refitting the leaders finds the same winner
    at a fraction of the cost), rescored, and the best one inside the prior's window wins.
    """
    hyp = hypotheses(scan, mp, win, p)
    if hyp.poses.shape[0] == 0:
        return None
    sc = score_poses(hyp.poses, scan, mp, p)
    top = np.argsort(-sc.score, kind="stable")[: p.refine_top]
    poses = hyp.poses[top]
    deg = np.zeros(poses.shape[0], dtype=bool)
    for _ in range(p.refit_rounds):
        new, deg = refit_poses(poses, scan, mp, p, win.prior[:2])
        step = new - poses
        step[:, 2] = wrap_angle(step[:, 2])  # a heading across +-pi moved by 1e-4 rad, not 2 pi
        moved = np.abs(step).max(initial=0.0)
        poses = new
        if moved < 1e-9:
            break
    sc = score_poses(poses, scan, mp, p)
    inside = win.contains(poses)
    if not inside.any():
        return None
    best = int(np.argmax(np.where(inside, sc.score, -np.inf)))
    return SegmentAlignment(
        poses[best].copy(),
        float(sc.score[best]),
        float(sc.matched_length[best]),
        bool(deg[best]),
        int(hyp.poses.shape[0]),
        hyp.n_scan_pairs,
    )
