"""Property tests of the NBV planner on random maps, against slow, obviously correct references.

The references use shapely one ray / one sample / one segment at a time; the planner's vectorised code
must agree with them (exactly for A(q) and path lengths, within the stated discretisation for zeta).
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import nbv
from nbv.gain import gain_per_ray
from nbv.overlap import visible_solid_length, visible_solid_scatter, weakest_overlap
from nbv.raycast import cast_rays, ray_directions

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ----------------------------------------------------------------------------------------------- maps
def _labels(rng: np.random.Generator, n: int, p_free: float = 0.3) -> np.ndarray:
    lab = rng.random(n) >= p_free
    lab[rng.integers(n)] = True  # at least one solid edge
    if lab.all():
        lab[rng.integers(n)] = False  # and one free edge
    return lab


def star_map(seed: int) -> nbv.MapSnapshot:
    """A random star-shaped simple polygon (5..12 vertices) with random solid/free labels."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 13))
    while True:
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        gaps = np.diff(np.r_[ang, ang[0] + 2 * np.pi])
        if gaps.max() < 0.9 * np.pi and gaps.min() > 0.05:
            break
    r = rng.uniform(2.0, 8.0, n)
    ring = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)
    return nbv.MapSnapshot.from_labelled_rings([ring], [_labels(rng, n)])


def room_with_pillars(seed: int) -> nbv.MapSnapshot:
    """A rectangular room with one or two rectangular pillars (holes); random frontier edges."""
    rng = np.random.default_rng(seed)
    w, h = rng.uniform(6, 14), rng.uniform(4, 10)
    rings = [np.array([(0, 0), (w, 0), (w, h), (0, h)])]
    labels = [_labels(rng, 4, 0.4)]
    boxes: list[shapely.Polygon] = []
    for _ in range(int(rng.integers(1, 3))):
        bw, bh = rng.uniform(0.4, 1.5), rng.uniform(0.4, 1.5)
        x, y = rng.uniform(1.2, w - 1.2 - bw), rng.uniform(1.2, h - 1.2 - bh)
        b = shapely.box(x, y, x + bw, y + bh)
        if any(b.buffer(0.8).intersects(o) for o in boxes):
            continue
        boxes.append(b)
        rings.append(np.array([(x, y), (x, y + bh), (x + bw, y + bh), (x + bw, y)]))
        labels.append(np.ones(4, bool))
    return nbv.MapSnapshot.from_labelled_rings(rings, labels)


def union_of_boxes(seed: int) -> nbv.MapSnapshot:
    """An orthogonal polygon: the union of 2..4 overlapping boxes (corridors and rooms)."""
    rng = np.random.default_rng(seed)
    geom = shapely.box(0, 0, rng.uniform(3, 8), rng.uniform(2, 6))
    for _ in range(int(rng.integers(1, 4))):
        cx, cy = random_points(geom, 1, rng)[0]
        bw, bh = rng.uniform(1.5, 7), rng.uniform(1.5, 7)
        geom = geom.union(shapely.box(cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2))
    geom = shapely.simplify(geom, 0.0)
    ring = shapely.get_coordinates(geom.exterior)[:-1]
    return nbv.MapSnapshot.from_labelled_rings([ring], [_labels(rng, len(ring))])


MAPS = {"star": star_map, "room": room_with_pillars, "boxes": union_of_boxes}
maps = st.tuples(st.sampled_from(sorted(MAPS)), st.integers(0, 2**31 - 1)).map(
    lambda t: (MAPS[t[0]](t[1]), t[1])
)


def random_points(geom: shapely.Geometry, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` uniform random points strictly inside ``geom`` (rejection sampling)."""
    x0, y0, x1, y1 = geom.bounds
    out = np.zeros((0, 2))
    for _ in range(200):
        p = rng.uniform((x0, y0), (x1, y1), (4 * n + 16, 2))
        p = p[shapely.contains_xy(geom, p[:, 0], p[:, 1])]
        out = np.vstack([out, p])
        if len(out) >= n:
            return out[:n]
    return out


# ------------------------------------------------------------------------------------------ references
def reference_gain(snapshot: nbv.MapSnapshot, q: np.ndarray, r_max: float, n_rays: int) -> np.ndarray:
    """A(q) per ray, one shapely ray at a time: cut at the first solid edge, area of the outside pieces."""
    solid = shapely.MultiLineString([list(map(tuple, e)) for e in snapshot.solid])
    dth = 2 * np.pi / n_rays
    out = np.zeros(n_rays)
    for k, d in enumerate(ray_directions(n_rays)):
        ray = shapely.LineString([q, q + r_max * d])
        hit = ray.intersection(solid)
        cut = r_max
        if not hit.is_empty:
            cut = min(cut, float(np.min(np.hypot(*(shapely.get_coordinates(hit) - q).T))))
        outside = shapely.LineString([q, q + cut * d]).difference(snapshot.region)
        for part in shapely.get_parts(outside):
            if part.is_empty or part.length == 0:
                continue
            s = np.hypot(*(shapely.get_coordinates(part) - q).T)
            out[k] += 0.5 * (s.max() ** 2 - s.min() ** 2) * dth
    return out


def reference_overlap(
    snapshot: nbv.MapSnapshot, q: np.ndarray, r_max: float, tau: float, step: float
) -> float:
    """zeta(q), one shapely sight line per sample of the solid edges (Definition 2.1, no field of view)."""
    boundary = snapshot.region.boundary
    total = 0.0
    for a, b in snapshot.solid:
        e = b - a
        length = float(np.hypot(*e))
        n = max(1, int(np.ceil(length / step)))
        normal = np.array([-e[1], e[0]]) / length
        for i in range(n):
            w = a + e * (i + 0.5) / n
            v = q - w
            dist = float(np.hypot(*v))
            if dist > r_max or abs(normal @ v) / dist < np.cos(tau):
                continue
            sight = shapely.LineString([q, w + 1e-7 * v / dist])  # the open segment q w
            if not sight.intersects(boundary):
                total += length / n
    return total


def naive_path_lengths(space: nbv.FreeSpace, start: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Shortest paths with networkx over the complete visibility graph of all vertices, start and targets."""
    shrunk = space.shrunk.buffer(1e-9, join_style="mitre")
    verts = np.vstack([shapely.get_coordinates(r)[:-1] for p in space.parts for r in shapely.get_rings(p)])
    pts = np.vstack([start[None], targets, verts])
    g = nx.Graph()
    g.add_nodes_from(range(len(pts)))
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            if (pts[i] == pts[j]).all() or shrunk.covers(shapely.LineString([pts[i], pts[j]])):
                g.add_edge(i, j, weight=float(np.hypot(*(pts[i] - pts[j]))))
    dist = nx.single_source_dijkstra_path_length(g, 0)
    return np.array([dist.get(1 + i, np.inf) for i in range(len(targets))])


# --------------------------------------------------------------------------------------------- tests
@SETTINGS
@given(maps, st.floats(3.0, 10.0), st.integers(24, 120))
def test_gain_matches_per_ray_shapely_reference(m, r_max, n_rays):
    snap, seed = m
    rng = np.random.default_rng(seed)
    q = random_points(snap.region, 3, rng)
    hits = cast_rays(q, snap.boundary.segments, n_rays, r_max)
    mine = gain_per_ray(hits, snap.boundary.is_solid, "area")
    for i in range(len(q)):
        ref = reference_gain(snap, q[i], r_max, n_rays)
        np.testing.assert_allclose(mine[i], ref, rtol=1e-7, atol=1e-7)
    # a ray whose first boundary crossing is a solid wall sees nothing of the unknown behind it
    first = hits.first()[1]
    behind_wall = (first >= 0) & snap.boundary.is_solid[np.maximum(first, 0)]
    assert (mine[behind_wall] == 0).all()


@SETTINGS
@given(maps, st.floats(3.0, 10.0), st.floats(np.deg2rad(40), np.deg2rad(85)))
def test_overlap_matches_per_sample_shapely_reference(m, r_max, tau):
    """zeta(q) (Section 4.2, step 2; Definition 2.1 without field of view) equals the per-sample shapely
    reference within one sample: only a sample within one ray spacing of an occlusion boundary may be
    misjudged, and a sample weighs at most ``step``."""
    snap, seed = m
    rng = np.random.default_rng(seed)
    q = random_points(snap.region, 3, rng)
    step, n_rays = 0.1, 720
    first = cast_rays(q, snap.boundary.segments, n_rays, r_max).first()[1]
    mine = visible_solid_length(snap, q, r_max, tau, first, step)
    for i in range(len(q)):
        ref = reference_overlap(snap, q[i], r_max, tau, step)
        assert mine[i] == pytest.approx(ref, abs=step + 1e-9), (q[i], mine[i], ref)


def test_overlap_is_exact_for_almost_every_candidate():
    """Over fixed random maps of every kind, ranges and incidence limits, zeta(q) equals the per-sample
    shapely reference to 1e-9 for at least 95% of the candidates (a misjudged sample next to an
    occlusion boundary is rare: the occluder the ray cast found there is tested against every sample
    of the cell), and every candidate within one sample (``step``)."""
    step, n_rays = 0.1, 720
    errors = []
    for kind in sorted(MAPS):
        for seed in range(6):
            snap = MAPS[kind](seed)
            rng = np.random.default_rng(seed)
            q = random_points(snap.region, 8, rng)
            r_max, tau = 3.0 + 1.4 * seed, np.deg2rad(40.0 + 9.0 * seed)
            first = cast_rays(q, snap.boundary.segments, n_rays, r_max).first()[1]
            mine = visible_solid_length(snap, q, r_max, tau, first, step)
            errors += [abs(mine[i] - reference_overlap(snap, q[i], r_max, tau, step)) for i in range(len(q))]
    errors = np.array(errors)
    assert len(errors) >= 100
    assert errors.max() <= step + 1e-9
    assert (errors <= 1e-9).mean() >= 0.95, f"only {(errors <= 1e-9).mean():.1%} of the candidates exact"


@SETTINGS
@given(maps, st.floats(3.0, 10.0), st.floats(np.deg2rad(40), np.deg2rad(85)))
def test_overlap_scatter_is_the_visible_walls_normal_moment(m, r_max, tau):
    """``S = sum l n n^T``: its trace is ``zeta``, it is positive semi-definite, and its weakest
    direction carries no more wall than the least-seen of any two orthogonal directions."""
    snap, seed = m
    rng = np.random.default_rng(seed)
    q = random_points(snap.region, 4, rng)
    first = cast_rays(q, snap.boundary.segments, 360, r_max).first()[1]
    S = visible_solid_scatter(snap, q, r_max, tau, first, 0.05)
    zeta = visible_solid_length(snap, q, r_max, tau, first, 0.05)
    np.testing.assert_allclose(S[:, 0] + S[:, 2], zeta, rtol=1e-9, atol=1e-9)
    assert (S[:, 0] * S[:, 2] - S[:, 1] ** 2 >= -1e-9).all()
    weak = weakest_overlap(S)
    assert (weak >= 0).all() and (weak <= np.minimum(S[:, 0], S[:, 2]) + 1e-9).all()
    assert (2 * weak <= zeta + 1e-9).all()


def test_weakest_overlap_of_parallel_walls_is_zero_and_of_a_corner_the_shorter_wall():
    sensor = nbv.SensorModel.from_degrees(10.0, 89.0)
    corridor = nbv.MapSnapshot.from_labelled_rings(
        [[(0, 0), (6, 0), (6, 1), (0, 1)]], [[True, False, True, False]]
    )
    room = nbv.MapSnapshot.from_labelled_rings(
        [[(0, 0), (4, 0), (4, 3), (0, 3)]], [[True, False, False, True]]
    )
    for snap, q, expect in ((corridor, (3.0, 0.5), 0.0), (room, (2.0, 1.5), 3.0)):
        first = cast_rays(np.array([q]), snap.boundary.segments, 720, sensor.r_max).first()[1]
        S = visible_solid_scatter(snap, np.array([q]), sensor.r_max, sensor.tau, first, 0.02)
        assert weakest_overlap(S)[0] == pytest.approx(expect, abs=0.05)


def start_and_targets(m, radius: float):
    """``(snap, space, start, points)``: the map's shrunk region, a start at ``points[0]`` and targets
    ``points[1:]``, all in its largest component; None when it has no two such points."""
    snap, seed = m
    rng = np.random.default_rng(seed)
    space = nbv.free_space(snap, radius)
    if not space.parts:
        return None
    part = max(range(len(space.parts)), key=lambda i: space.parts[i].area)
    pts = random_points(space.parts[part], 6, rng)
    if len(pts) < 2:
        return None
    return snap, space, nbv.locate_start(space, pts[0], 0.0), pts


@SETTINGS
@given(maps, st.floats(0.05, 0.6))
def test_paths_are_shortest_inside_shrunk_region(m, radius):
    case = start_and_targets(m, radius)
    if case is None:
        return
    snap, space, start, pts = case
    assert start is not None and not start.snapped
    tree = nbv.shortest_paths(space, start)
    L, via = tree.connect(pts[1:])
    ref = naive_path_lengths(space, pts[0], pts[1:])
    np.testing.assert_allclose(L, ref, rtol=1e-9, atol=1e-9)
    # the targets' own ray casts only speed the search up: same lengths with them
    hits = cast_rays(pts[1:], snap.boundary.segments, 90, 4.0)
    sight = nbv.FirstHits(pts[1:], hits.first()[1], snap.boundary.segments, 4.0)
    np.testing.assert_allclose(tree.connect(pts[1:], sight)[0], L, rtol=1e-12, atol=1e-12)
    grown = space.shrunk.buffer(1e-6)
    for i in range(len(L)):
        assert L[i] >= np.hypot(*(pts[1 + i] - pts[0])) - 1e-9
        if np.isfinite(L[i]):
            path = tree.path(pts[1 + i], int(via[i]))
            assert grown.covers(shapely.LineString(path))
            assert np.hypot(*np.diff(path, axis=0).T).sum() == pytest.approx(L[i], rel=1e-9)


@SETTINGS
@given(maps, st.floats(0.05, 0.6), st.floats(0.01, 0.5))
def test_paths_kept_clear_of_corners_stay_inside_and_join_the_same_points(m, radius, extra):
    """nbv.paths.keep_clear: the same start, bends and target, each bend moved by at most ``extra``, the
    whole path inside the shrunk region, and never shorter than the shortest path."""
    case = start_and_targets(m, radius)
    if case is None:
        return
    _, space, start, pts = case
    plain, clear = nbv.shortest_paths(space, start), nbv.shortest_paths(space, start, extra)
    L, via = plain.connect(pts[1:])
    grown = space.shrunk.buffer(1e-6)
    for i in np.flatnonzero(np.isfinite(L)):
        a, b = plain.path(pts[1 + i], int(via[i])), clear.path(pts[1 + i], int(via[i]))
        assert a.shape == b.shape
        np.testing.assert_array_equal(b[[0, -1]], a[[0, -1]])
        assert np.all(np.hypot(*(b - a).T) <= extra + 1e-9)
        assert grown.covers(shapely.LineString(b))
        assert np.hypot(*np.diff(b, axis=0).T).sum() >= L[i] - 1e-9


@SETTINGS
@given(maps, st.floats(0.05, 0.4))
def test_planner_paths_stay_inside_shrunk_region(m, radius):
    snap, seed = m
    rng = np.random.default_rng(seed)
    space = nbv.free_space(snap, radius)
    if not space.parts:
        return
    robot = random_points(space.shrunk, 1, rng)
    if len(robot) == 0:
        return
    sensor = nbv.SensorModel.from_degrees(6.0, 70.0)
    cfg = nbv.PlannerConfig(
        seed=seed, min_overlap=0.5, free_edge_threshold=0.2, max_candidates=60, n_rays=120
    )
    grown = space.shrunk.buffer(1e-6)
    for name in nbv.STRATEGIES:
        res = nbv.make_planner(name, cfg).plan(snap, (*robot[0], 0.0), sensor, radius)
        if res.goal is None:
            assert res.stop_reason is not None
            continue
        assert res.stop_reason is None
        assert np.allclose(res.path[0], robot[0]) and np.allclose(res.path[-1], res.goal)
        for rank in range(min(len(res.candidates), 8)):
            path = res.path_to(rank)
            assert grown.covers(shapely.LineString(path)), (name, rank, path)
            c = res.candidates[rank]
            assert np.hypot(*(np.asarray(c.position) - robot[0])) - 1e-9 <= c.L
        g = [c.g for c in res.candidates]
        assert g == sorted(g, reverse=True)
        if name == "nbv":
            assert all(c.zeta >= cfg.min_overlap for c in res.candidates)


@SETTINGS
@given(maps, st.integers(16, 200), st.floats(2.0, 9.0))
def test_visibility_radii_match_shapely(m, n_rays, r_max):
    snap, seed = m
    rng = np.random.default_rng(seed)
    q = random_points(snap.region, 2, rng)
    radii = nbv.visibility_radii(snap, q, n_rays, r_max)
    boundary = snap.region.boundary
    for i in range(len(q)):
        for k, d in enumerate(ray_directions(n_rays)):
            hit = shapely.LineString([q[i], q[i] + r_max * d]).intersection(boundary)
            dist = np.hypot(*(shapely.get_coordinates(hit) - q[i]).T)
            ref = r_max if hit.is_empty else min(r_max, float(dist.min()))
            assert radii[i, k] == pytest.approx(ref, abs=1e-9)


@SETTINGS
@given(maps, st.sampled_from([0.0, 0.05, 0.2, 0.5]), st.sampled_from([4, 16, 128]))
def test_tangent_pairs_match_all_pairs_reference(m, radius, bins):
    """The Hough-cell enumeration of the road map's tangent pairs finds exactly the pairs that testing all
    N^2 node pairs finds (radius 0 keeps the map's own sharp reflex corners, whose arcs are wide)."""
    from nbv.paths import tangent_pairs, tangent_pairs_brute

    snap, _ = m
    space = nbv.free_space(snap, radius)
    args = (space.nodes, space._e1, space._e2, space.node_part)
    got = tangent_pairs(*args, bins=bins)
    ref = tangent_pairs_brute(*args)
    np.testing.assert_array_equal(got[0], ref[0])
    np.testing.assert_array_equal(got[1], ref[1])
