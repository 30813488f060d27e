"""Merging (Section 5.4): the global safe region is the union of local ones, labels survive, collinear
edges are fused without moving the boundary out of the union, the model is rebuilt from (pose, local
model) pairs; small obstacles (5.5)."""

from __future__ import annotations

import numpy as np
import shapely
import shapely.affinity
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.laser import LaserModel
from drivers.se2 import compose, transform_points
from drivers.world import World
from drivers.world_files import bundled_world
from hybridmap.global_map import (
    LABEL_SAMPLE,
    OUTWARD_TOL,
    GlobalMap,
    _all_samples,
    edges_along,
    free_chains,
    merge_local_models,
    rings_of,
)
from hybridmap.local_model import LocalModelParams, build_local_model
from hybridmap.safe_region import LocalSafeRegion, ring_edges

LASER = LaserModel(r_max=5.5, tau=np.deg2rad(85), n_beams=720, range_sigma=0.0)
PARAMS = LocalModelParams(eps=0.02, noise_bound=0.0)


def _locals(world: World, poses):
    rng = np.random.default_rng(0)
    return [
        (np.asarray(p), build_local_model(LASER.scan(world, p, rng), LASER.sensor_model(), PARAMS))
        for p in poses
    ]


def _room() -> World:
    free = shapely.box(0, 0, 8, 5).difference(shapely.box(3, 1.5, 4, 2.5))
    return World.from_geometry("room", free)


def test_union_is_the_union_of_local_regions_and_labels_survive():
    world = _room()
    items = _locals(world, [(1.5, 2.0, 0.3), (5.0, 1.0, 0.0), (6.5, 4.0, 1.0), (2.0, 4.5, 0.0)])
    g = merge_local_models([(p, lm.region) for p, lm in items], resolution=0.01)
    union = shapely.union_all([lm.region.transformed(p).polygon for p, lm in items], grid_size=1e-6)
    assert abs(g.region.area - union.area) < 1e-3 * union.area
    assert shapely.symmetric_difference(g.region, union, grid_size=1e-6).area < 1e-3 * union.area
    # every solid edge of the global model lies on a wall of the true world
    walls = shapely.MultiLineString(list(world.walls))
    mids = shapely.points(0.5 * (g.solid_edges()[:, 0] + g.solid_edges()[:, 1]))
    assert (shapely.distance(mids, walls) < PARAMS.eps + 1e-6).all()
    # four views see almost the whole room: most of the boundary is wall
    solid_len = np.hypot(*np.diff(g.solid_edges(), axis=1)[:, 0].T).sum()
    assert solid_len > 0.95 * world.free.boundary.length
    # every free edge of the union lies on a free edge of some local model
    free_local = np.concatenate([lm.region.transformed(p).free_edges() for p, lm in items])
    fm = shapely.points(0.5 * (g.free_edges()[:, 0] + g.free_edges()[:, 1]))
    assert (shapely.distance(fm, shapely.MultiLineString(list(free_local))) < 0.011).all()


def test_collinear_edges_are_fused():
    world = _room()
    items = _locals(world, [(1.5, 2.0, 0.3), (5.0, 1.0, 0.0), (6.5, 4.0, 1.0), (2.0, 4.5, 0.0)])
    g = merge_local_models([(p, lm.region) for p, lm in items], resolution=0.01)
    # the room's 8 straight walls end up as few long solid edges, not hundreds of beam-sized pieces
    long = np.hypot(*np.diff(g.solid_edges(), axis=1)[:, 0].T) > 0.5
    assert long.sum() <= 16
    assert len(g.solid_edges()) < 60


def test_rebuilt_from_revised_poses_follows_them():
    world = _room()
    items = _locals(world, [(1.5, 2.0, 0.3), (5.0, 1.0, 0.0)])
    g0 = merge_local_models([(p, lm.region) for p, lm in items])
    shift = np.array([0.5, -0.2, 0.1])
    g1 = merge_local_models([(compose(shift, p), lm.region) for p, lm in items])
    moved = shapely.affinity.affine_transform(
        g0.region, [np.cos(0.1), -np.sin(0.1), np.sin(0.1), np.cos(0.1), 0.5, -0.2]
    )
    assert shapely.symmetric_difference(g1.region, moved, grid_size=1e-6).area < 1e-6 * g1.region.area + 1e-5
    assert len(g1.solid_edges()) == len(g0.solid_edges())
    assert np.allclose(
        transform_points(shift, g0.solid_edges()), g1.solid_edges(), atol=3e-6
    )  # the union snaps to a 1e-6 m grid


def test_termination_measures_free_curves_not_polygon_edges():
    ring = np.array([[0, 0], [4, 0], [4, 1], [3, 1.1], [2, 1.2], [1, 1.1], [0, 1.0]], float)
    solid = np.array([True, True, False, False, False, False, True])
    chains = free_chains(ring, solid)
    assert len(chains) == 1
    length = np.hypot(*np.diff(chains[0], axis=0).T).sum()
    assert np.isclose(length, np.hypot(1, 0.1) * 2 + np.hypot(1, 0.1) * 2)


def test_small_obstacles_are_kept_apart_from_the_layout():
    world = bundled_world("office_small_obstacles")
    legs = [shapely.Polygon(h) for h in world.free.interiors if shapely.Polygon(h).area < 0.01]
    centres = np.array([p.centroid.coords[0] for p in legs])
    pose = np.array([3.0, 4.2, 0.0])
    rng = np.random.default_rng(1)
    laser = LaserModel(r_max=5.5, tau=np.deg2rad(85), n_beams=720, range_sigma=0.005)
    params = LocalModelParams(eps=0.03, noise_bound=laser.noise_bound())
    lm = build_local_model(laser.scan(world, pose, rng), laser.sensor_model(), params)
    apexes = [transform_points(pose, a) for a in lm.apexes()]
    assert len(apexes) >= 3
    # every apex is on a small obstacle (a chair leg or tripod leg), none on a wall
    for a in apexes:
        d = np.hypot(*(centres - a.mean(axis=0)).T).min()
        assert d < 0.05, f"apex at {a.mean(axis=0)} is {d:.2f} m from the nearest leg"
    # the apex edges are not walls of the layout
    g = merge_local_models([(pose, lm.region)], small_obstacles=apexes)
    walls = g.solid_edges()
    assert len(walls) > 0  # the view sees the office's walls too
    mids = 0.5 * (walls[:, 0] + walls[:, 1])
    dist = np.hypot(*(mids[:, None, :] - centres[None, :, :]).transpose(2, 0, 1)).min(axis=1)
    assert (dist > 0.05).all()
    assert len(g.small_obstacles) == len(apexes)
    # and the local region still keeps the legs out (safety)
    region = lm.region.transformed(pose).polygon
    for leg in legs:
        assert not region.contains(leg.centroid)


def _rect_with_steps(notch: float, bump: float) -> LocalSafeRegion:
    """A 4 m x 3 m solid-walled room whose bottom wall has a notch ``notch`` deep into the room between
    x = 1.0 and 1.2 (two reflex corners) and whose top wall bulges ``bump`` out between x = 2.0 and 2.2."""
    ring = np.array(
        [
            [0, 0], [1.0, 0], [1.0, notch], [1.2, notch], [1.2, 0], [4, 0], [4, 3],
            [2.2, 3], [2.2, 3 + bump], [2.0, 3 + bump], [2.0, 3], [0, 3],
        ],
        dtype=float,
    )  # fmt: skip
    return LocalSafeRegion(ring, np.ones(len(ring), dtype=bool))


def test_collinear_fusion_never_moves_the_boundary_out_of_the_union():
    local = _rect_with_steps(notch=0.005, bump=0.005)  # both within the 1 cm fusion tolerance
    exact = local.polygon
    g = merge_local_models([(np.zeros(3), local)], resolution=0.01)
    # the bump is cut off (the boundary moves into the region) ...
    assert g.region.area < exact.area - 0.9 * 0.2 * 0.005
    # ... but the notch stays: filling it would claim 1e-3 m^2 that no view saw as free
    assert g.region.difference(exact).area <= OUTWARD_TOL * exact.length
    assert not g.region.covers(shapely.Point(1.1, 0.002))


def test_fused_noisy_union_stays_within_the_exact_union():
    world = bundled_world("apartment")
    laser = LaserModel(range_sigma=0.01)
    params = LocalModelParams(eps=0.03, noise_bound=laser.noise_bound())
    rng = np.random.default_rng(3)
    pts = world.sample_free_points(rng, 8, min_clearance=0.3)
    items = []
    for p in pts:
        pose = np.array([p[0], p[1], rng.uniform(-np.pi, np.pi)])
        items.append(
            (pose, build_local_model(laser.scan(world, pose, rng), laser.sensor_model(), params).region)
        )
    union = shapely.union_all([r.transformed(p).polygon for p, r in items], grid_size=1e-6)
    g = merge_local_models(items, resolution=0.01, label_tol=params.eps)
    assert g.region.is_valid
    assert g.region.difference(union).area <= OUTWARD_TOL * union.length
    assert union.difference(g.region).area <= 0.01 * union.length  # fusion cuts in by at most 1 cm
    assert len(g.edges) < 0.8 * sum(len(ring) for ring in rings_of(union))  # and still fuses


def test_a_hole_left_outside_by_fusion_keeps_its_polygon_exact():
    # a sliver hole inside a 5 mm bulge of the wall: cutting the bulge would leave the hole outside
    ext = np.array([[0, 0], [1.0, 0], [1.0, -0.005], [1.2, -0.005], [1.2, 0], [4, 0], [4, 3], [0, 3]], float)
    hole = np.array([[1.05, -0.004], [1.05, -0.002], [1.15, -0.002], [1.15, -0.004]], float)
    region = shapely.Polygon(ext, [hole])
    edges = np.concatenate([ring_edges(r) for r in (ext, hole)])
    base = GlobalMap(region, (), (), sources=edges)
    g = merge_local_models([], resolution=0.01, base=base)
    assert g.region.is_valid
    assert len(rings_of(g.region)) == len(g.rings) == 2  # every labelled ring is a boundary of the region
    assert abs(g.region.area - region.area) < 1e-9


def test_fusion_never_grows_the_region_into_a_hole():
    """Section 5.4: fusion never moves the boundary out of the union by more than OUTWARD_TOL, on holes
    too. A 1 m pillar (a hole, clockwise) whose bottom side has a vertex 5 mm into the free space: the
    merged region must not cover the 5 mm x 1 m triangle the vertex cuts off the free space (fusion took
    a clockwise hole's inside for the region and fused the vertex away: the map grew into the obstacle;
    found by a review, session 30)."""
    ext = np.array([[0, 0], [4, 0], [4, 3], [0, 3]], float)
    hole = np.array([[1, 1], [1, 2], [2, 2], [2, 1], [1.5, 0.995]], float)
    region = shapely.Polygon(ext, [hole])
    edges = np.concatenate([ring_edges(r) for r in (ext, hole)])
    g = merge_local_models([], resolution=0.01, base=GlobalMap(region, (), (), sources=edges))
    assert g.region.difference(region).area <= 1e-4 * region.length
    assert not g.region.covers(shapely.Point(1.5, 0.998))


def test_uniting_partial_unions_of_blocks_gives_the_same_model():
    """The mapper rebuilds from cached unions of blocks of keyframes (only moved blocks re-united): the
    result is the union of everything, with the same walls and frontiers."""
    world = bundled_world("apartment")
    rng = np.random.default_rng(2)
    pts = world.sample_free_points(rng, 9, min_clearance=0.4)
    items = [(p, lm.region) for p, lm in _locals(world, [(x, y, rng.uniform(-3, 3)) for x, y in pts])]
    whole = merge_local_models(items, 0.01, label_tol=0.02)
    blocks = [merge_local_models(items[i : i + 4], 0.01, label_tol=0.02) for i in range(0, len(items), 4)]
    joined = merge_local_models([], 0.01, label_tol=0.02, base=blocks)
    assert shapely.symmetric_difference(whole.region, joined.region).area < 1e-3 * whole.region.area
    # the blocks' exact unions are united (GlobalMap.exact), so fusion moves the boundary out of the
    # union once, by at most OUTWARD_TOL, not once in the blocks and once more when they are united
    exact = shapely.union_all([r.transformed(p).polygon for p, r in items], grid_size=1e-6)
    pts = shapely.get_coordinates(shapely.segmentize(joined.region.boundary, 0.002))
    assert shapely.distance(shapely.points(pts), exact).max() <= OUTWARD_TOL

    def length(e):
        return np.hypot(*np.diff(e, axis=1)[:, 0].T).sum()

    solid, free = length(whole.solid_edges()), length(whole.free_edges())
    assert abs(length(joined.solid_edges()) - solid) < 0.01 * solid
    assert abs(length(joined.free_edges()) - free) < 0.02 * free + 0.05


def test_a_long_wall_seen_in_overlapping_pieces_stays_solid_when_the_model_is_extended():
    """Each view sees 4 m of both walls of a straight corridor, the next one 1.5 m further on; the model is
    extended view by view (the mapper's incremental merge). The fused wall of the base model spans
    several views' solid edges and must stay solid: testing each edge against a single solid segment
    labelled 10 m of seen wall in the loop lab a frontier, so exploration never ended there."""
    items = []
    for k in range(7):
        x0 = 1.5 * k
        ring = np.array([[x0, 0.0], [x0 + 4.0, 0.0], [x0 + 4.0, 1.0 + 0.002 * k], [x0, 1.0 + 0.002 * k]])
        items.append((np.zeros(3), LocalSafeRegion(ring, np.array([True, False, True, False]))))
    model = None
    for item in items:
        model = merge_local_models([item], 0.01, label_tol=0.02, base=model)
    whole = merge_local_models(items, 0.01, label_tol=0.02)
    for m in (model, whole):
        walls = m.solid_edges()
        top = walls[(walls[:, :, 1] > 0.9).all(axis=1)]
        assert np.hypot(*np.diff(top, axis=1)[:, 0].T).sum() > 13.0  # the whole 13 m wall
        assert m.longest_free_curve() < 1.1  # only the corridor's two ends stay free


def _uncovered_length(edges: np.ndarray, segments: np.ndarray, r: float) -> np.ndarray:
    """Length of each edge (k, 2, 2) outside every shapely buffer of radius ``r`` of the segments: the
    piece of the edge inside each (convex) buffer is an interval of the edge's parameter ``s`` in [0, 1];
    the gaps between the intervals, sorted by start, are what is left uncovered."""
    n = len(segments)
    bufs = shapely.buffer(shapely.linestrings(segments), r, quad_segs=8)
    lines = shapely.linestrings(edges)
    i, j = shapely.STRtree(bufs).query(lines, predicate="intersects")  # the other pieces are empty
    xy, which = shapely.get_coordinates(shapely.intersection(lines[i], bufs[j]), return_index=True)
    pair = i[which] * n + j[which]
    a, d = edges[:, 0], edges[:, 1] - edges[:, 0]
    d2 = np.maximum((d * d).sum(axis=1), 1e-300)
    s = ((xy - a[pair // n]) * d[pair // n]).sum(axis=1) / d2[pair // n]
    lo, hi = np.full(len(edges) * n, np.inf), np.full(len(edges) * n, -np.inf)
    np.minimum.at(lo, pair, s)
    np.maximum.at(hi, pair, s)
    empty = lo > hi
    lo[empty] = hi[empty] = 0.0  # an empty piece covers nothing new
    lo, hi = lo.reshape(-1, n), hi.reshape(-1, n)
    order = np.argsort(lo, axis=1)
    lo, hi = np.take_along_axis(lo, order, axis=1), np.take_along_axis(hi, order, axis=1)
    reach = np.maximum(np.maximum.accumulate(hi, axis=1), 0.0)  # covered up to, after each interval
    before = np.c_[np.zeros(len(lo)), reach[:, :-1]]
    gaps = np.clip(np.minimum(lo, 1.0) - before, 0.0, None).sum(axis=1) + np.clip(
        1.0 - reach[:, -1], 0.0, None
    )
    return gaps * np.sqrt(d2)


@settings(max_examples=120, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([0.002, 0.01, 0.02]))
def test_edge_labels_are_those_of_points_sampled_along_every_edge(seed, tol):
    """Labelling (Section 5.4): an edge is solid when its points, sampled at most ``LABEL_SAMPLE`` apart,
    all lie within tol of the solid segments (not necessarily one). Checked against exact shapely
    geometry: an edge inside the tol-buffer of the segments' union is solid, one with a point farther
    than tol + LABEL_SAMPLE / 2 from them is free (the stretch of it outside the tol-buffer is then longer
    than the sampling step, so some sample falls in it); edges in between are left undecided."""
    rng = np.random.default_rng(seed)
    segments = rng.uniform(-3, 3, (int(rng.integers(1, 30)), 2, 2))
    # edges along pieces of the segments, pieces spanning two of them, and stray edges, with noise ~ tol
    pick = rng.integers(0, len(segments), 40)
    t = np.sort(rng.uniform(-0.1, 1.1, (40, 2)), axis=1)
    a, d = segments[pick, 0], segments[pick, 1] - segments[pick, 0]
    along = np.stack([a + t[:, :1] * d, a + t[:, 1:] * d], axis=1)
    spans = np.stack([segments[pick, 1], segments[np.roll(pick, 1), 0]], axis=1)
    edges = np.concatenate([along, spans, rng.uniform(-3, 3, (10, 2, 2))])
    edges = edges + rng.normal(0, tol, edges.shape)
    labels = edges_along(edges, segments, tol)

    # the exact oracle: the stretch of an edge within r of the segments is the union of its pieces inside
    # the segments' buffers. A buffer is an inscribed polygon (its round caps cut by chords), so an edge
    # covered by the buffers of radius r lies within r of the segments, and a stretch left uncovered by
    # those of radius r / cos(pi / 32) (8 chords a quarter) is farther than r
    inside = _uncovered_length(edges, segments, tol * (1 - 1e-6)) <= 1e-12
    outside = _uncovered_length(edges, segments, (tol + LABEL_SAMPLE / 2) / np.cos(np.pi / 32)) > 1e-9
    assert not (inside & outside).any()
    np.testing.assert_array_equal(labels[inside], True)
    np.testing.assert_array_equal(labels[outside], False)
    assert (inside | outside).mean() > 0.4 and inside.any() and outside.any()  # the oracle decides
    # and the labels are those of the points sampled along every edge
    tree = shapely.STRtree(shapely.linestrings(segments))

    def near(pts):
        hit = np.zeros(len(pts), dtype=bool)
        hit[tree.query(shapely.points(pts), predicate="dwithin", distance=tol)[0]] = True
        return hit

    np.testing.assert_array_equal(labels, _all_samples(edges, near))


def test_an_edge_across_a_gap_between_two_walls_is_free():
    """An edge from the end of one wall segment to the start of the next, across a gap wider than
    2 tol + LABEL_SAMPLE, has a sample farther than tol from both: free, although both its ends lie on a
    wall; across a gap narrower than 2 tol it is within tol all along: solid. A chord cutting the corner
    between two perpendicular walls is free too (its midpoint is 0.25 m from both)."""
    tol = 0.02
    left, right = [(0.0, 0.0), (1.0, 0.0)], [(1.1, 0.0), (2.0, 0.0)]  # a 0.1 m gap > 2 tol + 0.05
    close = [(1.03, 0.0), (2.0, 0.0)]  # a 0.03 m gap < 2 tol
    up = [(1.0, 0.0), (1.0, 1.0)]
    edges = np.array(
        [
            [(1.0, 0.0), (1.1, 0.0)],  # end to start across the gap
            [(0.5, 0.0), (1.6, 0.0)],  # along both walls and the gap
            [(0.5, 0.0), (0.9, 0.0)],  # along the left wall only
        ]
    )
    np.testing.assert_array_equal(edges_along(edges, np.array([left, right]), tol), [False, False, True])
    bridged = np.array([[(1.0, 0.0), (1.03, 0.0)], [(0.5, 0.0), (1.6, 0.0)]])
    np.testing.assert_array_equal(edges_along(bridged, np.array([left, close]), tol), [True, True])
    chord = np.array([[(0.5, 0.0), (1.0, 0.5)]])
    np.testing.assert_array_equal(edges_along(chord, np.array([left, up]), tol), [False])
