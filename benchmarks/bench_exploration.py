"""Exploration benchmark: the paper's NBV against nearest-frontier exploration, over real floor plans.

Strategies (same sensor and robot, several seeds): ``nbv`` (the paper's NBV, local alignment only),
``nbv_pg`` (NBV with the GTSAM pose graph), ``frontier`` (nearest frontier, Yamauchi 1997, with the pose
graph), ``nbv_no_overlap`` (NBV without the overlap constraint, with the pose graph), ``nbv_pg_zeta``
(``nbv_pg`` with the paper's overlap length alone: no angle of known wall, no relaxing), ``nbv_pg_commit``
(``nbv_pg`` keeping its goal across the legs of a long path, ``[run] commit_to_goal``), and on request
(``--strategies``) ``nbv_pg_lam02`` / ``_lam1`` / ``_lam3``: ``nbv_pg`` with lambda 0.2, 1 and 3 /m
instead of the default 0.5 (the sweep the default was chosen from), ``nbv_pg_mingain`` (``nbv_pg`` with
``planner.min_gain`` 1 m^2: slivers of frontier are not chosen while a candidate sees more) and
``nbv_pg_mingain_commit`` (the same, keeping the goal across legs), ``nbv_pg_exhaust`` /
``frontier_exhaust`` (``[run] exhaust_frontiers``), ``nbv_pg_noblind`` (``planner.blind_view``
false: the paper stops where no candidate overlaps the map) and ``nbv_pg_cont``
(``planner.wall_continuation`` 0.5 m: the walls that end at a frontier continued for the gain).
Every run records its coverage against path length after each sensing operation; the table reports
path length and sensing operations to reach 90 % and 95 % coverage, final coverage, the safe area
outside the true free space, the trajectory error and the decision time.

Reads the HouseExpo plans of ``../shared/data/worlds/raw/houseexpo`` when that folder exists (it says so),
otherwise the repository's bundled worlds. Runs in parallel worker processes and is resumable: finished
runs are kept in the CSV and skipped on the next call; ``--dry-run`` lists the runs a call would make.

    make exploration-benchmark       # the whole of docs/benchmarks.md: these commands, and the opt-in
                                     # variants (exhaust, noblind, cont) on both sets of plans
    .venv/bin/python benchmarks/bench_exploration.py --plans 12 --seeds 3 --max-views 300 \
        --csv docs/exploration_results.csv
    .venv/bin/python benchmarks/bench_exploration.py --plans 12 --seeds 6 --max-views 300 \
        --strategies nbv_pg,frontier --csv docs/exploration_results.csv  # seeds 4-6 for the goal's two
    .venv/bin/python benchmarks/bench_exploration.py --buildings --seeds 3 --max-views 300 \
        --strategies nbv,nbv_pg,frontier,nbv_no_overlap,nbv_pg_zeta,nbv_pg_commit \
        --csv docs/exploration_results.csv  # ipa
    .venv/bin/python benchmarks/bench_exploration.py --plans 12 --seeds 3 --max-views 300 \
        --strategies nbv_pg_lam02,nbv_pg_lam1,nbv_pg_lam3,nbv_pg_mingain,nbv_pg_mingain_commit \
        --csv docs/exploration_results.csv  # lambda, min_gain
    .venv/bin/python benchmarks/bench_exploration.py --report --csv docs/exploration_results.csv
    # and with --rerun docs/other.csv: the same runs made on another machine, compared (noise floor);
    # with --previous docs/old.csv: the same runs of earlier code on the same machine, compared

The command line only; the benchmark lives beside it: ``exploration_strategies.py`` (the strategies:
``STRATEGIES``, ``SWEEP``, ``PAIRED``), ``exploration_runs.py`` (making the runs), ``exploration_stats.py``
(figures over the CSV's rows) and the report's ``exploration_report.py``, ``exploration_tables.py``,
``exploration_comparisons.py``, ``exploration_bound.py`` and ``exploration_figures.py``. The names other
scripts and the tests use are importable from here.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the sibling modules below

from exploration_bound import BOUND_LAMBDAS, _bound, _bound_summary
from exploration_comparisons import _paired, _previous, _rerun
from exploration_figures import coverage_figure, ratio_figure
from exploration_report import report
from exploration_runs import (
    FIELDS,
    REPO,
    building_maps,
    code_id,
    machine_id,
    plans,
    run_config,
    run_jobs,
    run_missing,
    run_one,
)
from exploration_stats import over_aligned, path_ratios, path_to, ratio_interval
from exploration_strategies import (
    BEFORE_S31,
    ISSUE_STRATEGIES,
    NOTRACK,
    PAIRED,
    PAIRED_SINCE_GUARD_TOLERANCE,
    PAIRED_SINCE_S27,
    RELOC_GATE,
    RELOC_XY,
    SPIRAL_GAIN,
    SPIRAL_GAIN_OPTION,
    SPIRAL_GUARD,
    STRATEGIES,
    STRATEGIES_ALL,
    SWEEP,
    TODAY_FAMILIES,
    TODAY_OPTION,
    frontier_for,
)
from exploration_tables import (
    _aligned_cells,
    _aligned_verdict,
    _codes,
    _median_area_reading,
    _missing_strategies,
)

#: what other scripts (known_map_bound.py, bench_factor_calibration.py) and the tests use from here
__all__ = [
    "BEFORE_S31",
    "BOUND_LAMBDAS",
    "FIELDS",
    "ISSUE_STRATEGIES",
    "NOTRACK",
    "PAIRED",
    "PAIRED_SINCE_GUARD_TOLERANCE",
    "PAIRED_SINCE_S27",
    "RELOC_GATE",
    "RELOC_XY",
    "REPO",
    "SPIRAL_GAIN",
    "SPIRAL_GAIN_OPTION",
    "SPIRAL_GUARD",
    "STRATEGIES",
    "STRATEGIES_ALL",
    "SWEEP",
    "TODAY_FAMILIES",
    "TODAY_OPTION",
    "_aligned_cells",
    "_aligned_verdict",
    "_bound",
    "_bound_summary",
    "_codes",
    "_median_area_reading",
    "_missing_strategies",
    "_paired",
    "_previous",
    "_rerun",
    "building_maps",
    "code_id",
    "coverage_figure",
    "frontier_for",
    "machine_id",
    "main",
    "over_aligned",
    "path_ratios",
    "path_to",
    "plans",
    "ratio_figure",
    "ratio_interval",
    "report",
    "run_config",
    "run_jobs",
    "run_missing",
    "run_one",
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plans", type=int, default=6)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-views", type=int, default=300)
    ap.add_argument("--strategies", default=",".join(STRATEGIES))
    ap.add_argument("--csv", type=Path, default=REPO / "benchmarks" / "results" / "exploration.csv")
    ap.add_argument("--report", action="store_true", help="write docs/benchmarks.md from the CSV and stop")
    ap.add_argument("--buildings", action="store_true", help="the ipa building maps instead of HouseExpo")
    ap.add_argument("--dry-run", action="store_true", help="list the runs not yet in the CSV and stop")
    ap.add_argument(
        "--rerun", type=Path, help="with --report: a CSV of the same runs made on another machine, compared"
    )
    ap.add_argument(
        "--previous", type=Path, help="with --report: a CSV of the same runs made with earlier code, compared"
    )
    ap.add_argument(
        "--bound", type=Path, help="with --report: known_map_bound.py's CSV, the paths with the map known"
    )
    args = ap.parse_args()
    args.csv = args.csv.resolve()
    if args.report:
        return report(
            args.csv,
            args.rerun.resolve() if args.rerun else None,
            args.previous.resolve() if args.previous else None,
            args.bound.resolve() if args.bound else None,
        )
    asked = args.strategies.split(",")
    unknown = [s for s in asked if s not in STRATEGIES_ALL]
    if unknown:
        ap.error(f"--strategies: unknown {', '.join(unknown)} (known: {', '.join(sorted(STRATEGIES_ALL))})")
    return run_missing(
        args.csv,
        asked,
        buildings=args.buildings,
        n_plans=args.plans,
        seeds=args.seeds,
        max_views=args.max_views,
        workers=args.workers,
        dry_run=args.dry_run,
    )


if __name__ == "__main__":
    sys.exit(main())
