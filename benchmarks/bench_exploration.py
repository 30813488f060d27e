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
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import warnings
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data" / "worlds" / "raw" / "houseexpo"
STRATEGIES = {
    "nbv": ["planner.strategy=nbv", "slam.pose_graph=false"],
    "nbv_pg": ["planner.strategy=nbv", "slam.pose_graph=true"],
    "frontier": ["planner.strategy=nearest_frontier", "slam.pose_graph=true"],
    "nbv_no_overlap": ["planner.strategy=nbv_no_overlap", "slam.pose_graph=true"],
    # the paper's overlap test alone (zeta, a length), without the angle of known wall in view and
    # without relaxing it when no candidate qualifies: what the 30 deg angle buys
    "nbv_pg_zeta": [
        "planner.strategy=nbv",
        "slam.pose_graph=true",
        "planner.min_overlap_angle_deg=0",
        "planner.relax_overlap=false",
        "planner.blind_view=false",
        "planner.useful_gain=0",
    ],
    # nbv_pg keeping its goal across the legs of a long path (run.commit_to_goal) instead of deciding
    # anew after every leg
    "nbv_pg_commit": ["planner.strategy=nbv", "slam.pose_graph=true", "run.commit_to_goal=true"],
}
#: run only when asked for with --strategies: nbv_pg with other lambdas than the default 0.5 /m
SWEEP = {
    f"nbv_pg_lam{name}": ["planner.strategy=nbv", "slam.pose_graph=true", f"planner.lam={lam}"]
    for name, lam in (("02", 0.2), ("1", 1.0), ("3", 3.0))
}
#: run only when asked for: nbv_pg dropping candidates that see under 1 m^2 of unexplored area while any
#: sees more (planner.min_gain), alone and with the goal kept across legs
SWEEP["nbv_pg_mingain"] = ["planner.strategy=nbv", "slam.pose_graph=true", "planner.min_gain=1.0"]
SWEEP["nbv_pg_mingain_commit"] = [*SWEEP["nbv_pg_mingain"], "run.commit_to_goal=true"]
#: run only when asked for: frontiers that an unproductive sensing operation had in sight marked
#: exhausted (run.exhaust_frontiers), for nbv_pg and for nearest frontier alike
SWEEP["nbv_pg_exhaust"] = [*STRATEGIES["nbv_pg"], "run.exhaust_frontiers=true"]
SWEEP["frontier_exhaust"] = [*STRATEGIES["frontier"], "run.exhaust_frontiers=true"]
#: run only when asked for: nbv_pg stopping where no candidate has even the quartered overlap, as the
#: paper does, instead of taking a view without overlap (planner.blind_view, the default since session 14)
SWEEP["nbv_pg_noblind"] = [*STRATEGIES["nbv_pg"], "planner.blind_view=false"]
#: run only when asked for: nbv_pg with the walls that end at a frontier continued for the gain
#: (planner.wall_continuation, nbv.wall_continuation)
SWEEP["nbv_pg_cont"] = [*STRATEGIES["nbv_pg"], "planner.wall_continuation=0.5"]
#: run only when asked for: the leg guard's bump only on a wall the map does not hold
#: (run.guard_bump_unmapped_only: a seen door jamb no longer closes its door for the planner)
SWEEP["nbv_pg_gbump"] = [*STRATEGIES["nbv_pg"], "run.guard_bump_unmapped_only=true"]
SWEEP["frontier_gbump"] = [*STRATEGIES["frontier"], "run.guard_bump_unmapped_only=true"]
#: run only when asked for: ALIGN's factor of a keyframe no scan link holds tied to the keyframe whose
#: walls it matched, not to the predecessor, and its covariance's data part times 25
#: (slam.align_factor = "anchored", slam.align_factor_inflation; hybridmap.align_anchor)
SWEEP["nbv_pg_anchored"] = [
    *STRATEGIES["nbv_pg"],
    "slam.align_factor=anchored",
    "slam.align_factor_inflation=25",
]
#: run only when asked for: a keyframe no scan link holds from ALIGN's pose is linked again from the
#: odometry's prediction (slam.relink_from_odometry)
SWEEP["nbv_pg_relink"] = [*STRATEGIES["nbv_pg"], "slam.relink_from_odometry=true"]
#: run only when asked for: scan links compare the directions of normals that face their sensors, not
#: their lines (slam.signed_normals)
SWEEP["nbv_pg_signed"] = [*STRATEGIES["nbv_pg"], "slam.signed_normals=true"]
#: run only when asked for: the goal is the first stop of a short open tour through every free curve's best
#: view, not the best g (planner.tour, nbv.tour)
SWEEP["nbv_pg_tour"] = [*STRATEGIES["nbv_pg"], "planner.tour=true"]
#: run only when asked for: the score is the unexplored area per metre of path, A / (L + 1 m), not
#: eq. 1's A exp(-lambda L) (planner.score_form)
SWEEP["nbv_pg_rate"] = [*STRATEGIES["nbv_pg"], "planner.score_form=rate"]
#: run only when asked for: the goal is the best view two steps ahead (its eq. 1 score plus the best second
#: view's after it, less what both see) among the 10 best by g and every free curve's best view
#: (planner.lookahead, nbv.lookahead)
SWEEP["nbv_pg_look"] = [*STRATEGIES["nbv_pg"], "planner.lookahead=10"]
#: run only when asked for: a leg ends where its sensing operation sees the planner's overlap of mapped
#: wall, not every max_leg_m (run.leg_stops_in_view): no keyframe placed by the odometry alone in the open
SWEEP["nbv_pg_legview"] = [*STRATEGIES["nbv_pg"], "run.leg_stops_in_view=true"]
SWEEP["frontier_legview"] = [*STRATEGIES["frontier"], "run.leg_stops_in_view=true"]
#: run only when asked for: twice the safety margin, 0.1 m (robot.safety_margin): the planner's disc and
#: with it the reachable space that coverage is measured on (gaps under 0.6 m cut off)
SWEEP["nbv_pg_margin10"] = [*STRATEGIES["nbv_pg"], "robot.safety_margin=0.1"]
SWEEP["frontier_margin10"] = [*STRATEGIES["frontier"], "robot.safety_margin=0.1"]
#: run only when asked for: paths bend round convex corners up to 0.1 m farther than the planning radius
#: where there is room (planner.corner_clearance, nbv.paths.keep_clear)
SWEEP["nbv_pg_clear"] = [*STRATEGIES["nbv_pg"], "planner.corner_clearance=0.1"]
SWEEP["frontier_clear"] = [*STRATEGIES["frontier"], "planner.corner_clearance=0.1"]
#: run only when asked for: ALIGN's heading factor of a keyframe no scan link holds gives way to the
#: tracker's prediction where the two differ by more than 2 combined sigma (slam.align_gate_sigma)
SWEEP["nbv_pg_gate"] = [*STRATEGIES["nbv_pg"], "slam.align_gate_sigma=2"]
SWEEP["frontier_gate"] = [*STRATEGIES["frontier"], "slam.align_gate_sigma=2"]
#: run only when asked for: nbv_pg whose gain A(q) is the true visible area outside the safe region, an
#: oracle (benchmarks/oracle_gain.py): what of the gap to the goal is the gain's estimate
SWEEP["nbv_pg_oracle"] = list(STRATEGIES["nbv_pg"])
ORACLES = {"nbv_pg_oracle"}
#: the leg guard's tolerance (run.guard_tolerance) became 0.025 m by default in session 24. Every variant
#: above was measured before, with 0 (as were nbv_pg_zeta and nbv_pg_commit): each is defined with it,
#: and paired with its base strategy as it then was, nbv_pg_gtol0 or frontier_gtol0 (the base with 0)
BEFORE_GUARD_TOLERANCE = {"nbv_pg": "nbv_pg_gtol0", "frontier": "frontier_gtol0"}


def _measured_before(option: str, bases: dict[str, str]) -> None:
    """A default changed: every strategy defined so far (the opt-in variants, ``nbv_pg_zeta`` and
    ``nbv_pg_commit``) was measured with the old value, so it is defined with ``option`` (the override
    that restores it), and each base of ``bases`` (base -> name) as it then was, under its name."""
    for name in ("nbv_pg_zeta", "nbv_pg_commit"):
        STRATEGIES[name] = [*STRATEGIES[name], option]
    for name in SWEEP:
        SWEEP[name] = [*SWEEP[name], option]
    for base, name in bases.items():
        SWEEP[name] = [*STRATEGIES[base], option]


_measured_before("run.guard_tolerance=0", BEFORE_GUARD_TOLERANCE)
#: run only when asked for: nbv_pg whose candidates also hold the spots next to every frontier that
#: nearest frontier drives to (planner.frontier_candidates, nbv.candidates.approach_points)
SWEEP["nbv_pg_approach"] = [*STRATEGIES["nbv_pg"], "planner.frontier_candidates=true"]
#: run only when asked for: a leg started nearer than the guard's disc to a wall may stay that near only
#: for its first 0.5 m (run.guard_near_start_m)
SWEEP["nbv_pg_nearstart"] = [*STRATEGIES["nbv_pg"], "run.guard_near_start_m=0.5"]
SWEEP["frontier_nearstart"] = [*STRATEGIES["frontier"], "run.guard_near_start_m=0.5"]
#: run only when asked for: nbv_pg drawing its candidates four times as densely, from twice as many points
#: of the free curves (planner.rho, planner.sigma), evaluating up to 1200: is eq. 1's best view missed?
SWEEP["nbv_pg_dense"] = [
    *STRATEGIES["nbv_pg"],
    "planner.rho=8",
    "planner.sigma=2",
    "planner.max_candidates=1200",
]
#: run only when asked for: the walls of keyframes placed by the odometry alone are no reference for ALIGN
#: where anchored walls hold the view, which then ties the keyframe to them (slam.reanchor)
SWEEP["nbv_pg_reanchor"] = [*STRATEGIES["nbv_pg"], "slam.reanchor=true"]
SWEEP["frontier_reanchor"] = [*STRATEGIES["frontier"], "slam.reanchor=true"]
#: run only when asked for: the oracle again with the guard's tolerance (nbv_pg as it now is, the true
#: gain A(q)): what of today's gap to the goal is the gain's estimate
SWEEP["nbv_pg_oracle2"] = list(STRATEGIES["nbv_pg"])
ORACLES.add("nbv_pg_oracle2")
#: run only when asked for: the lambda sweep made again with the guard's tolerance (session 26), on either
#: side of the default 0.5 /m
SWEEP_TOL = {"nbv_pg_lam025_tol": 0.25, "nbv_pg_lam1_tol": 1.0}
for _name, _lam in SWEEP_TOL.items():
    SWEEP[_name] = [*STRATEGIES["nbv_pg"], f"planner.lam={_lam}"]
#: run only when asked for: a wall's extension into the next beam gap also bounded by the spiral from its
#: last return (mapping.spiral_bounds_extension, hybridmap.safe_region._line_or_spiral), every strategy
SPIRAL = {s: f"{s}_spiral" for s in ("nbv", "nbv_pg", "frontier", "nbv_no_overlap")}
for _base, _name in SPIRAL.items():
    SWEEP[_name] = [*STRATEGIES[_base], "mapping.spiral_bounds_extension=true"]
#: the leg guard checks every tracking scan on the way by default since session 27 (run.guard_on_track).
#: Every strategy above was measured before, without it: each is defined without it and paired with its
#: base as it then was, nbv_pg_notrack or frontier_notrack (the base without it; the runs of the four
#: bases made before are kept under these names)
NOTRACK = {s: f"{s}_notrack" for s in ("nbv", "nbv_pg", "frontier", "nbv_no_overlap")}
_measured_before("run.guard_on_track=false", NOTRACK)
#: run only when asked for: the spiral bound with the guard on the tracking scans (today's default): does
#: the guard take away the contacts the spiral added?
SPIRAL_GUARD = {s: f"{s}_spiralguard" for s in ("nbv_pg", "frontier")}
for _base, _name in SPIRAL_GUARD.items():
    SWEEP[_name] = [*STRATEGIES[_base], "mapping.spiral_bounds_extension=true"]
STRATEGIES_ALL = {**STRATEGIES, **SWEEP}
#: the issue's four strategies, (a)-(d): the report's first table, per-plan table and figure
ISSUE_STRATEGIES = {
    "nbv": "(a) the paper's NBV",
    "nbv_pg": "(b) NBV with the pose graph",
    "frontier": "(c) nearest frontier",
    "nbv_no_overlap": "(d) NBV without the overlap constraint",
}
#: the section linking the cost report of bench_stages.py (which adds the same text when it is missing)
COST_LINK = (
    "## Cost and scale\n\n"
    "Per-stage timings against map size, from small rooms to the largest building maps, with fitted "
    "power laws: [stage_costs.md](stage_costs.md) (written by `benchmarks/bench_stages.py --report`).\n"
)
FIELDS = [
    "world",
    "area_m2",
    "strategy",
    "seed",
    "views",
    "path_m",
    "coverage",
    "coverage_of_component",
    "outside_fraction",
    "ate_m",
    "collisions",
    "decision_ms",
    "path_to_90",
    "views_to_90",
    "path_to_95",
    "views_to_95",
    "termination",
    "curve",
    "machine",
    "code",
    "outside_aligned",
    "ate_aligned_m",
    "odometry_only",
]


def machine_id() -> str:
    """A short fingerprint of what decides a run's floating-point results besides the code: the CPU
    (model and instruction-set flags) and the numeric libraries' versions.  Runs agree bit for bit on one
    machine and part between machines (see ``_rerun``), so run-by-run comparisons pair equal ids."""
    import hashlib
    import platform

    import shapely

    cpu = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("model name", "flags") and key.strip() not in cpu:
                cpu[key.strip()] = value.strip()
    except OSError:
        cpu["model name"] = platform.processor()
    try:
        import gtsam

        gtsam_version = getattr(gtsam, "__version__", "?")
    except ImportError:
        gtsam_version = "-"
    text = "|".join((platform.machine(), *cpu.values(), np.__version__, shapely.__version__, gtsam_version))
    return hashlib.sha1(text.encode()).hexdigest()[:10]


def code_id() -> str:
    """The commit of the code a run was made with (``git describe --always --dirty`` of the repository
    this file belongs to, whose packages the workers import): rows of several versions of the code may
    share a CSV, and the report says which strategy was run with which."""
    import subprocess

    try:
        out = subprocess.run(
            ["git", "-C", str(REPO), "describe", "--always", "--dirty", "--abbrev=7"],
            capture_output=True,
            text=True,
            check=True,
        )
    except (OSError, subprocess.CalledProcessError):
        return "?"
    return out.stdout.strip()


IPA = SHARED.parent / "ipa"
#: ipa building maps of the benchmark (``--buildings``): clean single-building maps of 350-430 m2
BUILDINGS = ("lab_c_scan", "lab_b_scan")


def building_maps(out_dir: Path) -> list[str]:
    """ROS map_server YAMLs (written to ``out_dir``) for the ipa building maps: 0.05 m per pixel, origin
    (0, 0), grey >= 250 free (the ipa package's own rule; README of ../shared/data/worlds)."""
    if not IPA.is_dir():
        print("../shared ipa maps not found: no building maps", file=sys.stderr)
        return []
    out_dir.mkdir(parents=True, exist_ok=True)
    out = []
    for name in BUILDINGS:
        y = out_dir / f"{name}.yaml"
        y.write_text(
            f"image: {IPA / (name + '.png')}\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
            "occupied_thresh: 0.65\nfree_thresh: 0.02\n"
        )
        out.append(str(y))
    return out


def plans(n: int) -> list[str]:
    if SHARED.is_dir():
        import shapely

        print(f"reading HouseExpo plans from {SHARED}", file=sys.stderr)
        files = sorted(SHARED.glob("*.json"))
        area = [shapely.Polygon(json.loads(p.read_text())["verts"]).area for p in files]
        by_area = [files[i] for i in np.argsort(area)]
        # n plans spread evenly over the area range (the files span 15 to 1400 m2)
        pick = np.unique(np.linspace(0, len(by_area) - 1, n).round().astype(int))
        return [str(by_area[i]) for i in pick]
    print("../shared not found: using the bundled worlds", file=sys.stderr)
    return ["apartment", "house", "large_house"][:n]


def run_config(world: str, strategy: str, seed: int, max_views: int, extra=(), time_budget_s: float = 600):
    """The bundled default config for one benchmark run: the plan, seed, view limit, the strategy's
    overrides, then ``extra`` ones."""
    from hybridmap.config import load_config

    overrides = [
        f"world.path={json.dumps(world)}",
        f"run.seed={seed}",
        f"run.max_views={max_views}",
        f"run.time_budget_s={time_budget_s:g}",
        "run.progress=false",
        *STRATEGIES_ALL[strategy],
        *extra,
    ]
    return load_config(REPO / "configs" / "default.toml", overrides)


def run_one(world: str, strategy: str, seed: int, max_views: int) -> dict:
    """One exploration; returns a CSV row (the coverage curve as JSON)."""
    import shapely

    from hybridmap.explore import explore, load_config_world
    from hybridmap.run_report import reachable_free_space

    cfg = run_config(world, strategy, seed, max_views)
    w = load_config_world(cfg)
    curve: list[tuple[float, float]] = []
    state = {"reach": None, "path": 0.0, "last": None}

    def on_step(step, mapper):
        if state["reach"] is None:
            state["reach"] = reachable_free_space(w, step.true_pose[:2], cfg.robot.planning_radius)
        p = step.true_pose[:2]
        if state["last"] is not None:
            state["path"] += float(np.hypot(*(p - state["last"])))
        state["last"] = p
        region = mapper.global_map().region
        cov = shapely.intersection(region, state["reach"], grid_size=1e-6).area / state["reach"].area
        curve.append((round(state["path"], 3), round(cov, 4)))

    planner = None
    if strategy in ORACLES:
        from oracle_gain import OracleNBVPlanner

        from hybridmap.explore import planner_config

        planner = OracleNBVPlanner(w, cfg.sensor.r_max, config=planner_config(cfg))
    res = explore(cfg, on_step, planner=planner)
    r = res.report
    row = {
        "world": Path(world).stem[:12],
        "area_m2": round(w.area, 1),
        "strategy": strategy,
        "seed": seed,
        "views": r["sensing_operations"],
        "path_m": round(r["path_length_m"], 2),
        "coverage": round(r["coverage"], 4),
        "coverage_of_component": round(r["coverage_of_component"], 4),
        "outside_fraction": round(r["outside_free_space_fraction"], 4),
        "ate_m": round(r["trajectory_error"]["ate_rmse_m"], 4),
        "collisions": r["collisions"],
        "decision_ms": round(1e3 * r["timings_s"].get("plan", 0.0) / max(1, r["sensing_operations"]), 1),
        "termination": r["termination"],
        "curve": json.dumps(curve),
        "machine": machine_id(),
        "code": code_id(),
        # after the rigid fit of the trajectory onto the truth (hybridmap.metrics.rigid_alignment)
        "outside_aligned": round(r["outside_free_space_fraction_aligned"], 4),
        "ate_aligned_m": round(r["trajectory_error"]["ate_aligned_rmse_m"], 4),
        # keyframes placed by the odometry alone (neither ALIGN, a scan link nor a turn measurement)
        "odometry_only": r["odometry_only_keyframes"],
    }
    for goal in (90, 95):
        hit = [i for i, (_, c) in enumerate(curve) if c >= goal / 100]
        row[f"path_to_{goal}"] = curve[hit[0]][0] if hit else ""
        row[f"views_to_{goal}"] = hit[0] + 1 if hit else ""
    return row


def done_keys(path: Path) -> set[tuple[str, str, int]]:
    if not path.exists():
        return set()
    with path.open() as f:
        return {(r["world"], r["strategy"], int(r["seed"])) for r in csv.DictReader(f)}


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
    args.csv.parent.mkdir(parents=True, exist_ok=True)
    done = done_keys(args.csv)
    jobs = [
        (w, s, seed)
        for w in (
            building_maps(REPO / "benchmarks" / "results" / "ipa_yaml")
            if args.buildings
            else plans(args.plans)
        )
        for s in asked
        for seed in range(1, args.seeds + 1)
        if (Path(w).stem[:12], s, seed) not in done
    ]
    print(f"{len(jobs)} runs to do ({len(done)} already in {args.csv})", file=sys.stderr)
    if args.dry_run:
        for (w, s), n in Counter((Path(w).stem[:12], s) for w, s, _ in jobs).items():
            print(f"  {w} {s}: {n} seeds", file=sys.stderr)
        return 0
    run_jobs(
        args.csv,
        FIELDS,
        [(w, s, seed, args.max_views) for w, s, seed in jobs],
        run_one,
        args.workers,
        lambda r: (
            f"{r['world']} {r['strategy']} seed {r['seed']}: coverage {r['coverage']:.3f}, "
            f"path {r['path_m']} m, {r['views']} views"
        ),
    )
    return 0


def run_jobs(path: Path, fields: list[str], jobs: list[tuple], work, workers: int, say) -> None:
    """``work(*job)`` for every job in ``workers`` processes, each row appended to the CSV at ``path`` as
    it comes (and ``say(row)`` printed): a run that raises is reported and the others go on. A CSV written
    before a column was added keeps its own columns."""
    new_file = not path.exists()
    if not new_file:
        with path.open() as f:
            fields = next(csv.reader(f), fields)
    with path.open("a", newline="") as f, ProcessPoolExecutor(workers) as pool:
        writer = csv.DictWriter(f, fields, extrasaction="ignore")
        if new_file:
            writer.writeheader()
        futures = {pool.submit(work, *job): job for job in jobs}
        for fut in as_completed(futures):
            try:
                row = fut.result()
            except Exception as e:  # a broken run is reported, the others go on
                job = futures[fut]  # the plan, then strategy and seed (or seed alone)
                name = " ".join([Path(job[0]).stem, *map(str, job[1:3])])
                print(f"failed: {name}: {type(e).__name__}: {e}", file=sys.stderr)
                continue
            writer.writerow(row)
            f.flush()
            print(say(row), file=sys.stderr)


def _per_plan(rows: list[dict], strategies: list[str]) -> list[str]:
    """Per plan (medians over seeds): path to 90 % and 95 % and final coverage of each of ``strategies``
    (the issue's four)."""
    plans, area = _plans_by_area(rows)
    head = " | ".join(f"{s} 90 / 95 %" for s in strategies)
    out = [
        "",
        "## Per plan",
        "",
        "Path length (m) to 90 % / 95 % coverage, median over the seeds that reached it (how many of how "
        "many in brackets); final coverage median. '-': no seed reached it within the view limit.",
        "",
        f"| plan | area (m²) | {head} | final coverage ({', '.join(strategies)}) |",
        "|---|---|" + "---|" * len(strategies) + "---|",
    ]
    for w in plans:
        cells, finals = [], []
        for st_ in strategies:
            p90, k90, n = _plan_median(rows, w, st_, "path_to_90")
            p95, k95, _ = _plan_median(rows, w, st_, "path_to_95")
            f90 = f"{p90:.0f}" if k90 else "-"
            f95 = f"{p95:.0f}" if k95 else "-"
            cells.append(f"{f90} / {f95} ({k95}/{n})")
            c, kc, _ = _plan_median(rows, w, st_, "coverage")
            finals.append(f"{c:.2f}" if kc else "-")
        out.append(f"| {w} | {area[w]:.0f} | " + " | ".join(cells) + f" | {' / '.join(finals)} |")
    return out


def _per_plan_variants(rows: list[dict], variants: list[str]) -> list[str]:
    """Per plan, one row per variant: its median path to 95 % (m) and how many seeds reached it."""
    if not variants:
        return []
    plans, _ = _plans_by_area(rows)
    out = [
        "",
        "### Per plan, the variants",
        "",
        "Path length (m) to 95 % coverage, median over the seeds that reached it (how many of how many in "
        "brackets; plans smallest first, blank where the variant was not run).",
        "",
        "| strategy | " + " | ".join(plans) + " |",
        "|---|" + "---|" * len(plans),
    ]
    for s in variants:
        cells = []
        for w in plans:
            p95, k95, n = _plan_median(rows, w, s, "path_to_95")
            cells.append("" if n == 0 else f"{p95:.0f} ({k95}/{n})" if k95 else f"- (0/{n})")
        out.append(f"| {s} | " + " | ".join(cells) + " |")
    return out


def _plans_by_area(rows: list[dict]) -> tuple[list[str], dict[str, float]]:
    """The plans of ``rows``, smallest first, and their areas (m²)."""
    area = {r["world"]: float(r["area_m2"]) for r in rows}
    return sorted(area, key=area.get), area


def _plan_median(rows: list[dict], plan: str, strategy: str, key: str) -> tuple[float, int, int]:
    """Median of ``key`` over the runs of ``strategy`` on ``plan`` that have it, how many have it, and how
    many runs there are."""
    runs = [r for r in rows if r["world"] == plan and r["strategy"] == strategy]
    return (*_median_of(runs, key), len(runs))


def _median_of(runs: list[dict], key: str) -> tuple[float, int]:
    """Median of ``key`` over the runs that have it (NaN when none does), and how many have it."""
    v = [float(r[key]) for r in runs if r.get(key) not in ("", None)]
    return (float(np.median(v)), len(v)) if v else (float("nan"), 0)


def _ratio_table(rows: list[dict], strategies: list[str]) -> list[str]:
    """Every strategy's path to 90 % and 95 % over nearest frontier's on the median plan (the goal's
    rule, :func:`path_ratios`)."""
    if "frontier" not in strategies:
        return []
    plans, _ = _plans_by_area(rows)
    out = [
        "",
        "## Against nearest frontier, every strategy",
        "",
        "Path relative to nearest frontier on the median plan (the issue's goal for the paper's NBV: at "
        "most 0.75x at 95 %). *All plans*: per plan the median over seeds, a seed that never reached the "
        "coverage counting as an infinitely long path, over the plans where either strategy reached it "
        "(a plan only the strategy reached counts 0x, one only frontier reached counts infinite). *Both "
        "reached*: only the plans where both medians are finite. A strategy measured with the leg "
        "guard's tolerance 0 (`_gtol0` and every opt-in variant made before session 24) is set against "
        "`frontier_gtol0`, the frontier runs made then; one measured without the guard on the tracking "
        "scans (`_notrack` and every variant made in sessions 24-27) against `frontier_notrack`, and a "
        "`_spiral` one against `frontier_spiral`.",
        "",
        "| strategy | to 90 %, all plans | to 95 %, all plans | to 95 %, both reached |",
        "|---|---|---|---|",
    ]
    for st_ in (s for s in strategies if s != frontier_for(s)):
        cells = [_ratio_cell(rows, plans, st_, goal, strict=False) for goal in (90, 95)]
        cells.append(_ratio_cell(rows, plans, st_, 95, strict=True))
        out.append(f"| {st_} | " + " | ".join(cells) + " |")
    return out


def frontier_for(strategy: str) -> str:
    """The nearest-frontier runs ``strategy`` is compared with: ``frontier_gtol0`` for a strategy measured
    with the leg guard's tolerance 0 (every variant measured before session 24), ``frontier_spiral`` for
    one with the spiral bound on extensions (:data:`SPIRAL`: the same safe region), ``frontier_notrack``
    for any other measured without the guard on the tracking scans (before session 27), else
    ``frontier``."""
    options = STRATEGIES_ALL.get(strategy, ())
    if "run.guard_tolerance=0" in options:
        return BEFORE_GUARD_TOLERANCE["frontier"]
    if strategy in SPIRAL.values():
        return SPIRAL["frontier"]
    if strategy in SPIRAL_GUARD.values():
        return SPIRAL_GUARD["frontier"]
    return NOTRACK["frontier"] if "run.guard_on_track=false" in options else "frontier"


def seed_paths(rows: list[dict], plan: str, strategy: str, goal: int) -> np.ndarray:
    """The path to ``goal`` % coverage of every seed of ``strategy`` on ``plan``, infinite for a seed
    that never reached it."""
    return np.array(
        [
            float(r[f"path_to_{goal}"]) if r[f"path_to_{goal}"] != "" else np.inf
            for r in rows
            if r["world"] == plan and r["strategy"] == strategy
        ]
    )


def path_to(rows: list[dict], plan: str, strategy: str, goal: int) -> float:
    """Median over seeds of the path to ``goal`` % coverage, a seed that never reached it counting as
    infinite (NaN when the strategy has no run on the plan)."""
    v = seed_paths(rows, plan, strategy, goal)
    return float(np.median(v)) if len(v) else float("nan")


def path_ratios(rows: list[dict], plans: list[str], strategy: str, goal: int, strict: bool) -> list[float]:
    """Per plan, ``strategy``'s path to ``goal`` % over nearest frontier's (see :func:`path_to`)."""
    out = []
    for w in plans:
        a, b = path_to(rows, w, strategy, goal), path_to(rows, w, frontier_for(strategy), goal)
        if np.isnan(a) or np.isnan(b) or (np.isinf(a) and np.isinf(b)):
            continue
        if strict and not (np.isfinite(a) and np.isfinite(b)):
            continue
        if a == b:  # a tie, also where both reach the goal with the first scan (no path at all)
            out.append(1.0)
        elif b == 0.0:
            out.append(float("inf"))
        else:
            out.append(0.0 if np.isinf(b) else float(a / b))
    return out


def _plan_ratio(a: np.ndarray, b: np.ndarray, strict: bool) -> np.ndarray:
    """:func:`path_ratios`' rule, element-wise: ``strategy``'s median path ``a`` over frontier's ``b``
    (infinite where never reached), NaN where the plan does not count."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(np.isinf(b), 0.0, a / b)
    r = np.where(b == 0.0, np.inf, r)
    r = np.where(a == b, 1.0, r)
    r = np.where(np.isinf(a) & np.isinf(b), np.nan, r)
    if strict:
        r = np.where(np.isfinite(a) & np.isfinite(b), r, np.nan)
    return r


def ratio_interval(
    rows: list[dict], plans: list[str], strategy: str, goal: int, strict: bool, n: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """How far the median-plan ratio of :func:`path_ratios` rests on the seeds drawn: the seeds of every
    plan and strategy are resampled with replacement (bootstrap, ``n`` draws), the ratio recomputed.
    Returns its 5th and 95th percentiles and the share of draws at or under 0.75 (the issue's goal)."""
    rng = np.random.default_rng(seed)
    per_plan = []
    for w in plans:
        meds = []
        for s in (strategy, frontier_for(strategy)):
            v = seed_paths(rows, w, s, goal)
            meds.append(np.median(v[rng.integers(0, len(v), (n, len(v)))], axis=1) if len(v) else None)
        if meds[0] is not None and meds[1] is not None:
            per_plan.append(_plan_ratio(meds[0], meds[1], strict))
    if not per_plan:
        return float("nan"), float("nan"), float("nan")
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a draw where no plan has a finite ratio: NaN
        ratio = np.nanmedian(np.array(per_plan), axis=0)
    ratio = ratio[~np.isnan(ratio)]
    lo, hi = np.percentile(ratio, [5, 95], method="inverted_cdf")  # no interpolation: ratios may be inf
    return float(lo), float(hi), float(np.mean(ratio <= 0.75))


def _ratio_cell(rows: list[dict], plans: list[str], strategy: str, goal: int, strict: bool) -> str:
    r = path_ratios(rows, plans, strategy, goal, strict)
    if not r:
        return "-"
    wins = sum(x < 1.0 for x in r)
    return f"{np.median(r):.2f}x ({len(r)} plans, shorter on {wins})"


def _verdict(rows: list[dict], strategies: list[str]) -> list[str]:
    """The issue's goal, checked on the results: the paper's NBV reaches 95 % with at least 25 % shorter
    paths than nearest frontier on the median plan, with no safety violation."""
    if "frontier" not in strategies:
        return []
    plans = sorted({r["world"] for r in rows})
    out = ["", "## In short: the goal, checked", ""]
    for s in (s for s in ("nbv", "nbv_pg") if s in strategies):
        runs = [r for r in rows if r["strategy"] == s]
        all_plans = path_ratios(rows, plans, s, 95, strict=False)
        both = path_ratios(rows, plans, s, 95, strict=True)
        n_over, n_touched = sum(map(over, runs)), sum(map(touched, runs))
        m_all = float(np.median(all_plans)) if all_plans else float("nan")
        m_both = float(np.median(both)) if both else float("nan")
        verdict = {True: "met", False: "not met"}
        safe = "no safety violation" if n_over + n_touched == 0 else "safety: not met"
        out.append(
            f"* `{s}`: path to 95 % {m_all:.2f}x frontier's on the median plan with unreached counted "
            f"infinite ({verdict[m_all <= 0.75]}), {m_both:.2f}x where both reached it "
            f"({verdict[m_both <= 0.75]}); {n_over} of {len(runs)} runs over 0.5 % outside the free space, "
            f"{n_touched} with a contact ({safe})." + _aligned_verdict(runs)
        )
        out[-1] += _median_area_reading(rows, s)
        intervals = [ratio_interval(rows, plans, s, 95, strict) for strict in (False, True)]
        out.append(
            "  Resampling the seeds of every plan (bootstrap, 2000 draws), the first figure lies between "
            f"{intervals[0][0]:.2f}x and {intervals[0][1]:.2f}x in 90 % of draws and is at or under 0.75x in "
            f"{100 * intervals[0][2]:.0f} %; the second between {intervals[1][0]:.2f}x and "
            f"{intervals[1][1]:.2f}x, at or under 0.75x in {100 * intervals[1][2]:.0f} %."
        )
    return out


def _median_area_reading(rows: list[dict], strategy: str) -> str:
    """The goal's other reading: ``strategy`` against frontier on the plan of median area (the middle
    one, or the middle two of an even number of plans), each by :func:`path_ratios`."""
    plans, area = _plans_by_area([r for r in rows if r["strategy"] in (strategy, frontier_for(strategy))])
    if not plans:
        return ""
    k = len(plans)
    middle = plans[(k - 1) // 2 : k // 2 + 1]
    cells = []
    for w in middle:
        r = path_ratios(rows, [w], strategy, 95, strict=False)
        cells.append(f"{r[0]:.2f}x on {w} ({area[w]:.0f} m²)" if r else f"no ratio on {w}")
    return f" Read as the plan of median area (of {k}): {' and '.join(cells)}."


def _aligned_verdict(runs: list[dict]) -> str:
    """The safety count again once each map is moved by its trajectory's rigid fit onto the truth."""
    flags = [over_aligned(r) for r in runs]
    known = [f for f in flags if f is not None]
    if not known:
        return ""
    return (
        f" Moved by the rigid fit of its trajectory onto the truth (the frame's offset, such as the heading "
        f"of moves made before any wall was in range, taken out), {sum(known)} of {len(known)} maps lie over "
        "0.5 % outside."
    )


def _sweep_text(rows: list[dict]) -> str:
    """The lambda sweep: nbv_pg's path to 95 % over frontier's (median plan) for each lambda run."""
    done = {r["strategy"] for r in rows}
    # the plans the other lambdas ran on (HouseExpo), for every lambda alike
    plans = sorted({r["world"] for r in rows if r["strategy"].startswith("nbv_pg_lam")})
    cells = []
    # the sweep was made with the leg guard's tolerance 0: its 0.5 /m is nbv_pg as it then was
    base = BEFORE_GUARD_TOLERANCE["nbv_pg"] if BEFORE_GUARD_TOLERANCE["nbv_pg"] in done else "nbv_pg"
    for name, lam in (("nbv_pg_lam02", 0.2), (base, 0.5), ("nbv_pg_lam1", 1.0), ("nbv_pg_lam3", 3.0)):
        if name in done and frontier_for(name) in done:
            ratios = path_ratios(rows, plans, name, 95, strict=False)
            if ratios:
                cells.append(f"{lam:g} /m: {np.median(ratios):.2f}x")
    first = (
        "lambda = 0.5 /m was chosen from a sweep (0.2 / 0.5 / 1 / 3 /m) run in session 5 (0.99x / 0.89x / "
        "0.99x / 0.93x frontier's path to 95 %) and again in session 6 (0.99x / 0.83x / 0.99x / 0.93x; "
        "its 318 runs, with the coverage of the whole free component, are kept in "
        "`exploration_results_s6.csv`) and in session 7 (1.01x / 0.89x / 0.95x / 1.11x over the HouseExpo "
        "plans; its 360 runs, with ALIGN's whole pose as the factor of a keyframe no scan link holds, are "
        "kept in `exploration_results_s7.csv`)."
    )
    if len(cells) < 2:
        return first + " The sweep was not run on this code (`make exploration-benchmark` runs it)."
    now = []
    # and made without the guard on the tracking scans (before session 27): its 0.5 /m is nbv_pg_notrack
    base_tol = NOTRACK["nbv_pg"] if NOTRACK["nbv_pg"] in done else "nbv_pg"
    for name, lam in sorted([*SWEEP_TOL.items(), (base_tol, 0.5)], key=lambda x: x[1]):
        if name in done:
            ratios = path_ratios(rows, plans, name, 95, strict=False)
            if ratios:
                now.append(f"{lam:g} /m: {np.median(ratios):.2f}x")
    again = f"; with it (session 26, 6 seeds): {', '.join(now)}" if len(now) > 1 else ""
    return (
        f"{first} The sweep on the code before the guard's tolerance (session 24), over the HouseExpo "
        f"plans: {', '.join(cells)}{again}."
    )


def reached(r: dict) -> bool:
    """The run reached 95 % coverage."""
    return r["path_to_95"] != ""


def views(r: dict) -> int:
    return int(r["views"])


def over(r: dict) -> bool:
    """The run's safe region lies more than 0.5 % outside the true free space (the run issue's limit)."""
    return float(r["outside_fraction"]) > 0.005


def over_aligned(r: dict) -> bool | None:
    """:func:`over` once the map is moved by the rigid fit of its trajectory onto the truth; None for a
    row written before the column existed."""
    v = r.get("outside_aligned")
    return None if v in ("", None) else float(v) > 0.005


def _aligned_cells(runs: list[dict]) -> tuple[str, str]:
    """(median / max outside after the rigid fit, runs over 0.5 % after it) of the rows that have it."""
    vals = [float(r["outside_aligned"]) for r in runs if over_aligned(r) is not None]
    if not vals:
        return "-", "-"
    n = f" (of {len(vals)})" if len(vals) < len(runs) else ""
    return f"{100 * np.median(vals):.2f} / {100 * max(vals):.1f} %", f"{sum(v > 0.005 for v in vals)}{n}"


def odometry_only(r: dict) -> int | None:
    """The run's keyframes placed by the odometry alone; None for a row written before the column."""
    v = r.get("odometry_only")
    return None if v in ("", None) else int(v)


def touched(r: dict) -> bool:
    """The robot touched a wall in the run."""
    return int(r.get("collisions") or 0) > 0


def _pair_path_ratio(pairs: list[tuple[dict, dict]]) -> tuple[str, list[tuple[float, float]]]:
    """Over the pairs ``(first, second)`` where both reached 95 %: the second's summed path to 95 % over
    the first's (a table cell), and those paths."""
    both = [(float(a["path_to_95"]), float(b["path_to_95"])) for a, b in pairs if reached(a) and reached(b)]
    first = sum(x for x, _ in both)
    cell = f"{sum(y for _, y in both) / first:.2f}x ({len(both)} runs)" if first > 0 else "-"
    return cell, both


def completed(r: dict) -> bool:
    """The run ended with exploration complete (Section 4.4's test), not at a limit or stuck."""
    return str(r.get("termination", "")).startswith("complete")


def _pair_whole_path_ratio(pairs: list[tuple[dict, dict]]) -> str:
    """Over the pairs where both runs ended complete: the second's summed whole path over the first's."""
    both = [(float(a["path_m"]), float(b["path_m"])) for a, b in pairs if completed(a) and completed(b)]
    first = sum(x for x, _ in both)
    return f"{sum(y for _, y in both) / first:.2f}x ({len(both)} runs)" if first > 0 else "-"


def _pair_counts(f, pairs: list[tuple[dict, dict]]) -> str:
    """``first -> second``: how many runs of each side of the pairs ``f`` holds for (or their sum)."""
    return f"{sum(f(a) for a, _ in pairs)} -> {sum(f(b) for _, b in pairs)}"


def run_key(r: dict) -> tuple[str, str, str]:
    """What identifies a run across CSVs: plan, strategy, seed."""
    return r["world"], r["strategy"], r["seed"]


def same_machine(a: dict, b: dict) -> bool:
    """Both runs were made on one machine (rows without the column count as one unknown machine)."""
    return (a.get("machine") or "?") == (b.get("machine") or "?")


def _matched(first: list[dict], second: list[dict]) -> list[tuple[dict, dict]]:
    """``(a, b)``: every run ``b`` of ``second`` with the run ``a`` of ``first`` that has its key, in the
    order of ``second``."""
    by = {run_key(r): r for r in first}
    return [(by[k], r) for r in second if (k := run_key(r)) in by]


def _by_strategy(pairs: list[tuple[dict, dict]]):
    """The pairs of each strategy, strategies in name order, with how many have identical curves."""
    for s in sorted({a["strategy"] for a, _ in pairs}):
        ps = [(a, b) for a, b in pairs if a["strategy"] == s]
        yield s, ps, sum(a["curve"] == b["curve"] for a, b in ps)


#: opt-in variants and the strategy each differs from by one option (paired by plan and seed)
PAIRED = {
    variant: BEFORE_GUARD_TOLERANCE[base]
    for variant, base in {
        "nbv_pg_commit": "nbv_pg",
        "nbv_pg_mingain": "nbv_pg",
        "nbv_pg_exhaust": "nbv_pg",
        "frontier_exhaust": "frontier",
        "nbv_pg_noblind": "nbv_pg",
        "nbv_pg_cont": "nbv_pg",
        "nbv_pg_gbump": "nbv_pg",
        "frontier_gbump": "frontier",
        "nbv_pg_anchored": "nbv_pg",
        "nbv_pg_relink": "nbv_pg",
        "nbv_pg_signed": "nbv_pg",
        "nbv_pg_tour": "nbv_pg",
        "nbv_pg_rate": "nbv_pg",
        "nbv_pg_look": "nbv_pg",
        "nbv_pg_legview": "nbv_pg",
        "frontier_legview": "frontier",
        "nbv_pg_margin10": "nbv_pg",
        "frontier_margin10": "frontier",
        "nbv_pg_clear": "nbv_pg",
        "frontier_clear": "frontier",
        "nbv_pg_gate": "nbv_pg",
        "frontier_gate": "frontier",
        "nbv_pg_oracle": "nbv_pg",
    }.items()
}
#: and the guard's tolerance itself: the bases without it against the bases
PAIRED.update({old: base for base, old in BEFORE_GUARD_TOLERANCE.items()})
#: the variants measured since, against the bases with the tolerance
PAIRED_SINCE_GUARD_TOLERANCE = {
    "nbv_pg_dense": "nbv_pg",
    "nbv_pg_approach": "nbv_pg",
    "nbv_pg_nearstart": "nbv_pg",
    "frontier_nearstart": "frontier",
    "nbv_pg_reanchor": "nbv_pg",
    "frontier_reanchor": "frontier",
    "nbv_pg_oracle2": "nbv_pg",
    "nbv_pg_lam025_tol": "nbv_pg",
    "nbv_pg_lam1_tol": "nbv_pg",
}
PAIRED.update({variant: NOTRACK[base] for variant, base in PAIRED_SINCE_GUARD_TOLERANCE.items()})
#: the variants measured since session 27, against today's bases
PAIRED_SINCE_S27 = {name: NOTRACK[base] for base, name in SPIRAL.items()}
PAIRED_SINCE_S27.update({name: base for base, name in SPIRAL_GUARD.items()})
PAIRED.update(PAIRED_SINCE_S27)
#: and the guard on the tracking scans itself: the bases without it against the bases
PAIRED.update({old: base for base, old in NOTRACK.items()})


#: what each variant's suffix changes, for the run-by-run section (only those with rows are listed)
VARIANT_NOTES = {
    "_lam025_tol": "`planner.lam` 0.25 /m instead of 0.5, with the guard's tolerance (session 26)",
    "_lam1_tol": "`planner.lam` 1 /m, the same",
    "_exhaust": (
        "`[run] exhaust_frontiers` (frontiers an unproductive sensing operation saw from about as close "
        "as the robot can get are no longer explored, `nbv.exhaustion`)"
    ),
    "_noblind": (
        "`planner.blind_view` false (no candidate meets even the quartered overlap: stop, rather than a "
        "view without overlap)"
    ),
    "_cont": (
        "`planner.wall_continuation` 0.5 m (the gain's rays stop where they cross, in unexplored space, "
        "the line of a straight wall that ends at a free edge, `nbv.wall_continuation`: an unseen room "
        "corner is credited with the corner, not with the outside of the building)"
    ),
    "_gbump": (
        "`[run] guard_bump_unmapped_only` (a leg the guard stops at once leaves a bump only on a wall "
        "that lies inside the map's safe region, and one just covering it: a 0.1 m disc on each jamb of a"
        " seen 0.55 m door had shut it for the planner)"
    ),
    "_anchored": (
        '`slam.align_factor` "anchored" and `slam.align_factor_inflation` 25 (ALIGN\'s factor of a '
        "keyframe no scan link holds is tied to the earlier keyframe whose walls hold the scan, "
        "`hybridmap.align_anchor`, not to the predecessor, whose own error it carried, and its "
        "covariance's data part is inflated for the points along one wall sharing that wall's model "
        "error)"
    ),
    "_relink": (
        "`slam.relink_from_odometry` (a keyframe that no scan link holds from ALIGN's pose is linked "
        "again from the odometry's prediction, and ALIGN, off by more than the links' gate, gives no "
        "factor where links hold)"
    ),
    "_signed": (
        "`slam.signed_normals` (scan links compare the directions of normals that face their sensors, not"
        " their lines: a wall's face does not pair with its other face seen from the next room)"
    ),
    "_tour": (
        "`planner.tour` (the goal is the first stop of a short open tour from the robot through the "
        "largest-gain view of every free curve, `nbv.tour`)"
    ),
    "_rate": (
        '`planner.score_form` "rate" (the score is the unexplored area per metre of path, A / (L + 1 m), '
        "not eq. 1)"
    ),
    "_look": (
        "`planner.lookahead` 10 (the goal is the view of best two-step value, its eq. 1 score plus that "
        "of the best second view after it less what both see, among the 10 best by g and every free "
        "curve's best view, `nbv.lookahead`)"
    ),
    "_legview": (
        "`[run] leg_stops_in_view` (a leg ends where its sensing operation sees the planner's overlap of "
        "mapped wall, not every 2 m: `hybridmap.legs.leg_length_in_view`)"
    ),
    "_margin10": (
        "`robot.safety_margin` 0.1 m instead of 0.05 (the planner's disc, and with it the reachable space"
        " coverage is measured on)"
    ),
    "_clear": (
        "`planner.corner_clearance` 0.1 m (the paths' bends moved up to 0.1 m away from the corners they "
        "wrap where the shrunk region leaves room, `nbv.paths.keep_clear`; the margin and coverage's "
        "space unchanged)"
    ),
    "_gate": (
        "`slam.align_gate_sigma` 2 (the heading factor ALIGN gives a keyframe no scan link holds takes "
        "the pose tracker's predicted heading and variance where ALIGN's lies more than 2 combined "
        "standard deviations from it: an innovation gate)"
    ),
    "_oracle": (
        "not a strategy, an oracle: the gain A(q) is the area a view at q would truly see outside the "
        "safe region, among the world's walls (`benchmarks/oracle_gain.py`)"
    ),
    "_oracle2": "the same made again in session 25 with the guard's tolerance",
    "_dense": (
        "candidates drawn four times as densely (`planner.rho` 8) from twice as many points of the free "
        "curves (`planner.sigma` 2), up to 1200 evaluated (`planner.max_candidates`): whether the "
        "sampling misses eq. 1's best view"
    ),
    "_approach": (
        "`planner.frontier_candidates` (the candidates also hold the spots next to every frontier that "
        "nearest frontier drives to, `nbv.candidates.approach_points`, scored by eq. 1)"
    ),
    "_nearstart": (
        "`[run] guard_near_start_m` 0.5 (a leg started nearer than the guard's disc to a wall it sees may"
        " stay that near for its first 0.5 m only, then the whole disc must be clear)"
    ),
    "_reanchor": (
        "`slam.reanchor` (the walls of keyframes placed by the odometry alone, and of those tied only to "
        "such, are no reference for ALIGN where the other walls hold the view; a keyframe tied only to "
        "such ones that ALIGN so holds gets ALIGN's factor, Huber, from the keyframe whose walls hold it)"
    ),
    "_spiral": (
        "`[mapping] spiral_bounds_extension` (a wall's extension into the next beam gap is bounded by the "
        "larger of its line moved in by eps + noise and the spiral from its last return, "
        "`hybridmap.safe_region._line_or_spiral`: no pinch of the region at a sensor on the line of a wall "
        "seen at grazing incidence, but the region hugs the wall where it goes on unseen; session 27, every"
        " strategy, each `_spiral` set against `frontier_spiral`)"
    ),
    "_spiralguard": (
        "the same spiral bound with the guard on the tracking scans (today's default), against today's "
        "bases and `frontier_spiralguard`"
    ),
    "_notrack": (
        "`[run] guard_on_track` false, the default before session 27 (the leg guard checked the path "
        "against the leg's first scan only, not again on the tracking scans on the way); every variant "
        "above was measured then and is paired with these, or with the `_gtol0` bases"
    ),
    "_gtol0": (
        "`[run] guard_tolerance` 0, the default before session 24 (the leg guard kept the planner's whole"
        " disc clear of the walls the robot sees, and refused legs whose path passed a few mm nearer to a"
        " scan's wall than to the map's); every other variant was measured then, with 0, and is paired "
        "with its base as it was, `nbv_pg_gtol0` or `frontier_gtol0`"
    ),
}


def _variant_notes(strategies: set[str]) -> str:
    """The notes of :data:`VARIANT_NOTES` whose suffix ends one of ``strategies``, joined."""
    return (
        "; ".join(f"`{k}`: {v}" for k, v in VARIANT_NOTES.items() if any(s.endswith(k) for s in strategies))
        + "."
    )


def _paired(rows: list[dict]) -> list[str]:
    """Each opt-in variant against its base strategy, run by run (same plan, same seed: same start and
    noise): the path to 95 % summed over the runs where both reached it, how many reached it, the
    sensing operations, the runs over 0.5 % outside and with contact."""
    by = {run_key(r): r for r in rows}
    out = [
        "",
        "## Opt-in variants, run by run",
        "",
        "Each variant against the strategy it differs from by one option, over the runs both have (same "
        "plan and seed: the same start pose and odometry noise until their decisions part). *Path to 95 %*: "
        "the sum over the runs where both reached 95 %, variant over base. "
        + _variant_notes({r["strategy"] for r in rows})
        + " "
        "*After the fit*: the runs over 0.5 % once the map is moved by the rigid fit of its trajectory "
        "onto the truth (pairs with the column on both sides). "
        "Only runs made on the same machine are paired (the CSV's `machine` column; see the last section "
        "for why); *runs* says how many pairs were left out for that. *Whole path*: the path of the whole "
        "run, summed over the pairs where both ended with exploration complete, variant over base. "
        "*Odometry only*: the keyframes that neither ALIGN, a scan link nor a turn measurement placed, "
        "summed over the pairs with the column on both sides (since session 20).",
        "",
        "| variant | base | runs | path to 95 % | reached 95 % | sensing operations | runs > 0.5 % | "
        "after the fit | runs with contact | whole path | odometry only |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    header = len(out)
    for variant, base in PAIRED.items():
        every = [
            (by[(w, base, seed)], r)
            for (w, s, seed), r in by.items()
            if s == variant and (w, base, seed) in by
        ]
        pairs = [(a, b) for a, b in every if same_machine(a, b)]
        if not pairs:
            continue
        left_out = f" ({len(every) - len(pairs)} left out)" if len(every) > len(pairs) else ""
        ratio, _ = _pair_path_ratio(pairs)
        counts = " | ".join(_pair_counts(f, pairs) for f in (reached, views, over))
        fitted = [(a, b) for a, b in pairs if over_aligned(a) is not None and over_aligned(b) is not None]
        aligned = _pair_counts(over_aligned, fitted) + (
            f" (of {len(fitted)})" if len(fitted) < len(pairs) else ""
        )
        counted = [(a, b) for a, b in pairs if odometry_only(a) is not None and odometry_only(b) is not None]
        cells = (
            f"{counts} | {aligned if fitted else '-'} | {_pair_counts(touched, pairs)} | "
            f"{_pair_whole_path_ratio(pairs)} | {_pair_counts(odometry_only, counted) if counted else '-'}"
        )
        out.append(f"| {variant} | {base} | {len(pairs)}{left_out} | {ratio} | {cells} |")
    return out if len(out) > header else []


def _rerun(rows: list[dict], original: list[dict], name: str) -> list[str]:
    """``rows``: runs (plan, strategy, seed) of the same code made on another machine, against the
    ``original`` rows of the report's CSV: how many came out the same, and how far the others moved.
    A run is reproducible on one machine, but floating-point results differ in their last bits between
    machines (instruction sets, library builds); an exploration is chaotic, so one near tie decided the
    other way parts the two runs for good.  This is the noise floor of any run-by-run comparison."""
    pairs = [(a, b) for b, a in _matched(rows, original)]
    if not pairs:
        return []
    out = [
        "",
        "## The same runs on another machine",
        "",
        f"`{name}` holds the same runs (plan, strategy, seed) of the same code made on another machine. "
        "*Same*: identical coverage curves. *Path to 95 %*: the sum over the runs where both reached 95 %, "
        "the other machine's over this CSV's, and the median and largest change of a single run; the "
        "counts go from this CSV to the other. A run is reproducible on one machine, but floating-point "
        "results differ in their last bits between machines, and an exploration is chaotic: one near tie "
        "decided the other way parts two runs for good. A run-by-run difference between two variants "
        "smaller than this is not a measured effect.",
        "",
        "| strategy | runs | same | path to 95 % | single run: median / largest change | reached 95 % | "
        "runs > 0.5 % | runs with contact |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s, ps, same in _by_strategy(pairs):
        ratio, both = _pair_path_ratio(ps)
        rel = [abs(y - x) / x for x, y in both if x > 0]
        change = f"{100 * np.median(rel):.0f} / {100 * max(rel):.0f} %" if rel else "-"
        counts = " | ".join(_pair_counts(f, ps) for f in (reached, over, touched))
        out.append(f"| {s} | {len(ps)} | {same} | {ratio} | {change} | {counts} |")
    plans = sorted({r["world"] for r in rows if r["strategy"] == "frontier"})
    both_have = {r["strategy"] for r in rows} & {r["strategy"] for r in original}
    others = sorted(both_have - {"frontier"}) if plans and "frontier" in both_have else []
    if others:
        out += [
            "",
            f"The goal's figure, machine by machine, over the {len(plans)} plans and the seeds of `{name}`: "
            "the path to 95 % over nearest frontier's on the median plan (unreached counted infinite).",
            "",
            f"| strategy | this CSV | `{name}` |",
            "|---|---|---|",
        ]
        keys = {run_key(r) for r in rows}
        same_runs = [r for r in original if run_key(r) in keys]  # this CSV's runs that the other has
        for s in others:
            here = _ratio_cell(same_runs, plans, s, 95, strict=False)
            there = _ratio_cell(rows, plans, s, 95, strict=False)
            out.append(f"| {s} | {here} | {there} |")
    return out


def _previous(rows: list[dict], current: list[dict], name: str) -> list[str]:
    """``rows``: the same runs (plan, strategy, seed) made with earlier code, against the ``current``
    rows of the report's CSV, paired only where both were made on the same machine (so that what differs
    is the code): how many came out the same, the summed path to 95 % and the safety counts, earlier ->
    now.  A change of the code parts most runs (an exploration is chaotic), so single runs say little;
    the sums and counts over many runs are the measurement."""
    every = _matched(rows, current)
    pairs = [(a, b) for a, b in every if a.get("machine") and same_machine(a, b)]
    if not pairs:
        return []
    out = [
        "",
        "## Against the previous code",
        "",
        f"`{name}` holds runs of the previous code; each run of this CSV is paired with the one of the same "
        f"plan, strategy and seed made on the same machine ({len(every) - len(pairs)} made on another "
        "machine left out). *Same*: identical coverage curves. *Path to 95 %*: the sum over the runs where "
        "both reached 95 %, now over before. Counts go from the previous code to this one.",
        "",
        "| strategy | runs | same | path to 95 % | reached 95 % | runs > 0.5 % | runs with contact | "
        "contacts |",
        "|---|---|---|---|---|---|---|---|",
    ]
    unchanged = []
    for s, ps, same in _by_strategy(pairs):
        if same == len(ps):  # the same rows in both files: runs not made again
            unchanged.append(s)
            continue
        ratio, _ = _pair_path_ratio(ps)
        counts = " | ".join(_pair_counts(f, ps) for f in (reached, over, touched, contacts))
        out.append(f"| {s} | {len(ps)} | {same} | {ratio} | {counts} |")
    if unchanged:
        out += ["", f"Left out, every run the same in both files (not made again): {', '.join(unchanged)}."]
    return out


def contacts(r: dict) -> int:
    """How many times the robot touched a wall in the run."""
    return int(r.get("collisions") or 0)


def _machines(rows: list[dict]) -> str:
    """A sentence saying how many runs each machine made, when there are several (``machine_id``)."""
    count = Counter(r.get("machine") or "not recorded" for r in rows)
    if len(count) < 2:
        return ""
    cells = ", ".join(f"{n} on `{m}`" for m, n in count.most_common())
    return f" The runs were made on {len(count)} machines (the CSV's `machine` column): {cells}."


def _codes(rows: list[dict]) -> str:
    """A sentence saying which version of the code (the ``code`` column) each strategy's runs were made
    with, when the CSV holds more than one."""
    by = {s: Counter(r.get("code") or "not recorded" for r in rows if r["strategy"] == s) for s in STRATEGIES}
    if len({c for count in by.values() for c in count}) < 2:
        return ""
    cells = "; ".join(
        f"`{s}` " + ", ".join(f"{c} ({n} runs)" for c, n in count.most_common())
        for s, count in by.items()
        if count
    )
    return f" The runs were made with more than one version of the code (the CSV's `code` column): {cells}."


def _missing_strategies(rows: list[dict]) -> str:
    """A sentence naming the main strategies (``STRATEGIES``) that have no run in the CSV."""
    missing = [s for s in STRATEGIES if not any(r["strategy"] == s for r in rows)]
    if not missing:
        return ""
    names = ", ".join(f"`{s}`" for s in missing)
    return f" Strategies not run on this code: {names} (`make exploration-benchmark` resumes the CSV)."


def _missing_buildings(rows: list[dict]) -> str:
    """A sentence naming the building maps of ``--buildings`` that have no run in the CSV."""
    missing = [b for b in BUILDINGS if not any(r["world"] == b[:12] for r in rows)]
    if not missing:
        return ""
    return f" Not run on this code (no rows in the CSV): {', '.join(missing)}."


def _losses(rows: list[dict], strategies: list[str]) -> list[str]:
    """Where the paper's NBV, with and without the graph, loses to nearest frontier: the plans whose
    median path to 95 % is longer, or that only frontier reached."""
    if "frontier" not in strategies:
        return []
    out = []
    area = {r["world"]: float(r["area_m2"]) for r in rows}
    for s in (s for s in ("nbv_pg", "nbv") if s in strategies):
        out += ["", f"### Where `{s}` loses", ""]
        head = len(out)
        for plan in sorted(area, key=area.get):
            f, n = path_to(rows, plan, "frontier", 95), path_to(rows, plan, s, 95)
            if np.isnan(f) or np.isnan(n):
                continue
            if n > f:  # also a plan only frontier reached (infinite against finite)
                nb = "never (median)" if np.isinf(n) else f"{n:.1f} m"
                fr = "never (median)" if np.isinf(f) else f"{f:.1f} m"
                out.append(f"* {plan} ({area[plan]:.0f} m²): {s} {nb} against frontier's {fr} to 95 %.")
        if len(out) == head:
            out.append("* nowhere.")
    if "db88164d9803" in area:
        out += [
            "",
            "Traced (session 26, db88164d9803 seed 2, an apartment of four rooms): both strategies are "
            "at 90 % after 8 m; nearest frontier had cleared the room beside the start first (seen "
            "through its wide door), and one far room then gives it 95 % (4.0 m more); NBV, which rated that "
            "room's remnants below the far rooms' larger unexplored areas, left them for last and needs both "
            "far rooms to reach 95 % (13.5 m more). With the true gain the path is as long "
            "(`nbv_pg_oracle2`, 21.8 m, median over seeds), while eq. 1 with the map known takes 12.7 m: "
            "not the gain's "
            "estimate but the views an exploring robot has to choose from (near the frontiers of what it "
            "has seen, reached through it) are what cost it here.",
        ]
    return out


def median_curve(curves: list[np.ndarray], grid: np.ndarray) -> np.ndarray:
    """Median over runs of coverage against path length on ``grid`` (each run's coverage is a step
    function of its path; beyond a run's end it keeps its final coverage)."""
    at = [c[np.clip(np.searchsorted(c[:, 0], grid, side="right") - 1, 0, None), 1] for c in curves if len(c)]
    return np.median(np.array(at), axis=0) if at else np.full(grid.shape, np.nan)


def coverage_figure(rows: list[dict], strategies: list[str], plt):
    """One panel per plan (smallest first): median coverage over the seeds against path length, one line
    per strategy, with the 95 % goal dashed."""
    area = {r["world"]: float(r["area_m2"]) for r in rows}
    plans = sorted(area, key=area.get)
    cols = 4
    n_rows = -(-len(plans) // cols)
    fig, axes = plt.subplots(n_rows, cols, figsize=(3.2 * cols, 2.4 * n_rows), dpi=100, squeeze=False)
    for ax, plan in zip(axes.ravel(), plans, strict=False):
        runs = [r for r in rows if r["world"] == plan]
        longest = max(max((p for p, _ in json.loads(r["curve"])), default=0.0) for r in runs)
        grid = np.linspace(0.0, max(longest, 1.0), 200)
        for k, s in enumerate(strategies):
            curves = [np.array(json.loads(r["curve"])) for r in runs if r["strategy"] == s]
            if curves:
                ax.plot(grid, median_curve(curves, grid), lw=1.2, color=f"C{k}", label=s)
        ax.axhline(0.95, color="0.5", lw=0.6, ls="--")
        ax.set_title(f"{plan} ({area[plan]:.0f} m²)", fontsize=8)
        ax.set_ylim(0, 1.02)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(plans) :]:
        ax.axis("off")
    for ax in axes[:, 0]:
        ax.set_ylabel("coverage", fontsize=8)
    for ax in axes[-1, :]:
        ax.set_xlabel("path length (m)", fontsize=8)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower right", fontsize=8, ncol=1)
    fig.suptitle("Coverage of the reachable free space against path length, median over seeds", fontsize=10)
    fig.tight_layout()
    return fig


def ratio_figure(rows: list[dict], strategies: list[str], plt, bound: list[dict] | None = None):
    """Per plan (largest on top), each strategy's median path to 95 % over nearest frontier's, with the
    median over plans marked and the goal's 0.75x dashed; with ``bound``, eq. 1 with the map known
    (lambda 0.5 /m) and the best known-map plan beside them. A ratio off the scale (a plan one side never
    reached) is drawn at its edge."""
    plans, area = _plans_by_area(rows)
    series = [(s, rows, s) for s in strategies if s != "frontier"]
    if bound:
        _, both = _bound_rows(rows, bound)
        series += [
            ("eq. 1, map known", both, "known_eq1_lam0.5"),
            ("best plan, map known", both, "known_map"),
        ]
    hi = 2.0
    fig, ax = plt.subplots(figsize=(7.0, 0.38 * len(plans) + 1.6), dpi=100)
    for k, (label, data, s) in enumerate(series):
        ratios = [path_ratios(data, [w], s, 95, strict=False) for w in plans]
        y = [i + 0.12 * (k - (len(series) - 1) / 2) for i, r in enumerate(ratios) if r]
        x = [min(r[0], hi) for r in ratios if r]
        if not x:
            continue
        marker = "o" if data is rows else "s"  # squares: with the map known
        ax.plot(x, y, marker, ms=5, color=f"C{k}", label=label, alpha=0.85, ls="none")
        med = float(np.median([r[0] for r in ratios if r]))
        ax.axvline(min(med, hi), color=f"C{k}", lw=0.8, alpha=0.6)
    ax.axvline(0.75, color="k", lw=1.0, ls="--", label="the goal, 0.75x")
    ax.axvline(1.0, color="0.5", lw=0.6)
    ax.set_yticks(range(len(plans)), [f"{w} ({area[w]:.0f} m²)" for w in plans], fontsize=7)
    ax.set_xlim(0.0, hi + 0.05)
    ax.set_xlabel(
        "path to 95 % / nearest frontier's (median over seeds); thin lines: median plan", fontsize=8
    )
    ax.grid(axis="x", alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return fig


#: known_map_bound.py's eq. 1 lambdas (1/m), in the order of its CSV's ``greedy_paths`` column
BOUND_LAMBDAS = (0.25, 0.5, 1.0, 2.0)


def _median_plan_figure(
    rows: list[dict], plans: list[str], strategy: str
) -> tuple[float, int, float, float, float]:
    """The goal's figure for ``strategy`` against frontier (median plan, unreached infinite): the median,
    the number of plans, and the bootstrap's interval and share of draws at or under 0.75x."""
    r = path_ratios(rows, plans, strategy, 95, strict=False)
    return (float(np.median(r)), len(r), *ratio_interval(rows, plans, strategy, 95, strict=False))


def _known_eq1(bound: list[dict]) -> list[dict]:
    """Rows ``known_eq1_lam<lambda>``: eq. 1 alone with the map known, one per lambda of the bound's
    ``greedy_paths`` (an infinite path, never reaching 95 %, as an empty cell)."""
    out = []
    for r in bound:
        for lam, v in zip(BOUND_LAMBDAS, r.get("greedy_paths", "").split(), strict=False):
            path = float(v)
            out.append(
                {
                    "world": r["world"],
                    "seed": r["seed"],
                    "strategy": f"known_eq1_lam{lam:g}",
                    "path_to_95": f"{path:g}" if np.isfinite(path) else "",
                }
            )
    return out


def _bound_rows(rows: list[dict], bound: list[dict]) -> tuple[list[str], list[dict]]:
    """The plans both the bound and frontier ran, and on them the rows of frontier and nbv_pg with the
    bound's as strategies ``known_map`` (its best path) and ``known_eq1_lam<lambda>`` (eq. 1 alone)."""
    known = [
        {"world": r["world"], "seed": r["seed"], "strategy": "known_map", "path_to_95": r["path_to_95"]}
        for r in bound
    ]
    plans = sorted({r["world"] for r in known} & {r["world"] for r in rows if r["strategy"] == "frontier"})
    runs = [r for r in rows if r["strategy"] in ("frontier", "nbv_pg") and r["world"] in plans]
    return plans, runs + known + _known_eq1(bound)


def _bound_summary(rows: list[dict], bound: list[dict]) -> str:
    """One sentence for the report's summary: the goal's figure with the map known, for the best known
    plan and for eq. 1 alone at the runs' lambda."""
    plans, both = _bound_rows(rows, bound)
    if not plans:
        return ""
    known, *_ = _median_plan_figure(both, plans, "known_map")
    text = (
        f"With the map known (*With the map known* below), the best plan found reaches 95 % in {known:.2f}x "
        "frontier's path on the median plan"
    )
    if any(r["strategy"] == "known_eq1_lam0.5" for r in both):
        eq1, _, lo, hi, _ = _median_plan_figure(both, plans, "known_eq1_lam0.5")
        text += (
            f", and the paper's own rule, eq. 1 at lambda 0.5 /m, in {eq1:.2f}x (bootstrap {lo:.2f}x-"
            f"{hi:.2f}x): the goal's 0.75x is what eq. 1 does with nothing left to estimate"
        )
    return text + "."


def _bound(rows: list[dict], bound: list[dict], name: str) -> list[str]:
    """The path to 95 % with the map known (``known_map_bound.py``, an upper bound on the shortest one)
    beside the runs' own, plan by plan, with the goal's rule (:func:`path_ratios`); and eq. 1 alone with
    the map known, at each lambda: the paper's rule with nothing left to estimate."""
    plans, both = _bound_rows(rows, bound)
    known = [r for r in both if r["strategy"] == "known_map"]
    eq1 = [r for r in both if r["strategy"].startswith("known_eq1_")]
    methods = Counter(r["method"].split("_lam")[0] for r in bound if r["world"] in plans)
    out = [
        "",
        "## With the map known",
        "",
        f"`benchmarks/known_map_bound.py` (`{name}`, {len(known)} starts: the runs' plans and seeds) "
        "plans the same robot's sensing operations on the known plan: the same sensor, coverage "
        "measure and legs of 2 m with a sensing operation after each, the disc's shortest paths in "
        "the true free space; the shorter of eq. 1 with the true gain and true paths (lambda 0.25-2 /m, "
        "decided after every leg) and an open tour through a greedy set cover of 95 % of the reachable "
        f"free space (shorter: greedy on {methods.get('greedy', 0)}, tour on {methods.get('tour', 0)} "
        "starts). Both are heuristics: the figure is an upper bound on the shortest path to 95 % with "
        "the map known, which no exploring robot can beat. Medians over the seeds of each plan (m; a "
        "start that never reached 95 % counts infinite); ratios by the goal's rule (0.00: frontier's "
        "median never reached 95 %, nan: neither did).",
        "",
        "| plan | area (m²) | known map | nbv_pg | frontier | known map / frontier | nbv_pg / frontier |",
        "|---|---|---|---|---|---|---|",
    ]
    for w in plans:
        k, n, f = (path_to(both, w, s, 95) for s in ("known_map", "nbv_pg", "frontier"))
        area = next(r["area_m2"] for r in bound if r["world"] == w)
        kr, nr = (_plan_ratio(np.array([a]), np.array([f]), False)[0] for a in (k, n))
        out.append(f"| {w} | {area} | {k:.1f} | {n:.1f} | {f:.1f} | {kr:.2f} | {nr:.2f} |")
    lines = []
    for s in ("known_map", "nbv_pg"):
        median, n, lo, hi, share = _median_plan_figure(both, plans, s)
        lines.append(
            f"`{s}` {median:.2f}x frontier's path to 95 % on the median plan ({n} plans; "
            f"bootstrap over the seeds {lo:.2f}x-{hi:.2f}x, at or under 0.75x in {100 * share:.0f} % "
            "of draws)"
        )
    out += ["", "; ".join(lines) + "."]
    present = {r["strategy"] for r in eq1}
    cells = []
    for lam in BOUND_LAMBDAS:
        if f"known_eq1_lam{lam:g}" not in present:
            continue
        median, _, lo, hi, share = _median_plan_figure(both, plans, f"known_eq1_lam{lam:g}")
        if not np.isfinite(median):
            cells.append(f"lambda {lam:g} /m short of 95 % on the median plan")
        else:
            cells.append(
                f"lambda {lam:g} /m {median:.2f}x (bootstrap {lo:.2f}x-{hi:.2f}x, "
                f"at or under 0.75x in {100 * share:.0f} % of draws)"
            )
    if cells:
        out += [
            "",
            "Eq. 1 alone with the map known (the true gain, the true free space's paths; "
            "`greedy_paths`), frontier's path to 95 % on the median plan by the goal's rule: "
            + "; ".join(cells)
            + ". At the runs' lambda (0.5 /m) this is the paper's decision rule with nothing left to "
            "estimate: the goal asks the exploring robot to match it.",
        ]
    return out


def _strategy_table(
    rows: list[dict], strategies: list[str], label: dict[str, str] | None = None
) -> list[str]:
    """One row per strategy: medians over its runs of coverage, path and views to 90 % and 95 % (over the
    runs that reached each), whole path, safety (outside the free space, before and after the rigid fit;
    contacts), trajectory error and decision time."""
    label = label or {}
    out = [
        "| strategy | final coverage (component) | path to 90 % (m) | views to 90 % | path to 95 % (m) | "
        "views to 95 % | path (m) | outside (median / max) | runs > 0.5 % | outside after the fit (median "
        "/ max) | runs > 0.5 % after it | runs with contact | ATE (m) | ATE after the fit (m) | decision "
        "(ms) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in strategies:
        runs = [r for r in rows if r["strategy"] == s]
        c, _ = _median_of(runs, "coverage")
        cc, _ = _median_of(runs, "coverage_of_component")
        p90, n90 = _median_of(runs, "path_to_90")
        v90, _ = _median_of(runs, "views_to_90")
        p95, n95 = _median_of(runs, "path_to_95")
        v95, _ = _median_of(runs, "views_to_95")
        p, _ = _median_of(runs, "path_m")
        o, _ = _median_of(runs, "outside_fraction")
        a, _ = _median_of(runs, "ate_m")
        d, _ = _median_of(runs, "decision_ms")
        worst = max(float(r["outside_fraction"]) for r in runs)
        n_over, n_touched = sum(map(over, runs)), sum(map(touched, runs))
        o_fit, n_fit = _aligned_cells(runs)
        a_fit, n_a = _median_of(runs, "ate_aligned_m")
        a_fit_cell = f"{a_fit:.3f}" if n_a else "-"
        name = f"{label[s]}: `{s}`" if s in label else s
        out.append(
            f"| {name} | {c:.3f} ({cc:.3f}) | {p90:.1f} ({n90} reached) | {v90:.0f} |"
            f" {p95:.1f} ({n95} of {len(runs)} runs reached 95 %) | {v95:.0f} | {p:.1f} |"
            f" {100 * o:.2f} / {100 * worst:.1f} % | {n_over} | {o_fit} | {n_fit} |"
            f" {n_touched} | {a:.3f} | {a_fit_cell} | {d:.0f} |"
        )
    return out


def report(
    path: Path,
    rerun: Path | None = None,
    previous: Path | None = None,
    bound: Path | None = None,
    out_dir: Path = REPO / "docs",
) -> int:
    """``out_dir``/benchmarks.md: the goal checked, the issue's four strategies (table, coverage-against-
    path plot, per plan), then every variant; with ``rerun`` (a CSV of the same runs made on another
    machine) how far they moved; with ``previous`` (runs of earlier code) what the code change did, run
    by run on one machine; with ``bound`` (known_map_bound.py's CSV) the path to 95 % with the map known
    beside the runs'."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with path.open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        print(f"no results in {path}", file=sys.stderr)
        return 1
    present = {r["strategy"] for r in rows}
    issue = [s for s in ISSUE_STRATEGIES if s in present]
    variants = sorted(present - set(issue))
    strategies = issue + variants
    lines = [
        "# Exploration benchmark",
        "",
        f"Generated by `make exploration-benchmark` (runs, then `benchmarks/bench_exploration.py --report`) "
        f"from `{path.name}` ({len(rows)} runs, {len({r['world'] for r in rows})} plans). The same "
        "simulated sensor (r_max 5.5 m, tau 85 deg, 360 beams), disc robot (R 0.2 m) and odometry noise "
        "for every strategy; seeds change the start pose and the noise."
        + _missing_buildings(rows)
        + _missing_strategies(rows)
        + _machines(rows)
        + _codes(rows),
    ]
    method = [
        "",
        "## How the runs are made",
        "",
        "Medians over the runs of each strategy; path and views to 95 % are medians over the runs that "
        "reached 95 % (their number is given). Coverage: share of the reachable true free space covered by "
        "the safe region, reachable meaning what the planner's disc (robot radius plus safety margin, "
        "0.25 m) sweeps from the start: a gap narrower than 0.5 m cuts off what lies behind it for every "
        "strategy alike. *Component*: the final coverage of the whole connected free space holding the "
        "start (the denominator up to session 6).",
        "",
        "Safety: *outside* is the share of the safe region lying outside the true free space (the "
        "guarantee of Theorem 3.1 holds in the map frame, so this measures the map's misregistration); "
        "*runs > 0.5 %* counts the runs above the run issue's limit; *contact* counts the runs in which the "
        "robot touched a wall. *After the fit*: the same once the map is moved by the rigid fit of its "
        "estimated trajectory onto the true one (`hybridmap.metrics.rigid_alignment`, as the TUM "
        "benchmark's ATE and `evo_ape --align`): a run that starts out of range of every wall (66629d413160 "
        "seed 6: one return) takes its first headings from the odometry alone, and the whole map sits "
        "rotated about the start (0.5-1.1 deg in the runs traced), consistent in itself; what the fit "
        "leaves is the misregistration between the map's parts. Rows written before session 16 have no such "
        "column ('-', or 'of n'). Since session 16 a run whose planner finds no reachable candidate asks "
        "once more with a smaller disc before it ends (`[run] retry_without_margin`: half the safety margin, "
        "or the bare robot radius for a robot standing in a door it drove into): runs that ended in a door "
        "at 23-42 % coverage now finish; the runs that ended otherwise are unchanged by it, bit for bit "
        "(session 16 re-ran only the runs of the four strategies that had ended with no reachable "
        "candidate; those of `nbv_pg_zeta`, `nbv_pg_commit` and the opt-in variants predate it). "
        "Since session 18 the nearest-frontier baseline, when even that finds no point next to a frontier "
        "it can reach and has not blacklisted, goes to the nearest reachable view from which unexplored "
        "area is in sight (`NearestFrontierPlanner.plan_view`), instead of ending the run: it had ended 4 of "
        "6 runs of db88164d9803 at 32-42 % coverage in the door of the first room (cracks of unknown space "
        "along the jambs' shadows narrowed the door below the robot's disc); session 18 re-ran the "
        "`frontier` runs that had ended with no reachable candidate (those of `frontier_gbump` and "
        "`frontier_exhaust` predate it). "
        "Since session 24 the leg guard keeps the planner's disc less 0.025 m clear of the walls the robot "
        "sees (`[run] guard_tolerance`; before, the whole disc): the map's region, a union of views, lies "
        "as far out as the farthest of them put a wall, and a path the planner keeps at its radius from "
        "the map passed 6-11 mm nearer to one scan's polyline of the same wall; the guard refused every "
        "leg through a 0.65 m door of 4650545388fd, blacklisted its goals and left a bump on each jamb, "
        "and runs of both strategies ended there with no reachable candidate (nbv_pg at 23 %). Session 24 "
        "made the runs of `nbv`, `nbv_pg`, `frontier` and `nbv_no_overlap` again; those made before are "
        "`nbv_pg_gtol0` and `frontier_gtol0` (and `exploration_results_s23.csv`), against which the "
        "variants, all measured before, are paired. "
        "Since session 27 the leg guard checks the rest of the leg again on every tracking scan taken on "
        "the way, 0.5 m apart (`[run] guard_on_track`): a wall the leg's first scan did not see (at "
        "grazing incidence, or beyond range), held a few cm off by the drifted map, had been driven into "
        "(61bb855d31b0 nbv_pg seed 6: a wall face 11 cm off in the map, the estimate 9.7 cm off). Session "
        "27 made the runs of `nbv`, `nbv_pg`, `frontier` and `nbv_no_overlap` again; those made before are "
        "`*_notrack`, against which every variant, all measured before, is paired (the `nbv_pg` and "
        "`frontier` runs on the HouseExpo plans were made as `nbv_pg_trackguard` and `frontier_trackguard` "
        "at cebf250, where the option was still opt-in; the same runs, re-made identical with the "
        "default). "
        "Since session 11 a scan is cut between two neighbouring returns farther "
        "apart than one flat wall seen within tau allows (`polylines.join_limit`; the former bound let a "
        "polyline bridge a corner at grazing incidence and the safe region hold its end), and between "
        "returns more than 0.5 m apart (`[mapping] max_point_gap`: a doorway between two returns on a wall "
        "seen at grazing incidence was closed by a solid edge).",
        "",
        "Noise: a run is bit-reproducible on one machine, not across machines (floating-point last bits), "
        "and an exploration is chaotic; session 10 re-ran 108 runs on a second machine: 3-6 of 36 per "
        "strategy came out the same, single runs' path to 95 % moved by a median 1-5 % (up to 42 %), the "
        "goal's figure by 6 % (`--rerun`, `exploration_results_s9machine.csv`); in session 15 the same 72 "
        "nbv_pg and frontier runs gave the goal's figure 0.85x on one machine and 0.78x on another, and "
        "0.92x once seeds 4-6 were added (the bootstrap interval under *In short* says how far "
        "the figure rests on the seeds drawn). Differences of that size with 3 seeds per plan are not "
        "measured effects.",
        "",
        "Overlap (Section 4.2 step 2): every NBV strategy except `nbv_pg_zeta` and `nbv_no_overlap` asks "
        "for both the paper's 1.5 m of visible known wall and known walls filling 30 deg of the view "
        "(`planner.min_overlap_angle_deg`: the beams that fall on mapped walls, ALIGN's point-to-line "
        "pairs, which a length does not count: 1.5 m of wall seen at 5 m and grazing incidence fills 3 "
        "deg), relaxed to a half, then a quarter, when no candidate qualifies (`planner.relax_overlap`). "
        "Every strategy's mapper measures a turn on the spot from the scans before and after it "
        "(`slam.turn_match`), at a sensing operation and, since session 7, in pose tracking on the way "
        "(`track_turns_measured`), where ALIGN and ICP find too few pairs. Paths longer than 2.25 m are "
        "driven in legs of 2 m with a sensing operation after each; the NBV decision is made anew after "
        "every leg, except in `nbv_pg_commit`, which keeps its goal while it stays valid and keeps half "
        "its gain (`[run] commit_to_goal`). In every strategy with the pose graph a keyframe that no scan "
        "link holds is tied to its predecessor by ALIGN's heading and the odometry's translation (since "
        'session 8, `slam.align_factor = "heading"`; before, by ALIGN\'s whole pose relative to the nearest '
        "keyframe). " + _sweep_text(rows),
    ]
    bound_rows = None
    if bound is not None:
        with bound.open() as f:
            bound_rows = list(csv.DictReader(f))
    lines += _verdict(rows, strategies)
    if bound_rows:
        lines += ["", _bound_summary(rows, bound_rows)]
    lines += _losses(rows, strategies)
    figure = out_dir / "benchmarks_coverage.png"
    coverage_figure(rows, issue, plt).savefig(figure)
    lines += ["", "### The issue's strategies", "", *_strategy_table(rows, issue, ISSUE_STRATEGIES)]
    lines += ["", f"![coverage against path length, the issue's strategies]({figure.name})"]
    ratios = out_dir / "benchmarks_ratios.png"
    if "frontier" in issue:
        ratio_figure(rows, issue, plt, bound_rows).savefig(ratios)
        lines += ["", f"![path to 95 % against nearest frontier's, plan by plan]({ratios.name})"]
    lines += method
    lines += _per_plan(rows, issue)
    if variants:
        lines += [
            "",
            "## Variants",
            "",
            "Each variant differs from `nbv_pg` or `frontier` by the options its definition in "
            "`benchmarks/bench_exploration.py` (`STRATEGIES`, `SWEEP`) names; *Opt-in variants, run by run* "
            "below sets each against its base on the same starts.",
            "",
            *_strategy_table(rows, variants),
        ]
        lines += _per_plan_variants(rows, variants)
    lines += _ratio_table(rows, strategies)
    lines += _paired(rows)
    if rerun is not None:
        with rerun.open() as f:
            lines += _rerun(list(csv.DictReader(f)), rows, rerun.name)
    if previous is not None:
        with previous.open() as f:
            lines += _previous(list(csv.DictReader(f)), rows, previous.name)
    if bound_rows is not None:
        lines += _bound(rows, bound_rows, bound.name)
    lines += [""]
    if (out_dir / "stage_costs.md").exists():  # bench_stages.py --report writes that file
        lines += [COST_LINK]
    (out_dir / "benchmarks.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
