"""Factor calibration: every pose-graph factor of simulated explorations against the true poses.

Runs explorations (``nbv_pg`` by default: the paper's NBV with the GTSAM pose graph) and, at the end of
each, takes every active factor of its graph, computes the factor's error against the true relative pose
and its squared Mahalanobis distance under the covariance the factor was given
(``slam.factor_calibration``), and writes one CSV row per factor; a second CSV keeps each run's map
figures (outside the free space after the rigid fit, ATE after the fit). The report gives, per variant and
factor kind, how far the factors follow the chi-square law they claim (median and mean squared distance,
the shares beyond the 99 % and the 99.99 % bounds), and the map figures of the variants over the runs they
have in common. A variant is ``--tag NAME`` with ``--set section.key=value`` overrides.

Worlds: the HouseExpo plans of ``../shared/data/worlds/raw/houseexpo`` spread over their area range, as
``bench_exploration.py`` picks them (``--plans``), with ``--buildings`` also its two ipa building maps;
without ``../shared`` (it says so), the bundled worlds. Parallel worker processes, resumable: runs already
in the runs CSV are skipped.

    .venv/bin/python benchmarks/bench_factor_calibration.py --plans 12 --buildings --seeds 3
    .venv/bin/python benchmarks/bench_factor_calibration.py --plans 12 --buildings --seeds 3 \
        --tag relink --set slam.relink_from_odometry=true
    .venv/bin/python benchmarks/bench_factor_calibration.py --report   # docs/factor_calibration.md
    .venv/bin/python benchmarks/bench_factor_calibration.py --quick    # two bundled worlds (make bench)

The rows go to ``docs/factor_calibration.csv.gz`` (one per factor, compressed) and
``docs/factor_calibration_runs.csv`` (one per run); ``--quick`` writes to ``benchmarks/results``.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import bench_exploration as be  # noqa: E402  (the plans and strategies of the exploration benchmark)

REPO = HERE.parent
RESULTS = REPO / "benchmarks" / "results"
FACTOR_FIELDS = ["tag", "world", "seed", "kind", "i", "j", "dof", "d2", "ex", "ey", "eth", "sx", "sy", "sth"]
RUN_FIELDS = [
    "tag",
    "world",
    "seed",
    "strategy",
    "overrides",
    "views",
    "coverage",
    "outside_fraction",
    "outside_aligned",
    "ate_aligned_m",
    "factors",
    "loop_closures",
    "relinked",
    "machine",
    "code",
]


def run_one(world: str, strategy: str, seed: int, max_views: int, overrides: list[str], tag: str):
    """One exploration: its run row and one row per factor."""
    from hybridmap.explore import explore
    from slam.factor_calibration import factor_errors

    cfg = be.run_config(world, strategy, seed, max_views, overrides, time_budget_s=900)
    res = explore(cfg)
    mapper, r = res.mapper, res.report
    if mapper.graph is None:
        raise SystemExit(f"{strategy} has no pose graph: nothing to calibrate")
    truth = np.array([k.true_pose for k in mapper.keyframes])
    active = [f for f in mapper.graph.factors if mapper.graph.is_active(f.index)]
    name = Path(world).stem[:12]
    factors = [
        {
            "tag": tag,
            "world": name,
            "seed": seed,
            "kind": e.kind,
            "i": e.i,
            "j": e.j,
            "dof": e.dof,
            "d2": f"{e.d2:.6g}",
            **{k: f"{v:.6g}" for k, v in zip(("ex", "ey", "eth"), e.error, strict=True)},
            **{k: f"{v:.6g}" for k, v in zip(("sx", "sy", "sth"), e.sd, strict=True)},
        }
        for e in factor_errors(active, truth)
    ]
    run = {
        "tag": tag,
        "world": name,
        "seed": seed,
        "strategy": strategy,
        "overrides": " ".join(overrides),
        "views": r["sensing_operations"],
        "coverage": round(r["coverage"], 4),
        "outside_fraction": round(r["outside_free_space_fraction"], 5),
        "outside_aligned": round(r["outside_free_space_fraction_aligned"], 5),
        "ate_aligned_m": round(r["trajectory_error"]["ate_aligned_rmse_m"], 4),
        "factors": len(factors),
        "loop_closures": r["loop_closures"],
        "relinked": r.get("relinked_from_odometry", 0),
        "machine": be.machine_id(),
        "code": be.code_id(),
    }
    return run, factors


def _runs_csv(factors_csv: Path) -> Path:
    """The runs CSV beside a factors CSV: ``x.csv`` or ``x.csv.gz`` -> ``x_runs.csv``."""
    stem = factors_csv.name.removesuffix(".gz").removesuffix(".csv")
    return factors_csv.with_name(stem + "_runs.csv")


def _open(path: Path, mode: str):
    """A text file, gzip-compressed when its name ends in .gz (appending adds a gzip member)."""
    if path.suffix == ".gz":
        return gzip.open(path, mode + "t", newline="")
    return path.open(mode, newline="")


def _read(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with _open(path, "r") as f:
        return list(csv.DictReader(f))


def _writer(path: Path, fields: list[str]):
    new = not path.exists()
    f = _open(path, "a")
    w = csv.DictWriter(f, fields)
    if new:
        w.writeheader()
    return f, w


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plans", type=int, default=12)
    ap.add_argument("--buildings", action="store_true", help="also the ipa building maps")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-views", type=int, default=300)
    ap.add_argument("--strategy", default="nbv_pg", choices=sorted(be.STRATEGIES_ALL))
    ap.add_argument("--tag", default="default", help="the variant's name in the CSVs")
    ap.add_argument(
        "--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="a config override"
    )
    ap.add_argument(
        "--csv",
        type=Path,
        default=REPO / "docs" / "factor_calibration.csv.gz",
        help="per-factor rows (.gz: compressed)",
    )
    ap.add_argument("--quick", action="store_true", help="two bundled worlds, one seed, 40 views")
    ap.add_argument("--report", action="store_true", help="write docs/factor_calibration.md and stop")
    args = ap.parse_args()
    runs_csv = _runs_csv(args.csv)
    if args.report:
        return report(args.csv, runs_csv, REPO / "docs" / "factor_calibration.md")
    if args.quick:
        worlds, seeds, max_views = ["apartment", "house"], [1], 40
        args.csv = RESULTS / "factor_calibration_quick.csv"
        runs_csv = _runs_csv(args.csv)
        for p in (args.csv, runs_csv):
            p.unlink(missing_ok=True)
    else:
        worlds = be.plans(args.plans) + (be.building_maps(RESULTS / "ipa_yaml") if args.buildings else [])
        seeds, max_views = list(range(1, args.seeds + 1)), args.max_views
    args.csv.parent.mkdir(parents=True, exist_ok=True)
    done = {(r["tag"], r["world"], int(r["seed"])) for r in _read(runs_csv)}
    jobs = [(w, s) for w in worlds for s in seeds if (args.tag, Path(w).stem[:12], s) not in done]
    print(f"{len(jobs)} runs to do ({len(done)} already in {runs_csv})", file=sys.stderr)
    rf, rw = _writer(runs_csv, RUN_FIELDS)
    try:
        with ProcessPoolExecutor(args.workers) as pool:
            futures = {
                pool.submit(run_one, w, args.strategy, s, max_views, args.set, args.tag): (w, s)
                for w, s in jobs
            }
            for fut in as_completed(futures):
                w, s = futures[fut]
                try:
                    run, factors = fut.result()
                except Exception as e:  # a broken run is reported, the others go on
                    print(f"failed: {Path(w).stem} seed {s}: {type(e).__name__}: {e}", file=sys.stderr)
                    continue
                # factors first, each run's in a file (a gzip member) of its own, closed at once: a run in
                # the runs CSV has all its factors, and a benchmark stopped between runs leaves no
                # truncated stream behind
                ff, fw = _writer(args.csv, FACTOR_FIELDS)
                with ff:
                    fw.writerows(factors)
                rw.writerow(run)
                rf.flush()
                print(f"{run['world']} seed {s}: {run['factors']} factors", file=sys.stderr)
    finally:
        rf.close()
    if args.quick:
        print("\n".join(calibration_table(_read(args.csv), _read(runs_csv))))
    return 0


def _complete(factors: list[dict], runs: list[dict]) -> list[dict]:
    """Factor rows of the runs the runs CSV holds (an interrupted run's factors are left out)."""
    keys = {(r["tag"], r["world"], r["seed"]) for r in runs}
    return [f for f in factors if (f["tag"], f["world"], f["seed"]) in keys]


def calibration_table(factors: list[dict], runs: list[dict]) -> list[str]:
    """Markdown: per variant and factor kind, the squared distances against their chi-square law."""
    from slam.factor_calibration import FactorError, calibration_summary

    factors = _complete(factors, runs)
    lines = [
        "| variant | factor | runs | n | median d² (ideal) | mean d² per dof (ideal 1) "
        "| beyond 99 % (ideal 1 %) | beyond 99.99 % (ideal 0.01 %) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for tag in sorted({f["tag"] for f in factors}):
        rows = [f for f in factors if f["tag"] == tag]
        n_runs = len({(f["world"], f["seed"]) for f in rows})
        errors = [
            FactorError(
                f["kind"], int(f["i"]), int(f["j"]), np.zeros(3), float(f["d2"]), int(f["dof"]), np.zeros(3)
            )
            for f in rows
        ]
        for kind, s in calibration_summary(errors).items():
            median = f"{s['median_d2']:.2f} ({s['ideal_median']:.2f})"
            lines.append(
                f"| {tag} | {kind} | {n_runs} | {int(s['n'])} | {median} | {s['mean_d2_per_dof']:.2f} "
                f"| {100 * s['beyond_99']:.2f} % | {100 * s['beyond_9999']:.2f} % |"
            )
    return lines


def map_table(runs: list[dict]) -> list[str]:
    """Markdown: each variant's map figures over the runs (plan, seed) every variant has, machine by
    machine (a run is reproducible on one machine only: variants are compared where they were made)."""
    lines: list[str] = []
    for machine in sorted({r["machine"] for r in runs}):
        here = [r for r in runs if r["machine"] == machine]
        tags = sorted({r["tag"] for r in here})
        common = set.intersection(*({(r["world"], r["seed"]) for r in here if r["tag"] == t} for t in tags))
        lines += [
            f"On machine `{machine}`, over the {len(common)} runs (plan, seed) that every variant made there "
            "has.",
            "",
            "| variant | runs > 0.5 % outside after the fit | outside after the fit, median / mean | "
            "ATE after the fit, mean (m) | coverage < 0.95 |",
            "|---|---|---|---|---|",
        ]
        for t in tags:
            rs = [r for r in here if r["tag"] == t and (r["world"], r["seed"]) in common]
            if not rs:
                continue
            out = np.array([float(r["outside_aligned"]) for r in rs])
            ate = np.array([float(r["ate_aligned_m"]) for r in rs])
            low = sum(float(r["coverage"]) < 0.95 for r in rs)
            lines.append(
                f"| {t} | {int((out > 0.005).sum())} | {100 * np.median(out):.3f} / {100 * out.mean():.3f} % "
                f"| {ate.mean():.3f} | {low} |"
            )
        lines.append("")
    return lines


def _base_on(runs: list[dict], machine: str, base: str) -> str | None:
    """The base variant on ``machine``: ``base`` itself, else the one named ``base_*`` made there."""
    tags = sorted({r["tag"] for r in runs if r["machine"] == machine})
    if base in tags:
        return base
    return next((t for t in tags if t.startswith(base + "_")), None)


def changed_runs(runs: list[dict], base: str = "default") -> list[str]:
    """Markdown: per variant, the runs (same plan, seed and machine) whose map differs from the base's
    (on each machine ``base``, or the ``base_*`` variant made there)."""
    by = {(r["tag"], r["world"], r["seed"], r["machine"]): r for r in runs}
    lines = []
    for machine in sorted({r["machine"] for r in runs}):
        b = _base_on(runs, machine, base)
        if b is None:
            continue
        for tag in sorted({r["tag"] for r in runs if r["machine"] == machine} - {b}):
            pairs = [
                (by[(b, w, s, m)], r)
                for (t, w, s, m), r in sorted(by.items())
                if t == tag and m == machine and (b, w, s, m) in by
            ]
            differ = [
                (x, y)
                for x, y in pairs
                if (x["views"], x["outside_aligned"]) != (y["views"], y["outside_aligned"])
            ]
            lines += ["", f"`{tag}` against `{b}`: {len(differ)} of {len(pairs)} runs differ."]
            if differ:
                lines += [
                    "",
                    "| plan | seed | sensing operations | outside after the fit | ATE after the fit (m) "
                    "| coverage |",
                    "|---|---|---|---|---|---|",
                ]
                for x, y in differ:
                    out_x, out_y = 100 * float(x["outside_aligned"]), 100 * float(y["outside_aligned"])
                    lines.append(
                        f"| {x['world']} | {x['seed']} | {x['views']} -> {y['views']} "
                        f"| {out_x:.2f} -> {out_y:.2f} % | {x['ate_aligned_m']} -> {y['ate_aligned_m']} "
                        f"| {x['coverage']} -> {y['coverage']} |"
                    )
    return lines


def report(factors_csv: Path, runs_csv: Path, out: Path) -> int:
    factors, runs = _read(factors_csv), _read(runs_csv)
    if not runs:
        print(f"no runs in {runs_csv}", file=sys.stderr)
        return 1
    variants = sorted({(r["tag"], r["strategy"], r["overrides"]) for r in runs})
    lines = [
        "# Factor calibration",
        "",
        f"Generated by `benchmarks/bench_factor_calibration.py --report` from `{factors_csv.name}` and "
        f"`{runs_csv.name}` ({len(runs)} runs). Every active factor of each run's final pose graph against "
        "the true poses: the error is GTSAM's (the log of measurement⁻¹ · x_i⁻¹ x_j) and d² its squared "
        "Mahalanobis distance under the covariance the factor was given, over the 3 components, or over the "
        "heading alone for a factor whose position variance is 1 m² or more (*heading*: a turn measured on "
        "the spot, ALIGN's heading factor of a keyframe no scan link holds). *scan*: scan links (ICP to the "
        "nearest earlier scans) and turn factors; *loop*: loop closures (robust Cauchy kernel: what the "
        "optimiser does with an outlier is not counted here). A calibrated kind has its median d² at the "
        "chi-square median and 1 % of its factors beyond the 99 % bound; many more beyond the 99.99 % bound "
        "means the optimiser trusts errors it should not.",
        "",
        "Variants: " + "; ".join(f"`{t}` ({s}{', ' + o if o else ''})" for t, s, o in variants) + ".",
        "",
        *calibration_table(factors, runs),
        "",
        "## Maps",
        "",
        *map_table(runs),
        *changed_runs(runs),
        "",
    ]
    out.write_text("\n".join(lines))
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
