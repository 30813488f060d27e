"""Statistics over the exploration benchmark's CSV rows: a run's tests (reached 95 %, over 0.5 % outside,
contact), medians per plan, the path to 95 % against nearest frontier's by the goal's rule and its
bootstrap interval, and runs paired across strategies and CSVs."""

from __future__ import annotations

import warnings

import numpy as np
from exploration_strategies import frontier_for


def _plans_by_area(rows: list[dict]) -> tuple[list[str], dict[str, float]]:
    """The plans of ``rows``, smallest first, and their areas (m²)."""
    area = {r["world"]: float(r["area_m2"]) for r in rows}
    return sorted(area, key=area.get), area


def _plan_median(rows: list[dict], plan: str, strategy: str, key: str) -> tuple[float, int, int]:
    """Median of ``key`` over the runs of ``strategy`` on ``plan`` that have it, how many have it, and how
    many runs there are."""
    runs = [r for r in rows if r["world"] == plan and r["strategy"] == strategy]
    return (*_median_of(runs, key), len(runs))


def _median_of(runs: list[dict], key: str) -> tuple[float, int]:
    """Median of ``key`` over the runs that have it (NaN when none does), and how many have it."""
    v = [float(r[key]) for r in runs if r.get(key) not in ("", None)]
    return (float(np.median(v)), len(v)) if v else (float("nan"), 0)


def _path_of(r: dict, goal: int) -> float:
    """A run's path to ``goal`` % coverage, infinite where it never reached it."""
    return float(r[f"path_to_{goal}"]) if r[f"path_to_{goal}"] != "" else np.inf


def seed_paths(rows: list[dict], plan: str, strategy: str, goal: int) -> np.ndarray:
    """The path to ``goal`` % coverage of every seed of ``strategy`` on ``plan``, infinite for a seed
    that never reached it."""
    return np.array([_path_of(r, goal) for r in rows if r["world"] == plan and r["strategy"] == strategy])


def shared_seed_paths(
    rows: list[dict], plan: str, strategy: str, other: str, goal: int
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`seed_paths` of ``strategy`` and ``other`` on ``plan`` over the seeds both were run on, in
    seed order: the same starts (a seed sets the start pose and the noise), so that a strategy run on
    seeds 1-3 is not set against frontier's median over seeds 1-6."""
    runs = [r for r in rows if r["world"] == plan]
    mine = {r["seed"]: r for r in runs if r["strategy"] == strategy}
    theirs = {r["seed"]: r for r in runs if r["strategy"] == other}
    common = sorted(mine.keys() & theirs.keys(), key=str)
    return tuple(np.array([_path_of(by[k], goal) for k in common]) for by in (mine, theirs))


def path_to(rows: list[dict], plan: str, strategy: str, goal: int) -> float:
    """Median over seeds of the path to ``goal`` % coverage, a seed that never reached it counting as
    infinite (NaN when the strategy has no run on the plan)."""
    v = seed_paths(rows, plan, strategy, goal)
    return float(np.median(v)) if len(v) else float("nan")


def path_ratios(rows: list[dict], plans: list[str], strategy: str, goal: int, strict: bool) -> list[float]:
    """Per plan, ``strategy``'s path to ``goal`` % over nearest frontier's (see :func:`path_to`), each the
    median over the seeds both were run on (:func:`shared_seed_paths`)."""
    out = []
    for w in plans:
        v, u = shared_seed_paths(rows, w, strategy, frontier_for(strategy), goal)
        if not len(v):
            continue
        a, b = float(np.median(v)), float(np.median(u))
        if np.isinf(a) and np.isinf(b):
            continue
        if strict and not (np.isfinite(a) and np.isfinite(b)):
            continue
        if a == b:  # a tie, also where both reach the goal with the first scan (no path at all)
            out.append(1.0)
        elif b == 0.0:
            out.append(float("inf"))
        else:
            out.append(0.0 if np.isinf(b) else float(a / b))
    return out


def _plan_ratio(a: np.ndarray, b: np.ndarray, strict: bool) -> np.ndarray:
    """:func:`path_ratios`' rule, element-wise: ``strategy``'s median path ``a`` over frontier's ``b``
    (infinite where never reached), NaN where the plan does not count."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(np.isinf(b), 0.0, a / b)
    r = np.where(b == 0.0, np.inf, r)
    r = np.where(a == b, 1.0, r)
    r = np.where(np.isinf(a) & np.isinf(b), np.nan, r)
    if strict:
        r = np.where(np.isfinite(a) & np.isfinite(b), r, np.nan)
    return r


def ratio_interval(
    rows: list[dict], plans: list[str], strategy: str, goal: int, strict: bool, n: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """How far the median-plan ratio of :func:`path_ratios` rests on the seeds drawn: the seeds of every
    plan (those both were run on, :func:`shared_seed_paths`) are resampled with replacement (bootstrap,
    ``n`` draws), the ratio recomputed. A seed is one start pose for both strategies, so a draw takes the
    same seeds for both (a paired bootstrap: the spread of the starts is common to the two and not counted
    twice). Returns the ratio's 5th and 95th percentiles and the share of draws at or under 0.75 (the
    issue's goal)."""
    rng = np.random.default_rng(seed)
    per_plan = []
    for w in plans:
        both = shared_seed_paths(rows, w, strategy, frontier_for(strategy), goal)
        if len(both[0]):
            pick = rng.integers(0, len(both[0]), (n, len(both[0])))
            meds = [np.median(v[pick], axis=1) for v in both]
            per_plan.append(_plan_ratio(meds[0], meds[1], strict))
    if not per_plan:
        return float("nan"), float("nan"), float("nan")
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a draw where no plan has a finite ratio: NaN
        ratio = np.nanmedian(np.array(per_plan), axis=0)
    ratio = ratio[~np.isnan(ratio)]
    if not ratio.size:  # no draw with a plan that counts (say, neither ever reached the goal)
        return float("nan"), float("nan"), float("nan")
    lo, hi = np.percentile(ratio, [5, 95], method="inverted_cdf")  # no interpolation: ratios may be inf
    return float(lo), float(hi), float(np.mean(ratio <= 0.75))


def reached(r: dict) -> bool:
    """The run reached 95 % coverage."""
    return r["path_to_95"] != ""


def views(r: dict) -> int:
    return int(r["views"])


def over(r: dict) -> bool:
    """The run's safe region lies more than 0.5 % outside the true free space (the run issue's limit)."""
    return float(r["outside_fraction"]) > 0.005


def over_aligned(r: dict) -> bool | None:
    """:func:`over` once the map is moved by the rigid fit of its trajectory onto the truth; None for a
    row written before the column existed."""
    v = r.get("outside_aligned")
    return None if v in ("", None) else float(v) > 0.005


def odometry_only(r: dict) -> int | None:
    """The run's keyframes placed by the odometry alone; None for a row written before the column."""
    v = r.get("odometry_only")
    return None if v in ("", None) else int(v)


def touched(r: dict) -> bool:
    """The robot touched a wall in the run."""
    return int(r.get("collisions") or 0) > 0


def _pair_path_ratio(pairs: list[tuple[dict, dict]]) -> tuple[str, list[tuple[float, float]]]:
    """Over the pairs ``(first, second)`` where both reached 95 %: the second's summed path to 95 % over
    the first's (a table cell), and those paths."""
    both = [(float(a["path_to_95"]), float(b["path_to_95"])) for a, b in pairs if reached(a) and reached(b)]
    first = sum(x for x, _ in both)
    cell = f"{sum(y for _, y in both) / first:.2f}x ({len(both)} runs)" if first > 0 else "-"
    return cell, both


def completed(r: dict) -> bool:
    """The run ended with exploration complete (Section 4.4's test), not at a limit or stuck."""
    return str(r.get("termination", "")).startswith("complete")


def _pair_whole_path_ratio(pairs: list[tuple[dict, dict]]) -> str:
    """Over the pairs where both runs ended complete: the second's summed whole path over the first's."""
    both = [(float(a["path_m"]), float(b["path_m"])) for a, b in pairs if completed(a) and completed(b)]
    first = sum(x for x, _ in both)
    return f"{sum(y for _, y in both) / first:.2f}x ({len(both)} runs)" if first > 0 else "-"


def _pair_counts(f, pairs: list[tuple[dict, dict]]) -> str:
    """``first -> second``: how many runs of each side of the pairs ``f`` holds for (or their sum)."""
    return f"{sum(f(a) for a, _ in pairs)} -> {sum(f(b) for _, b in pairs)}"


def run_key(r: dict) -> tuple[str, str, str]:
    """What identifies a run across CSVs: plan, strategy, seed."""
    return r["world"], r["strategy"], r["seed"]


def same_machine(a: dict, b: dict) -> bool:
    """Both runs were made on one machine (rows without the column count as one unknown machine)."""
    return (a.get("machine") or "?") == (b.get("machine") or "?")


def _matched(first: list[dict], second: list[dict]) -> list[tuple[dict, dict]]:
    """``(a, b)``: every run ``b`` of ``second`` with the run ``a`` of ``first`` that has its key, in the
    order of ``second``."""
    by = {run_key(r): r for r in first}
    return [(by[k], r) for r in second if (k := run_key(r)) in by]


def _by_strategy(pairs: list[tuple[dict, dict]]):
    """The pairs of each strategy, strategies in name order, with how many have identical curves."""
    for s in sorted({a["strategy"] for a, _ in pairs}):
        ps = [(a, b) for a, b in pairs if a["strategy"] == s]
        yield s, ps, sum(a["curve"] == b["curve"] for a, b in ps)


def contacts(r: dict) -> int:
    """How many times the robot touched a wall in the run."""
    return int(r.get("collisions") or 0)


def median_curve(curves: list[np.ndarray], grid: np.ndarray) -> np.ndarray:
    """Median over runs of coverage against path length on ``grid`` (each run's coverage is a step
    function of its path; beyond a run's end it keeps its final coverage)."""
    at = [c[np.clip(np.searchsorted(c[:, 0], grid, side="right") - 1, 0, None), 1] for c in curves if len(c)]
    return np.median(np.array(at), axis=0) if at else np.full(grid.shape, np.nan)


def _median_plan_figure(
    rows: list[dict], plans: list[str], strategy: str
) -> tuple[float, int, float, float, float]:
    """The goal's figure for ``strategy`` against frontier (median plan, unreached infinite): the median,
    the number of plans, and the bootstrap's interval and share of draws at or under 0.75x."""
    r = path_ratios(rows, plans, strategy, 95, strict=False)
    return (float(np.median(r)), len(r), *ratio_interval(rows, plans, strategy, 95, strict=False))
