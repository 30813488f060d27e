"""Collinear fusion (Section 5.4, hybridmap.collinear_fusion): the vectorised one-sided Douglas-Peucker,
all rings at once, keeps exactly the vertices that the recursion chain by chain keeps, and never moves the
boundary out of the region by more than its outward tolerance."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridmap.collinear_fusion import fuse_collinear, signed_area

# The specified outward tolerance (Section 5.4 as implemented: fusion may move the boundary out of the
# union by at most 0.1 mm), written out here rather than imported, so that the tests check the module's
# constant instead of following it.
SPEC_OUTWARD_TOL = 1e-4  # m


def _dp_chain(pts: np.ndarray, tol: float, tol_out: float, orient: float) -> np.ndarray:
    """The recursion on one chain, as the fusion was written before it was vectorised (the oracle)."""
    keep = [0, len(pts) - 1]
    stack = [(0, len(pts) - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        a, ab = pts[i], pts[j] - pts[i]
        length = float(np.hypot(*ab))
        q = pts[i + 1 : j] - a
        if length < 1e-12:
            inside = outside = np.hypot(*q.T)
        else:
            d = orient * (ab[0] * q[:, 1] - ab[1] * q[:, 0]) / length
            inside, outside = -d, d
        bad = np.maximum(inside - tol, outside - tol_out)
        k = int(np.argmax(bad))
        if bad[k] > 0:
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
            keep.append(i + 1 + k)
    return np.unique(keep)


def _fuse_one(
    ring: np.ndarray, solid: np.ndarray, tol: float, hole: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    n = len(ring)
    if n <= 3:
        return ring, solid
    change = np.flatnonzero(solid != np.roll(solid, 1))
    if change.size == 0:
        change = np.array([0, n // 2])
    # the region is inside the ring, or outside it for a hole
    orient = (1.0 if signed_area(ring) > 0 else -1.0) * (-1.0 if hole else 1.0)
    keep = np.zeros(n, dtype=bool)
    for s, e in zip(change, np.append(change[1:], change[0] + n), strict=True):
        idx = np.arange(s, e + 1) % n
        keep[idx[_dp_chain(ring[idx], tol, SPEC_OUTWARD_TOL, orient)]] = True
    if keep.sum() < 3 or signed_area(ring[keep]) * signed_area(ring) <= 0:  # too few, or turned over
        return ring, solid
    return ring[keep], solid[keep]


@st.composite
def noisy_rings(draw, degenerate: bool = True):
    """Star-shaped rings with many nearly collinear vertices along straight sides, some on a coarse
    grid, some with repeated vertices, either orientation, and random labels in runs."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    sides = draw(st.integers(3, 9))
    corners = np.sort(rng.uniform(0, 2 * np.pi, sides))
    radius = rng.uniform(1.0, 6.0, sides)
    corner_xy = np.c_[radius * np.cos(corners), radius * np.sin(corners)]
    pts = []
    for a, b in zip(corner_xy, np.roll(corner_xy, -1, axis=0), strict=True):
        t = np.sort(rng.uniform(0, 1, draw(st.integers(0, 30))))
        side = (
            a + t[:, None] * (b - a) + rng.normal(0, draw(st.sampled_from([0.0, 0.002, 0.02])), (t.size, 2))
        )
        pts += [a, *side]
    ring = np.array(pts)
    if degenerate and draw(
        st.booleans()
    ):  # on a coarse grid: ties between equally far vertices (argmax takes the first)
        ring = np.round(ring / 0.25) * 0.25
        ring = ring[np.any(ring != np.roll(ring, 1, axis=0), axis=1)]
    if degenerate and draw(st.booleans()):  # repeated vertices: chords of zero length
        dup = rng.choice(len(ring), size=min(3, len(ring)), replace=False)
        ring = np.insert(ring, dup, ring[dup], axis=0)
    if draw(st.booleans()):
        ring = ring[::-1]  # clockwise: a hole's ring
    run = rng.integers(1, 12, size=len(ring))
    solid = np.repeat(rng.random(len(run)) < 0.6, run)[: len(ring)]
    if solid.size < len(ring):
        solid = np.r_[solid, np.ones(len(ring) - solid.size, bool)]
    return ring, solid


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.tuples(noisy_rings(), st.booleans()), min_size=1, max_size=5),
    st.sampled_from([0.001, 0.01, 0.05]),
)
def test_all_rings_at_once_keep_what_the_chain_by_chain_recursion_keeps(rings, tol):
    """Rings and holes (the region outside) together, either orientation, against the recursion."""
    holes = [h for _, h in rings]
    fused = fuse_collinear([r for (r, _), _ in rings], [s for (_, s), _ in rings], tol, holes=holes)
    for ((ring, solid), hole), (fr, fl) in zip(rings, fused, strict=True):
        er, el = _fuse_one(ring, solid, tol, hole)
        np.testing.assert_array_equal(fr, er)
        np.testing.assert_array_equal(fl, el)


@settings(max_examples=80, deadline=None)
@given(noisy_rings(degenerate=False), st.booleans())  # distinct vertices: each kept one is in the ring
def test_fusion_keeps_vertices_labels_and_run_ends_and_stays_inside(ring_solid, hole):
    """Fusion (Section 5.4) keeps a subsequence of the ring's vertices with their labels and every run
    end; each dropped vertex lies at most ``tol`` outside its chord (the boundary moves into the region)
    and at most the specified 1e-4 m inside it (the boundary moves out of the region), so the fused
    region gains at most 1e-4 m times the boundary length."""
    ring, solid = ring_solid
    tol = 0.01
    ((fr, fl),) = fuse_collinear([ring], [solid], tol, holes=[hole])
    # every kept vertex is one of the ring's, in order, with its own label: no vertex moves
    pos, j = [], 0
    for v in fr:
        while not (ring[j] == v).all():
            j += 1
        pos.append(j)
        j += 1
    np.testing.assert_array_equal(fl, solid[pos])
    # label changes are run ends, and run ends are kept
    change = np.flatnonzero(solid != np.roll(solid, 1))
    assert set(change) <= set(pos) or len(fr) == len(ring)
    # every dropped vertex against the chord that replaced it: the region is the ring's inside, on the
    # left of a counter-clockwise ring (positive shoelace area), or its outside for a hole
    x, y = ring.T
    orient = 1.0 if (x * np.roll(y, -1) - np.roll(x, -1) * y).sum() > 0 else -1.0
    orient *= -1.0 if hole else 1.0
    n = len(ring)
    for i0, i1 in zip(pos, [*pos[1:], pos[0] + n], strict=True):
        a, ab = ring[i0], ring[i1 % n] - ring[i0]
        q = ring[np.arange(i0 + 1, i1) % n] - a
        into_region = orient * (ab[0] * q[:, 1] - ab[1] * q[:, 0]) / np.hypot(*ab)
        assert (into_region <= SPEC_OUTWARD_TOL + 1e-12).all(), into_region.max()
        assert (into_region >= -tol - 1e-12).all(), into_region.min()
    exact, simple = shapely.Polygon(ring), shapely.Polygon(fr)
    if exact.is_valid and simple.is_valid:  # the region gains: inside the fused ring, or outside a hole's
        gained = exact.difference(simple) if hole else simple.difference(exact)
        assert gained.area <= SPEC_OUTWARD_TOL * exact.length + 1e-9


def test_a_notch_is_kept_from_a_tenth_of_a_millimetre_and_a_bump_cut_up_to_tol():
    """The one-sided tolerance on a straight solid wall of a room (Section 5.4), with ``tol`` = 1 cm: a
    vertex that pokes into the room (fusing it would move the wall out of the region) is dropped 0.09 mm
    deep and kept 0.11 mm deep; one that pokes out of it (fusing cuts into the region) is dropped 9 mm
    out and kept 11 mm out."""
    tol = 0.01

    def kept(dy: float) -> bool:
        # a 4 m square room, counter-clockwise, with one extra vertex dy above the middle of its bottom wall
        ring = np.array([(0, 0), (1, 0), (2, dy), (3, 0), (4, 0), (4, 4), (0, 4)], dtype=float)
        ((fr, _),) = fuse_collinear([ring], [np.ones(len(ring), bool)], tol)
        return bool((fr == (2.0, dy)).all(axis=1).any())

    assert not kept(0.9e-4) and kept(1.1e-4)  # into the room: at most the outward tolerance
    assert not kept(-0.009) and kept(-0.011)  # out of the room: at most tol


def test_a_straight_noiseless_wall_fuses_to_its_corners():
    side = np.linspace(0, 4, 41)[:-1]
    ring = np.r_[
        np.c_[side, 0 * side],
        np.c_[4 + 0 * side, side],
        np.c_[4 - side, 4 + 0 * side],
        np.c_[0 * side, 4 - side],
    ]
    ((fr, fl),) = fuse_collinear([ring], [np.ones(len(ring), bool)], 0.001)
    # a run end is kept where the one label all round is cut in two (vertex 0 and n // 2)
    assert {tuple(p) for p in fr} == {(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)}
    assert fl.all()


def test_rings_of_three_and_empty_input_come_back_unchanged():
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    lab = np.array([True, False, True])
    ((fr, fl),) = fuse_collinear([tri], [lab], 0.01)
    assert fr is tri and fl is lab
    assert fuse_collinear([], [], 0.01) == []
