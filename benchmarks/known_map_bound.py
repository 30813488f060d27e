"""How short can the path to 95 % coverage be when the map is known? A bound for the exploration benchmark.

Issue 8's goal asks the paper's NBV (Section 4) for a path to 95 % coverage 25 % shorter than nearest
frontier's. Both explore an unknown plan. This script plans the same robot's sensing operations on the
*known* plan, with the same sensor, the same coverage measure and the same rules of motion, so that its path
says what share of that 25 % any planner could reach at all:

- views: points 0.5 m apart in the space the planner's disc (robot radius plus safety margin) can reach
  from the start; each one's coverage is the local safe region of one scan there (the mapper's own
  polylines and Theorem 3.1 region, ``hybridmap.local_model``, from the simulated laser with its noise)
  drawn on 0.1 m cells of the reachable free space (the benchmark's coverage denominator,
  ``hybridmap.run_report.reachable_free_space``);
- motion: shortest paths of the disc in the true free space (``nbv.paths``: the planner's visibility
  graph), driven in legs of ``[run] max_leg_m`` (2 m, the last 0.25 m not split off) with a sensing
  operation after each, as in every benchmark run; the path is the length of the legs driven, as the
  benchmark's ``path_to_95`` is the true path driven;
- two planners that know the map, the shorter path kept for each start:
  ``greedy``: eq. 1 with the true gain (cells a view would newly cover) and the true path length,
  decided anew after every leg, lambda in ``LAMBDAS``; ``tour``: a greedy set cover of 95 % of the cells,
  ordered into an open tour from the start (nearest neighbour, then 2-opt) and driven in that order,
  skipping views the legs on the way have covered.

Both are heuristics, so the result is an upper bound on the shortest path to 95 % with the map known
(a robot that does not know the map cannot do better than the optimum, which lies at or below it).

    .venv/bin/python benchmarks/known_map_bound.py --plans 12 --seeds 6 --csv docs/known_map_bound.csv
    .venv/bin/python benchmarks/known_map_bound.py --buildings --seeds 3 --csv docs/known_map_bound.csv

Reads the HouseExpo plans of ``../shared/data`` like ``bench_exploration.py`` (and its start poses: the
same ``run.seed``); resumable; ``bench_exploration.py --report --bound docs/known_map_bound.csv`` puts its
figures beside the runs'.
"""

from __future__ import annotations

import argparse
import csv
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import bench_exploration as bench

Array = np.ndarray

CELL_M = 0.1  # m: the coverage grid
SPACING_M = 0.5  # m: between candidate views
LAMBDAS = bench.BOUND_LAMBDAS  # 1/m: the greedy planner's eq. 1 lambdas tried (the CSV's order)
GOAL = 0.95
LEG_SLACK_M = 0.25  # as hybridmap.explore.LEG_SLACK_M
MIN_NEW_M2 = 0.05  # a view that would newly cover less is not a candidate
BATCH = 32  # candidates whose exact paths are found at once (greedy)
FIELDS = [
    "world",
    "area_m2",
    "seed",
    "views",
    "method",
    "path_to_95",
    "greedy_paths",
    "tour_path",
    "tour_views",
]


@dataclass
class Plan:
    """A plan with its start, coverage cells, candidate views and the disc's free space."""

    world: object
    start: Array
    origin: Array
    shape: tuple[int, int]
    reach_cells: Array  # (h*w,) bool: the cells of the reachable free space
    space: object  # nbv.paths.FreeSpace of the reachable free space, shrunk by the planning radius
    views: Array  # (V, 2)
    cells: Array  # concatenated cell indices of every view's coverage
    owner: Array  # the view each entry of ``cells`` belongs to
    cell_owner: (
        Array  # the same views, ordered by cell: those of cell c are cell_owner[cell_ptr[c]:cell_ptr[c+1]]
    )
    cell_ptr: Array
    sense: object  # xy -> cell indices covered by a sensing operation there
    max_leg: float


def _polygon_cells(poly: shapely.Geometry, origin: Array, shape: tuple[int, int]) -> Array:
    """Flat indices of the grid cells whose centres ``poly`` contains (an unbiased count of its area,
    which drawing its outline would not be: that takes every cell the boundary touches)."""
    if poly.is_empty:
        return np.zeros(0, np.int64)
    x0, y0, x1, y1 = poly.bounds
    i0 = max(int(np.floor((x0 - origin[0]) / CELL_M)), 0)
    j0 = max(int(np.floor((y0 - origin[1]) / CELL_M)), 0)
    i1 = min(int(np.ceil((x1 - origin[0]) / CELL_M)) + 1, shape[1])
    j1 = min(int(np.ceil((y1 - origin[1]) / CELL_M)) + 1, shape[0])
    if i1 <= i0 or j1 <= j0:
        return np.zeros(0, np.int64)
    jj, ii = np.mgrid[j0:j1, i0:i1]
    xy = origin + CELL_M * (np.stack((ii.ravel(), jj.ravel()), axis=1) + 0.5)
    shapely.prepare(poly)
    inside = shapely.contains_xy(poly, xy[:, 0], xy[:, 1])
    return (jj.ravel() * shape[1] + ii.ravel())[inside]


def load_plan(world_path: str, seed: int) -> Plan:
    """The plan, its start for ``seed`` (as ``bench_exploration``'s runs) and its candidate views."""
    from drivers.world import boundary_segments
    from hybridmap.from_config import laser_of, load_config_world, local_model_params, start_pose
    from hybridmap.local_model import build_local_model
    from hybridmap.run_report import reachable_free_space
    from nbv.paths import free_space
    from nbv.snapshot import MapSnapshot

    cfg = bench.run_config(world_path, "nbv_pg", seed, 300)
    world = load_config_world(cfg)
    start = start_pose(cfg, world)
    radius = cfg.robot.planning_radius
    reach = reachable_free_space(world, start[:2], radius)
    x0, y0, x1, y1 = reach.bounds
    origin = np.array([x0, y0]) - CELL_M
    shape = (int(np.ceil((y1 - y0) / CELL_M)) + 3, int(np.ceil((x1 - x0) / CELL_M)) + 3)
    reach_cells = np.zeros(shape[0] * shape[1], bool)
    reach_cells[_polygon_cells(reach, origin, shape)] = True

    laser = laser_of(cfg)
    params = local_model_params(cfg, laser.noise_bound())
    sensor = laser.sensor_model()

    def sense(xy: Array) -> Array:
        pose = (float(xy[0]), float(xy[1]), 0.0)
        rng = [seed, *np.round(np.asarray(xy) * 1e3).astype(np.int64) % (1 << 31)]  # noise of this spot
        model = build_local_model(laser.scan(world, pose, rng), sensor, params)
        cells = _polygon_cells(model.region.transformed(pose).polygon, origin, shape)
        return cells[reach_cells[cells]]

    snap = MapSnapshot(reach, boundary_segments(reach)[0], np.zeros((0, 2, 2)))
    space = free_space(snap, radius)
    g = np.mgrid[x0:x1:SPACING_M, y0:y1:SPACING_M].reshape(2, -1).T + SPACING_M / 4
    ok = space.part_of(g) >= 0
    views = g[ok]
    per = [sense(v) for v in views]
    cells = np.concatenate(per) if per else np.zeros(0, np.int64)
    owner = np.repeat(np.arange(len(views)), [len(c) for c in per])
    by_cell = np.argsort(cells, kind="stable")
    cell_ptr = np.searchsorted(cells[by_cell], np.arange(shape[0] * shape[1] + 1))
    return Plan(
        world,
        start,
        origin,
        shape,
        reach_cells,
        space,
        views,
        cells,
        owner,
        owner[by_cell],
        cell_ptr,
        sense,
        cfg.run.max_leg_m,
    )


def _tree(plan: Plan, xy: Array):
    from nbv.paths import locate_start, shortest_paths

    start = locate_start(plan.space, xy, 0.5)
    return None if start is None else shortest_paths(plan.space, start)


class Coverage:
    """The cells covered so far, and how many each view would newly cover."""

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        self.covered = np.zeros_like(plan.reach_cells)
        self.total = int(plan.reach_cells.sum())
        self.new = np.bincount(plan.owner, minlength=len(plan.views)).astype(np.int64)

    def copy(self) -> Coverage:
        c = Coverage.__new__(Coverage)
        c.plan, c.covered, c.total, c.new = self.plan, self.covered.copy(), self.total, self.new.copy()
        return c

    @property
    def share(self) -> float:
        return float(self.covered.sum()) / self.total

    def cover(self, cells: Array) -> None:
        """Mark ``cells`` covered and take them off the views' counts of cells they would newly cover."""
        p = self.plan
        fresh = np.unique(cells[~self.covered[cells]])
        self.covered[fresh] = True
        lo, hi = p.cell_ptr[fresh], p.cell_ptr[fresh + 1]
        n = hi - lo
        idx = np.repeat(lo - np.cumsum(np.r_[0, n[:-1]]), n) + np.arange(n.sum())
        self.new -= np.bincount(p.cell_owner[idx], minlength=len(p.views))


class Drive:
    """The robot on the known plan: where it is, what its sensing operations covered, the path so far."""

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        self.cov = Coverage(plan)
        self.at = plan.start[:2].copy()
        self.path = 0.0
        self.n = 0
        self._sense()

    def _sense(self) -> None:
        self.cov.cover(self.plan.sense(self.at))
        self.n += 1

    @property
    def coverage(self) -> float:
        return self.cov.share

    def leg(self, path: Array) -> None:
        """Drive the first leg of ``path`` and sense at its end."""
        from hybridmap.legs import path_length, truncate_path

        leg = truncate_path(path, self.plan.max_leg, LEG_SLACK_M)
        self.path += path_length(np.vstack((self.at, leg)))  # along its bends, not the chord
        self.at = np.asarray(leg[-1], dtype=float)
        self._sense()


def greedy(plan: Plan, lam: float, max_views: int = 400) -> Drive:
    """The drive to 95 % with eq. 1 on the true gain and true path lengths, decided after every leg (it
    stops short where no view is left that would cover something new, or after ``max_views``)."""
    d = Drive(plan)
    while d.coverage < GOAL and d.n < max_views:
        new = d.cov.new * CELL_M**2
        cand = np.flatnonzero(new >= MIN_NEW_M2)
        tree = _tree(plan, d.at)
        if cand.size == 0 or tree is None:
            break
        # branch and bound: the straight line is the shortest path's lower bound, so a candidate's score
        # is at most new * exp(-lam * |q - robot|); exact paths for the best bounds first, until no
        # bound left beats the best score found
        bound = new[cand] * np.exp(-lam * np.hypot(*(plan.views[cand] - d.at).T))
        rank = np.argsort(-bound)
        order, bound = cand[rank], bound[rank]
        best, goal = 0.0, None
        for lo in range(0, order.size, BATCH):
            if bound[lo] <= best:
                break
            sel = order[lo : lo + BATCH]
            length, via = tree.connect(plan.views[sel])
            score = new[sel] * np.exp(-lam * length)
            k = int(np.argmax(score))
            if score[k] > best:
                best, goal = float(score[k]), (sel[k], int(via[k]))
        if goal is None:
            break
        d.leg(tree.path(plan.views[goal[0]], goal[1]))
    return d


def set_cover(plan: Plan, cov: Coverage) -> list[int]:
    """Greedy set cover: the views that newly cover the most cells, one at a time, to 95 %."""
    cov = cov.copy()
    chosen: list[int] = []
    while cov.share < GOAL:
        k = int(np.argmax(cov.new))
        if cov.new[k] <= 0:
            break
        chosen.append(k)
        cov.cover(plan.cells[plan.owner == k])
    return chosen


def open_tour(dist: Array) -> list[int]:
    """An open tour from node 0 through every node of the ``dist`` matrix: nearest neighbour, then 2-opt."""
    n = len(dist)
    order, left = [0], set(range(1, n))
    while left:
        last = order[-1]
        nxt = min(left, key=lambda j: dist[last, j])
        order.append(nxt)
        left.remove(nxt)
    order_a = np.array(order)
    improved = True
    while improved:
        improved = False
        for i in range(1, n - 1):
            a, b = order_a[i - 1], order_a[i]
            # reversing order[i:j+1]: edges (a, b) and (c, d) become (a, c) and (b, d); d absent at the end
            c = order_a[i + 1 :]
            d = np.r_[order_a[i + 2 :], -1]
            old = dist[a, b] + np.where(d >= 0, dist[c, np.maximum(d, 0)], 0.0)
            new = dist[a, c] + np.where(d >= 0, dist[b, np.maximum(d, 0)], 0.0)
            gain = old - new
            j = int(np.argmax(gain))
            if gain[j] > 1e-9:
                order_a[i : i + j + 2] = order_a[i : i + j + 2][::-1]
                improved = True
    return [int(k) for k in order_a]


def tour(plan: Plan) -> tuple[Drive, int]:
    """The drive to 95 % along an open tour through a greedy set cover; the number of views it covers
    with."""
    d = Drive(plan)
    chosen = set_cover(plan, d.cov)
    pts = np.vstack((plan.start[:2], plan.views[chosen]))
    dist = np.full((len(pts), len(pts)), np.inf)
    for i, p in enumerate(pts):
        t = _tree(plan, p)
        if t is not None:
            dist[i] = t.connect(pts)[0]
    dist = np.minimum(dist, dist.T)
    order = open_tour(np.where(np.isfinite(dist), dist, 1e6))[1:]
    for k in order:
        if d.coverage >= GOAL:
            break
        target = plan.views[chosen[k - 1]]
        while np.hypot(*(target - d.at)) > 1e-6:
            if d.cov.new[chosen[k - 1]] * CELL_M**2 < MIN_NEW_M2 or d.coverage >= GOAL:
                break  # the legs on the way covered it
            t = _tree(plan, d.at)
            length, via = t.connect(target[None]) if t is not None else (np.array([np.inf]), None)
            if not np.isfinite(length[0]):
                break
            d.leg(t.path(target, int(via[0])))
    return d, len(chosen)


def path_to_goal(d: Drive) -> float:
    """The path of a drive that reached 95 %; infinite for one that did not."""
    return d.path if d.coverage >= GOAL else np.inf


def run_one(world_path: str, seed: int) -> dict:
    plan = load_plan(world_path, seed)
    paths = [path_to_goal(greedy(plan, lam)) for lam in LAMBDAS]
    drive, tour_views = tour(plan)
    tour_path = path_to_goal(drive)
    options = {f"greedy_lam{lam:g}": p for lam, p in zip(LAMBDAS, paths, strict=True)} | {"tour": tour_path}
    best = min(options, key=options.get)
    return {
        "world": Path(world_path).stem[:12],
        "area_m2": round(plan.world.area, 1),
        "seed": seed,
        "views": len(plan.views),
        "method": best,
        "path_to_95": round(options[best], 2) if np.isfinite(options[best]) else "",
        "greedy_paths": " ".join(f"{p:.2f}" for p in paths),
        "tour_path": round(tour_path, 2) if np.isfinite(tour_path) else "",
        "tour_views": tour_views,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plans", type=int, default=12)
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--buildings", action="store_true", help="the ipa building maps instead of HouseExpo")
    ap.add_argument("--only", default="", help="plans whose name holds this string only")
    ap.add_argument("--csv", type=Path, default=bench.REPO / "benchmarks" / "results" / "known_map_bound.csv")
    args = ap.parse_args()
    worlds = (
        bench.building_maps(bench.REPO / "benchmarks" / "results" / "ipa_yaml")
        if args.buildings
        else bench.plans(args.plans)
    )
    done = set()
    if args.csv.exists():
        with args.csv.open() as f:
            done = {(r["world"], int(r["seed"])) for r in csv.DictReader(f)}
    jobs = [
        (w, s)
        for w in worlds
        if args.only in Path(w).stem
        for s in range(1, args.seeds + 1)
        if (Path(w).stem[:12], s) not in done
    ]
    print(f"{len(jobs)} plans and starts to do ({len(done)} already in {args.csv})", file=sys.stderr)
    args.csv.parent.mkdir(parents=True, exist_ok=True)
    bench.run_jobs(
        args.csv,
        FIELDS,
        jobs,
        run_one,
        args.workers,
        lambda r: f"{r['world']} seed {r['seed']}: {r['path_to_95']} m ({r['method']})",
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
