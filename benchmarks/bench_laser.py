"""Time the simulated laser (drivers.laser): one 360-beam and one 720-beam scan, median of many.

    .venv/bin/python benchmarks/bench_laser.py [--repeat N] [--map PATH_TO_LARGE_IPA_PNG]

Worlds: the bundled ``house`` (HouseExpo, 130 m^2) and ``freiburg52`` (ipa raster), and a large ipa map
(``office_g``, 2,850 m^2, from the shared dataset folder if it is there, or ``--map``). Poses are drawn
with ``auto_start_pose`` (fixed seeds), so the figures are comparable between runs.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import shapely

from drivers.laser import LaserModel
from drivers.world import World
from drivers.world_files import bundled_world, load_world

REPO = Path(__file__).resolve().parents[1]
LARGE_IPA = "data/worlds/raw/ipa/office_g.png"


def find_large_map(explicit: str | None) -> Path | None:
    if explicit:
        return Path(explicit) if Path(explicit).is_file() else None
    candidates = [REPO.parent / "shared" / LARGE_IPA, Path("/work/shared") / LARGE_IPA]
    return next((p for p in candidates if p.is_file()), None)


def time_scans(world: World, n_beams: int, repeat: int) -> tuple[float, float, int]:
    """Median and 90th percentile (ms) of one scan, and the mean number of candidate walls."""
    laser = LaserModel(n_beams=n_beams)
    poses = [world.auto_start_pose(k, min_clearance=0.3) for k in range(10)]
    rng = np.random.default_rng(0)
    laser.scan(world, poses[0], rng)  # build the STRtree and normals once
    times = []
    for i in range(repeat):
        t0 = time.perf_counter()
        laser.scan(world, poses[i % len(poses)], rng)
        times.append(1e3 * (time.perf_counter() - t0))
    cand = [
        world.wall_tree.query(shapely.points(p[:2]), predicate="dwithin", distance=laser.r_max).size
        for p in poses
    ]
    return statistics.median(times), float(np.percentile(times, 90)), round(float(np.mean(cand)))


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--map", default=None, help="a large ipa PNG (0.05 m/pixel)")
    args = ap.parse_args(argv)

    worlds: list[tuple[str, World]] = [
        ("house (bundled)", bundled_world("house")),
        ("freiburg52 (bundled)", bundled_world("freiburg52")),
    ]
    big = find_large_map(args.map)
    if big is not None:
        t0 = time.perf_counter()
        w = load_world(big, resolution=0.05)
        load_ms = 1e3 * (time.perf_counter() - t0)
        worlds.append((f"{big.stem} (ipa, loaded in {load_ms:.0f} ms)", w))
    else:
        print("large ipa map not found (pass --map PATH); skipping it")

    print(f"{'world':44s} {'walls':>6s} {'beams':>5s} {'cand.':>5s} {'median ms':>10s} {'p90 ms':>8s}")
    for label, world in worlds:
        for n in (360, 720):
            med, p90, cand = time_scans(world, n, args.repeat)
            print(f"{label:44s} {world.walls.shape[0]:6d} {n:5d} {cand:5d} {med:10.3f} {p90:8.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
