"""The pruned pairings of ALIGN give the same bits as the dense ones they replace.

* ``slam.icp._pair`` measures only the (point, segment) pairs whose grown bounding box holds the point;
  ``_pair_dense`` measures all of them;
* ``slam.segment_match._match`` drops the (pose, scan segment, map segment) triples whose two ends lie
  beyond the distance tolerance on one side of the map line before the rest of the test; the reference
  below is the former code, which tested every triple.

Explorations are chaotic: one different bit in a pairing changes a run, so equality here is exact.
"""

from __future__ import annotations

import numpy as np
import pytest

from drivers.se2 import inverse, transform_points
from slam import icp
from slam import segment_match as sm
from slam.align import AlignParams
from slam.segment_match import lines_of


def _case(seed: int):
    rng = np.random.default_rng(seed)
    m, k = int(rng.integers(1, 300)), int(rng.integers(0, 400))
    seg = rng.uniform(-5, 5, (m, 2, 2))
    if seed % 3 == 0:  # short segments, duplicated ones (ties) and a degenerate one
        seg[:, 1] = seg[:, 0] + rng.normal(0, 0.3, (m, 2))
        seg[: m // 4] = seg[m // 4 : 2 * (m // 4)]
        seg[-1, 1] = seg[-1, 0]
    on = rng.integers(0, m, k)
    t = rng.uniform(0, 1, k)
    near = seg[on, 0] + t[:, None] * (seg[on, 1] - seg[on, 0]) + rng.normal(0, 0.05, (k, 2))
    pose = np.array([rng.normal(0, 0.3), rng.normal(0, 0.3), rng.normal(0, 0.2)])
    pts = transform_points(inverse(pose), near)
    dirs = None
    if seed % 2 == 0:
        dirs = rng.normal(size=(k, 2))
        dirs /= np.hypot(dirs[:, 0], dirs[:, 1])[:, None]
    return rng, seg, pts, pose, dirs


@pytest.mark.parametrize("seed", range(60))
def test_icp_pairing_pruned_is_dense(seed):
    _, seg, pts, pose, dirs = _case(seed)
    along = np.zeros((0, 2)) if seed % 5 else np.array([[1.0, 0.0]])
    max_dist = (0.1, 0.05, 0.3)[seed % 3]
    args = (max_dist, dirs, float(np.cos(0.3)), bool(seed % 4), along, float(np.sin(0.35)))
    ok0, r0, n0 = icp._pair_dense(pts, pose, seg, icp._Pairing(*args))
    ok1, r1, n1 = icp._pair(pts, pose, seg, icp._Pairing(*args, icp._boxes(seg, max_dist)))
    assert np.array_equal(ok0, ok1)
    assert np.array_equal(r0[ok0], r1[ok1])
    assert np.array_equal(n0[ok0], n1[ok1])


def test_icp_pairing_without_finite_gate_is_dense():
    assert icp._boxes(np.zeros((3, 2, 2)), np.inf) is None
    assert icp._boxes(np.zeros((0, 2, 2)), 0.1) is None


def _match_dense(poses, scan, mp, p):
    """``segment_match._match`` without its pruning: every compatible triple through the overlap test."""
    poses = np.atleast_2d(poses)
    k, u, v = sm._compatible(poses, scan, mp, p)
    c, s = np.cos(poses[k, 2]), np.sin(poses[k, 2])

    def tf(q):
        x = c * q[:, 0] - s * q[:, 1] + poses[k, 0]
        return np.column_stack((x, s * q[:, 0] + c * q[:, 1] + poses[k, 1]))

    A, B = tf(scan.a[u]), tf(scan.b[u])
    n = mp.n[v]
    dA = np.einsum("ij,ij->i", A, n) - mp.c[v]
    dB = np.einsum("ij,ij->i", B, n) - mp.c[v]
    return sm._overlaps(poses.shape[0], k, u, v, A, B, dA, dB, scan, mp, p)  # no triple dropped first


@pytest.mark.parametrize("seed", range(40))
def test_segment_matches_pruned_are_dense(seed):
    rng = np.random.default_rng(1000 + seed)
    walls = rng.uniform(-6, 6, (int(rng.integers(5, 200)), 2, 2))
    pose = np.array([rng.normal(0, 0.5), rng.normal(0, 0.5), rng.normal(0, 0.5)])
    # scan segments: pieces of the walls seen from the pose (with noise), and a few strays
    pick = rng.integers(0, len(walls), int(rng.integers(1, 30)))
    t0, t1 = np.sort(rng.uniform(0, 1, (2, pick.size)), axis=0)
    a = walls[pick, 0] + t0[:, None] * (walls[pick, 1] - walls[pick, 0])
    b = walls[pick, 0] + t1[:, None] * (walls[pick, 1] - walls[pick, 0])
    scan_seg = np.stack((a, b), axis=1) + rng.normal(0, 0.03, (pick.size, 2, 2))
    scan_seg[: pick.size // 5] = rng.uniform(-6, 6, (pick.size // 5, 2, 2))
    inv = inverse(pose)
    scan_seg = transform_points(inv, scan_seg.reshape(-1, 2)).reshape(-1, 2, 2)
    poses = pose + rng.normal(0, [0.2, 0.2, 0.1], (int(rng.integers(1, 60)), 3))
    scan, mp, p = lines_of(scan_seg), lines_of(walls), AlignParams()
    got, ref = sm._match(poses, scan, mp, p), _match_dense(poses, scan, mp, p)
    for name in ("K", "k", "u", "v", "overlap", "quality", "mid"):
        g, r = np.asarray(getattr(got, name)), np.asarray(getattr(ref, name))
        assert g.dtype == r.dtype and np.array_equal(g, r), name
