"""The exploration report's figures: coverage against path length per plan, and each strategy's path to
95 % against nearest frontier's, plan by plan."""

from __future__ import annotations

import json

import numpy as np
from exploration_bound import _bound_rows
from exploration_stats import _plans_by_area, median_curve, path_ratios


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
