"""The merge (Section 5.4): the fall-back to the exact union, and the outward tolerance of
collinear fusion when the model is extended view by view."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from sim_poses import random_walk

from drivers.laser import LaserModel
from drivers.world import World
from drivers.world_files import bundled_world
from hybridmap.collinear_fusion import fuse_collinear, signed_area
from hybridmap.global_map import OUTWARD_TOL, GlobalMap, merge_local_models, rings_of
from hybridmap.local_model import LocalModelParams, build_local_model
from hybridmap.safe_region import LocalSafeRegion, ring_edges


def _is_edge(edges: np.ndarray, a, b) -> np.ndarray:
    return np.isclose(edges, [a, b]).all(axis=(1, 2)) | np.isclose(edges, [b, a]).all(axis=(1, 2))


def test_fused_parts_overlapping_fall_back_to_the_exact_union_with_an_island_in_a_hole():
    """A square region with a 10 m hole, and an island inside the hole 50 micrometres from it. The
    island's left side has a vertex 90 micrometres into the island (fused away: the side moves out by
    less than OUTWARD_TOL), and the hole's left side a vertex 100 micrometres into the hole where its
    label changes (kept): the fused island overlaps the outer part, so the merge falls back to the exact
    union. Rebuilt from its rings, the hole went to the island too (its centroid lies in the island): an
    invalid region 100 m^2 short."""
    ext = np.array([[-10, -10], [10, -10], [10, 10], [-10, 10]], float)
    hole = np.array([[-5, -5], [5, -5], [5, 5], [-5, 5], [-4.9999, 0.0]])[::-1]
    island = np.array([[-4.99995, -4], [4, -4], [4, 4], [-4.99995, 4], [-4.99985, 0.0]])
    region = shapely.MultiPolygon([shapely.Polygon(ext, [hole]), shapely.Polygon(island)])
    assert region.is_valid
    edges = np.concatenate([ring_edges(r) for r in rings_of(region)])
    # the hole's upper left side and the island's bottom are free (label changes at the right places)
    free = _is_edge(edges, (-4.9999, 0), (-5, 5)) | _is_edge(edges, (-4.99995, -4), (4, -4))
    g = merge_local_models([], resolution=0.01, base=GlobalMap(region, (), (), sources=edges[~free]))
    assert g.region.is_valid
    assert abs(g.region.area - region.area) < 1e-6
    assert len(rings_of(g.region)) == len(g.rings) == 3
    assert g.solid_edges().shape[0] + g.free_edges().shape[0] == len(g.edges)


def _farthest_outside(region, union, step: float = 0.002) -> float:
    """How far the boundary of ``region`` (sampled every ``step``) gets out of ``union``."""
    pts = shapely.get_coordinates(shapely.segmentize(region.boundary, step))
    return float(shapely.distance(shapely.points(pts), union).max())


def test_extending_the_model_view_by_view_does_not_add_up_fusions_outward_moves():
    """Section 5.4 as implemented: fusion moves the boundary out of the union by at most OUTWARD_TOL.
    A wall bulging slightly into the free space (``y = -0.001 x^2``, a large round pillar) seen in 40
    steps of 5 cm, the model extended view by view as the mapper does: each fusion dropped the last
    step's end vertex, 0.001 * k * 0.05^2 <= OUTWARD_TOL behind the new chord, so the 2 m chord ended
    1 mm (10 OUTWARD_TOL) out of the union, into the pillar. Uniting the base's exact union keeps it to
    what one fusion does."""

    def wall(x):
        return -0.001 * x * x

    items, model = [], None
    for k in range(1, 41):
        x0, x1 = 0.05 * (k - 1), 0.05 * k
        ring = np.array([[x0, wall(x0)], [x1, wall(x1)], [x1, 1.0], [x0, 1.0]])
        items.append((np.zeros(3), LocalSafeRegion(ring, np.array([True, True, False, True]))))
        model = merge_local_models([items[-1]], 0.01, base=model)
    union = shapely.union_all([r.polygon for _, r in items], grid_size=1e-6)
    whole = merge_local_models(items, 0.01)
    assert _farthest_outside(whole.region, union) <= OUTWARD_TOL
    assert _farthest_outside(model.region, union) <= OUTWARD_TOL
    assert shapely.difference(model.region, union).area <= OUTWARD_TOL * union.length
    assert len(model.edges) < 0.8 * len(rings_of(union)[0])  # and it still fuses


def _random_world(rng: np.random.Generator) -> World:
    """A few overlapping rectangular rooms with small square pillars: the largest free component."""
    free = shapely.union_all(
        [shapely.box(0, 0, *rng.uniform(3, 6, 2))]
        + [
            shapely.box(x, y, x + rng.uniform(1, 4), y + rng.uniform(0.8, 3))
            for x, y in rng.uniform(0, 5, (3, 2))
        ]
    )
    for x, y in rng.uniform(0, 5, (int(rng.integers(0, 3)), 2)):
        free = free.difference(shapely.box(x, y, x + rng.uniform(0.1, 0.6), y + rng.uniform(0.1, 0.6)))
    return World.from_geometry("random", max(getattr(free, "geoms", [free]), key=lambda g: g.area))


LASER = LaserModel(range_sigma=0.01, n_beams=180)
PARAMS = LocalModelParams(eps=0.03, noise_bound=LASER.noise_bound())


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_view_by_view_model_stays_within_outward_tol_of_the_union_and_valid(seed, apartment):
    """Random walks in random worlds (or the apartment), noisy scans and registration, the model extended
    view by view: after every merge the region is valid, its rings are its boundary, its boundary stays
    within OUTWARD_TOL of the exact union of the local regions, and every solid edge lies on a wall."""
    rng = np.random.default_rng(seed)
    world = bundled_world("apartment") if apartment else _random_world(rng)
    walls = shapely.MultiLineString(list(world.walls))
    items, model = [], None
    for p in random_walk(world, rng, 8, 0.6):
        truth = np.asarray(p)
        lm = build_local_model(LASER.scan(world, truth, rng), LASER.sensor_model(), PARAMS)
        est = truth + np.r_[rng.normal(0, 0.01, 2), rng.normal(0, 0.005)]  # a registration error
        items.append((est, lm.region))
        model = merge_local_models([items[-1]], 0.01, label_tol=PARAMS.eps, base=model)
        union = shapely.union_all([r.transformed(q).polygon for q, r in items], grid_size=1e-6)
        assert model.region.is_valid
        assert len(rings_of(model.region)) == len(model.rings)
        assert _farthest_outside(model.region, union) <= OUTWARD_TOL + 1e-6
    mids = shapely.points(0.5 * (model.solid_edges()[:, 0] + model.solid_edges()[:, 1]))
    slack = PARAMS.eps + 0.01 + PARAMS.noise_bound + 0.05  # eps, fusion, range noise, registration
    assert (shapely.distance(mids, walls) < slack).all()


def test_a_sliver_thinner_than_tol_is_not_turned_over_by_fusion():
    """A 2 m sliver of safe region at most 6 mm thick, walled all round (the mapper's label tolerance,
    3 cm). Fusion dropped its corner (2, 0): the triangle left over runs clockwise, and the region became
    the triangle above the sliver's top, 2 mm (20 OUTWARD_TOL) out of it. Such a ring is kept as it was."""
    ring = np.array([[2, 0.006], [1, 0.002], [0, 0.002], [2, 0]])
    sliver = shapely.Polygon(ring)
    g = merge_local_models([], 0.01, label_tol=0.03, base=GlobalMap(sliver, (), (), sources=ring_edges(ring)))
    assert g.region.is_valid
    assert _farthest_outside(g.region, sliver, 0.001) <= OUTWARD_TOL
    assert all(signed_area(r) > 0 for r in g.rings)  # exteriors counter-clockwise


# most random rings of 4-12 points cross themselves and are filtered out (about 6 in 7): on purpose
@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.integers(0, 2**32 - 1), st.integers(4, 12), st.booleans(), st.booleans())
def test_fused_slivers_and_sliver_holes_gain_at_most_outward_tol(seed, n, on_grid, hole):
    """Random rings 2 m long and at most 1.2 cm thick (the slivers a union leaves where two views of a
    wall disagree), as regions or holes, random labels: the region fusion gains lies within OUTWARD_TOL
    of the ring's region, and a fused ring keeps its orientation."""
    rng = np.random.default_rng(seed)
    if on_grid:
        ring = np.c_[rng.integers(0, 5, n) * 0.5, rng.integers(0, 7, n) * 0.002]
    else:
        ring = np.c_[rng.uniform(0, 2, n), rng.uniform(0, 0.012, n)]
    poly = shapely.Polygon(ring)
    assume(poly.is_valid and poly.area > 1e-6 and len(np.unique(ring, axis=0)) == n)
    ring = ring if (signed_area(ring) > 0) != hole else ring[::-1]  # holes run clockwise
    ((fused, _),) = fuse_collinear([ring], [rng.random(n) < 0.5], 0.01, holes=[hole])
    assert np.sign(signed_area(fused)) == np.sign(signed_area(ring))
    if len(fused) == n or not shapely.LinearRing(fused).is_simple:
        return  # unchanged, or left to the caller (merge_local_models keeps the ring as it was)
    kept = shapely.Polygon(fused)
    gained = poly.difference(kept) if hole else kept.difference(poly)
    if gained.is_empty:
        return
    region = shapely.box(-1, -1, 3, 1).difference(poly) if hole else poly
    assert _farthest_outside(gained, region, 0.001) <= OUTWARD_TOL + 1e-9
