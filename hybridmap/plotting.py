"""Pictures of one local model: scan points, polylines and the local safe region (as Figures 6 to 8)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection

from drivers.scan import Scan
from drivers.se2 import transform_points

from .polylines import Polyline
from .safe_region import LocalSafeRegion

__all__ = ["plot_local_model", "save_local_model_png"]


def plot_local_model(
    ax,
    scan: Scan,
    polylines: Sequence[Polyline],
    region: LocalSafeRegion | None,
    pose=(0.0, 0.0, 0.0),
    truth=None,
) -> None:
    """Draw a local model on ``ax`` in the frame of ``pose``'s parent (the world when pose is the sensor's).

    ``truth`` (a shapely geometry of the true free space) is drawn in light grey underneath when given.
    """
    if truth is not None:
        geoms = getattr(truth, "geoms", [truth])
        for g in geoms:
            ax.fill(*g.exterior.xy, color="0.88", zorder=0, lw=0)
            for hole in g.interiors:
                ax.fill(*hole.xy, color="white", zorder=0, lw=0)
    if region is not None and not region.is_empty:
        ring = transform_points(pose, region.ring)
        ax.fill(ring[:, 0], ring[:, 1], color="#f6e27a", alpha=0.8, zorder=1, lw=0, label="safe region")
        edges = transform_points(pose, region.edges)
        ax.add_collection(
            LineCollection(
                edges[~region.solid], colors="#2a9d8f", linewidths=1.0, zorder=2, label="free edges"
            )
        )
        ax.add_collection(
            LineCollection(edges[region.solid], colors="black", linewidths=2.0, zorder=3, label="solid edges")
        )
    pts = transform_points(pose, scan.points())
    ax.plot(pts[:, 0], pts[:, 1], ".", ms=2.5, color="#d62828", zorder=4, label="scan points")
    for pl in polylines:
        v = transform_points(pose, pl.vertices)
        ax.plot(v[:, 0], v[:, 1], "-", color="#1d3557", lw=0.8, zorder=5)
    ax.plot([pose[0]], [pose[1]], marker=(3, 0, np.degrees(pose[2]) - 90), ms=10, color="#1d3557", zorder=6)
    ax.set_aspect("equal")
    ax.autoscale_view()


def save_local_model_png(
    path: str | Path, scan: Scan, polylines, region, pose=(0.0, 0.0, 0.0), truth=None, title=""
):
    """Write a PNG of one local model (scan, polylines, safe region)."""
    fig, ax = plt.subplots(figsize=(7, 7), dpi=120)
    plot_local_model(ax, scan, polylines, region, pose, truth)
    ax.legend(loc="upper right", fontsize=8)
    if title:
        ax.set_title(title)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
