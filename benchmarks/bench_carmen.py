"""Time streaming + parsing a CARMEN log (drivers.carmen): the full Intel Research Lab log, scans per second.

    .venv/bin/python benchmarks/bench_carmen.py [--log PATH] [--repeat N]

Reads ``/work/shared/data/real/intel.clf`` (16.4 MB, 13,631 FLASER scans; or ``../shared/data/real``
next to the repository, or ``--log``). When it is absent, says so and times the repository's excerpt
``tests/data/intel_head.clf`` instead. Reports the median wall time of a full pass (records created and
dropped, as a mapper consuming the stream would), scans/s and MB/s, the same with the reorder buffer off,
the ODOM reader, and the peak Python memory of one streaming pass (tracemalloc) to show it is bounded.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

from drivers.carmen import CarmenReader, read_carmen_odometry

REPO = Path(__file__).resolve().parents[1]
CANDIDATES = [
    Path("/work/shared/data/real/intel.clf"),
    REPO.parent / "shared" / "data" / "real" / "intel.clf",
]
EXCERPT = REPO / "tests" / "data" / "intel_head.clf"


def find_log(explicit: str | None) -> tuple[Path, bool]:
    """The log to time and whether it is the full Intel log."""
    if explicit:
        return Path(explicit), True
    for p in CANDIDATES:
        if p.is_file():
            return p, True
    return EXCERPT, False


def stream(path: Path, **options) -> tuple[float, int, CarmenReader]:
    reader = CarmenReader(path, **options)
    t0 = time.perf_counter()
    n = sum(1 for _ in reader)
    return time.perf_counter() - t0, n, reader


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", default=None, help="a CARMEN log (default: the shared Intel log)")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    path, full = find_log(args.log)
    if not path.is_file():
        print(f"no log at {path}; nothing to time")
        return 0
    if not full:
        print(
            "the shared Intel log (/work/shared/data/real/intel.clf) is absent: timing the excerpt "
            f"{path.relative_to(REPO)} instead"
        )
    mb = path.stat().st_size / 1e6
    print(f"log: {path} ({mb:.1f} MB)")

    for label, opts in (
        ("sorted (2 s reorder window)", {}),
        ("file order (no reorder buffer)", {"reorder_window": None}),
    ):
        times = []
        for _ in range(args.repeat):
            dt, n, reader = stream(path, **opts)
            times.append(dt)
        med = statistics.median(times)
        print(
            f"{label:32s} {n} scans in {med:.3f} s (median of {args.repeat}): {n / med:,.0f} scans/s, "
            f"{mb / med:.1f} MB/s; reordered {reader.reordered}, no-return readings {reader.no_returns}"
        )

    t0 = time.perf_counter()
    odo = read_carmen_odometry(path)
    dt = time.perf_counter() - t0
    print(f"{'read_carmen_odometry':32s} {odo.timestamps.size} ODOM messages in {dt:.3f} s")

    tracemalloc.start()
    reader = CarmenReader(path)
    peak_buffer = 0
    for _ in reader:
        peak_buffer = max(peak_buffer, reader.buffered)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(
        f"{'streaming memory':32s} peak {peak / 1e6:.2f} MB traced, at most {peak_buffer} scans in the "
        f"reorder buffer (the file is {mb:.1f} MB)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
