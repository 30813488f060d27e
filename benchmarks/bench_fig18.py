"""The Figure 18 experiment: the loop mismatch of local alignment only against the GTSAM pose graph.

``configs/fig18_loop.toml`` drives the robot once round the corridor loop of the bundled ``loop_lab`` (25 x 15
m; the middle 11 m of each long corridor is featureless) and 6 m on past its start, sensing every metre, with
realistic odometry noise. For each seed and each variant it records

* the loop mismatch (:func:`hybridmap.metrics.loop_mismatch`): the error of the estimated relative pose
  between the first view and the view on return nearest to it -- how far the walls seen on return are
  drawn from the same walls seen at the start (the paper's "final mismatch", about 30 cm);
* the absolute trajectory error (RMSE, max, last pose).

Variants: ``local`` (the paper: every alignment final, ``slam.pose_graph=false``), ``pg`` (pose graph with
loop closures, ALIGN against the whole map), ``pg_window`` (pose graph, ALIGN against the last 10
keyframes first, ``slam.align_window=10``). Needs no data outside the repository.

    .venv/bin/python benchmarks/bench_fig18.py [--seeds 10] [--out docs]

writes ``docs/fig18.md`` (table), ``docs/fig18_error.png`` (error along the tour, median over seeds) and
``docs/fig18_map.png`` (the walls of every view, those of the view on return in red, as in Figure 18,
for seed 2).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

VARIANTS = {
    "local": ["slam.pose_graph=false"],
    "pg": ["slam.pose_graph=true"],
    "pg_window": ["slam.pose_graph=true", "slam.align_window=10"],
}


def run_one(variant: str, seed: int):
    from hybridmap.config import load_config
    from hybridmap.explore import drive_route

    cfg = load_config(REPO / "configs" / "fig18_loop.toml", [f"run.seed={seed}", *VARIANTS[variant]])
    return drive_route(cfg)


def _progress(total: int):
    try:
        from tqdm import tqdm

        return tqdm(total=total, desc="fig18", unit="run", disable=not sys.stderr.isatty())
    except ImportError:  # pragma: no cover - tqdm is a dependency

        class _Plain:
            def update(self, n: int = 1) -> None:
                pass

            def close(self) -> None:
                pass

        return _Plain()


def _walls_figure(results: dict, path: Path) -> None:
    """Top: the walls of every view at the estimated poses, those of the view on return to the start in
    red (Figure 18). Bottom: a 4 m zoom on the start, where the loop closes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from drivers.se2 import transform_points

    fig, axes = plt.subplots(2, len(results), figsize=(6.0 * len(results), 8.0), squeeze=False)
    for col, (variant, res) in enumerate(results.items()):
        m, mm = res.mapper, res.report["loop_mismatch"]
        for ax in axes[:, col]:
            for k, (pose, kf) in enumerate(zip(m.poses, m.keyframes, strict=True)):
                segs = kf.local.wall_segments()
                if not len(segs):
                    continue
                w = transform_points(pose, segs.reshape(-1, 2)).reshape(-1, 2, 2)
                ret = k == mm["revisit"]
                style = {"color": "red", "lw": 1.2, "zorder": 3} if ret else {"color": "0.35", "lw": 0.5}
                for sg in w:
                    ax.plot(*sg.T, **style)
            ax.plot(*res.trajectory[:, :2].T, ".-", color="tab:blue", ms=2, lw=0.6, label="estimate")
            ax.plot(*res.ground_truth[:, :2].T, "-", color="tab:green", lw=0.6, label="truth")
            ax.set_aspect("equal")
        axes[0, col].set_title(f"{variant}: loop mismatch {100 * mm['mismatch_m']:.1f} cm")
        axes[0, col].legend(loc="upper right", fontsize=7)
        x0, y0 = res.ground_truth[0, :2]
        axes[1, col].set_xlim(x0 - 1.5, x0 + 2.5)
        axes[1, col].set_ylim(y0 - 1.5, y0 + 2.0)
        axes[1, col].set_title("at the start: walls seen on return (red)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _error_figure(curves: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.8))
    for variant, errs in curves.items():
        n = min(len(e) for e in errs)
        e = np.array([x[:n] for x in errs])
        med = np.median(e, axis=0)
        ax.plot(med, label=f"{variant} (median of {len(errs)})")
        ax.fill_between(np.arange(n), np.percentile(e, 25, axis=0), np.percentile(e, 75, axis=0), alpha=0.2)
    ax.set_xlabel("sensing operation along the tour")
    ax.set_ylabel("position error (m)")
    ax.set_title("Figure 18 tour: absolute position error (25-75 % band)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--out", type=Path, default=REPO / "docs")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows, curves, example = [], {v: [] for v in VARIANTS}, {}
    bar = _progress(args.seeds * len(VARIANTS))
    for seed in range(1, args.seeds + 1):
        for variant in VARIANTS:
            res = run_one(variant, seed)
            r = res.report
            mm, te = r["loop_mismatch"], r["trajectory_error"]
            rows.append(
                (
                    variant,
                    seed,
                    mm["mismatch_m"],
                    mm["mismatch_deg"],
                    te["ate_rmse_m"],
                    te["ate_max_m"],
                    te["final_error_m"],
                    r["loop_closures"],
                    r["alignments_failed"],
                )
            )
            curves[variant].append(np.hypot(*(res.trajectory[:, :2] - res.ground_truth[:, :2]).T))
            if seed == 2:
                example[variant] = res
            bar.update()
    bar.close()
    lines = [
        "# Figure 18: loop mismatch, local alignment against the pose graph",
        "",
        "Generated by `benchmarks/bench_fig18.py` (`configs/fig18_loop.toml`, bundled `loop_lab`, "
        f"seeds 1-{args.seeds}). Loop mismatch: error of the estimated relative pose between the first view "
        "and the view on return nearest to it (the paper reports about 30 cm). ATE: absolute position "
        "error over the tour.",
        "",
        "| variant | loop mismatch median (cm) | max (cm) | heading median (deg) | ATE RMSE median (cm) "
        "| ATE max median (cm) | last pose median (cm) | loop closures | failed ALIGN |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    print(f"{'variant':10s} {'mismatch med':>12s} {'max':>6s} {'ATE med':>8s} {'ATEmax':>7s} {'last':>6s}")
    for variant in VARIANTS:
        v = np.array([r[2:] for r in rows if r[0] == variant], dtype=float)
        med = np.median(v, axis=0)
        lines.append(
            f"| {variant} | {100 * med[0]:.1f} | {100 * v[:, 0].max():.1f} | {med[1]:.2f} "
            f"| {100 * med[2]:.1f} "
            f"| {100 * med[3]:.1f} | {100 * med[4]:.1f} | {med[5]:.0f} | {v[:, 6].sum():.0f} |"
        )
        print(
            f"{variant:10s} {100 * med[0]:11.1f}cm {100 * v[:, 0].max():5.1f} {100 * med[2]:7.1f} "
            f"{100 * med[3]:7.1f} {100 * med[4]:6.1f}"
        )
    ratio = np.median([r[2] for r in rows if r[0] == "local"]) / np.median(
        [r[2] for r in rows if r[0] == "pg"]
    )
    lines += [
        "",
        f"Median loop mismatch, local only / pose graph: **{ratio:.0f}x**.",
        "",
        "Per seed (mismatch cm / ATE RMSE cm):",
        "",
        "| seed | " + " | ".join(VARIANTS) + " |",
        "|---|" + "---|" * len(VARIANTS),
    ]
    for seed in range(1, args.seeds + 1):
        cells = [
            f"{100 * r[2]:.1f} / {100 * r[4]:.1f}"
            for v in VARIANTS
            for r in rows
            if r[0] == v and r[1] == seed
        ]
        lines.append(f"| {seed} | " + " | ".join(cells) + " |")
    lines += ["", "![error along the tour](fig18_error.png)", "", "![walls of every view](fig18_map.png)", ""]
    (args.out / "fig18.md").write_text("\n".join(lines), encoding="utf-8")
    _error_figure(curves, args.out / "fig18_error.png")
    if example:
        _walls_figure(example, args.out / "fig18_map.png")
    print(f"wrote {args.out / 'fig18.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
