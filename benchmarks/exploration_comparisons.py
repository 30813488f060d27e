"""The exploration report's run-by-run sections: each opt-in variant against its base, the same runs
made on another machine (the noise floor) and the same runs made with the previous code."""

from __future__ import annotations

import numpy as np
from exploration_stats import (
    _by_strategy,
    _matched,
    _pair_counts,
    _pair_path_ratio,
    _pair_whole_path_ratio,
    contacts,
    odometry_only,
    over,
    over_aligned,
    reached,
    run_key,
    same_machine,
    touched,
    views,
)
from exploration_strategies import PAIRED, VARIANT_NOTES
from exploration_tables import _ratio_cell


def _variant_notes(strategies: set[str]) -> str:
    """The notes of :data:`VARIANT_NOTES` whose suffix ends one of ``strategies``, joined."""
    return (
        "; ".join(f"`{k}`: {v}" for k, v in VARIANT_NOTES.items() if any(s.endswith(k) for s in strategies))
        + "."
    )


def _paired(rows: list[dict]) -> list[str]:
    """Each opt-in variant against its base strategy, run by run (same plan, same seed: same start and
    noise): the path to 95 % summed over the runs where both reached it, how many reached it, the
    sensing operations, the runs over 0.5 % outside and with contact."""
    by = {run_key(r): r for r in rows}
    out = [
        "",
        "## Opt-in variants, run by run",
        "",
        "Each variant against the strategy it differs from by one option, over the runs both have (same "
        "plan and seed: the same start pose and odometry noise until their decisions part). *Path to 95 %*: "
        "the sum over the runs where both reached 95 %, variant over base. "
        + _variant_notes({r["strategy"] for r in rows})
        + " "
        "*After the fit*: the runs over 0.5 % once the map is moved by the rigid fit of its trajectory "
        "onto the truth (pairs with the column on both sides). "
        "Only runs made on the same machine are paired (the CSV's `machine` column; see the last section "
        "for why); *runs* says how many pairs were left out for that, and *each across two machines* "
        "marks a variant made only on another machine than its base, paired anyway: a difference within "
        "that section's noise is no measured effect. *Whole path*: the path of the whole run, summed over "
        "the pairs where both ended with exploration complete, variant over base. "
        "*Odometry only*: the keyframes that neither ALIGN, a scan link nor a turn measurement placed, "
        "summed over the pairs with the column on both sides (since session 20).",
        "",
        "| variant | base | runs | path to 95 % | reached 95 % | sensing operations | runs > 0.5 % | "
        "after the fit | runs with contact | whole path | odometry only |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    header = len(out)
    for variant, base in PAIRED.items():
        every = [
            (by[(w, base, seed)], r)
            for (w, s, seed), r in by.items()
            if s == variant and (w, base, seed) in by
        ]
        pairs = [(a, b) for a, b in every if same_machine(a, b)]
        left_out = f" ({len(every) - len(pairs)} left out)" if len(every) > len(pairs) else ""
        # a variant made only on another machine than its base: paired anyway, and said so
        if not pairs and every:
            pairs, left_out = every, " (each across two machines)"
        if not pairs:
            continue
        ratio, _ = _pair_path_ratio(pairs)
        counts = " | ".join(_pair_counts(f, pairs) for f in (reached, views, over))
        fitted = [(a, b) for a, b in pairs if over_aligned(a) is not None and over_aligned(b) is not None]
        aligned = _pair_counts(over_aligned, fitted) + (
            f" (of {len(fitted)})" if len(fitted) < len(pairs) else ""
        )
        counted = [(a, b) for a, b in pairs if odometry_only(a) is not None and odometry_only(b) is not None]
        cells = (
            f"{counts} | {aligned if fitted else '-'} | {_pair_counts(touched, pairs)} | "
            f"{_pair_whole_path_ratio(pairs)} | {_pair_counts(odometry_only, counted) if counted else '-'}"
        )
        out.append(f"| {variant} | {base} | {len(pairs)}{left_out} | {ratio} | {cells} |")
    return out if len(out) > header else []


def _rerun(rows: list[dict], original: list[dict], name: str) -> list[str]:
    """``rows``: runs (plan, strategy, seed) of the same code made on another machine, against the
    ``original`` rows of the report's CSV: how many came out the same, and how far the others moved.
    A run is reproducible on one machine, but floating-point results differ in their last bits between
    machines (instruction sets, library builds); an exploration is chaotic, so one near tie decided the
    other way parts the two runs for good.  This is the noise floor of any run-by-run comparison."""
    pairs = [(a, b) for b, a in _matched(rows, original)]
    if not pairs:
        return []
    out = [
        "",
        "## The same runs on another machine",
        "",
        f"`{name}` holds the same runs (plan, strategy, seed) of the same code made on another machine. "
        "*Same*: identical coverage curves. *Path to 95 %*: the sum over the runs where both reached 95 %, "
        "the other machine's over this CSV's, and the median and largest change of a single run; the "
        "counts go from this CSV to the other. A run is reproducible on one machine, but floating-point "
        "results differ in their last bits between machines, and an exploration is chaotic: one near tie "
        "decided the other way parts two runs for good. A run-by-run difference between two variants "
        "smaller than this is not a measured effect.",
        "",
        "| strategy | runs | same | path to 95 % | single run: median / largest change | reached 95 % | "
        "runs > 0.5 % | runs with contact |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s, ps, same in _by_strategy(pairs):
        ratio, both = _pair_path_ratio(ps)
        rel = [abs(y - x) / x for x, y in both if x > 0]
        change = f"{100 * np.median(rel):.0f} / {100 * max(rel):.0f} %" if rel else "-"
        counts = " | ".join(_pair_counts(f, ps) for f in (reached, over, touched))
        out.append(f"| {s} | {len(ps)} | {same} | {ratio} | {change} | {counts} |")
    plans = sorted({r["world"] for r in rows if r["strategy"] == "frontier"})
    both_have = {r["strategy"] for r in rows} & {r["strategy"] for r in original}
    others = sorted(both_have - {"frontier"}) if plans and "frontier" in both_have else []
    if others:
        out += [
            "",
            f"The goal's figure, machine by machine, over the {len(plans)} plans and the seeds of `{name}`: "
            "the path to 95 % over nearest frontier's on the median plan (unreached counted infinite).",
            "",
            f"| strategy | this CSV | `{name}` |",
            "|---|---|---|",
        ]
        keys = {run_key(r) for r in rows}
        same_runs = [r for r in original if run_key(r) in keys]  # this CSV's runs that the other has
        for s in others:
            here = _ratio_cell(same_runs, plans, s, 95, strict=False)
            there = _ratio_cell(rows, plans, s, 95, strict=False)
            out.append(f"| {s} | {here} | {there} |")
    return out


def _previous(rows: list[dict], current: list[dict], name: str) -> list[str]:
    """``rows``: the same runs (plan, strategy, seed) made with earlier code, against the ``current``
    rows of the report's CSV, paired only where both were made on the same machine (so that what differs
    is the code): how many came out the same, the summed path to 95 % and the safety counts, earlier ->
    now.  A change of the code parts most runs (an exploration is chaotic), so single runs say little;
    the sums and counts over many runs are the measurement."""
    every = _matched(rows, current)
    pairs = [(a, b) for a, b in every if a.get("machine") and same_machine(a, b)]
    if not pairs:
        return []
    out = [
        "",
        "## Against the previous code",
        "",
        f"`{name}` holds runs of the previous code; each run of this CSV is paired with the one of the same "
        f"plan, strategy and seed made on the same machine ({len(every) - len(pairs)} made on another "
        "machine left out). *Same*: identical coverage curves. *Path to 95 %*: the sum over the runs where "
        "both reached 95 %, now over before. Counts go from the previous code to this one.",
        "",
        "| strategy | runs | same | path to 95 % | reached 95 % | runs > 0.5 % | runs with contact | "
        "contacts |",
        "|---|---|---|---|---|---|---|---|",
    ]
    unchanged = []
    for s, ps, same in _by_strategy(pairs):
        if same == len(ps):  # the same rows in both files: runs not made again
            unchanged.append(s)
            continue
        ratio, _ = _pair_path_ratio(ps)
        counts = " | ".join(_pair_counts(f, ps) for f in (reached, over, touched, contacts))
        out.append(f"| {s} | {len(ps)} | {same} | {ratio} | {counts} |")
    if out[-1].startswith("|---"):  # every strategy left out: no table
        del out[-3:]
    if unchanged:
        out += ["", f"Left out, every run the same in both files (not made again): {', '.join(unchanged)}."]
    return out
