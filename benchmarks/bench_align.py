"""Benchmark of ALIGN (Section 5.3): success rate against overlap, and time per alignment.

For each overlap fraction (the share of the scan's segment length that the map contains, 10% to 100%)
it runs seeded trials of two kinds and prints one table row per fraction:

* ``intel``: a real scan of the Intel Research Lab log against a map made of a contiguous part of its own
  segments (the map frame puts the sensor at a random pose), with 1 cm of extra range noise on the scan.
  The log is read from ``/work/shared/data/real/intel.clf`` when that file exists (scans drawn from the
  whole log), otherwise from the repository's excerpt ``tests/data/intel_sample.clf``; ``--log`` names
  another CARMEN log.
* ``sim``: the simulated laser (720 beams over 360 deg, 1 cm noise) in the bundled worlds; the map is a
  contiguous part of the segments of the scan at pose A, the scan is taken at B = A * motion (up to
  0.5 m and 10 deg): a different scan, as in exploration.

The prior is the truth perturbed by up to 0.3 m and 8 deg (uniform), with no ``prior_cov`` (the default
window). Outcomes: ``correct`` (ok, error < 2 cm and 0.5 deg), ``consistent`` (ok, larger error but
explained by the reported covariance, NEES < 16.3 = chi2(3) at 99.9%: the parallel case, where the
position along the walls is the prior's), ``WRONG`` (ok with an error the covariance does not explain) and
``rejected`` (ok is False). Run: ``.venv/bin/python benchmarks/bench_align.py [--trials N]``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from drivers.laser import LaserModel
from drivers.scan import Scan
from drivers.se2 import between, compose, transform_points
from drivers.world_files import bundled_world
from hybridmap.polylines import extract_polylines
from slam.align import AlignResult, align, crop_segments, segments_of_polylines

FULL_LOG = Path("/work/shared/data/real/intel.clf")
EXCERPT = Path(__file__).resolve().parents[1] / "tests" / "data" / "intel_sample.clf"
FRACTIONS = [round(0.1 * i, 1) for i in range(1, 11)]
WORLDS = ["apartment", "house", "large_house", "freiburg52"]
CHI2_3_999 = 16.27


def read_flaser(path: Path) -> list[Scan]:
    """FLASER lines of a CARMEN log: 180 beams over 180 deg from the right; >= 80 m means no return."""
    scans = []
    with path.open() as f:
        for lineno, line in enumerate(f, 1):
            if not line.startswith("FLASER"):
                continue
            v = line.split()
            n = int(v[1])
            r = np.array(v[2 : 2 + n], dtype=float)
            r[r >= 80.0] = np.inf
            scans.append(Scan(r, -np.pi / 2, np.pi / n, 50.0, float(v[-3]), f"{path.name}:{lineno}"))
    return scans


def random_pose(rng: np.random.Generator, t: float, deg: float) -> np.ndarray:
    return np.array([rng.uniform(-t, t), rng.uniform(-t, t), np.deg2rad(rng.uniform(-deg, deg))])


def outcome(truth: np.ndarray, r: AlignResult) -> str:
    if not r.ok:
        return "rejected"
    e = between(truth, r.pose)
    if np.hypot(e[0], e[1]) < 0.02 and abs(e[2]) < np.deg2rad(0.5):
        return "correct"
    return "consistent" if float(e @ np.linalg.solve(r.covariance, e)) < CHI2_3_999 else "WRONG"


def timed_align(times: list[float], *args, **kw) -> AlignResult:
    t = time.perf_counter()
    r = align(*args, **kw)
    times.append(time.perf_counter() - t)
    return r


def intel_trials(scans: list[Scan], fraction: float, n: int, rng: np.random.Generator, times, errors):
    tau = np.deg2rad(80.0)
    out = []
    for _ in range(n):
        s = scans[int(rng.integers(len(scans)))]
        segs = segments_of_polylines(extract_polylines(s, 0.01, 0.03, tau))
        if segs.shape[0] == 0:
            continue
        truth = np.array([rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-np.pi, np.pi)])
        map_segments = transform_points(truth, crop_segments(segs, fraction, rng.uniform()))
        r_noisy = np.where(s.valid, np.maximum(s.ranges + rng.normal(0, 0.01, s.n), 0.05), np.inf)
        noisy = Scan(r_noisy, s.angle_min, s.angle_increment, s.range_max)
        scan_segs = segments_of_polylines(extract_polylines(noisy, 0.01, 0.03, tau))
        r = timed_align(
            times,
            scan_segs,
            map_segments,
            compose(truth, random_pose(rng, 0.3, 8.0)),
            scan_points=noisy.points(),
        )
        out.append(outcome(truth, r))
        if fraction == 1.0 and r.ok:
            errors.append(between(truth, r.pose))
    return out


def sim_trials(fraction: float, n: int, rng: np.random.Generator, times, errors):
    laser = LaserModel(r_max=8.0, n_beams=720, range_sigma=0.01)

    def segs(scan: Scan) -> np.ndarray:
        return segments_of_polylines(extract_polylines(scan, 0.02, laser.noise_bound(), laser.tau))

    out = []
    while len(out) < n:
        world = bundled_world(WORLDS[int(rng.integers(len(WORLDS)))])
        a = world.auto_start_pose(int(rng.integers(1 << 30)), min_clearance=0.6)
        b = compose(a, random_pose(rng, 0.5, 10.0))
        if not world.contains(b[:2]) or float(world.clearance(b[:2])) < 0.2:
            continue
        seen = crop_segments(segs(laser.scan(world, a, rng)), fraction, rng.uniform())
        map_segments = transform_points(a, seen)
        scan = laser.scan(world, b, rng)
        r = timed_align(
            times, segs(scan), map_segments, compose(b, random_pose(rng, 0.3, 8.0)), scan_points=scan.points()
        )
        out.append(outcome(b, r))
        if fraction == 1.0 and r.ok:
            errors.append(between(b, r.pose))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=40, help="trials per overlap fraction and source")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--log", type=Path, default=None, help="CARMEN log (default: the shared Intel log)")
    args = ap.parse_args()
    log = args.log or (FULL_LOG if FULL_LOG.is_file() else EXCERPT)
    scans = read_flaser(log)
    print(
        f"ALIGN benchmark: {args.trials} trials per row and source; intel scans from {log} ({len(scans)}"
        f" scans); sim worlds {', '.join(WORLDS)}"
    )
    cols = ("correct", "consistent", "WRONG", "rejected")
    sources = ("intel (real scan, own map)", "sim (new scan, map of another)")
    head = " | ".join(f"{src:^35}" for src in sources)
    print(f"{'overlap':>7} | {head}")
    print(f"{'':>7} | " + " | ".join(" ".join(f"{c:>8}" for c in cols) for _ in range(2)))
    times: list[float] = []
    errs = {"intel": [], "sim": []}
    for i, f in enumerate(FRACTIONS):
        rng = np.random.default_rng([args.seed, i])
        rows = {
            "intel": intel_trials(scans, f, args.trials, rng, times, errs["intel"]),
            "sim": sim_trials(f, args.trials, rng, times, errs["sim"]),
        }
        cells = []
        for src in ("intel", "sim"):
            o = rows[src]
            cells.append(" ".join(f"{100 * o.count(c) / max(len(o), 1):7.0f}%" for c in cols))
        print(f"{100 * f:6.0f}% | " + " | ".join(cells))
    print(
        f"median time per alignment: {1000 * np.median(times):.1f} ms (95th percentile "
        f"{1000 * np.percentile(times, 95):.1f} ms, {len(times)} alignments)"
    )
    for src, e in errs.items():
        if e:
            e = np.array(e)
            dt, dr = np.hypot(e[:, 0], e[:, 1]), np.rad2deg(np.abs(e[:, 2]))
            print(
                f"{src} at 100% overlap, ok results: translation error median"
                f" {1000 * np.median(dt):.1f} mm, max {1000 * dt.max():.1f} mm;"
                f" rotation error median {np.median(dr):.3f} deg,"
                f" max {dr.max():.3f} deg"
            )


if __name__ == "__main__":
    main()
