"""MapSnapshot construction and validation, free-curve fusion and the termination test (Section 4.4)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

import nbv

ROOM = [(0, 0), (10, 0), (10, 4), (0, 4)]


def test_from_labelled_rings_open_and_closed_rings_agree():
    a = nbv.MapSnapshot.from_labelled_rings([ROOM], [[True, False, True, True]])
    b = nbv.MapSnapshot.from_labelled_rings([[*ROOM, ROOM[0]]], [[True, False, True, True]])
    assert a.region.equals(b.region)
    assert len(a.solid) == 3 and len(a.free) == 1
    np.testing.assert_array_equal(a.free[0], [[10, 0], [10, 4]])
    assert a.boundary.is_solid.sum() == 3


def test_holes_follow_even_odd_nesting():
    hole = [(4, 1), (5, 1), (5, 2), (4, 2)]
    island = [(4.3, 1.3), (4.7, 1.3), (4.7, 1.7), (4.3, 1.7)]
    snap = nbv.MapSnapshot.from_labelled_rings([ROOM, hole, island], [[True] * 4] * 3)
    assert snap.region.area == pytest.approx(40 - 1 + 0.16)
    assert isinstance(snap.region, shapely.MultiPolygon)


def test_boundary_pieces_are_oriented_with_region_on_the_left():
    hole = [(4, 1), (4, 2), (5, 2), (5, 1)]
    snap = nbv.MapSnapshot.from_labelled_rings([ROOM[::-1], hole], [[True] * 4, [True] * 4])
    seg = snap.boundary.segments
    mid = seg.mean(axis=1)
    d = seg[:, 1] - seg[:, 0]
    left = mid + 1e-3 * np.stack([-d[:, 1], d[:, 0]], axis=1) / np.hypot(*d.T)[:, None]
    assert shapely.contains_xy(snap.region, left[:, 0], left[:, 1]).all()


def test_fragmented_labels_split_the_region_boundary():
    region = shapely.box(0, 0, 10, 4)
    solid = np.array([[[0, 0], [4, 0]], [[4, 0], [10, 0]], [[10, 4], [0, 4]], [[0, 4], [0, 0]]], float)
    free = np.array([[[10, 0], [10, 1]], [[10, 1], [10, 2.5]], [[10, 2.5], [10, 4]]], float)
    snap = nbv.MapSnapshot(region, solid, free)
    assert len(snap.boundary) == 7  # bottom split in 2, right side in 3
    assert (~snap.boundary.is_solid).sum() == 3


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"region": shapely.LineString([(0, 0), (1, 1)])}, "Polygon or MultiPolygon"),
        ({"region": shapely.Polygon()}, "empty"),
        ({"region": shapely.Polygon([(0, 0), (2, 2), (2, 0), (0, 2)])}, "not a valid polygon"),
        ({"solid": np.zeros((3, 2))}, "shape (n, 2, 2)"),
        ({"solid": np.full((1, 2, 2), np.nan)}, "non-finite"),
        ({"solid": np.array([[[1, 1], [2, 2]]], float)}, "solid edge 0"),
        ({"free": np.zeros((0, 2, 2))}, "covered by neither"),
    ],
)
def test_snapshot_validation_names_the_problem(kwargs, message):
    args = {
        "region": shapely.box(0, 0, 10, 4),
        "solid": np.array([[[0, 0], [10, 0]], [[10, 4], [0, 4]], [[0, 4], [0, 0]]], float),
        "free": np.array([[[10, 0], [10, 4]]], float),
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        nbv.MapSnapshot(args["region"], args["solid"], args["free"])


@pytest.mark.parametrize(
    ("rings", "labels", "message"),
    [
        ([ROOM], [[True, True]], "has 4 edges but 2 labels"),
        ([ROOM], [], "1 rings but 0 label"),
        ([[(0, 0), (1, 0), (1, 0)]], [[True, True, True]], "fewer than 3"),
        ([[(0, 0), (2, 2), (2, 0), (0, 2)]], [[True] * 4], "self-intersecting"),
        ([np.zeros((4, 3))], [[True] * 4], "shape (p, 2)"),
    ],
)
def test_labelled_rings_validation(rings, labels, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        nbv.MapSnapshot.from_labelled_rings(rings, labels)


def _corridor_with_fragmented_frontier(n: int, zigzag: float = 0.0) -> nbv.MapSnapshot:
    """A 10 x 2 m corridor whose right end is a frontier made of ``n`` short free edges."""
    ys = np.linspace(0, 2, n + 1)
    xs = 10 + zigzag * (np.arange(n + 1) % 2)
    ring = [(0, 0), *zip(xs, ys, strict=True), (0, 2)]
    labels = [True] + [False] * n + [True, True]
    return nbv.MapSnapshot.from_labelled_rings([ring], [labels])


def test_collinear_free_fragments_are_fused_into_one_curve():
    snap = _corridor_with_fragmented_frontier(8)
    curves = nbv.free_curves(snap)
    assert len(curves) == 1
    assert curves.lengths[0] == pytest.approx(2.0)
    # each fragment (0.25 m) is below the threshold, the fused curve (2 m) is not
    assert not nbv.exploration_complete(snap, threshold=0.5)


def test_a_chain_of_short_turning_free_edges_is_one_free_curve():
    """A polygonised arc or spiral turns at every vertex: the chain is one free curve (Theorem 3.1)."""
    snap = _corridor_with_fragmented_frontier(8, zigzag=0.05)  # ~11 deg turns between fragments
    curves = nbv.free_curves(snap)
    assert len(curves) == 1
    assert curves.lengths[0] == pytest.approx(np.hypot(*np.diff(snap.free, axis=1)[:, 0].T).sum())
    assert not nbv.exploration_complete(snap, threshold=0.5)
    # fusing collinear pieces only (the other reading of Section 5.4) would call it complete
    assert len(nbv.free_curves(snap, angle_tol=np.deg2rad(1.0))) == 8
    assert nbv.exploration_complete(snap, threshold=0.5, angle_tol=np.deg2rad(1.0))


def test_no_free_edge_at_all_terminates():
    snap = nbv.MapSnapshot.from_labelled_rings([ROOM], [[True] * 4])
    assert nbv.exploration_complete(snap, 0.0)
    for name in nbv.STRATEGIES:
        res = nbv.make_planner(name).plan(snap, (1, 1, 0), nbv.SensorModel(5.0, 1.2), 0.2)
        assert res.stop_reason == "no free edge longer than the threshold"


def test_exact_and_fragmented_labelling_give_the_same_views():
    ring = [(0, 0), (12, 0), (12, 12), (10, 12), (10, 2), (0, 2)]
    labels = [True, True, False, True, True, True]
    exact = nbv.MapSnapshot.from_labelled_rings([ring], [labels])
    # the same map with every edge cut in three and the cut edges listed in a shuffled order
    seg = np.stack([np.asarray(ring, float), np.roll(np.asarray(ring, float), -1, axis=0)], axis=1)
    f = np.array([0.0, 0.3, 0.7, 1.0])
    parts = seg[:, None, 0] + (seg[:, None, 1] - seg[:, None, 0]) * f[None, :, None]
    pieces = np.stack([parts[:, :-1], parts[:, 1:]], axis=2).reshape(-1, 2, 2)
    lab = np.repeat(labels, 3)
    order = np.random.default_rng(0).permutation(len(pieces))
    pieces, lab = pieces[order], lab[order]
    split = nbv.MapSnapshot(exact.region, pieces[lab], pieces[~lab][:, ::-1])
    assert len(split.boundary) == 3 * len(exact.boundary)
    assert nbv.free_curves(split).lengths == pytest.approx(nbv.free_curves(exact).lengths)
    q = np.array([[11.0, 7.0], [10.5, 10.0], [11.5, 11.5]])
    sensor = nbv.SensorModel.from_degrees(6.0, 70.0)
    ha = nbv.cast_rays(q, exact.boundary.segments, 180, sensor.r_max)
    hb = nbv.cast_rays(q, split.boundary.segments, 180, sensor.r_max)
    ga = nbv.visibility_gain(ha, exact.boundary.is_solid)
    assert ga.min() > 0
    assert nbv.visibility_gain(hb, split.boundary.is_solid) == pytest.approx(ga, rel=1e-9, abs=1e-9)
    za = nbv.visible_solid_length(exact, q, sensor.r_max, sensor.tau, ha.first()[1], 0.05)
    zb = nbv.visible_solid_length(split, q, sensor.r_max, sensor.tau, hb.first()[1], 0.05)
    assert za.min() > 1
    assert zb == pytest.approx(za, abs=0.2)  # the same walls, sampled along differently cut pieces
