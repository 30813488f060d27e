"""Making the exploration benchmark's runs: the worlds (HouseExpo plans, ipa building maps), one run's
config and CSV row (:func:`run_one`, what the worker processes call), the machine and code a row was made
with, and the parallel, resumable loop that appends the rows to the CSV."""

from __future__ import annotations

import csv
import json
import sys
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
from exploration_strategies import ORACLES, STRATEGIES_ALL

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data" / "worlds" / "raw" / "houseexpo"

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


def coverage_recorder(world, planning_radius: float):
    """``(curve, on_step)``: an ``explore`` callback appending ``(path driven, coverage)`` to ``curve`` once
    per sensing operation (the true path driven before it, ``ExplorationStep.travelled``, as the report's
    ``path_length_m``, in m to 3 decimals: not the straight lines between sensing positions, which cut the
    bends of the legs; the share of the reachable free space, as ``report.json``'s ``coverage``, to 4). A
    sensing operation notified again (the plan after a leg the guard refused, the stop) adds no point:
    the curve's i-th point is the (i+1)-th sensing operation, as ``views_to_*`` say."""
    import shapely

    from hybridmap.run_report import reachable_free_space

    curve: list[tuple[float, float]] = []
    state = {"reach": None, "views": 0}

    def on_step(step, mapper):
        if state["reach"] is None:
            state["reach"] = reachable_free_space(world, step.true_pose[:2], planning_radius)
        if mapper.n <= state["views"]:  # no sensing operation since the last point
            return
        state["views"] = mapper.n
        region = mapper.global_map().region
        cov = shapely.intersection(region, state["reach"], grid_size=1e-6).area / state["reach"].area
        curve.append((round(step.travelled, 3), round(cov, 4)))

    return curve, on_step


def first_reaching(curve: list[tuple[float, float]], share: float) -> int | None:
    """Index of the first sensing operation of ``curve`` (:func:`coverage_recorder`) whose coverage is at
    least ``share``; None if none is."""
    return next((i for i, (_, c) in enumerate(curve) if c >= share), None)


def run_one(world: str, strategy: str, seed: int, max_views: int) -> dict:
    """One exploration; returns a CSV row (the coverage curve as JSON)."""
    from hybridmap.explore import explore, load_config_world

    cfg = run_config(world, strategy, seed, max_views)
    w = load_config_world(cfg)
    curve, on_step = coverage_recorder(w, cfg.robot.planning_radius)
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
        i = first_reaching(curve, goal / 100)
        row[f"path_to_{goal}"] = curve[i][0] if i is not None else ""
        row[f"views_to_{goal}"] = i + 1 if i is not None else ""
    return row


def done_keys(path: Path) -> set[tuple[str, str, int]]:
    if not path.exists():
        return set()
    with path.open() as f:
        return {(r["world"], r["strategy"], int(r["seed"])) for r in csv.DictReader(f)}


def run_missing(
    path: Path,
    strategies: list[str],
    *,
    buildings: bool,
    n_plans: int,
    seeds: int,
    max_views: int,
    workers: int,
    dry_run: bool,
) -> int:
    """The command line's runs: every (world, strategy, seed) not yet in the CSV at ``path``, the worlds the
    ipa building maps (``buildings``) or ``n_plans`` HouseExpo plans, seeds 1 to ``seeds``; with
    ``dry_run`` only listed, else made in ``workers`` processes and appended to the CSV."""
    path.parent.mkdir(parents=True, exist_ok=True)
    done = done_keys(path)
    jobs = [
        (w, s, seed)
        for w in (
            building_maps(REPO / "benchmarks" / "results" / "ipa_yaml") if buildings else plans(n_plans)
        )
        for s in strategies
        for seed in range(1, seeds + 1)
        if (Path(w).stem[:12], s, seed) not in done
    ]
    print(f"{len(jobs)} runs to do ({len(done)} already in {path})", file=sys.stderr)
    if dry_run:
        for (w, s), n in Counter((Path(w).stem[:12], s) for w, s, _ in jobs).items():
            print(f"  {w} {s}: {n} seeds", file=sys.stderr)
        return 0
    run_jobs(
        path,
        FIELDS,
        [(w, s, seed, max_views) for w, s, seed in jobs],
        run_one,
        workers,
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
