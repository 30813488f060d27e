"""``hybridmap``: the command line.

    hybridmap run CONFIG.toml [--out DIR] [--set section.key=value ...] [--quiet]

Bad input (a malformed config, world or log) ends with a one-line error naming the file and the key or
line, and a non-zero exit status; an output folder that was started gets a ``report.json`` saying the run
failed.
"""

from __future__ import annotations

import argparse
import logging
import sys
import traceback
from pathlib import Path

__all__ = ["main"]

log = logging.getLogger("hybridmap")

EXIT_INPUT = 2  # bad config, world or log
EXIT_FAILED = 1  # the run itself failed


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="hybridmap", description="Autonomous exploration and hybrid mapping.")
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="explore a simulated world (or replay a log) and write the maps")
    run.add_argument("config", type=Path, help="a TOML configuration (see configs/)")
    run.add_argument("--out", type=Path, default=None, help="output folder (default: out/<config name>)")
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override a config value (TOML syntax for the value); repeatable",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar and no log lines")
    ev = sub.add_parser("eval", help="evaluate a trajectory")
    evsub = ev.add_subparsers(dest="metric", required=True)
    rel = evsub.add_parser("relations", help="Kummerle et al. 2009 relations metric (e.g. intel.relations)")
    rel.add_argument("relations", type=Path, help="relations file: t1 t2 x y z roll pitch yaw per line")
    rel.add_argument("trajectory", type=Path, help="TUM trajectory (timestamp x y z qx qy qz qw)")
    rel.add_argument("--json", action="store_true", help="print the figures as JSON")
    return ap


def _input_errors() -> tuple[type[BaseException], ...]:
    from drivers.log_source import LogError
    from drivers.scan import ScanError
    from drivers.tcp_link import LinkError
    from drivers.world import WorldError

    from .config import ConfigError

    # LinkError: a live link's server that does not speak the protocol (the client gives up)
    return (ConfigError, WorldError, ScanError, LogError, LinkError, FileNotFoundError)


def cmd_run(args: argparse.Namespace) -> int:
    from .config import load_config, sensor_warnings

    try:
        cfg = load_config(args.config, args.overrides)
    except _input_errors() as e:
        print(f"hybridmap: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    for warning in sensor_warnings(cfg):
        print(f"hybridmap: warning: {warning}", file=sys.stderr)
    out = args.out or Path("out") / args.config.stem
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:  # a file of that name, or one on the way
        print(
            f"hybridmap: error: --out {out}: cannot make the output folder: {e.strerror or e}",
            file=sys.stderr,
        )
        return EXIT_INPUT
    quiet = args.quiet or not cfg.run.progress
    logging.basicConfig(level=logging.WARNING if quiet else logging.INFO, format="%(message)s")
    from .run_outputs import write_failure

    try:
        result = _run(cfg, out, quiet)
    except _input_errors() as e:
        print(f"hybridmap: error: {e}", file=sys.stderr)
        write_failure(out, str(e), cfg.as_dict())
        return EXIT_INPUT
    except Exception as e:  # the run itself broke: say so in the folder, keep the traceback for a bug report
        write_failure(out, f"{type(e).__name__}: {e}", cfg.as_dict())
        traceback.print_exc()
        print(
            f"hybridmap: run failed: {type(e).__name__}: {e} (report in {out / 'report.json'})",
            file=sys.stderr,
        )
        return EXIT_FAILED
    r = result.report
    if not quiet:
        # coverage needs the true world: a log or a live link has none; there the scans and loops count
        measured = (
            f"coverage {100 * r['coverage']:.1f} %"
            if "coverage" in r
            else f"{r.get('scans', 0)} scans, {r.get('loop_closures', 0)} loop closures"
        )
        print(
            f"{r['termination']}; {r['sensing_operations']} sensing operations, "
            f"path {r['path_length_m']:.1f} m, {measured}; maps in {out}"
        )
    return 0


def _run(cfg, out: Path, quiet: bool):
    from .explore import explore
    from .run_outputs import SnapshotWriter, write_run

    out.mkdir(parents=True, exist_ok=True)
    snap = None
    if cfg.run.snapshots:
        from .explore import load_config_world

        snap = SnapshotWriter(out, None if cfg.run.mode in ("log", "tcp") else load_config_world(cfg))
    bar = None
    if not quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=cfg.run.max_views, unit="view", desc="exploring", file=sys.stderr)

    # a log or a live link has thousands of keyframes: no map merge per progress line
    replay = cfg.run.mode in ("log", "tcp")

    def on_step(step, mapper):
        if snap is not None:
            snap(step, mapper)
        if bar is not None:
            bar.update(mapper.n - bar.n)
            if not replay:
                bar.set_postfix_str(f"free curve {mapper.global_map().longest_free_curve():.1f} m")
        elif not quiet and replay:
            if step.index % 50 == 0:
                log.info("keyframe %d: pose (%.2f, %.2f)", step.index, *step.pose[:2])
        elif not quiet:
            log.info(
                "view %d: pose (%.2f, %.2f), safe area %.1f m2",
                step.index,
                *step.pose[:2],
                mapper.global_map().area,
            )

    try:
        if cfg.run.mode == "log":
            from .replay import replay_log

            result = replay_log(cfg, on_step)
        elif cfg.run.mode == "tcp":
            from .replay import replay_tcp

            result = replay_tcp(cfg, on_step)
        else:
            result = explore(cfg, on_step)
    finally:
        if bar is not None:
            bar.close()
    write_run(result, out, cfg.output.datum, cfg.as_dict())
    if snap is not None:
        snap.write_gif(out / "run.gif")
    return result


def cmd_eval_relations(args: argparse.Namespace) -> int:
    import json

    from .relations import evaluate_relations, nothing_matched, read_relations, read_trajectory

    try:
        rel = read_relations(args.relations)
        t, poses = read_trajectory(args.trajectory)
    except (ValueError, FileNotFoundError) as e:
        print(f"hybridmap: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except OSError as e:  # a folder, no permission
        print(f"hybridmap: error: {e.filename}: cannot read it: {e.strerror or e}", file=sys.stderr)
        return EXIT_INPUT
    res = evaluate_relations(rel, t, poses)
    print(json.dumps(res.as_dict(), indent=2) if args.json else res.summary())
    error = nothing_matched(res, rel, t, args.relations, args.trajectory)
    if error:
        print(f"hybridmap: error: {error}", file=sys.stderr)
        return EXIT_INPUT
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "run":
        return cmd_run(args)
    if args.command == "eval" and args.metric == "relations":
        return cmd_eval_relations(args)
    return EXIT_INPUT


if __name__ == "__main__":
    sys.exit(main())
