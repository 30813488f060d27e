"""Time the polyline fit (Section 5.1) and the local safe region (Theorem 3.1) per scan.

Median over many scans taken at random poses in the bundled real floor plans (HouseExpo plans and the
Freiburg 52 building map), for 360-beam and 720-beam scans at the paper's Figure 8(b) settings
(r_max 5.5 m, tau 85 deg) and 1 cm range noise. Goal (issue): polylines under 2 ms and safe region
under 5 ms per 360-beam scan on a 2-core machine.

    .venv/bin/python benchmarks/bench_local_model.py [--scans N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from drivers.laser import LaserModel
from drivers.world_files import bundled_world
from hybridmap.polylines import extract_polylines
from hybridmap.safe_region import local_safe_region

WORLDS = ["apartment", "house", "large_house", "freiburg52"]


def bench(n_beams: int, n_scans: int, seed: int = 0) -> dict[str, float]:
    laser = LaserModel(r_max=5.5, tau=np.deg2rad(85), n_beams=n_beams, range_sigma=0.01)
    noise = laser.noise_bound()
    eps = 2 * noise
    sensor = laser.sensor_model()
    rng = np.random.default_rng(seed)
    t_poly, t_region, n_vertices = [], [], []
    for k in range(n_scans):
        world = bundled_world(WORLDS[k % len(WORLDS)])
        p = world.sample_free_points(rng, 1, min_clearance=0.3)[0]
        scan = laser.scan(world, (p[0], p[1], rng.uniform(-np.pi, np.pi)), rng)
        t0 = time.perf_counter()
        pls = extract_polylines(scan, eps, noise, sensor.tau)
        t1 = time.perf_counter()
        region = local_safe_region(scan, pls, sensor, eps, noise)
        t2 = time.perf_counter()
        t_poly.append(t1 - t0)
        t_region.append(t2 - t1)
        n_vertices.append(len(region.ring))
    return {
        "polylines_ms": 1e3 * float(np.median(t_poly)),
        "safe_region_ms": 1e3 * float(np.median(t_region)),
        "polylines_p90_ms": 1e3 * float(np.percentile(t_poly, 90)),
        "safe_region_p90_ms": 1e3 * float(np.percentile(t_region, 90)),
        "ring_vertices": float(np.median(n_vertices)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scans", type=int, default=400)
    args = ap.parse_args()
    head = ("beams", "polylines ms", "(p90)", "safe region ms", "(p90)", "ring verts")
    widths = (6, 13, 7, 15, 7, 11)
    print(" ".join(f"{h:>{w}}" for h, w in zip(head, widths, strict=True)))
    for n in (360, 720):
        bench(n, 10)  # warm-up
        r = bench(n, args.scans)
        print(
            f"{n:>6} {r['polylines_ms']:>13.2f} {r['polylines_p90_ms']:>7.2f} {r['safe_region_ms']:>15.2f}"
            f" {r['safe_region_p90_ms']:>7.2f} {r['ring_vertices']:>11.0f}"
        )


if __name__ == "__main__":
    main()
