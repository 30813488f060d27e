"""Decision time of the NBV planner against map size.

Synthetic office-like maps: wings of rooms on both sides of a corridor, stacked and joined by a vertical
corridor; every room has a door, some rooms hold a pillar (a hole).  A fifth of the rooms are unexplored
(only their doorway is in the safe region, its far end a free edge) and the corridors run on into the
unknown past the last rooms (free edges).  Map sizes range from ~100 to ~5000 boundary edges.

For every size the planner decides from the same robot pose ``--runs`` times; the table shows medians:

* ``cold``: a fresh ``MapSnapshot`` every run, so the shrunk region and its road map are rebuilt (this is
  what a real exploration step pays, since the map changes at every step);
* ``warm``: the same snapshot again (road map cached), i.e. the per-decision cost on a fixed map;

and the split of the cold time over the steps.  Run ``python benchmarks/bench_nbv.py --help``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
import shapely
from shapely.geometry import box

import nbv


def office_map(
    n_rooms: int,
    seed: int = 0,
    room: float = 4.0,
    wall: float = 0.2,
    corridor: float = 2.0,
    door: float = 1.0,
    explored: float = 0.8,
    pillars: float = 0.3,
) -> nbv.MapSnapshot:
    """An office-like snapshot with about ``n_rooms`` rooms (about 8-12 boundary edges per room)."""
    rng = np.random.default_rng(seed)
    per_wing = max(2, int(np.ceil(np.sqrt(n_rooms / 2.0) * 1.5)))
    wings = max(1, int(np.ceil(n_rooms / (2 * per_wing))))
    pitch = corridor + 2 * (room + wall) + wall
    length = per_wing * room
    free_geoms, parts = [], []
    parts.append(box(-corridor - wall, 0.0, -wall, (wings - 1) * pitch + corridor))  # vertical corridor
    made = 0
    for k in range(wings):
        y0 = k * pitch
        # the wing corridor runs on into the unknown
        parts.append(box(-wall - 0.01, y0, length + 1.0, y0 + corridor))
        free_geoms.append(shapely.LineString([(length + 1.0, y0), (length + 1.0, y0 + corridor)]))
        for i in range(per_wing):
            for side in (+1, -1):
                if made >= n_rooms:
                    continue
                made += 1
                x0, x1 = i * room + wall / 2, (i + 1) * room - wall / 2
                if side > 0:
                    r = box(x0, y0 + corridor + wall, x1, y0 + corridor + wall + room)
                    dy0, dy1 = y0 + corridor - 0.01, y0 + corridor + wall + 0.01
                else:
                    r = box(x0, y0 - wall - room, x1, y0 - wall)
                    dy0, dy1 = y0 - wall - 0.01, y0 + 0.01
                cx = 0.5 * (x0 + x1) + rng.uniform(-1.0, 1.0)
                d = box(cx - door / 2, dy0, cx + door / 2, dy1)
                if rng.random() < explored:
                    parts += [r, d]
                    if rng.random() < pillars:
                        px = rng.uniform(r.bounds[0] + 1.2, r.bounds[2] - 1.6)
                        py = rng.uniform(r.bounds[1] + 1.2, r.bounds[3] - 1.6)
                        parts.append(shapely.Polygon(r.exterior, [box(px, py, px + 0.4, py + 0.4).exterior]))
                else:
                    # doorway explored, room not: the doorway's far end is a frontier
                    dd = box(
                        cx - door / 2,
                        max(dy0, y0 - wall) if side < 0 else dy0,
                        cx + door / 2,
                        min(dy1, y0 + corridor + wall) if side > 0 else dy1,
                    )
                    parts.append(dd)
                    free_geoms.append(r.boundary)
    region = shapely.union_all(parts)
    holes = [p.interiors[0] for p in parts if isinstance(p, shapely.Polygon) and len(p.interiors)]
    if holes:
        region = region.difference(shapely.union_all([shapely.Polygon(h) for h in holes]))
    region = shapely.normalize(shapely.simplify(region, 0.0))
    if isinstance(region, shapely.MultiPolygon):
        region = max(region.geoms, key=lambda g: g.area)
    frontier = shapely.union_all(free_geoms)
    rings, labels = [], []
    for ring in [region.exterior, *region.interiors]:
        xy = shapely.get_coordinates(ring)[:-1]
        mid = 0.5 * (xy + np.roll(xy, -1, axis=0))
        labels.append(~(shapely.distance(frontier, shapely.points(mid)) < 1e-6))
        rings.append(xy)
    return nbv.MapSnapshot.from_labelled_rings(rings, labels)


def n_edges(snap: nbv.MapSnapshot) -> int:
    return len(snap.solid) + len(snap.free)


def _timed(fn, *args):
    w, c = time.perf_counter(), time.process_time()
    out = fn(*args)
    return out, time.perf_counter() - w, time.process_time() - c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rooms", type=int, nargs="+", default=[10, 25, 50, 100, 130, 200, 400, 600])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--candidates", type=int, default=300)
    ap.add_argument("--r-max", type=float, default=8.0)
    ap.add_argument("--tau-deg", type=float, default=70.0)
    ap.add_argument("--radius", type=float, default=0.25)
    ap.add_argument("--n-rays", type=int, default=360)
    args = ap.parse_args()

    sensor = nbv.SensorModel.from_degrees(args.r_max, args.tau_deg)
    cfg = nbv.PlannerConfig(max_candidates=args.candidates, n_rays=args.n_rays, rho=50.0, sigma=1.0, seed=0)
    steps = ["termination", "free_space", "candidates", "raycast", "overlap", "paths", "gain", "score"]
    print(
        f"# {len(os.sched_getaffinity(0))} cores, load average {os.getloadavg()[0]:.2f} at start; "
        f"r_max {args.r_max} m, tau {args.tau_deg} deg, R {args.radius} m, {args.n_rays} rays, "
        f"up to {args.candidates} candidates; medians of {args.runs} runs; wall and CPU (process) time"
    )
    print(
        "# snap: MapSnapshot construction; cold: plan on a new snapshot (road map built); "
        "warm: same snapshot again; then the cold plan's wall time per step (ms)"
    )
    head = (
        f"{'rooms':>5} {'edges':>6} {'reflex':>6} {'cands':>5} {'snap':>6} {'cold':>7} {'cold cpu':>8} "
        f"{'warm':>7} {'warm cpu':>8} | "
    )
    print(head + " ".join(f"{s[:7]:>7}" for s in steps))
    pose = (-1.2, 1.0, 0.0)
    for rooms in args.rooms:
        base = office_map(rooms)
        res = None
        snap_t, cold, cold_cpu, warm, warm_cpu, split = [], [], [], [], [], {s: [] for s in steps}
        for _ in range(args.runs):
            snap, t, _ = _timed(nbv.MapSnapshot, base.region, base.solid, base.free)
            snap_t.append(t)
            planner = nbv.make_planner("nbv", cfg)
            res, t, c = _timed(planner.plan, snap, pose, sensor, args.radius)
            cold.append(t)
            cold_cpu.append(c)
            for s in steps:
                split[s].append(res.timings.get(s, 0.0))
            _, t, c = _timed(planner.plan, snap, pose, sensor, args.radius)
            warm.append(t)
            warm_cpu.append(c)
        assert res is not None and res.goal is not None, res
        reflex = len(nbv.free_space(base, args.radius).nodes)

        def ms(v: list[float]) -> float:
            return 1e3 * statistics.median(v)

        row = (
            f"{rooms:>5} {n_edges(base):>6} {reflex:>6} {res.counts.get('evaluated', 0):>5} "
            f"{ms(snap_t):>6.1f} {ms(cold):>7.1f} {ms(cold_cpu):>8.1f} {ms(warm):>7.1f} "
            f"{ms(warm_cpu):>8.1f} | "
        )
        print(row + " ".join(f"{ms(split[s]):>7.1f}" for s in steps), flush=True)


if __name__ == "__main__":
    main()
