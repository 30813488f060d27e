"""Review of the merge (Section 5.4): the fall-back to the exact union, and the outward tolerance of
collinear fusion when the model is extended view by view."""

from __future__ import annotations

import numpy as np
import shapely

from hybridmap.global_map import GlobalMap, merge_local_models, rings_of
from hybridmap.safe_region import ring_edges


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
