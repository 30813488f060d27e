"""The path to 95 % with the map known (``known_map_bound.py``'s CSV) in the exploration report: its rows
as strategies beside the runs', the summary's sentence and the section *With the map known*."""

from __future__ import annotations

from collections import Counter

import numpy as np
from exploration_stats import _median_plan_figure, _plan_ratio, path_to

#: known_map_bound.py's eq. 1 lambdas (1/m), in the order of its CSV's ``greedy_paths`` column
BOUND_LAMBDAS = (0.25, 0.5, 1.0, 2.0)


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
        verdict = (
            "the goal's 0.75x is what eq. 1 does with nothing left to estimate"
            if eq1 <= 0.75
            else "even eq. 1 with nothing left to estimate falls short of the goal's 0.75x"
        )
        text += (
            f", and the paper's own rule, eq. 1 at lambda 0.5 /m, in {eq1:.2f}x (bootstrap {lo:.2f}x-"
            f"{hi:.2f}x): {verdict}"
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
            "estimate: the goal asks the exploring robot to match it, or to beat it where it is over 0.75x.",
        ]
    return out
