"""The occupancy layer: cells, traversal, no-return beams, rebuilds and incremental updates."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import example, given, settings
from hypothesis import strategies as st

from drivers.laser import scan_of_segments
from drivers.scan import Scan
from hybridmap.occupancy import OccupancyGrid, OccupancyParams, build_occupancy, update

RES = 0.1
# Square-ish room, walls off the 0.1 m lattice so that no endpoint lies on a cell border.
ROOM = np.array([[0.02, 0.02], [4.02, 0.02], [4.02, 3.02], [0.02, 3.02]])
BOUNDS = (
    -0.5,
    -0.5,
    4.5,
    3.5,
)  # origin (-0.5, -0.5): wall x=0.02 -> col 5, x=4.02 -> col 45, y=3.02 -> row 35
POSES = np.array([[1.0, 1.0, 0.0], [3.0, 1.0, 1.0], [3.0, 2.2, 2.0], [1.0, 2.2, -1.0], [2.0, 1.5, 0.5]])


def segments_of(ring: np.ndarray) -> np.ndarray:
    return np.stack((ring, np.roll(ring, -1, axis=0)), axis=1)


def raycast(segments: np.ndarray, pose, n_beams: int = 1440, r_max: float = 10.0) -> Scan:
    """A 360-degree scan of the segments (m, 2, 2) from the sensor pose (x, y, theta)."""
    return scan_of_segments(segments, pose, n_beams, r_max)


def room_scans(poses: np.ndarray) -> list[Scan]:
    return [raycast(segments_of(ROOM), p) for p in poses]


def cells(mask: np.ndarray) -> set[tuple[int, int]]:
    return set(map(tuple, np.argwhere(mask).tolist()))


def test_square_room_walls_occupied_interior_free_outside_unknown():
    grid = build_occupancy(room_scans(POSES), POSES, OccupancyParams(resolution=RES), bounds=BOUNDS)
    assert grid.shape == (40, 50) and grid.origin == (-0.5, -0.5)
    rows, cols = np.indices(grid.shape)
    on_wall = ((np.isin(cols, (5, 45))) & (rows >= 5) & (rows <= 35)) | (
        np.isin(rows, (5, 35)) & (cols >= 5) & (cols <= 45)
    )
    occ = grid.occupied_mask()
    assert not (occ & ~on_wall).any(), "occupied cells off the walls"
    assert occ[on_wall].mean() > 0.97
    interior = (rows >= 6) & (rows <= 34) & (cols >= 6) & (cols <= 44)
    assert grid.free_mask()[interior].all()
    outside = (rows < 5) | (rows > 35) | (cols < 5) | (cols > 45)
    assert (grid.log_odds[outside] == 0).all()
    assert grid.trinary()[outside].tolist() == [-1] * int(outside.sum())


def test_endpoints_and_free_cells_hand_computed():
    # Sensor at (0.25, 0.35) in a grid with origin (0, 0), 0.1 m cells: it sits in (row 3, col 2).
    params = OccupancyParams(resolution=RES, no_return_free_length=3.0)
    scan = Scan(np.array([1.0, 0.5, np.inf, 0.3]), angle_min=0.0, angle_increment=np.pi / 2, range_max=2.0)
    grid = build_occupancy([scan], [[0.25, 0.35, 0.0]], params, bounds=(0.0, 0.0, 2.0, 1.0))
    assert grid.shape == (10, 20)
    # beam 0 (east, 1.0 m) ends at (1.25, 0.35); beam 1 (north, 0.5 m) at (0.25, 0.85);
    # beam 3 (south, 0.3 m) at (0.25, 0.05); beam 2 (west) has no return.
    assert cells(grid.occupied_mask()) == {(3, 12), (8, 2), (0, 2)}
    assert np.allclose(grid.log_odds[[3, 8, 0], [12, 2, 2]], params.l_occ)
    free = {(3, c) for c in range(0, 12)} | {(r, 2) for r in range(1, 8)}
    assert cells(grid.log_odds < 0) == free
    assert np.allclose(grid.log_odds[grid.log_odds < 0], params.l_free)
    # The same scan from a pose turned by +90 deg: beam 0 now points north.
    grid = build_occupancy([scan], [[0.25, 0.35, np.pi / 2]], params, bounds=(0.0, 0.0, 2.0, 1.0))
    # beam 0 -> (0.25, 1.35) and beam 1 -> (-0.25, 0.35) leave the grid; beam 3 -> (0.55, 0.35).
    assert cells(grid.occupied_mask()) == {(3, 5)}


def test_no_return_beam_clears_only_up_to_bounded_length():
    scan = Scan(np.full(1440, np.inf), angle_min=0.0, angle_increment=2 * np.pi / 1440, range_max=10.0)
    centre = np.array([0.03, 0.07])
    for free_len, r_max, limit in ((2.0, 10.0, 2.0), (3.0, 1.5, 1.5), (0.0, 10.0, 0.0)):
        s = Scan(scan.ranges, 0.0, scan.angle_increment, range_max=r_max)
        params = OccupancyParams(resolution=RES, no_return_free_length=free_len)
        grid = build_occupancy([s], [[*centre, 0.3]], params, bounds=(-4.0, -4.0, 4.0, 4.0))
        rc = np.indices(grid.shape).reshape(2, -1).T
        dist = np.linalg.norm(grid.cell_to_world(rc) - centre, axis=1).reshape(grid.shape)
        half_diag = RES * np.sqrt(0.5)
        assert not grid.occupied_mask().any()
        assert (grid.log_odds[dist > limit + half_diag] == 0).all()
        if limit > 0:
            assert np.allclose(grid.log_odds[dist < limit - half_diag], params.l_free)


def test_rebuild_with_shifted_poses_shifts_the_cells():
    scans = room_scans(POSES)
    params = OccupancyParams(resolution=RES)
    shift = np.array([1.3, -0.7])  # whole cells
    a = build_occupancy(scans, POSES, params)
    b = build_occupancy(scans, POSES + np.array([*shift, 0.0]), params)
    dc, dr = np.round((np.array(b.origin) - a.origin - shift) / RES).astype(int)
    assert a.shape == b.shape
    assert np.allclose(np.array(b.origin) - a.origin - shift, (dc * RES, dr * RES), atol=1e-9)
    occ_a = grid_world_cells(a, a.occupied_mask(), offset=shift)
    occ_b = grid_world_cells(b, b.occupied_mask())
    assert len(occ_a) > 100 and occ_a == occ_b
    free_a = grid_world_cells(a, a.free_mask(), offset=shift)
    free_b = grid_world_cells(b, b.free_mask())
    assert len(free_a ^ free_b) <= 0.001 * len(free_a)


def grid_world_cells(grid: OccupancyGrid, mask: np.ndarray, offset=(0.0, 0.0)) -> set[tuple[int, int]]:
    """Cells of ``mask`` as integer lattice coordinates of their world centres (+ offset)."""
    xy = grid.cell_to_world(np.argwhere(mask)) + offset
    return set(map(tuple, np.round(xy / grid.resolution - 0.5).astype(int).tolist()))


def test_incremental_update_matches_batch_build_and_grows():
    scans = room_scans(POSES)
    params = OccupancyParams(resolution=RES)
    batch = build_occupancy(scans, POSES, params)
    grid = OccupancyGrid.empty((1.0, 1.0, 1.5, 1.5), RES)  # tiny, on the same 0.1 m lattice
    for scan, pose in zip(scans, POSES, strict=True):
        assert update(grid, scan, pose, params) is grid
    x0, y0, x1, y1 = grid.extent
    assert x0 <= -0.5 and y0 <= -0.5 and x1 >= 4.5 and y1 >= 3.5
    for mask in ("occupied_mask", "free_mask"):
        assert grid_world_cells(grid, getattr(grid, mask)()) == grid_world_cells(
            batch, getattr(batch, mask)()
        )
    assert np.isclose(grid.log_odds.sum(), batch.log_odds.sum(), rtol=1e-5)


def test_log_odds_clamped_and_probabilities_in_open_interval():
    params = OccupancyParams(resolution=RES)
    pose = np.array([2.0, 1.5, 0.0])
    grid = build_occupancy(room_scans(np.tile(pose, (30, 1))), np.tile(pose, (30, 1)), params)
    assert grid.log_odds.min() == params.l_min and grid.log_odds.max() == params.l_max
    p = grid.probabilities()
    assert ((p > 0) & (p < 1)).all()
    assert np.isclose(p.min(), 1 / (1 + np.exp(4.0))) and np.isclose(p.max(), 1 / (1 + np.exp(-4.0)))
    assert grid.log_odds.dtype == np.float32


@settings(max_examples=60, deadline=None)
@given(
    st.floats(0.05, 3.95),
    st.floats(0.05, 2.95),
    st.floats(-np.pi, np.pi),
    st.lists(st.one_of(st.floats(0.05, 6.0), st.just(np.inf)), min_size=1, max_size=40),
)
def test_any_scan_marks_its_returns_occupied_and_nothing_beyond_its_beams(x, y, theta, ranges):
    """Any scan, taken twice (mirrored): the cell of every return is occupied (occupied wins over free
    within a scan, and one other scan's free pass cannot undo it), no cell farther from the sensor than
    the longest traced beam is touched, probabilities lie in (0, 1), and the scans integrated one by one
    give the batch grid."""
    scan = Scan(np.array(ranges), -1.0, 2.0 / len(ranges), range_max=6.0)
    poses = np.array([[x, y, theta], [x, y, -theta]])
    params = OccupancyParams(resolution=RES)
    grid = build_occupancy([scan, scan], poses, params)
    ends, mids = [], []
    for pose in poses:
        ang = pose[2] + scan.angles[scan.valid]
        dirs = np.column_stack((np.cos(ang), np.sin(ang)))
        ends.append(pose[:2] + scan.ranges[scan.valid, None] * dirs)
        long = scan.ranges[scan.valid] > 4 * RES
        mids.append(pose[:2] + 0.5 * scan.ranges[scan.valid][long, None] * dirs[long])
    end_cells = grid.world_to_cell(np.vstack(ends))
    assert (grid.log_odds[end_cells[:, 0], end_cells[:, 1]] > 0).all()
    # half way along a return's beam, in a cell holding no return, the beam has cleared the cell
    mid_cells = grid.world_to_cell(np.vstack(mids))
    hit = {tuple(c) for c in end_cells}
    mid_cells = np.array([c for c in mid_cells if tuple(c) not in hit], dtype=np.int64).reshape(-1, 2)
    assert (grid.log_odds[mid_cells[:, 0], mid_cells[:, 1]] < 0).all()
    assert ((grid.log_odds >= params.l_min) & (grid.log_odds <= params.l_max)).all()
    reach = max(np.max(scan.ranges[scan.valid], initial=0.0), min(params.no_return_free_length, 6.0))
    centres = grid.cell_to_world(np.argwhere(grid.log_odds != 0))
    assert (np.hypot(*(centres - (x, y)).T) <= reach + RES * np.sqrt(2) / 2 + 1e-9).all()
    p = grid.probabilities()
    assert ((p > 0) & (p < 1)).all()
    one_by_one = OccupancyGrid.empty(grid.extent, RES)
    for pose in poses:
        update(one_by_one, scan, pose, params)
    assert np.array_equal(one_by_one.log_odds, grid.log_odds)


@settings(max_examples=150, deadline=None)
@given(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(-np.pi, np.pi), st.floats(0.01, 3.0))
@example(0.0, 0.0, -2.0, 1.0)  # sensor on a grid corner
@example(0.0, 0.0, 0.0, 1.0)  # beam along a grid line
@example(-1.7, 0.9419189694302696, -np.pi / 2, 2.7232231094369093)  # near-parallel to a line
@example(1.2, -1.2, 3 * np.pi / 4, 0.3195220174643315)  # diagonal through grid corners
def test_traversal_is_exactly_the_cells_the_beam_touches(x, y, angle, r):
    """The touched cells are exactly those whose square the segment sensor->endpoint intersects."""
    scan = Scan(np.array([r]), angle_min=angle, angle_increment=0.1, range_max=5.0)
    grid = build_occupancy([scan], [[x, y, 0.0]], OccupancyParams(resolution=RES), bounds=(-6, -6, 6, 6))
    end = np.array([x + r * np.cos(angle), y + r * np.sin(angle)])
    (r0, c0), (r1, c1) = np.sort(grid.world_to_cell([[x, y], end]), axis=0) + np.array([[-2], [2]])
    rc = np.argwhere(np.ones((r1 - r0 + 1, c1 - c0 + 1), bool)) + np.array([r0, c0])  # around the segment
    lo = np.array(grid.origin) + rc[:, ::-1] * RES
    boxes = shapely.box(lo[:, 0], lo[:, 1], lo[:, 0] + RES, lo[:, 1] + RES)
    seg = shapely.LineString([[x, y], end])
    touched = grid.log_odds[rc[:, 0], rc[:, 1]] != 0
    assert touched.sum() == (grid.log_odds != 0).sum()
    # every touched cell meets the segment (to rounding) ...
    assert (shapely.distance(boxes[touched], seg) < 1e-9).all()
    # ... and every cell whose interior the segment crosses is touched (a beam running exactly along
    # a grid line is counted on one side only)
    crossed = shapely.length(shapely.intersection(shapely.buffer(boxes, -1e-9, join_style="mitre"), seg)) > 0
    assert touched[crossed].all()
    assert cells(grid.occupied_mask()) == {tuple(grid.world_to_cell(end).tolist())}


def test_cell_convention_row_zero_at_bottom():
    grid = OccupancyGrid.empty((1.0, 2.0, 2.0, 2.5), 0.1)
    assert grid.shape == (5, 10)
    assert grid.world_to_cell([1.01, 2.01]).tolist() == [0, 0]
    assert grid.world_to_cell([1.05, 2.15]).tolist() == [1, 0]  # row grows with y
    assert grid.world_to_cell([1.99, 2.49]).tolist() == [4, 9]
    assert np.allclose(grid.cell_to_world([4, 9]), [1.95, 2.45])
    rc = np.array([[0, 0], [3, 7], [4, 9]])
    assert (grid.world_to_cell(grid.cell_to_world(rc)) == rc).all()
    assert grid.contains([[0, 0], [5, 0], [0, -1]]).tolist() == [True, False, False]
    assert grid.extent == pytest.approx((1.0, 2.0, 2.0, 2.5))


def test_invalid_inputs_raise():
    with pytest.raises(ValueError, match="l_free"):
        OccupancyParams(l_free=0.3)
    with pytest.raises(ValueError, match="no_return_free_length"):
        OccupancyParams(no_return_free_length=-1.0)
    with pytest.raises(ValueError, match="scans but"):
        build_occupancy(room_scans(POSES[:2]), POSES)
    with pytest.raises(ValueError, match="no scans"):
        build_occupancy([], np.zeros((0, 3)))
    with pytest.raises(ValueError, match="resolution"):
        update(OccupancyGrid.empty((0, 0, 1, 1), 0.1), room_scans(POSES[:1])[0], POSES[0], OccupancyParams())
    with pytest.raises(ValueError, match="2-D"):
        OccupancyGrid(np.zeros(3), 0.1, (0.0, 0.0))


def test_no_return_beams_are_traced_free_only_inside_the_scans_safe_region():
    """A beam that grazes a wall (beyond the incidence limit tau) returns nothing; traced free for
    ``no_return_free_length`` it crossed wall stubs of the apartment. Limited to where it leaves the
    scan's local safe region (``Mapper``'s ``safe_beam_lengths``), no cell a scan clears lies outside the
    true free space (one cell and the range noise of slack), over 60 random poses; without the limits
    some do (the case the limit is for)."""
    from drivers.laser import LaserModel
    from drivers.world_files import bundled_world
    from hybridmap.local_model import LocalModelParams, build_local_model
    from hybridmap.mapper import safe_beam_lengths

    world = bundled_world("apartment")
    laser = LaserModel(r_max=5.5, n_beams=360, range_sigma=0.01)
    rng = np.random.default_rng(0)
    params = OccupancyParams(resolution=0.05)
    slack = shapely.buffer(world.free, params.resolution + 0.03)
    outside = {"limited": 0, "unlimited": 0}
    for _ in range(60):
        pose = world.auto_start_pose(rng, min_clearance=0.3)
        scan = laser.scan(world, pose, rng)
        limit = safe_beam_lengths(build_local_model(scan, laser.sensor_model(), LocalModelParams()))
        assert limit.shape == scan.ranges.shape and (limit >= 0).all() and (limit <= 5.5 + 1e-9).all()
        for name, limits in (("limited", [limit]), ("unlimited", None)):
            grid = build_occupancy([scan], [pose], params, free_limits=limits)
            xy = grid.cell_to_world(np.argwhere(grid.log_odds < 0))
            outside[name] += int((~shapely.contains_xy(slack, xy[:, 0], xy[:, 1])).sum())
    assert outside["limited"] == 0 and outside["unlimited"] > 0, outside


def test_free_limits_are_checked():
    scan = raycast(segments_of(ROOM), POSES[0], n_beams=8)
    with pytest.raises(ValueError, match="free_limit"):
        build_occupancy([scan], POSES[:1], OccupancyParams(), free_limits=[np.ones(7)])
    with pytest.raises(ValueError, match="free_limit"):
        build_occupancy([scan], POSES[:1], OccupancyParams(), free_limits=[np.full(8, np.nan)])
    with pytest.raises(ValueError, match="free limits"):
        build_occupancy([scan], POSES[:1], OccupancyParams(), free_limits=[])


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-50, 50),
    st.floats(-50, 50),
    st.sampled_from([0.025, 0.03, 0.05, 0.1]),
    st.integers(1, 600),
    st.integers(1, 600),
    st.lists(st.floats(-3.0, 3.0), min_size=4, max_size=4),
)
def test_a_grid_grows_by_whole_cells_on_the_sides_the_scan_passes_only(ox, oy, res, rows, cols, push):
    """``update``'s growth: by whole cells of the same lattice, on the sides the scan's box passes (by
    at most one cell more than it needs, padding included), and on no other side (the new extent,
    snapped to the lattice anew, rounded the old one's float error up: 40 % of growths added a row or a
    column on a side that did not grow)."""
    from hybridmap.occupancy import _grow

    grid = OccupancyGrid(np.ones((rows, cols), np.float32), res, (ox, oy))
    old = grid.extent
    box = (old[0] - push[0], old[1] - push[1], old[2] + push[2], old[3] + push[3])
    _grow(grid, box, 0.2)
    new = grid.extent
    for side, (o, n, b) in enumerate(zip(old, new, box, strict=True)):
        out, p = ((o - n), (o - b)) if side < 2 else ((n - o), (b - o))  # how far it moved, was pushed
        if p <= 0:
            assert out == pytest.approx(0.0, abs=1e-9)
        else:
            assert p + 0.2 - 1e-9 <= out < p + 0.2 + res + 1e-9
        assert out / res == pytest.approx(round(out / res), abs=1e-6)
    r0 = round((old[1] - new[1]) / res)
    c0 = round((old[0] - new[0]) / res)
    assert (grid.log_odds[r0 : r0 + rows, c0 : c0 + cols] == 1).all()
    assert grid.log_odds.sum() == rows * cols
