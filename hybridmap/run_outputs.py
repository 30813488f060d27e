"""The files a run writes in its output folder (a contract other tools rely on).

``map.geojson``, ``map.svg``, ``occupancy.pgm`` + ``occupancy.yaml`` (ROS map_server), ``map.png``,
``trajectory.tum`` (estimated poses), ``ground_truth.tum`` (simulation), ``report.json``; with snapshots on,
``snapshots/NNN.png`` after every sensing operation and ``run.gif``. A failed run still writes
``report.json`` with ``"status": "failed"`` and the error.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .export import Datum, write_geojson, write_ros_map, write_svg
from .tum import write_tum

__all__ = ["SnapshotWriter", "write_failure", "write_run"]


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_report(out: Path, report: dict) -> Path:
    p = out / "report.json"
    p.write_text(json.dumps(_jsonable(report), indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return p


def write_failure(out: Path, error: str, config: dict | None = None) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    return write_report(out, {"status": "failed", "error": error, "config": config or {}})


def write_run(result, out: Path, datum: list[float] | None = None, config: dict | None = None) -> list[Path]:
    """Write every file of the run contract; returns the paths written."""
    from .export.render import render_png

    out.mkdir(parents=True, exist_ok=True)
    d = Datum(*datum) if datum else None
    written = [
        write_geojson(out / "map.geojson", result.layers, datum=d),
        write_svg(out / "map.svg", result.layers),
        *write_ros_map(out / "occupancy", result.layers.occupancy),
        render_png(out / "map.png", result.layers, title=f"hybridmap: {result.report.get('world', '')}"),
        write_tum(
            out / "trajectory.tum", result.timestamps, result.trajectory, getattr(result, "stamp_text", None)
        ),
    ]
    if result.ground_truth is not None and len(result.ground_truth):  # none for a log replay
        if len(result.ground_truth) != len(result.timestamps):
            raise ValueError(
                f"ground truth has {len(result.ground_truth)} poses for {len(result.timestamps)} timestamps"
            )
        written.append(write_tum(out / "ground_truth.tum", result.timestamps, result.ground_truth))
    report = dict(result.report)
    if config is not None:
        report["config"] = config
    report["files"] = [*sorted(p.name for p in written), "report.json"]
    written.append(write_report(out, report))
    return written


class SnapshotWriter:
    """``snapshots/NNN.png`` after every sensing operation (as Figures 13, 14 and 16), then ``run.gif``."""

    def __init__(self, out: Path, world=None) -> None:
        self.dir = out / "snapshots"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.world = world
        self.frames: list[Path] = []

    def __call__(self, step, mapper) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .export.render import plot_layers

        layers = mapper.layers(with_occupancy=False)
        fig, ax = plt.subplots(figsize=(7, 7), dpi=100)
        if self.world is not None:
            for g in getattr(self.world.free, "geoms", [self.world.free]):
                ax.fill(*g.exterior.xy, color="0.93", zorder=0, lw=0)
                for h in g.interiors:
                    ax.fill(*h.xy, color="white", zorder=0, lw=0)
        plot_layers(ax, layers, occupancy=False, legend=False, view_labels=False)
        if step.path is not None:
            ax.plot(step.path[:, 0], step.path[:, 1], "--", color="#e76f51", lw=1.5, zorder=9)
            ax.plot(*step.goal, marker="*", ms=14, color="#e76f51", zorder=10)
        title = f"sensing operation {step.index}"
        if step.stop_reason:
            title += f": {step.stop_reason}"
        ax.set_title(title, fontsize=9)
        p = self.dir / f"{len(self.frames):03d}.png"
        fig.savefig(p)
        plt.close(fig)
        self.frames.append(p)

    def write_gif(self, path: Path, ms_per_frame: int = 600) -> Path | None:
        if not self.frames:
            return None
        from PIL import Image

        imgs = [Image.open(p).convert("P", palette=Image.Palette.ADAPTIVE) for p in self.frames]
        imgs[0].save(path, save_all=True, append_images=imgs[1:], duration=ms_per_frame, loop=0)
        return path
