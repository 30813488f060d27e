"""The exploration report's sections on the runs of its CSV: the goal checked, the strategy tables, per
plan, every strategy against nearest frontier, where NBV loses, the lambda sweep's sentences and the
page's opening sentences (machines, code versions, what was not run)."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
from exploration_runs import BUILDINGS
from exploration_stats import (
    _median_of,
    _plan_median,
    _plans_by_area,
    completed,
    over,
    over_aligned,
    path_ratios,
    path_to,
    ratio_interval,
    touched,
)
from exploration_strategies import BEFORE_GUARD_TOLERANCE, NOTRACK, STRATEGIES, SWEEP_TOL, frontier_for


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
        "most 0.75x at 95 %). *All plans*: per plan the median over the seeds both were run on (the same "
        "starts: a variant run on seeds 1-3 against frontier's seeds 1-3), a seed that never reached the "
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
            "  Resampling the seeds of every plan (bootstrap, 2000 draws, the same seeds for both "
            "strategies: a seed is one start), the first figure lies between "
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


def _path_measure(rows: list[dict], strategies: list[str]) -> str:
    """How the path to 90 % and 95 % is read, and how far the curves of ``strategies`` fall short of the
    path driven: rows recorded before the curve took the true path driven (``ExplorationStep.travelled``)
    summed the straight lines between sensing positions, which cut the bends of the legs."""
    groups = [(s, {s}) for s in strategies]
    # the variants, paired against these bases, by the base they differ from
    others = {r["strategy"] for r in rows} - set(strategies)
    for base, label in (("nbv", "the NBV variants"), ("frontier", "the frontier variants")):
        groups.append((label, {s for s in others if s.startswith(base)}))
    cells = []
    for label, names in groups:
        done = [r for r in rows if r["strategy"] in names and completed(r) and float(r["path_m"]) > 0]
        short = [1.0 - json.loads(r["curve"])[-1][0] / float(r["path_m"]) for r in done if r.get("curve")]
        if short:
            cells.append(f"{round(100 * np.median(short), 1) + 0.0:.1f} % ({label})")  # no -0.0
    text = (
        "Path to 90 % and 95 %: the path at the first sensing operation whose coverage is at or over it "
        "(no interpolation), read off the run's coverage curve, whose path is the true path driven "
        "(`ExplorationStep.travelled`); rows recorded before it was summed the straight lines between "
        "sensing positions, short of the path driven where a leg bends round a corner"
    )
    if cells:
        text += (
            ": over the runs that ended complete (sensed after their last leg), the last point of the curve "
            f"lies short of the path driven by a median {', '.join(cells)} (0 for a row recorded since)"
        )
    # views to 90 % and 95 % count the curve's points: rows recorded before it had one per sensing
    # operation also had one for every plan made again from the same view (a leg the guard refused); over
    # every row, as the shortfall above: the variants' were all recorded before
    runs = [r for r in rows if r.get("curve") and r.get("views")]
    extra = sum(len(json.loads(r["curve"])) > int(r["views"]) for r in runs)
    if extra:
        text += (
            f". Views to 90 % and 95 % count the curve's points, one per sensing operation; in {extra} of "
            f"these {len(runs)} runs the curve holds more points than sensing operations (rows recorded "
            "before: a point also for every plan made again from one view, after a leg the leg guard "
            "refused), and their views to 90 % and 95 % may count more than were made"
        )
    return text + "."


def _aligned_cells(runs: list[dict]) -> tuple[str, str]:
    """(median / max outside after the rigid fit, runs over 0.5 % after it) of the rows that have it."""
    vals = [float(r["outside_aligned"]) for r in runs if over_aligned(r) is not None]
    if not vals:
        return "-", "-"
    n = f" (of {len(vals)})" if len(vals) < len(runs) else ""
    return f"{100 * np.median(vals):.2f} / {100 * max(vals):.1f} %", f"{sum(v > 0.005 for v in vals)}{n}"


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
