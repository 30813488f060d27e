"""The probabilistic occupancy layer of the hybrid map: a log-odds grid built from laser scans.

Grid convention (the same as ROS ``nav_msgs/OccupancyGrid``): ``log_odds[row, col]``, row 0 at the
BOTTOM (lowest y), y up, x to the right (REP 103). ``origin`` is the world (x, y) of the lower-left
corner of cell (0, 0), so cell (r, c) covers ``[ox + c*res, ox + (c+1)*res) x [oy + r*res, oy + (r+1)*res)``.
Image exporters flip the rows (first image row = max y).

Inverse sensor model: a beam with a return marks the cells it crosses free (``l_free``) and the cell of
its endpoint occupied (``l_occ``). A beam without a return proves nothing far away: a surface out of
range or seen beyond the incidence limit ``tau`` returns nothing (Definition 2.1 of the paper), so it is
traced free only up to ``min(no_return_free_length, range_max)``, and, where the caller gives per-beam
limits (``free_limits``: the mapper passes where each beam leaves the scan's local safe region, the
space Theorem 3.1 proves free), to those too: a beam grazing a wall stub returns nothing, and the
stub is not traced free. Within one scan each cell is updated at most once, occupied winning over
free; log-odds are clamped after every scan.

Tracing is vectorised numpy with exact cell traversal: every cell a beam passes through is found from
the grid lines it crosses (see ``_crossed_cells``), for all beams of a scan at once, and the updates
are applied with fancy indexing (repeated indices write the same value, so a cell counts once per
scan). One Python loop per scan, none per beam or per cell. Cells lying in the angular gap between two
diverging beams far from the sensor are not touched (no interpolation between beams).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from drivers.scan import Scan

OCCUPIED_THRESH = 0.65
"""Probability above which a cell is occupied (ROS map_server ``occupied_thresh``)."""
FREE_THRESH = 0.196
"""Probability below which a cell is free (ROS map_server ``free_thresh``; with 0.25 the trinary
unknown pixel 205, ``(255-205)/255 = 0.196``, would read back as free)."""

Bounds = tuple[float, float, float, float]


@dataclass(frozen=True)
class OccupancyParams:
    """Parameters of the log-odds occupancy grid.

    Attributes:
        resolution: cell side (m).
        l_occ: log-odds increment for a beam endpoint (> 0).
        l_free: log-odds increment for a cell crossed by a beam (< 0).
        l_min, l_max: clamping bounds of the log-odds (keep the map able to change; |l| <= 30).
        no_return_free_length: a no-return beam is traced free up to ``min(this, range_max)`` metres
            (incidence constraint, Section 2: no return does not prove free space far away); 0 disables.
        padding: margin (m) added around the data when the grid extent is computed or grown.
    """

    resolution: float = 0.05
    l_occ: float = 0.85
    l_free: float = -0.4
    l_min: float = -4.0
    l_max: float = 4.0
    no_return_free_length: float = 3.0
    padding: float = 0.5

    def __post_init__(self) -> None:
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise ValueError(f"resolution must be > 0, got {self.resolution}")
        if not self.l_occ > 0:
            raise ValueError(f"l_occ must be > 0, got {self.l_occ}")
        if not self.l_free < 0:
            raise ValueError(f"l_free must be < 0, got {self.l_free}")
        if not (-30 <= self.l_min < 0 < self.l_max <= 30):
            raise ValueError(f"need -30 <= l_min < 0 < l_max <= 30, got {self.l_min}, {self.l_max}")
        if not self.no_return_free_length >= 0:
            raise ValueError(f"no_return_free_length must be >= 0, got {self.no_return_free_length}")
        if not self.padding >= 0:
            raise ValueError(f"padding must be >= 0, got {self.padding}")


@dataclass(eq=False)
class OccupancyGrid:
    """Log-odds occupancy grid, row 0 at the bottom (see the module docstring).

    Attributes:
        log_odds: (rows, cols) float32; 0 = unknown (p = 0.5).
        resolution: cell side (m).
        origin: world (x, y) of the lower-left corner of cell (0, 0).
    """

    log_odds: np.ndarray
    resolution: float
    origin: tuple[float, float]

    def __post_init__(self) -> None:
        lo = np.ascontiguousarray(self.log_odds, dtype=np.float32)
        if lo.ndim != 2 or lo.size == 0:
            raise ValueError(f"log_odds must be a non-empty 2-D array, got shape {lo.shape}")
        if not np.isfinite(lo).all():
            raise ValueError("log_odds contains NaN or inf")
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise ValueError(f"resolution must be > 0, got {self.resolution}")
        ox, oy = (float(v) for v in self.origin)
        if not (np.isfinite(ox) and np.isfinite(oy)):
            raise ValueError(f"origin must be finite, got {self.origin}")
        self.log_odds, self.resolution, self.origin = lo, float(self.resolution), (ox, oy)

    @classmethod
    def empty(cls, bounds: Bounds, resolution: float) -> OccupancyGrid:
        """An all-unknown grid covering ``bounds`` (xmin, ymin, xmax, ymax), origin at (xmin, ymin)."""
        x0, y0, x1, y1 = (float(b) for b in bounds)
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"bounds must have xmax > xmin and ymax > ymin, got {bounds}")
        cols = max(1, int(np.ceil((x1 - x0) / resolution - 1e-9)))
        rows = max(1, int(np.ceil((y1 - y0) / resolution - 1e-9)))
        return cls(np.zeros((rows, cols), np.float32), resolution, (x0, y0))

    @property
    def shape(self) -> tuple[int, int]:
        return self.log_odds.shape

    @property
    def extent(self) -> Bounds:
        """(xmin, ymin, xmax, ymax) of the grid's outer border (m)."""
        rows, cols = self.shape
        ox, oy = self.origin
        return ox, oy, ox + cols * self.resolution, oy + rows * self.resolution

    def copy(self) -> OccupancyGrid:
        return OccupancyGrid(self.log_odds.copy(), self.resolution, self.origin)

    def probabilities(self) -> np.ndarray:
        """Occupancy probability per cell, ``1 / (1 + exp(-l))``, strictly in (0, 1) (float64)."""
        return 1.0 / (1.0 + np.exp(-self.log_odds.astype(np.float64)))

    def world_to_cell(self, xy) -> np.ndarray:
        """(..., 2) world points -> (..., 2) int (row, col) of the containing cell (may lie outside)."""
        xy = np.asarray(xy, dtype=float)
        ox, oy = self.origin
        col = np.floor((xy[..., 0] - ox) / self.resolution)
        row = np.floor((xy[..., 1] - oy) / self.resolution)
        return np.stack((row, col), axis=-1).astype(np.int64)

    def cell_to_world(self, rc) -> np.ndarray:
        """(..., 2) (row, col) -> (..., 2) world (x, y) of the cell centres."""
        rc = np.asarray(rc, dtype=float)
        ox, oy = self.origin
        x = ox + (rc[..., 1] + 0.5) * self.resolution
        y = oy + (rc[..., 0] + 0.5) * self.resolution
        return np.stack((x, y), axis=-1)

    def contains(self, rc) -> np.ndarray:
        """Boolean mask: which (row, col) indices lie inside the grid."""
        rc = np.asarray(rc)
        rows, cols = self.shape
        return (rc[..., 0] >= 0) & (rc[..., 0] < rows) & (rc[..., 1] >= 0) & (rc[..., 1] < cols)

    def occupied_mask(self, thresh: float = OCCUPIED_THRESH) -> np.ndarray:
        """Cells with occupancy probability > ``thresh``."""
        return self.probabilities() > thresh

    def free_mask(self, thresh: float = FREE_THRESH) -> np.ndarray:
        """Cells with occupancy probability < ``thresh``."""
        return self.probabilities() < thresh

    def trinary(
        self, occupied_thresh: float = OCCUPIED_THRESH, free_thresh: float = FREE_THRESH
    ) -> np.ndarray:
        """int8 grid in ``nav_msgs/OccupancyGrid`` values: 100 occupied, 0 free, -1 unknown (row 0 bottom)."""
        p = self.probabilities()
        out = np.full(p.shape, -1, np.int8)
        out[p < free_thresh] = 0
        out[p > occupied_thresh] = 100
        return out


@dataclass(frozen=True)
class _Beams:
    """One scan's beams, map frame: start (2,), unit directions (n, 2), traced lengths (n,), hit (n,)."""

    start: np.ndarray
    dirs: np.ndarray
    lengths: np.ndarray
    hit: np.ndarray

    @classmethod
    def from_scan(cls, scan: Scan, pose, params: OccupancyParams, free_limit=None) -> _Beams:
        """``free_limit``: None, or per beam (n,) the longest free trace of a no-return beam (m)."""
        x, y, theta = (float(v) for v in pose)
        ang = theta + scan.angles
        dirs = np.column_stack((np.cos(ang), np.sin(ang)))
        hit = scan.valid
        no_return = np.full(len(ang), min(params.no_return_free_length, scan.range_max))
        if free_limit is not None:
            limit = np.asarray(free_limit, dtype=float).reshape(-1)
            if limit.shape != no_return.shape or np.isnan(limit).any() or (limit < 0).any():
                raise ValueError(f"free_limit must be {len(ang)} non-negative lengths, one per beam")
            no_return = np.minimum(no_return, limit)
        lengths = np.where(hit, scan.ranges, no_return)
        return cls(np.array([x, y]), dirs, lengths, hit)

    @property
    def ends(self) -> np.ndarray:
        return self.start + self.dirs * self.lengths[:, None]

    def bounds(self) -> Bounds:
        pts = np.vstack((self.start[None], self.ends))
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def _crossed_cells(grid: OccupancyGrid, beams: _Beams) -> np.ndarray:
    """Flat indices of the cells crossed by the beams, end cells included (may repeat, may be outside).

    Exact traversal (the cells of Amanatides & Woo's walk), vectorised: a beam enters exactly one new
    cell at each grid line it crosses, so the crossed cells are the start cell plus, for every vertical
    (horizontal) grid line between start and end, the column (row) entered and the row (column) of the
    crossing point. No sorting is needed because the order along the beam does not matter.
    """
    ox, oy = grid.origin
    # Cell units. Each beam starts a hair along its own direction, so that a sensor lying exactly on a
    # grid line starts in the cell the beam actually goes into.
    s = (beams.start - (ox, oy)) / grid.resolution + 1e-9 * beams.dirs
    e = (beams.ends - (ox, oy)) / grid.resolution
    start = np.floor(s).astype(np.int64)
    rows_cols: list[tuple[np.ndarray, np.ndarray]] = [(start[:, 1], start[:, 0])]
    for axis in (0, 1):
        other = 1 - axis
        last = np.floor(e[:, axis]).astype(np.int64)
        counts = np.abs(last - start[:, axis])
        step = np.where(last > start[:, axis], 1, -1)
        # k-th crossed line of a beam: start + 1 + k going up, start - k going down; written with the
        # global sample index g = offset + k as ``line = base + step * g``.
        base = start[:, axis] + (step > 0) - step * (np.cumsum(counts) - counts)
        step_g = np.repeat(step, counts)
        line = np.repeat(base, counts) + step_g * np.arange(step_g.size)
        entered = line + (step_g - 1) // 2  # the cell after the line: line going up, line - 1 going down
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            slope = beams.dirs[:, other] / beams.dirs[:, axis]
            # + 1e-9 along the motion: the other coordinate just after the crossing, so that a beam
            # through a grid corner enters the diagonal cell, not a side cell it only touches
            intercept = s[:, other] - s[:, axis] * slope + 1e-9 * np.sign(beams.dirs[:, other])
        along = np.floor(np.repeat(intercept, counts) + line * np.repeat(slope, counts)).astype(np.int64)
        # The crossing lies between the start and end cells; clamping only matters for beams so nearly
        # parallel to the grid line that the crossing is rounding noise (huge slope).
        lo = np.minimum(start[:, other], np.floor(e[:, other]).astype(np.int64))
        hi = np.maximum(start[:, other], np.floor(e[:, other]).astype(np.int64))
        along = np.clip(along, np.repeat(lo, counts), np.repeat(hi, counts))
        rows_cols.append((along, entered) if axis == 0 else (entered, along))
    rows = np.concatenate([rc[0] for rc in rows_cols])
    cols = np.concatenate([rc[1] for rc in rows_cols])
    return _flat(grid, rows, cols)


def _flat(grid: OccupancyGrid, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Flat indices of the (row, col) cells that lie inside the grid."""
    nr, nc = grid.shape
    inside = (rows >= 0) & (rows < nr) & (cols >= 0) & (cols < nc)
    return rows[inside] * nc + cols[inside]


def _integrate(grid: OccupancyGrid, beams: _Beams, params: OccupancyParams) -> None:
    """Apply one scan to ``grid`` in place: crossed cells free, endpoint cells occupied (occupied wins)."""
    free = _crossed_cells(grid, beams)
    rc = grid.world_to_cell(beams.ends[beams.hit])
    occ = _flat(grid, rc[:, 0], rc[:, 1])
    if not (grid.log_odds.flags.c_contiguous and grid.log_odds.dtype == np.float32):
        grid.log_odds = np.ascontiguousarray(grid.log_odds, dtype=np.float32)
    flat = grid.log_odds.reshape(-1)  # a view: updates land in the grid
    before = flat[occ]
    flat[free] = np.clip(flat[free] + params.l_free, params.l_min, params.l_max)
    flat[occ] = np.clip(before + params.l_occ, params.l_min, params.l_max)


def _aligned_bounds(box: Bounds, pad: float, res: float) -> Bounds:
    """``box`` grown by ``pad`` and snapped outwards to the lattice ``k * res``."""
    x0 = np.floor((box[0] - pad) / res) * res
    y0 = np.floor((box[1] - pad) / res) * res
    x1 = np.ceil((box[2] + pad) / res) * res
    y1 = np.ceil((box[3] + pad) / res) * res
    return float(x0), float(y0), float(max(x1, x0 + res)), float(max(y1, y0 + res))


def _union(boxes: Sequence[Bounds]) -> Bounds:
    arr = np.asarray(boxes, dtype=float)
    return (float(arr[:, 0].min()), float(arr[:, 1].min()), float(arr[:, 2].max()), float(arr[:, 3].max()))


def _check_params(grid: OccupancyGrid, params: OccupancyParams | None) -> OccupancyParams:
    if params is None:
        return OccupancyParams(resolution=grid.resolution)
    if not np.isclose(params.resolution, grid.resolution):
        raise ValueError(f"params.resolution {params.resolution} != grid resolution {grid.resolution}")
    return params


def build_occupancy(
    scans: Sequence[Scan],
    poses,
    params: OccupancyParams | None = None,
    bounds: Bounds | None = None,
    free_limits: Sequence[np.ndarray | None] | None = None,
) -> OccupancyGrid:
    """Build the occupancy grid from scratch from scans and their sensor poses (map frame).

    Meant to be re-run whenever the pose graph revises the poses. With ``bounds`` None the extent is
    that of the traced beams plus ``params.padding``, snapped to multiples of the resolution (so grids
    built from shifted poses stay cell-aligned); otherwise the origin is ``(xmin, ymin)`` of ``bounds``
    and beams leaving the grid are cut.

    Args:
        scans: k scans.
        poses: (k, 3) sensor poses (x, y, theta) in the map frame.
        params: grid parameters (defaults: :class:`OccupancyParams`).
        bounds: (xmin, ymin, xmax, ymax) of the grid, or None.
        free_limits: None, or per scan None or (n_beams,) the longest free trace (m) of each of its
            no-return beams (see the module docstring).
    """
    params = params or OccupancyParams()
    poses = np.asarray(poses, dtype=float).reshape(-1, 3) if len(scans) else np.zeros((0, 3))
    if len(poses) != len(scans):
        raise ValueError(f"{len(scans)} scans but {len(poses)} poses")
    if not np.isfinite(poses).all():
        raise ValueError("poses contain NaN or inf")
    if free_limits is None:
        free_limits = [None] * len(scans)
    if len(free_limits) != len(scans):
        raise ValueError(f"{len(scans)} scans but {len(free_limits)} free limits")
    beams = [_Beams.from_scan(s, p, params, lim) for s, p, lim in zip(scans, poses, free_limits, strict=True)]
    if bounds is None:
        if not beams:
            raise ValueError("no scans and no bounds: cannot size the grid")
        bounds = _aligned_bounds(_union([b.bounds() for b in beams]), params.padding, params.resolution)
    grid = OccupancyGrid.empty(bounds, params.resolution)
    for b in beams:
        _integrate(grid, b, params)
    return grid


def _grow(grid: OccupancyGrid, box: Bounds, pad: float) -> None:
    """Enlarge ``grid`` in place (whole cells, same lattice) to cover ``box``, with ``pad`` on grown sides."""
    old = grid.extent
    want = (
        min(old[0], box[0] - pad) if box[0] < old[0] else old[0],
        min(old[1], box[1] - pad) if box[1] < old[1] else old[1],
        max(old[2], box[2] + pad) if box[2] > old[2] else old[2],
        max(old[3], box[3] + pad) if box[3] > old[3] else old[3],
    )
    if want == old:
        return
    # whole cells added on each side, counted from the old extent (snapping the new extent to the
    # lattice anew rounded the old extent's own float error up: a side that did not grow got a cell)
    grown = np.array([old[0] - want[0], old[1] - want[1], want[2] - old[2], want[3] - old[3]])
    dc, dr, ec, er = np.maximum(np.ceil(grown / grid.resolution - 1e-9), 0).astype(int)
    r0, c0 = grid.shape
    lo = np.zeros((dr + r0 + er, dc + c0 + ec), np.float32)
    lo[dr : dr + r0, dc : dc + c0] = grid.log_odds
    res = grid.resolution
    grid.log_odds = lo
    grid.origin = (grid.origin[0] - dc * res, grid.origin[1] - dr * res)


def update(
    grid: OccupancyGrid, scan: Scan, pose, params: OccupancyParams | None = None, free_limit=None
) -> OccupancyGrid:
    """Integrate one scan taken at sensor pose ``pose`` (x, y, theta) into ``grid``, in place.

    The grid grows (by whole cells, keeping its lattice, plus ``params.padding``) when the scan reaches
    beyond it. Returns ``grid`` itself. Same result as :func:`build_occupancy` on the same grid extent.
    """
    params = _check_params(grid, params)
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (3,) or not np.isfinite(pose).all():
        raise ValueError(f"pose must be a finite (x, y, theta), got {pose}")
    beams = _Beams.from_scan(scan, pose, params, free_limit)
    _grow(grid, beams.bounds(), params.padding)
    _integrate(grid, beams, params)
    return grid
