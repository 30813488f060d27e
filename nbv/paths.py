"""Collision-free shortest paths for a disc robot of radius ``R`` (Section 6.2; Section 4.2 step 3).

1. The safe region is shrunk by ``R`` (``buffer(-R)`` with mitred joins, which keeps one vertex per corner
   and errs on the safe side at obstacle corners).  Once per snapshot and radius.
2. Shortest paths in a polygonal domain bend only at its reflex vertices, along lines tangent to the
   boundary there.  The road map is the *reduced visibility graph*: nodes are the reflex vertices of the
   shrunk region, edges join mutually visible pairs whose line is tangent at both ends.  The pairs tangent
   at both ends are enumerated through Hough cells of their common line (:func:`tangent_pairs`: about
   linear in the number of nodes N, where testing all pairs is O(N^2)), and each gets the exact test: GEOS
   ``contains_properly`` against the shrunk region grown by ``SLACK`` (prepared, so O(log n) a pair).
   Once per snapshot and radius.
3. One single-source Dijkstra (``scipy.sparse.csgraph``) from the robot over road map + robot.  Candidates
   are sinks of that graph (a shortest path never bends at a candidate): ``L(q)`` is the minimum over
   visible, tangent nodes ``v`` (or the robot) of ``dist(v) + |v q|``; the options are tested cheapest
   first (see :meth:`ShortestPathTree.connect`), so the first one that passes is optimal.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree
from shapely.geometry.base import BaseGeometry

from nbv.geometry import chunk_bounds, cross, oriented_rings, polygon_parts, ragged_arange
from nbv.raycast import FirstHits
from nbv.snapshot import MapSnapshot

Array = np.ndarray

#: the shrunk region is grown by this much (m) before testing that a path segment lies inside it
SLACK = 1e-9
#: direction bins of the Hough cells that enumerate tangent node pairs (see :func:`tangent_pairs`)
HOUGH_BINS = 128
#: up to this many road-map nodes, testing all pairs is cheaper than the Hough cells (both give the same
#: pairs; measured on the road maps of large_house: all pairs 0.4 / 3.1 / 12 ms at 100 / 312 / 790 nodes,
#: the Hough cells 0.4 / 0.9 / 1.9 ms)
BRUTE_NODES = 100
#: angle (rad) by which every node's set of tangent directions is widened (far above the tests' roundoff)
_ANGLE_PAD = 1e-6
#: relative tolerance of the orientation tests (collinear within this counts as collinear)
_REL = 1e-9


def _prepared(geom: BaseGeometry) -> BaseGeometry:
    g = shapely.from_wkb(shapely.to_wkb(geom))
    shapely.prepare(g)
    return g


def _unit(v: Array) -> Array:
    return v / np.hypot(v[..., 0], v[..., 1])[..., None]


def _tangent(d: Array, e1: Array, e2: Array) -> Array:
    """Whether a line of direction ``d`` through a node leaves both its ring neighbours (unit directions
    ``e1``, ``e2`` from the node) on one side, i.e. the line is tangent to the boundary there."""
    dx, dy = d[..., 0], d[..., 1]
    s1 = dx * e1[..., 1] - dy * e1[..., 0]
    s2 = dx * e2[..., 1] - dy * e2[..., 0]
    tol = _REL * np.sqrt(dx * dx + dy * dy)
    return ~(((s1 > tol) & (s2 < -tol)) | ((s1 < -tol) & (s2 > tol)))


def tangent_pairs_brute(
    nodes: Array, e1: Array, e2: Array, part: Array, chunk: int = 1 << 17
) -> tuple[Array, Array]:
    """All node pairs ``i < j`` of one part whose line is tangent at both ends, by testing every pair
    (O(N^2); the reference for :func:`tangent_pairs`)."""
    pi, pj = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for k in np.unique(part):
        idx = np.flatnonzero(part == k)
        rows = max(1, chunk // max(idx.size, 1))
        for r0 in range(0, idx.size - 1, rows):
            r1 = min(r0 + rows, idx.size - 1)
            d = nodes[idx[r0:r1], None, :] - nodes[idx[None, r0 + 1 :], :]  # columns j > r0
            ok = _tangent(d, e1[idx[r0:r1], None, :], e2[idx[r0:r1], None, :])
            ok &= _tangent(d, e1[idx[None, r0 + 1 :]], e2[idx[None, r0 + 1 :]])
            ok &= np.arange(r0 + 1, idx.size)[None, :] > np.arange(r0, r1)[:, None]
            ii, jj = np.nonzero(ok)
            pi.append(idx[ii + r0])
            pj.append(idx[jj + r0 + 1])
    return np.concatenate(pi), np.concatenate(pj)


def tangent_pairs(
    nodes: Array, e1: Array, e2: Array, part: Array, bins: int = HOUGH_BINS
) -> tuple[Array, Array]:
    """All node pairs ``i < j`` of one part whose line is tangent at both ends, sorted; the same set as
    :func:`tangent_pairs_brute` without testing all N^2 pairs.

    The lines tangent at a node ``x`` have their direction ``theta`` (mod pi) in an arc ``I`` of width
    ``pi - alpha`` (``alpha``: the angle between the node's two ring edges) centred on the direction from
    its ring predecessor to its successor: a few degrees at the vertices of the arcs that eroding by the
    robot's disc makes.  Each node's tangent lines form a curve ``s = n(theta) . x`` over ``I`` in the
    Hough plane (``n``: the line's normal); the line through a tangent pair lies on both curves, so the two
    nodes share the Hough cell ``(theta bin, s bin)`` that contains it.  Each node is entered in every cell
    its curve may cross (conservatively: ``|ds/dtheta| <= |x|``, and ``I`` widened by ``_ANGLE_PAD``), only
    nodes sharing a cell are paired, and the pairs get the exact tangency test.  Work is about
    ``N * (entries per node) * (nodes per cell)`` instead of ``N^2``.
    """
    n = len(nodes)
    if n < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    centre = nodes.mean(axis=0)
    xy = nodes - centre
    r = np.hypot(xy[:, 0], xy[:, 1])
    chord = e2 - e1
    c = np.arctan2(chord[:, 1], chord[:, 0]) % np.pi
    alpha = np.arctan2(np.abs(cross(e1, e2)), np.einsum("ij,ij->i", e1, e2))
    h = 0.5 * (np.pi - alpha) + _ANGLE_PAD
    w = np.pi / bins
    wide = h >= 0.5 * np.pi
    k_lo = np.where(wide, 0, np.floor((c - h) / w)).astype(np.int64)
    k_hi = np.where(wide, bins - 1, np.floor((c + h) / w)).astype(np.int64)
    # entries (node, theta bin) with the theta range of the node's arc inside the bin
    node, k = ragged_arange(k_lo, k_hi - k_lo + 1)
    lo = np.maximum(k * w, np.where(wide, -np.inf, c - h)[node])
    hi = np.minimum((k + 1) * w, np.where(wide, np.inf, c + h)[node])
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    s = -np.sin(mid) * xy[node, 0] + np.cos(mid) * xy[node, 1]
    spread = r[node] * half + 1e-9 * (1.0 + r[node])
    # theta outside [0, pi) is the same line with theta -/+ pi and the opposite normal
    wrap = (k < 0) | (k >= bins)
    s = np.where(wrap, -s, s)
    k = k % bins
    ds = max(w * float(np.median(r)), 1e-6)
    j_lo = np.floor((s - spread) / ds).astype(np.int64)
    j_hi = np.floor((s + spread) / ds).astype(np.int64)
    own, sj = ragged_arange(j_lo, j_hi - j_lo + 1)
    node, k = node[own], k[own]
    # cell key (part, theta bin, s bin); sort the entries by it and pair the entries of every cell
    key = np.stack([part[node], k, sj])
    order = np.lexsort(key[::-1])
    key, node = key[:, order], node[order]
    new = np.r_[True, np.any(key[:, 1:] != key[:, :-1], axis=0)]
    start = np.flatnonzero(new)
    end = np.r_[start[1:], node.size]
    pos = np.arange(node.size)
    stop = np.repeat(end, end - start)
    owner, other = ragged_arange(pos + 1, stop - pos - 1)
    a, b = node[owner], node[other]
    a, b = np.minimum(a, b), np.maximum(a, b)
    keep = a != b
    pair = np.unique(a[keep] * n + b[keep])
    a, b = pair // n, pair % n
    d = nodes[a] - nodes[b]
    ok = _tangent(d, e1[a], e2[a]) & _tangent(d, e1[b], e2[b])
    return a[ok], b[ok]


@dataclass(frozen=True, eq=False)
class FreeSpace:
    """The shrunk safe region and its reduced visibility graph (Section 6.2).

    Attributes:
        radius: the robot radius ``R`` the region was shrunk by.
        shrunk: ``S_g`` shrunk by ``R`` (Polygon, MultiPolygon or empty).
        parts: its connected components.
        nodes: ``(N, 2)`` reflex vertices of the shrunk region; ``node_part``, ``node_prev``, ``node_next``:
            their component and ring neighbours.
        edges: ``(E, 2)`` node pairs joined in the reduced visibility graph; ``edge_length``: their lengths.
    """

    radius: float
    shrunk: BaseGeometry
    parts: list[shapely.Polygon]
    nodes: Array
    node_part: Array
    node_prev: Array
    node_next: Array
    edges: Array
    edge_length: Array
    _e1: Array = field(repr=False)
    _e2: Array = field(repr=False)
    _inside: list[BaseGeometry] = field(repr=False)
    _tests: list[BaseGeometry] = field(repr=False)

    def tangent_from(self, node: Array, points: Array) -> Array:
        """Whether the line from each point through ``nodes[node]`` is tangent to the boundary there."""
        return _tangent(self.nodes[node] - points, self._e1[node], self._e2[node])

    def part_of(self, points: Array, *, closed: bool = False) -> Array:
        """Component index of each point (-1 outside); ``closed``: boundary points (within SLACK) count."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        out = np.full(len(pts), -1, dtype=np.int64)
        for i, g in enumerate(self._tests if closed else self._inside):
            inside = (out < 0) & shapely.contains_xy(g, pts[:, 0], pts[:, 1])
            out[inside] = i
        return out

    def segments_inside(self, part: int, p: Array, q: Array) -> Array:
        """Whether each segment ``p q`` lies inside component ``part`` (grown by SLACK)."""
        p = np.asarray(p, dtype=float).reshape(-1, 2)
        q = np.asarray(q, dtype=float).reshape(-1, 2)
        if len(p) == 0:
            return np.zeros(0, bool)
        same = np.all(p == q, axis=1)
        qq = np.where(same[:, None], q + SLACK / 4, q)
        ok = shapely.contains_properly(self._tests[part], shapely.linestrings(np.stack([p, qq], axis=1)))
        return ok

    def path_inside(self, path: Array) -> bool:
        """Whether a polyline lies inside the shrunk region (grown by SLACK)."""
        path = np.asarray(path, dtype=float)
        if len(path) < 2:
            return bool(self.part_of(path, closed=True)[0] >= 0) if len(path) else False
        part = int(self.part_of(path[:1], closed=True)[0])
        return part >= 0 and bool(self.segments_inside(part, path[:-1], path[1:]).all())


def shrink(region: BaseGeometry, radius: float) -> BaseGeometry:
    """``S_g`` shrunk by the robot radius (6.2 step 1): the points at least ``R`` from ``dS_g``.

    Round joins give the exact erosion by a disc (mitred ones cut up to ``mitre_limit * R`` deep behind
    the narrow spikes that free curves and small obstacles make, which can wrongly disconnect the robot).
    An arc is drawn with its number of chords rounded to the nearest multiple of ``pi / 2 quad_segs``
    (GEOS ``addDirectedFillet``), so a chord spans up to 1.5 of them and its midpoint lies
    ``r cos(3 pi / 8 quad_segs)`` from the corner: the radius is padded to ``R / cos(3 pi / 8 quad_segs)``,
    which keeps every chord at least ``R`` off."""
    if radius == 0:
        return region
    quad_segs = 16
    pad = radius * (1 / np.cos(3 * np.pi / (8 * quad_segs)) - 1)
    return region.buffer(-(radius + pad), quad_segs=quad_segs, join_style="round")


def free_space(snapshot: MapSnapshot, radius: float, chunk: int = 1 << 17) -> FreeSpace:
    """The shrunk region and its reduced visibility graph, cached on the snapshot per radius."""
    if not (np.isfinite(radius) and radius >= 0):
        raise ValueError(f"robot radius must be >= 0, got {radius}")
    return snapshot.cached(("free_space", float(radius)), lambda: _build_free_space(snapshot, radius, chunk))


def _build_free_space(snapshot: MapSnapshot, radius: float, chunk: int) -> FreeSpace:
    shrunk = shrink(snapshot.region, radius)
    parts = polygon_parts(shrunk) if not shrunk.is_empty else []
    nodes, prev, nxt, part_id = [], [], [], []
    for i, poly in enumerate(parts):
        for xy in oriented_rings(poly):
            p, n = np.roll(xy, 1, axis=0), np.roll(xy, -1, axis=0)
            e1, e2 = xy - p, n - xy
            turn = cross(e1, e2)
            scale = np.hypot(e1[:, 0], e1[:, 1]) * np.hypot(e2[:, 0], e2[:, 1])
            reflex = turn < -1e-12 * scale
            nodes.append(xy[reflex])
            prev.append(p[reflex])
            nxt.append(n[reflex])
            part_id.append(np.full(int(reflex.sum()), i))
    empty2 = np.zeros((0, 2))
    nodes_a = np.concatenate(nodes) if nodes else empty2
    prev_a = np.concatenate(prev) if prev else empty2
    next_a = np.concatenate(nxt) if nxt else empty2
    part_a = np.concatenate(part_id).astype(np.int64) if part_id else np.zeros(0, np.int64)
    tests = [_prepared(p.buffer(SLACK, join_style="mitre")) for p in parts]
    inside = [_prepared(p) for p in parts]
    space = FreeSpace(
        radius=float(radius),
        shrunk=shrunk,
        parts=parts,
        nodes=nodes_a,
        node_part=part_a,
        node_prev=prev_a,
        node_next=next_a,
        edges=np.zeros((0, 2), np.int64),
        edge_length=np.zeros(0),
        _e1=_unit(prev_a - nodes_a),
        _e2=_unit(next_a - nodes_a),
        _inside=inside,
        _tests=tests,
    )
    # node pairs whose line is tangent at both ends (all pairs tested while that is cheap, else through
    # Hough cells), then the exact test of each
    find = tangent_pairs_brute if len(nodes_a) <= BRUTE_NODES else tangent_pairs
    i, j = find(nodes_a, space._e1, space._e2, part_a)
    vis = np.zeros(i.size, bool)
    for k in range(len(parts)):
        m = np.flatnonzero(part_a[i] == k)
        for lo, hi in chunk_bounds(np.ones(m.size), chunk):
            sel = m[lo:hi]
            vis[sel] = space.segments_inside(k, nodes_a[i[sel]], nodes_a[j[sel]])
    edges = [np.stack([i[vis], j[vis]], axis=1)]
    e = np.concatenate(edges) if edges else np.zeros((0, 2), np.int64)
    length = np.hypot(*(nodes_a[e[:, 0]] - nodes_a[e[:, 1]]).T) if len(e) else np.zeros(0)
    object.__setattr__(space, "edges", e)
    object.__setattr__(space, "edge_length", length)
    return space


@dataclass(frozen=True)
class Start:
    """Where path planning starts.

    Attributes:
        robot: the robot's position.
        point: the start of the planned paths: the robot itself, or the nearest point of the shrunk region
            when the robot lies slightly outside it (``snapped``).
        snapped: True when ``point`` differs from ``robot``.
        offset: distance from ``robot`` to ``point`` (m).
        part: component of the shrunk region containing ``point``.
    """

    robot: tuple[float, float]
    point: tuple[float, float]
    snapped: bool
    offset: float
    part: int


def locate_start(
    space: FreeSpace, robot: Array, max_offset: float, walls: Array | None = None
) -> Start | None:
    """Where planning starts: the robot, or its nearest point in the shrunk region within ``max_offset``.
    With the solid edges ``walls`` (n, 2, 2) given, only a point whose straight join to the robot crosses
    none of them (the shrunk region may lie nearer behind a wall)."""
    xy = np.asarray(robot, dtype=float).reshape(2)
    if not space.parts:
        return None
    part = int(space.part_of(xy[None], closed=True)[0])
    if part >= 0:
        return Start((xy[0], xy[1]), (xy[0], xy[1]), False, 0.0, part)
    pt = shapely.Point(xy)
    dists = shapely.distance(np.asarray(space.parts, dtype=object), pt)
    blocking = None if walls is None or len(walls) == 0 else shapely.linestrings(np.asarray(walls))
    for part in np.argsort(dists, kind="stable"):
        if dists[part] > max_offset:
            return None
        join = shapely.shortest_line(space.parts[part], pt)
        if blocking is not None and shapely.intersects(join, blocking).any():
            continue
        near = shapely.get_coordinates(join)[0]
        return Start((xy[0], xy[1]), (near[0], near[1]), True, float(dists[part]), int(part))
    return None


@dataclass(frozen=True, eq=False)
class ShortestPathTree:
    """Single-source shortest paths from ``start`` over the reduced visibility graph (Section 6.2 step 2).

    Graph node ``i < N`` is ``space.nodes[i]``; node ``N`` is the start.
    """

    space: FreeSpace
    start: Start
    dist: Array
    pred: Array
    clearance: float = 0.0  # paths keep up to this much more from corners (:func:`keep_clear`)

    @property
    def start_node(self) -> int:
        return len(self.space.nodes)

    def connect(
        self, targets: Array, sight: FirstHits | None = None, exact_per_round: int = 2
    ) -> tuple[Array, Array]:
        """Shortest path length ``L`` to every target, and the graph node its path arrives from.

        Returns ``(length (T,), via (T,))``; ``via`` is -1 and ``length`` inf for unreachable targets.
        Targets outside the start's component (closed, within SLACK) are unreachable.

        The last edge comes from the start or from a node ``v`` tangent to the boundary, at cost
        ``dist(v) + |v t|``; the cheapest option whose segment lies in the shrunk region is optimal.
        Options are tested cheapest first: cheap numpy rejections (tangency; ``sight``, the targets' own
        ray casts aligned with ``targets``, which proves some segments blocked), then the exact GEOS test
        for a few survivors at a time.  With ``sight``, the nodes within its range are examined first,
        which usually settles a target at once; farther options are then examined only if cheaper.
        """
        tg = np.asarray(targets, dtype=float).reshape(-1, 2)
        length = np.full(len(tg), np.inf)
        via = np.full(len(tg), -1, dtype=np.int64)
        part = self.start.part
        reach = np.flatnonzero(self.space.part_of(tg, closed=True) == part) if len(tg) else np.zeros(0, int)
        if reach.size == 0:
            return length, via
        sp = self.space
        cand = np.flatnonzero((sp.node_part == part) & np.isfinite(self.dist[: len(sp.nodes)]))
        opt_node = np.r_[cand, self.start_node]
        opt_xy = np.vstack([sp.nodes[cand], np.asarray(self.start.point)[None]])
        t = tg[reach]
        cost = self.dist[opt_node][None, :] + np.hypot(
            t[:, None, 0] - opt_xy[None, :, 0], t[:, None, 1] - opt_xy[None, :, 1]
        )
        best = np.full(len(t), np.inf)
        best_opt = np.full(len(t), -1, dtype=np.int64)

        def cheap_ok(row: Array, opt: Array) -> Array:
            ok = np.ones(row.size, bool)
            is_node = opt < cand.size  # the start needs no tangency
            if is_node.any():
                ok[is_node] = sp.tangent_from(cand[opt[is_node]], t[row[is_node]])
            if sight is not None and ok.any():
                m = np.flatnonzero(ok)
                ok[m] = ~sight.blocked(reach[row[m]], opt_xy[opt[m]])
            return ok

        def exact(row: Array, opt: Array) -> Array:
            return sp.segments_inside(part, opt_xy[opt], t[row])

        def settle(row: Array, opt: Array, c: Array, passed: Array) -> None:
            """``row, opt, c`` (cost) sorted by row then cost: the first pass of each row is its best."""
            r, o, c = row[passed], opt[passed], c[passed]
            first = np.r_[True, r[1:] != r[:-1]] if r.size else np.zeros(0, bool)
            r, o, c = r[first], o[first], c[first]
            better = c < best[r]
            best[r[better]] = c[better]
            best_opt[r[better]] = o[better]

        def search(row: Array, opt: Array) -> None:
            """Best option of each row among ``(row, opt)``: cheap rejections for all, then exact tests of
            the survivors in cost order, ``exact_per_round`` more per unsettled row and round."""
            c = cost[row, opt]
            keep = c < best[row]
            row, opt, c = row[keep], opt[keep], c[keep]
            ok = cheap_ok(row, opt)
            row, opt, c = row[ok], opt[ok], c[ok]
            order = np.lexsort((c, row))
            row, opt, c = row[order], opt[order], c[order]
            rank = np.arange(row.size) - np.searchsorted(row, row)
            lo, width = 0, exact_per_round
            while True:
                sel = (rank >= lo) & (rank < lo + width) & (c < best[row])
                if not sel.any():
                    break
                settle(row[sel], opt[sel], c[sel], exact(row[sel], opt[sel]))
                lo, width = lo + width, 2 * width

        # phase 1: the options within the sensing range of each target usually settle it
        if sight is not None and sight.r_max is not None:
            row, opt = _pairs_within(t, opt_xy, sight.r_max)
            search(row, opt)
            cost[row, opt] = np.inf  # examined
        # phase 2: every other option cheaper than the best so far
        row, opt = np.nonzero(cost < best[:, None])
        search(row, opt)

        ok = best_opt >= 0
        length[reach[ok]] = best[ok]
        via[reach[ok]] = opt_node[best_opt[ok]]
        return length, via

    def path(self, target: Array, via: int) -> Array:
        """The polyline from the robot to ``target``, arriving from graph node ``via`` (see ``connect``)."""
        if via < 0:
            raise ValueError("target is unreachable")
        chain = []
        node = int(via)
        while node != self.start_node:
            if node < 0:
                raise ValueError("broken predecessor chain")
            chain.append(self.space.nodes[node])
            node = int(self.pred[node])
        pts = [np.asarray(self.start.robot)]
        if self.start.snapped:
            pts.append(np.asarray(self.start.point))
        pts.extend(reversed(chain))
        pts.append(np.asarray(target, dtype=float).reshape(2))
        path = np.vstack(pts)
        if self.clearance > 0 and len(chain):
            path = keep_clear(path, self.space, self.start.part, self.clearance, 1 + int(self.start.snapped))
        return path


def keep_clear(path: Array, space: FreeSpace, part: int, extra: float, first: int = 1) -> Array:
    """The shortest path with its bends moved up to ``extra`` (m) away from the corners they wrap.

    A shortest path bends only at reflex vertices of the shrunk region (Section 6.2), so it grazes every
    convex corner it turns round at exactly the planning radius; any error of the map or of the robot's
    pose there is a contact.  Each bend from ``path[first]`` on (the start, and the point it is snapped
    to, stay) is moved along the outside of its turn by ``extra``, else by half or a quarter of it, as far
    as both segments meeting there stay inside component ``part`` of the shrunk region: the corner's
    share of a ROS costmap's inflation, at the cost of a few centimetres of path per bend.  Bends are
    taken in order, each checked against its moved predecessor, so the whole result lies inside.
    """
    out = np.array(path, dtype=float)
    if extra <= 0 or len(out) < 3:
        return out
    # the outside of every turn, from the shortest path itself (a moved bend's own turn would zigzag)
    seg = np.diff(out, axis=0)
    n = np.hypot(seg[:, 0], seg[:, 1])[:, None]
    unit = np.divide(seg, n, out=np.zeros_like(seg), where=n > 0)
    away = unit[:-1] - unit[1:]  # away[k - 1]: at bend k, pointing from the corner it wraps
    size = np.hypot(away[:, 0], away[:, 1])
    steps = extra * np.array([1.0, 0.5, 0.25])
    for k in range(first, len(out) - 1):
        if size[k - 1] < 1e-9:  # straight on (or a repeated point): no corner to keep clear of
            continue
        moved = out[k] + steps[:, None] * (away[k - 1] / size[k - 1])
        prev = np.repeat(out[k - 1][None], len(steps), axis=0)
        nxt = np.repeat(out[k + 1][None], len(steps), axis=0)
        ok = space.segments_inside(part, np.r_[prev, moved], np.r_[moved, nxt]).reshape(2, -1).all(axis=0)
        if ok.any():
            out[k] = moved[int(np.argmax(ok))]
    return out


def _pairs_within(a: Array, b: Array, radius: float) -> tuple[Array, Array]:
    """All index pairs ``(i, j)`` with ``|a[i] - b[j]| <= radius``."""
    m = cKDTree(a).sparse_distance_matrix(cKDTree(b), radius, output_type="ndarray")
    return m["i"].astype(np.int64), m["j"].astype(np.int64)


def shortest_paths(space: FreeSpace, start: Start, clearance: float = 0.0) -> ShortestPathTree:
    """One Dijkstra from ``start`` over the reduced visibility graph plus the start's own edges; the
    tree's paths keep up to ``clearance`` more from the corners they bend round (:func:`keep_clear`; the
    lengths ``L`` are the shortest paths')."""
    n = len(space.nodes)
    s = np.asarray(start.point)
    cand = np.flatnonzero(space.node_part == start.part)
    if cand.size:
        tang = space.tangent_from(cand, s[None])
        cand = cand[tang]
        vis = space.segments_inside(start.part, np.repeat(s[None], cand.size, axis=0), space.nodes[cand])
        cand = cand[vis]
    rows = np.r_[space.edges[:, 0], np.full(cand.size, n)]
    cols = np.r_[space.edges[:, 1], cand]
    w = np.r_[space.edge_length, np.hypot(*(space.nodes[cand] - s).T)] if cand.size else space.edge_length
    w = np.maximum(w, 1e-300)  # csgraph drops explicit zeros
    graph = coo_matrix((w, (rows, cols)), shape=(n + 1, n + 1)).tocsr()
    dist, pred = dijkstra(graph, directed=False, indices=n, return_predecessors=True)
    return ShortestPathTree(space=space, start=start, dist=dist, pred=pred, clearance=float(clearance))
