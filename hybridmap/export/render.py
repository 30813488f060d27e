"""Pictures of the hybrid map with matplotlib (Agg, no pyplot state).

Drawn bottom to top: the occupancy grid in grey (white free, black occupied, mid-grey unknown), the safe
region filled light blue (holes left open), walls (solid edges) black, frontiers (free edges) dashed
red, small obstacles boxed as in the paper's Figure 11 (Section 5.5), the path driven, numbered sensing
positions with their heading (one label per spot), a scale bar, and a legend below the axes. Equal
aspect, map frame metres (REP 103).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, PathPatch, Rectangle
from matplotlib.path import Path as MplPath
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
from shapely.geometry import Polygon

from hybridmap.map_layers import MapLayers, views_by_spot

COLOURS = {
    "safe_region": "#9ecae1",
    "walls": "black",
    "frontiers": "#d62728",
    "small_obstacles": "#7b3294",
    "path": "#1f77b4",
    "views": "#ff7f0e",
}


def _polygon_path(poly: Polygon) -> MplPath:
    """A matplotlib path of a polygon with its holes (one compound path)."""
    verts, codes = [], []
    for ring in (poly.exterior, *poly.interiors):
        xy = np.asarray(ring.coords)
        verts.append(xy)
        codes += [MplPath.MOVETO] + [MplPath.LINETO] * (len(xy) - 2) + [MplPath.CLOSEPOLY]
    return MplPath(np.vstack(verts), codes)


def _nice_length(span: float) -> float:
    target = max(span / 5.0, 1e-3)
    k = 10.0 ** np.floor(np.log10(target))
    return float(max(m * k for m in (1, 2, 5) if m * k <= target))


def plot_layers(
    ax: Axes,
    layers: MapLayers,
    occupancy: bool = True,
    legend: bool = True,
    scale_bar: bool = True,
    view_labels: bool = True,
) -> list:
    """Draw the map layers on ``ax``; returns the legend handles (one per drawn layer)."""
    handles: list = []
    x0, y0, x1, y1 = layers.bounds()
    span = max(x1 - x0, y1 - y0, 1e-6)
    grid = layers.occupancy
    if occupancy and grid is not None:
        gx0, gy0, gx1, gy1 = grid.extent
        ax.imshow(
            1.0 - grid.probabilities(),
            cmap="gray",
            vmin=0.0,
            vmax=1.0,
            origin="lower",
            extent=(gx0, gx1, gy0, gy1),
            interpolation="nearest",
            zorder=0,
        )
        handles.append(Patch(facecolor="0.5", label="occupancy grid"))
    polys = layers.polygons()
    for poly in polys:
        ax.add_patch(
            PathPatch(
                _polygon_path(poly), facecolor=COLOURS["safe_region"], alpha=0.55, edgecolor="none", zorder=1
            )
        )
    if polys:
        handles.append(Patch(facecolor=COLOURS["safe_region"], alpha=0.55, label="safe region"))
    if len(layers.walls):
        ax.add_collection(LineCollection(layers.walls, colors=COLOURS["walls"], linewidths=2.0, zorder=3))
        handles.append(Line2D([], [], color=COLOURS["walls"], lw=2.0, label="walls (solid edges)"))
    if len(layers.frontiers):
        ax.add_collection(
            LineCollection(
                layers.frontiers, colors=COLOURS["frontiers"], linewidths=1.4, linestyles="--", zorder=3
            )
        )
        handles.append(
            Line2D([], [], color=COLOURS["frontiers"], lw=1.4, ls="--", label="frontiers (free edges)")
        )
    pad = 0.015 * span
    for ob in layers.small_obstacles:
        ax.plot(
            ob[:, 0],
            ob[:, 1],
            color=COLOURS["small_obstacles"],
            lw=1.5,
            marker="." if len(ob) == 1 else "",
            zorder=4,
        )
        lo, hi = ob.min(axis=0) - pad, ob.max(axis=0) + pad
        ax.add_patch(
            Rectangle(lo, *(hi - lo), fill=False, edgecolor=COLOURS["small_obstacles"], lw=1.0, zorder=4)
        )
    if layers.small_obstacles:
        handles.append(
            Line2D(
                [],
                [],
                color=COLOURS["small_obstacles"],
                marker="s",
                mfc="none",
                ls="",
                label="small obstacles",
            )
        )
    if len(layers.path):
        ax.plot(layers.path[:, 0], layers.path[:, 1], color=COLOURS["path"], lw=1.2, zorder=5)
        handles.append(Line2D([], [], color=COLOURS["path"], lw=1.2, label="path driven"))
    if len(layers.views):
        v = layers.views
        ax.scatter(v[:, 0], v[:, 1], s=30, color=COLOURS["views"], edgecolors="k", linewidths=0.5, zorder=6)
        ax.quiver(
            v[:, 0],
            v[:, 1],
            np.cos(v[:, 2]),
            np.sin(v[:, 2]),
            color=COLOURS["views"],
            zorder=6,
            angles="xy",
            scale_units="xy",
            scale=1.0 / (0.05 * span),
            width=0.004,
        )
        if view_labels:  # one label per spot: "3,4" for the views taken there
            for group in views_by_spot(v[:, :2], 0.01 * span):
                text = ",".join(map(str, group))
                ax.annotate(
                    text, v[group[0], :2], xytext=(4, 4), textcoords="offset points", fontsize=8, zorder=7
                )
        handles.append(
            Line2D([], [], color=COLOURS["views"], marker="o", ls="", mec="k", label="sensing positions")
        )
    margin = 0.03 * span
    ax.set_xlim(x0 - margin, x1 + margin)
    ax.set_ylim(y0 - margin, y1 + margin)
    ax.set_aspect("equal")
    ax.set_xlabel(f"x [m] ({layers.frame})")
    ax.set_ylabel("y [m]")
    if scale_bar:
        length = _nice_length(x1 - x0 if x1 > x0 else span)
        ax.add_artist(
            AnchoredSizeBar(
                ax.transData,
                length,
                f"{length:g} m",
                "lower right",
                pad=0.5,
                frameon=True,
                size_vertical=0.004 * span,
            )
        )
    if legend and handles:  # below the axes and their x label, off the map, at any aspect ratio
        ax.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, 0.0),
            borderaxespad=3.5,  # font sizes below the axes: clear of the tick labels and the x label
            ncol=min(3, len(handles)),
            fontsize=8,
            frameon=False,
        )
    return handles


def render_png(
    path: str | Path,
    layers: MapLayers,
    dpi: int = 150,
    figsize: tuple[float, float] = (8.0, 8.0),
    title: str | None = None,
) -> Path:
    """Write a PNG picture of the map (see the module docstring); returns the path."""
    fig = Figure(figsize=figsize, dpi=dpi)
    ax = fig.add_subplot(1, 1, 1)
    plot_layers(ax, layers)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, format="png")
    return path
