"""Time ``build_occupancy`` (full rebuild, as after a pose-graph revision) and incremental ``update``.

Synthetic world: a 20 m x 20 m square room with a 10 m x 2 m wall block in the middle, i.e. an annular
corridor; 360-beam scans (1 deg) with r_max = 8 m from random poses in the free space, at 0.05 m.

    .venv/bin/python benchmarks/bench_occupancy.py [--scans 100 1000] [--beams 360] [--resolution 0.05]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from drivers.laser import scan_of_segments
from drivers.scan import Scan
from hybridmap.occupancy import OccupancyGrid, OccupancyParams, build_occupancy, update

OUTER = np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 20.0], [0.0, 20.0]]) + 0.013
BLOCK = np.array([[5.0, 9.0], [15.0, 9.0], [15.0, 11.0], [5.0, 11.0]]) + 0.013


def ring_segments(ring: np.ndarray) -> np.ndarray:
    return np.stack((ring, np.roll(ring, -1, axis=0)), axis=1)


SEGMENTS = np.concatenate((ring_segments(OUTER), ring_segments(BLOCK)))


def raycast(pose: np.ndarray, n_beams: int, r_max: float) -> Scan:
    """One 360-degree scan of the synthetic world from the sensor pose (x, y, theta)."""
    return scan_of_segments(SEGMENTS, pose, n_beams, r_max)


def random_poses(k: int, rng: np.random.Generator) -> np.ndarray:
    """k poses in the free space (outside the block, 0.5 m from every wall)."""
    out = np.empty((0, 3))
    while len(out) < k:
        p = np.column_stack(
            (rng.uniform(0.5, 19.5, 2 * k), rng.uniform(0.5, 19.5, 2 * k), rng.uniform(-np.pi, np.pi, 2 * k))
        )
        inside_block = (p[:, 0] > 4.5) & (p[:, 0] < 15.5) & (p[:, 1] > 8.5) & (p[:, 1] < 11.5)
        out = np.vstack((out, p[~inside_block]))
    return out[:k]


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scans", type=int, nargs="+", default=[100, 1000])
    ap.add_argument("--beams", type=int, default=360)
    ap.add_argument("--resolution", type=float, default=0.05)
    ap.add_argument("--r-max", type=float, default=8.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    params = OccupancyParams(resolution=args.resolution)
    print(
        f"{args.beams}-beam scans, r_max {args.r_max} m, resolution {args.resolution} m, "
        f"best of {args.repeat}"
    )
    for k in args.scans:
        poses = random_poses(k, rng)
        scans = [raycast(p, args.beams, args.r_max) for p in poses]
        grid = build_occupancy(scans, poses, params)
        t_build = best_of(lambda s=scans, p=poses: build_occupancy(s, p, params), args.repeat)

        def incremental(s=scans, p=poses) -> None:
            g = OccupancyGrid.empty((9.0, 9.0, 10.0, 10.0), args.resolution)
            for scan, pose in zip(s, p, strict=True):
                update(g, scan, pose, params)

        t_update = best_of(incremental, 1)
        print(
            f"{k:6d} scans: build_occupancy {t_build * 1e3:8.1f} ms, {t_build / k * 1e3:6.3f} ms/scan | "
            f"update {t_update / k * 1e3:6.3f} ms/scan | grid {grid.shape[0]}x{grid.shape[1]}, "
            f"{int(grid.occupied_mask().sum())} occupied, {int(grid.free_mask().sum())} free cells"
        )


if __name__ == "__main__":
    main()
