"""Two-step lookahead on eq. 1 (not in the paper).

Eq. 1 scores a view by its own gain and path alone. Looking one view further, a view is worth its own
discounted gain plus the best discounted gain of a second view after it, less what the first already saw::

    v(i) = exp(-lambda L_i) (A_i + max_{j != i} exp(-lambda d_ij) (1 - o_ij) A_j)

with ``d_ij`` the shortest path between the views in the shrunk region and ``o_ij`` the share of the
unexplored space ``j`` would see that ``i`` sees as well. That share is counted on a grid: the ray
portions that make up ``A`` (Section 6.3: outside the safe region, before the first solid crossing and
``r_max``) are sampled and the cells they pass through are each view's seen set (:func:`seen_cells`).
The discount of the second step is the same exponential of path as the first's, so a second view is
worth what eq. 1 would give it from where the first leaves the robot. Planning (receding horizon)
drives to the best first view only and decides anew there.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from nbv.gain import ray_cuts
from nbv.geometry import ragged_arange
from nbv.raycast import RayHits, ray_directions

Array = np.ndarray


def outside_intervals(hits: RayHits, is_solid: Array) -> tuple[Array, Array, Array]:
    """The portions ``[t0, t1]`` of every ray that lie outside the region, before the ray's first solid
    crossing and ``r_max``; ``(key, t0, t1)`` with ``key = origin * n_rays + ray``. Origins lie strictly
    inside the region, so along a ray the crossings alternate: a leaving one opens a portion, the next
    crossing (an entry) or the cut closes it."""
    cut = ray_cuts(hits, is_solid)
    before = hits.t < cut[hits.key]
    key, t, leaving = hits.key[before], hits.t[before], hits.leaving[before]
    order = np.lexsort((t, key))
    key, t, leaving = key[order], t[order], leaving[order]
    nxt_same = np.r_[key[1:] == key[:-1], False]
    end = np.where(nxt_same, np.r_[t[1:], 0.0], cut[key])
    return key[leaving], t[leaving], end[leaving]


def seen_cells(
    origins: Array, hits: RayHits, is_solid: Array, cell: float, step: float | None = None
) -> sp.csr_matrix:
    """``(P, C)`` 0/1 matrix: the grid cells (side ``cell``, m) that each origin's outside ray
    portions pass through, sampled every ``step`` (default half a cell) along every portion. Columns are
    the cells of the samples' bounding box, row by row."""
    origins = np.asarray(origins, dtype=float).reshape(-1, 2)
    step = 0.5 * cell if step is None else step
    key, t0, t1 = outside_intervals(hits, is_solid)
    n = np.maximum(np.ceil((t1 - t0) / step).astype(np.int64), 1)
    owner, k = ragged_arange(np.zeros(n.size, np.int64), n)
    t = np.minimum(t0[owner] + (k + 0.5) * step, t1[owner])
    ray_key = key[owner]
    src = ray_key // hits.n_rays
    d = ray_directions(hits.n_rays)[ray_key % hits.n_rays]
    xy = origins[src] + t[:, None] * d
    ij = np.floor(xy / cell).astype(np.int64)
    if ij.size:
        ij -= ij.min(axis=0)
    span = ij.max(axis=0, initial=0) + 1
    col = ij[:, 0] * span[1] + ij[:, 1]
    # the conversion to CSR sums the samples that fall in one cell: each seen cell counts once
    m = sp.csr_matrix((np.ones(src.size), (src, col)), shape=(hits.n_origins, int(span[0] * span[1])))
    m.data[:] = 1.0
    return m


def shared_share(seen: sp.csr_matrix) -> Array:
    """``(P, P)`` ``o[i, j]``: the share of ``j``'s seen cells that ``i`` sees as well (0 where ``j``
    sees none)."""
    both = (seen @ seen.T).toarray()
    size = np.asarray(seen.sum(axis=1)).reshape(-1)
    return np.divide(both, size[None, :], out=np.zeros_like(both), where=size[None, :] > 0)


def two_step_value(A: Array, L: Array, dist: Array, shared: Array, lam: float) -> Array:
    """``v(i) = exp(-lam L_i) (A_i + max_{j != i} exp(-lam d_ij) (1 - o_ij) A_j)`` (module docstring);
    ``dist`` ``(P, P)`` between the views (inf: no path, no second step), ``shared`` from
    :func:`shared_share`."""
    A = np.asarray(A, dtype=float)
    L = np.asarray(L, dtype=float)
    second = np.exp(-lam * np.asarray(dist, dtype=float)) * (1.0 - shared) * A[None, :]
    np.fill_diagonal(second, 0.0)
    best = second.max(axis=1, initial=0.0)
    return np.exp(-lam * L) * (A + best)
