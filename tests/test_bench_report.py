"""The exploration benchmark's report (benchmarks/exploration_report.py and the modules beside it, loaded
through benchmarks/bench_exploration.py): runs are paired only when made on the same machine, and the same
runs made on two machines are compared.  Rows are written by hand here: the report's arithmetic, not an
exploration, is under test."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from bench_modules import load_benchmark

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent


@pytest.fixture(scope="module")
def bench():
    return load_benchmark("bench_exploration")


def _row(world, strategy, seed, path95, machine, views=10, outside=0.001, collisions=0, curve=None):
    return {
        "world": world,
        "area_m2": "50.0",
        "strategy": strategy,
        "seed": str(seed),
        "views": str(views),
        "path_to_95": "" if path95 is None else str(path95),
        "outside_fraction": str(outside),
        "collisions": str(collisions),
        "curve": json.dumps(curve or [[0.0, 0.5], [path95 or 9.0, 0.96]]),
        "machine": machine,
    }


def test_machine_id_is_a_stable_short_fingerprint(bench, monkeypatch):
    a = bench.machine_id()
    assert a == bench.machine_id() and re.fullmatch(r"[0-9a-f]{10}", a)
    # the same in another process: rows written by the benchmark's workers pair with the report's (a
    # fingerprint of Python's salted str hash would differ from one process to the next)
    code = f"import sys; sys.path.insert(0, {str(TESTS)!r}); from bench_modules import load_benchmark; "
    code += "print(load_benchmark('bench_exploration').machine_id())"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.strip() == a
    # and it changes with the numeric libraries' versions, which decide the floating point as the CPU does
    monkeypatch.setattr(np, "__version__", "0.0.0-not-this-one")
    assert bench.machine_id() != a


def test_variants_pair_only_with_bases_from_the_same_machine(bench):
    rows = [
        _row("p", "nbv_pg_gtol0", 1, 10.0, "m1"),
        _row("p", "nbv_pg_exhaust", 1, 8.0, "m1"),
        _row("p", "nbv_pg_gtol0", 2, 10.0, "m2"),
        _row("p", "nbv_pg_exhaust", 2, 20.0, "m1"),  # base made elsewhere: left out
    ]
    line = next(x for x in bench._paired(rows) if x.startswith("| nbv_pg_exhaust "))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[2] == "1 (1 left out)"
    assert cells[3] == "0.80x (1 runs)"  # 8 / 10, the other machine's 20 m not counted


def test_a_variant_made_only_on_another_machine_is_paired_and_marked(bench):
    rows = [
        _row("p", "nbv_pg_gtol0", 1, 10.0, "m1"),
        _row("p", "nbv_pg_gtol0", 2, 10.0, "m1"),
        _row("p", "nbv_pg_exhaust", 1, 9.0, "m2"),
        _row("p", "nbv_pg_exhaust", 2, 12.0, "m2"),
    ]
    line = next(x for x in bench._paired(rows) if x.startswith("| nbv_pg_exhaust "))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[2] == "2 (each across two machines)"
    assert cells[3] == "1.05x (2 runs)"  # (9 + 12) / (10 + 10)


def test_pairing_is_shown_for_a_single_variant(bench):
    rows = [_row("p", "frontier_gtol0", 1, 10.0, "m"), _row("p", "frontier_exhaust", 1, 12.0, "m")]
    lines = bench._paired(rows)
    assert any(x.startswith("| frontier_exhaust | frontier_gtol0 | 1 | 1.20x") for x in lines)


def test_the_same_runs_on_two_machines_are_compared(bench):
    here = [
        _row("p", "frontier", 1, 10.0, "a", curve=[[0.0, 0.5], [10.0, 0.96]]),
        _row("p", "nbv_pg", 1, 8.0, "a", curve=[[0.0, 0.5], [8.0, 0.96]]),
        _row("q", "frontier", 1, 10.0, "a", curve=[[0.0, 0.5], [10.0, 0.96]]),
        _row("q", "nbv_pg", 1, 12.0, "a", curve=[[0.0, 0.5], [12.0, 0.96]]),
    ]
    there = [dict(r, machine="b") for r in here]
    there[1] = _row("p", "nbv_pg", 1, 6.0, "b", outside=0.01, curve=[[0.0, 0.5], [6.0, 0.96]])
    lines = bench._rerun(there, here, "other.csv")
    frontier = next(x for x in lines if x.startswith("| frontier | 2 |"))
    assert frontier.split("|")[3].strip() == "2"  # both curves identical
    nbv = [c.strip() for c in next(x for x in lines if x.startswith("| nbv_pg | 2 |")).strip("|").split("|")]
    assert nbv[2] == "1"  # one of the two runs moved
    assert nbv[3] == "0.90x (2 runs)"  # (6 + 12) / (8 + 12)
    assert nbv[4] == "12 / 25 %"  # |6 - 8| / 8 = 25 %, median with the unchanged run 12.5 %
    assert nbv[6] == "0 -> 1"  # runs over 0.5 % outside, this CSV -> the other
    # the goal's figure on each machine: per plan 0.8 and 1.2 here (median 1.00), 0.6 and 1.2 there
    goal = next(x for x in lines if x.startswith("| nbv_pg | 1.00x"))
    assert "0.90x (2 plans, shorter on 1)" in goal
    # seeds this CSV has and the other does not are left out of the comparison of the goal's figure
    extra = [
        _row(w, s, k, 1.0 if s == "nbv_pg" else 10.0, "a")
        for w in "pq"
        for s in ("nbv_pg", "frontier")
        for k in (2, 3)
    ]
    lines = bench._rerun(there, here + extra, "other.csv")
    assert any(x.startswith("| nbv_pg | 1.00x") for x in lines)


def test_a_csv_without_the_machine_column_still_pairs(bench, tmp_path):
    """A CSV without the machine column (written before it existed) is still read and paired."""
    path = tmp_path / "old.csv"
    rows = [_row("p", "nbv_pg_gtol0", 1, 10.0, ""), _row("p", "nbv_pg_exhaust", 1, 9.0, "")]
    fields = [f for f in rows[0] if f != "machine"]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fields, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    with path.open() as f:
        read = list(csv.DictReader(f))
    line = next(x for x in bench._paired(read) if x.startswith("| nbv_pg_exhaust "))
    assert "0.90x (1 runs)" in line


def test_previous_code_is_compared_run_by_run_on_one_machine(bench):
    before = [
        _row("p", "nbv_pg", 1, 10.0, "m1", collisions=2),
        _row("p", "nbv_pg", 2, 20.0, "m1", outside=0.02),
        _row("p", "nbv_pg", 3, 30.0, "m2", collisions=5),  # made on another machine: left out
    ]
    now = [
        _row("p", "nbv_pg", 1, 9.0, "m1"),
        _row("p", "nbv_pg", 2, 18.0, "m1"),
        _row("p", "nbv_pg", 3, 60.0, "m1"),
    ]
    lines = bench._previous(before, now, "old.csv")
    assert any("1 made on another machine left out" in x for x in lines)
    cells = [c.strip() for c in next(x for x in lines if x.startswith("| nbv_pg ")).strip("|").split("|")]
    assert cells[1:] == ["2", "0", "0.90x (2 runs)", "2 -> 2", "1 -> 0", "1 -> 0", "2 -> 0"]
    assert bench._previous(before, [_row("q", "nbv_pg", 1, 9.0, "m1")], "old.csv") == []


def test_strategies_whose_runs_were_not_made_again_are_left_out_of_the_comparison(bench):
    before = [_row("p", "nbv_pg", 1, 10.0, "m1"), _row("p", "nbv_pg_tour", 1, 12.0, "m1")]
    now = [_row("p", "nbv_pg", 1, 9.0, "m1"), _row("p", "nbv_pg_tour", 1, 12.0, "m1")]
    lines = bench._previous(before, now, "old.csv")
    assert any(x.startswith("| nbv_pg ") for x in lines)
    assert not any(x.startswith("| nbv_pg_tour ") for x in lines)
    assert lines[-1] == "Left out, every run the same in both files (not made again): nbv_pg_tour."


def test_variants_measured_before_the_guard_tolerance_pair_with_the_base_as_it_was(bench):
    """Every variant was measured with [run] guard_tolerance 0: it is defined with it and paired with
    the base strategy with it; the bases without it are paired with the bases. Every one of them was
    measured before session 31's fixes: the bases they are paired with are the bases as session 27 made
    them (``*_s27``, the same options), which are paired with today's."""
    assert bench.PAIRED["nbv_pg_tour"] == "nbv_pg_gtol0" and bench.PAIRED["frontier_gate"] == "frontier_gtol0"
    assert bench.PAIRED["nbv_pg_gtol0"] == "nbv_pg_s27" and bench.PAIRED["frontier_gtol0"] == "frontier_s27"
    then = {old: base for base, old in bench.BEFORE_S31.items()}
    for old, base in then.items():
        assert bench.PAIRED[old] == base and bench.STRATEGIES_ALL[old] == bench.STRATEGIES[base]
        assert bench.frontier_for(old) == "frontier_s27" and bench.frontier_for(base) == "frontier"
    assert bench.frontier_for("nbv_pg_spiralgain") == "frontier_s27"
    today = {v: "mapping.spiral_bounds_extension=true" for v in bench.SPIRAL_GUARD.values()}
    today.update({v: "slam.relocalise_gate_sigma=4" for v in bench.RELOC_GATE.values()})
    today.update({v: "slam.relocalise_position_gate_sigma=3" for v in bench.RELOC_XY.values()})
    for scale in (1, 4):
        names = (f"nbv_pg_linkcov{scale}", f"frontier_linkcov{scale}")
        today.update({v: f"slam.scan_link_covariance_scale={scale}" for v in names})
    since_s31 = {"nbv_pg_reverse": "run.back_off=reverse", "frontier_reverse": "run.back_off=reverse"}
    assert {**today, **since_s31} == bench.TODAY_OPTION
    for variant, option in since_s31.items():  # measured since session 31: against today's bases
        base = bench.PAIRED[variant]
        assert base in bench.STRATEGIES and bench.STRATEGIES_ALL[variant] == [*bench.STRATEGIES[base], option]
    today.update({v: bench.SPIRAL_GAIN_OPTION for v in bench.SPIRAL_GAIN.values()})
    for variant, paired in bench.PAIRED.items():
        if variant in then or variant in since_s31:
            continue
        options = bench.STRATEGIES_ALL[variant]
        assert paired not in bench.STRATEGIES, variant  # nothing measured before is set against today's
        base = then.get(paired, paired)  # the options of the runs it is set against
        if variant in ("nbv_pg_linkcov1", "frontier_linkcov1"):  # against the default made beside it
            assert paired == variant.replace("linkcov1", "linkcov4")
            base_options = bench.STRATEGIES_ALL[base]
            assert options[:-1] == base_options[:-1] and options[-1] != base_options[-1]
            continue
        if variant in today:  # measured with today's defaults: against today's bases, one option apart
            assert base in bench.STRATEGIES and options == [*bench.STRATEGIES[base], today[variant]]
            continue
        if variant in bench.PAIRED_SINCE_GUARD_TOLERANCE or variant in bench.PAIRED_SINCE_S27:
            # measured without the guard on the tracking scans (sessions 24-27): against the bases then
            assert base in bench.NOTRACK.values() and "run.guard_tolerance=0" not in options
            assert set(bench.STRATEGIES_ALL[base]) <= set(options), variant
            continue
        if variant in bench.NOTRACK.values():  # the bases before session 27 against the bases
            assert options == [*bench.STRATEGIES[base], "run.guard_on_track=false"]
            continue
        assert "run.guard_tolerance=0" in options, variant
        if base in bench.STRATEGIES:  # the two bases without the tolerance: that option alone differs
            assert options == [*bench.STRATEGIES[base], "run.guard_tolerance=0", "run.guard_on_track=false"]
        else:
            assert set(bench.STRATEGIES_ALL[base]) <= set(options), variant
    assert not any("guard_" in o for s in ("nbv", "nbv_pg", "frontier") for o in bench.STRATEGIES[s])


def test_strategies_missing_from_the_csv_are_named(bench):
    rows = [_row("p", s, 1, 10.0, "m") for s in bench.STRATEGIES if s != "nbv_pg_zeta"]
    assert "`nbv_pg_zeta`" in bench._missing_strategies(rows)
    assert bench._missing_strategies([*rows, _row("p", "nbv_pg_zeta", 1, 9.0, "m")]) == ""


def _git(*args: str) -> subprocess.CompletedProcess | None:
    """``git -C <repository> args``, or None where there is no git."""
    try:
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, timeout=60)
    except OSError:
        return None


def test_code_id_names_the_commit_the_benchmark_runs(bench):
    code = bench.code_id()
    head = _git("rev-parse", "HEAD")
    if head is None or head.returncode != 0:  # no git, or not a checkout: the benchmark says it does not know
        assert code == "?"
        return
    # `git describe --always` of the checkout the tests run in: the commit (or tag-N-g<commit>), and
    # -dirty exactly when a tracked file differs from it
    described = code.removesuffix("-dirty")
    commit = described.rsplit("-g", 1)[-1]
    assert len(commit) >= 7 and head.stdout.strip().startswith(commit), (code, head.stdout)
    dirty = _git("diff", "--quiet", "HEAD").returncode != 0
    assert code.endswith("-dirty") == dirty, (code, dirty)


def test_strategies_run_with_different_code_are_named(bench):
    rows = [{**_row("p", s, 1, 10.0, "m"), "code": "abc1234"} for s in ("nbv", "frontier")]
    assert bench._codes(rows) == ""  # one version: nothing to say
    rows[1]["code"] = "def5678"
    text = bench._codes([*rows, _row("q", "frontier", 1, 9.0, "m")])
    assert "`nbv` abc1234 (1 runs)" in text and "`frontier` def5678 (1 runs), not recorded (1 runs)" in text


def test_the_goal_figure_gets_a_bootstrap_interval_over_seeds(bench):
    # three plans where nbv_pg is always half of frontier's path: every draw gives 0.5x
    rows = [
        _row(p, s, k, 5.0 if s == "nbv_pg" else 10.0, "m")
        for p in "abc"
        for s in ("nbv_pg", "frontier")
        for k in (1, 2, 3)
    ]
    lo, hi, share = bench.ratio_interval(rows, ["a", "b", "c"], "nbv_pg", 95, strict=False, n=200)
    assert (lo, hi, share) == (0.5, 0.5, 1.0)
    # one plan, one lucky seed of three: the median is 0.5x, but a draw holding the slow seed twice is 2x,
    # and a seed never reaching 95 % (infinite) drawn twice makes the plan a loss
    rows = [_row("a", "frontier", k, 10.0, "m") for k in (1, 2, 3)]
    rows += [
        _row("a", "nbv_pg", 1, 5.0, "m"),
        _row("a", "nbv_pg", 2, 5.0, "m"),
        _row("a", "nbv_pg", 3, None, "m"),
    ]
    assert bench.path_ratios(rows, ["a"], "nbv_pg", 95, strict=False) == [0.5]
    lo, hi, share = bench.ratio_interval(rows, ["a"], "nbv_pg", 95, strict=False, n=2000)
    assert lo == 0.5 and hi == float("inf")
    assert share == pytest.approx(20 / 27, abs=0.05)  # P(at most one of 3 draws is the slow seed)
    # where both must reach it, draws with the slow seed's median infinite drop the plan: no figure
    lo, hi, share = bench.ratio_interval(rows, ["a"], "nbv_pg", 95, strict=True, n=2000)
    assert lo == hi == 0.5 and share == 1.0


def test_the_bootstrap_draws_the_same_starts_for_both_strategies(bench):
    """A seed is one start for both strategies: where NBV's path is 0.8x frontier's on every start, however
    far the starts differ (10, 20, 40 m), every draw gives 0.8x (drawn apart, a draw set the lucky starts of
    one against the long ones of the other: 0.2x to 3.2x)."""
    rows = [_row("a", "frontier", k, p, "m") for k, p in ((1, 10.0), (2, 20.0), (3, 40.0))]
    rows += [_row("a", "nbv_pg", k, 0.8 * p, "m") for k, p in ((1, 10.0), (2, 20.0), (3, 40.0))]
    lo, hi, share = bench.ratio_interval(rows, ["a"], "nbv_pg", 95, strict=False, n=500)
    assert lo == pytest.approx(0.8) and hi == pytest.approx(0.8) and share == 0.0


def test_safety_after_the_rigid_fit_counts_only_rows_that_have_it(bench):
    """Rows written before the outside_aligned column existed are not counted as safe: the cells say how
    many rows carry the figure, and none at all gives '-'."""
    rows = [
        {**_row("p", "nbv_pg", 1, 10.0, "m", outside=0.02), "outside_aligned": "0.001"},
        {**_row("p", "nbv_pg", 2, 10.0, "m", outside=0.03), "outside_aligned": "0.009"},
        _row("p", "nbv_pg", 3, 10.0, "m", outside=0.04),  # an older row
    ]
    assert [bench.over_aligned(r) for r in rows] == [False, True, None]
    assert bench._aligned_cells(rows) == ("0.50 / 0.9 %", "1 (of 2)")
    assert bench._aligned_cells(rows[:2]) == ("0.50 / 0.9 %", "1")
    assert bench._aligned_cells(rows[2:]) == ("-", "-")
    assert "1 of 2 maps lie over 0.5 % outside" in bench._aligned_verdict(rows)
    assert bench._aligned_verdict(rows[2:]) == ""


def test_paired_variants_count_runs_over_the_limit_after_the_fit(bench):
    """The paired table's *after the fit* column counts, base -> variant, the pairs whose maps lie over
    0.5 % outside once moved by the rigid fit; pairs without the column on a side are left out of it."""
    rows = []
    fitted = [(0.006, 0.001), (0.007, 0.008), (0.001, 0.002), (None, 0.009)]
    for seed, (base, variant) in enumerate(fitted, 1):
        for strategy, value in (("nbv_pg_gtol0", base), ("nbv_pg_relink", variant)):
            r = _row("p", strategy, seed, 10.0, "m", outside=0.02)
            r["outside_aligned"] = "" if value is None else str(value)
            rows.append(r)
    line = next(x for x in bench._paired(rows) if x.startswith("| nbv_pg_relink "))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[6] == "4 -> 4"  # in the map frame every run is over
    assert cells[7] == "2 -> 1 (of 3)"
    assert cells[8] == "0 -> 0"


def test_paired_variants_compare_the_whole_path_of_runs_both_completed(bench):
    """The last column: the whole run's path, variant over base, over the pairs both ended complete."""
    rows = []
    for seed, (base, variant, done) in enumerate(
        [(20.0, 15.0, True), (30.0, 27.0, True), (9.0, 99.0, False)], 1
    ):
        for strategy, path in (("nbv_pg_gtol0", base), ("nbv_pg_tour", variant)):
            r = _row("p", strategy, seed, 10.0, "m")
            r["path_m"] = str(path)
            r["termination"] = "complete: no free curve longer than the threshold" if done else "view limit"
            rows.append(r)
    line = next(x for x in bench._paired(rows) if x.startswith("| nbv_pg_tour "))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[9] == "0.84x (2 runs)"  # (15 + 27) / (20 + 30); the third did not end
    assert cells[10] == "-"  # rows written before the odometry-only column


def test_paired_variants_sum_the_odometry_only_keyframes_where_both_have_them(bench):
    rows = []
    for seed, (base, variant) in enumerate([(3, 1), (5, 0), ("", 2)], 1):
        for strategy, count in (("nbv_pg_gtol0", base), ("nbv_pg_legview", variant)):
            r = _row("p", strategy, seed, 10.0, "m")
            r["odometry_only"] = str(count)
            rows.append(r)
    line = next(x for x in bench._paired(rows) if x.startswith("| nbv_pg_legview "))
    assert [c.strip() for c in line.strip("|").split("|")][10] == "8 -> 1"  # the third pair lacks a base


def test_the_known_map_bound_is_set_beside_the_runs_plan_by_plan(bench):
    """known_map_bound.py's rows against frontier and nbv_pg: per plan medians and ratios, and the
    median-plan figure by the goal's rule; a plan the bound has no start on is left out."""
    rows = [
        _row(p, s, k, {"nbv_pg": 8.0, "frontier": 10.0}[s], "m")
        for p in "abc"
        for s in ("nbv_pg", "frontier")
        for k in (1, 2, 3)
    ]
    bound = [
        {
            "world": p,
            "area_m2": "50.0",
            "seed": str(k),
            "method": m,
            "path_to_95": v,
            "greedy_paths": f"{float(v) + 1:.2f} {float(v) + 2:.2f} inf inf",
        }
        for p, v in (("a", "6.0"), ("b", "4.0"))
        for k, m in ((1, "tour"), (2, "greedy_lam0.5"), (3, "greedy_lam1"))
    ]
    text = "\n".join(bench._bound(rows, bound, "bound.csv"))
    assert "| a | 50.0 | 6.0 | 8.0 | 10.0 | 0.60 | 0.80 |" in text
    assert "| b | 50.0 | 4.0 | 8.0 | 10.0 | 0.40 | 0.80 |" in text
    assert "| c |" not in text
    assert "greedy on 4, tour on 2 starts" in text
    assert "`known_map` 0.50x frontier's path to 95 % on the median plan (2 plans" in text
    assert "`nbv_pg` 0.80x" in text
    # eq. 1 alone: lambda 0.5 took 8 and 6 m against frontier's 10 (median plan 0.70x), lambda 1 never
    # reached 95 % (infinite)
    assert "lambda 0.25 /m 0.60x" in text and "lambda 0.5 /m 0.70x" in text
    assert "lambda 1 /m short of 95 % on the median plan" in text


def test_a_variant_measured_before_the_guard_tolerance_is_set_against_the_frontier_runs_of_then(bench):
    rows = [
        _row("a", "frontier", 1, 10.0, "m"),
        _row("a", "frontier_gtol0", 1, 20.0, "m"),
        _row("a", "nbv_pg", 1, 8.0, "m"),
        _row("a", "nbv_pg_tour", 1, 16.0, "m"),
    ]
    assert bench.frontier_for("nbv_pg") == "frontier"
    assert bench.frontier_for("nbv_pg_tour") == "frontier_gtol0"
    assert bench.path_ratios(rows, ["a"], "nbv_pg", 95, strict=False) == [0.8]
    assert bench.path_ratios(rows, ["a"], "nbv_pg_tour", 95, strict=False) == [0.8]  # 16 / 20, not 16 / 10


def test_variants_are_set_against_the_frontier_runs_made_with_the_same_rules(bench):
    """``_spiral`` changes every strategy's safe region: each is set against ``frontier_spiral``; every
    variant measured before the guard on the tracking scans (session 27) against ``frontier_notrack``,
    and run by run against the base as it then was."""
    rows = [
        _row("a", "frontier", 1, 10.0, "m"),
        _row("a", "frontier_notrack", 1, 20.0, "m"),
        _row("a", "frontier_spiral", 1, 40.0, "m"),
        _row("a", "nbv_pg", 1, 8.0, "m"),
        _row("a", "nbv_pg_notrack", 1, 12.0, "m"),
        _row("a", "nbv_pg_spiral", 1, 24.0, "m"),
        _row("a", "nbv_pg_oracle2", 1, 6.0, "m"),
        _row("a", "nbv_pg_s27", 1, 16.0, "m"),
    ]
    assert bench.frontier_for("nbv_pg_spiral") == "frontier_spiral"
    assert bench.frontier_for("frontier_spiral") == "frontier_spiral"
    assert bench.frontier_for("nbv_pg_oracle2") == "frontier_notrack"
    assert bench.frontier_for("nbv_pg_notrack") == "frontier_notrack"
    assert bench.frontier_for("nbv_pg") == "frontier"
    assert bench.frontier_for("nbv_pg_tour") == "frontier_gtol0"  # before session 24: as it was
    assert bench.path_ratios(rows, ["a"], "nbv_pg_spiral", 95, strict=False) == [0.6]  # 24 / 40
    assert bench.path_ratios(rows, ["a"], "nbv_pg_oracle2", 95, strict=False) == [0.3]  # 6 / 20
    lines = bench._paired(rows)
    assert any(x.startswith("| nbv_pg_spiral | nbv_pg_notrack | 1 | 2.00x") for x in lines), lines
    assert any(x.startswith("| nbv_pg_oracle2 | nbv_pg_notrack | 1 | 0.50x") for x in lines), lines
    assert any(x.startswith("| nbv_pg_notrack | nbv_pg_s27 | 1 | 0.75x") for x in lines), lines
    assert any(x.startswith("| nbv_pg_s27 | nbv_pg | 1 | 2.00x") for x in lines), lines


def test_unknown_strategies_are_refused_before_any_run(bench, tmp_path, monkeypatch, capsys):
    argv = ["bench_exploration.py", "--strategies", "frontier,nbv_pg_typo", "--csv", str(tmp_path / "x.csv")]
    monkeypatch.setattr(sys, "argv", [*argv, "--dry-run"])
    with pytest.raises(SystemExit) as e:
        bench.main()
    assert e.value.code == 2 and "unknown nbv_pg_typo" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def _full_row(world, strategy, seed, path95, path90=None, coverage=0.99):
    """A row with every column the report's tables read."""
    r = _row(world, strategy, seed, path95, "m")
    r.update(
        {
            "coverage": str(coverage),
            "coverage_of_component": str(coverage),
            "views_to_95": "" if path95 is None else "7",
            "path_to_90": str(path90 if path90 is not None else (path95 or 20.0) * 0.8),
            "views_to_90": "5",
            "path_m": "30.0",
            "ate_m": "0.01",
            "decision_ms": "20",
            "outside_aligned": "0.001",
            "ate_aligned_m": "0.005",
            "odometry_only": "0",
        }
    )
    return r


def test_the_report_puts_the_issues_four_strategies_first_and_the_variants_apart(bench, tmp_path):
    """The summary table and the figure hold (a)-(d) only; every variant has its own rows, and its
    per-plan path to 95 % counts the seeds that never reached it."""
    paths = {"nbv": 9.0, "nbv_pg": 8.0, "frontier": 10.0, "nbv_no_overlap": 11.0}
    rows = [_full_row(p, s, k, v) for p in "ab" for s, v in paths.items() for k in (1, 2)]
    rows += [_full_row("a", "nbv_pg_tour", 1, 12.0), _full_row("a", "nbv_pg_tour", 2, None, coverage=0.9)]
    csv_path = tmp_path / "runs.csv"
    with csv_path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    assert bench.report(csv_path, out_dir=tmp_path) == 0
    text = (tmp_path / "benchmarks.md").read_text()
    assert (tmp_path / "benchmarks_coverage.png").stat().st_size > 0
    short = text[text.index("## In short") : text.index("## How the runs are made")]
    first = [x for x in short.splitlines() if x.startswith("| (")]
    assert [x.split("`")[1] for x in first] == ["nbv", "nbv_pg", "frontier", "nbv_no_overlap"]
    assert first[1].startswith(
        "| (b) NBV with the pose graph: `nbv_pg` | 0.990 (0.990) | 6.4 (4 reached) | 5 | 8.0 (4 of 4 runs"
    )
    assert "nbv_pg_tour" not in short
    # the goal's figure: nbv_pg 8 m against frontier's 10 m on both plans
    assert "`nbv_pg`: path to 95 % 0.80x frontier's on the median plan" in short
    variants = text[text.index("## Variants") :]
    # to 90 %: 9.6 m and 16 m (the seed that never reached 95 % reached 90 %); to 95 %: one seed
    assert (
        "| nbv_pg_tour | 0.945 (0.945) | 12.8 (2 reached) | 5 | 12.0 (1 of 2 runs reached 95 %) |" in variants
    )
    assert "| nbv_pg_tour | 12 (1/2) |  |" in variants  # plan b: not run
    per_plan = text[text.index("## Per plan") : text.index("## Variants")]
    assert "| a | 50 | 7 / 9 (2/2) | 6 / 8 (2/2) | 8 / 10 (2/2) | 9 / 11 (2/2) |" in per_plan


def test_the_summary_gives_the_known_map_figures(bench):
    rows = [
        _row(p, s, k, {"nbv_pg": 8.0, "frontier": 10.0}[s], "m")
        for p in "ab"
        for s in ("nbv_pg", "frontier")
        for k in (1, 2)
    ]
    bound = [
        {"world": p, "seed": str(k), "method": "tour", "path_to_95": v, "greedy_paths": f"9 {v} inf inf"}
        for p, v in (("a", "6.0"), ("b", "4.0"))
        for k in (1, 2)
    ]
    text = bench._bound_summary(rows, bound)
    assert "the best plan found reaches 95 % in 0.50x frontier's path" in text
    assert "eq. 1 at lambda 0.5 /m, in 0.50x" in text and "the goal's 0.75x is what eq. 1 does" in text
    assert bench._bound_summary(rows, [{**b, "world": "z"} for b in bound]) == ""
    # eq. 1 with the map known at 0.8x of frontier's path: the summary does not say it meets the goal
    slow = [{**b, "greedy_paths": "9 8.0 inf inf"} for b in bound]
    text = bench._bound_summary(rows, slow)
    assert "in 0.80x" in text and "even eq. 1 with nothing left to estimate falls short" in text


def test_the_goal_is_also_read_on_the_plan_of_median_area(bench):
    """Three plans: the middle one by area alone; four: the middle two."""
    rows = []
    for p, area, nbv in (("s", "10.0", 5.0), ("m", "50.0", 7.0), ("l", "90.0", 20.0)):
        for s, v in (("nbv_pg", nbv), ("frontier", 10.0)):
            rows.append({**_row(p, s, 1, v, "m"), "area_m2": area})
    assert (
        bench._median_area_reading(rows, "nbv_pg")
        == " Read as the plan of median area (of 3): 0.70x on m (50 m²)."
    )
    rows += [{**_row("x", s, 1, 10.0, "m"), "area_m2": "70.0"} for s in ("nbv_pg", "frontier")]
    assert "(of 4): 0.70x on m (50 m²) and 1.00x on x (70 m²)." in bench._median_area_reading(rows, "nbv_pg")


def test_the_ratio_figure_draws_one_point_per_plan_and_strategy_and_clips_unreached(bench):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [_row(p, s, 1, v, "m") for p in "ab" for s, v in (("nbv_pg", 8.0), ("frontier", 10.0))]
    rows += [_row("a", "nbv", 1, 5.0, "m"), _row("b", "nbv", 1, None, "m")]  # nbv never reached 95 % on b
    fig = bench.ratio_figure(rows, ["nbv", "nbv_pg", "frontier"], plt)
    points = {ln.get_label(): list(ln.get_xdata()) for ln in fig.axes[0].lines if ln.get_marker() == "o"}
    plt.close(fig)
    assert points["nbv_pg"] == [0.8, 0.8]
    assert points["nbv"] == [0.5, 2.0]  # infinite, drawn at the scale's edge
    assert "frontier" not in points


def test_a_dry_run_lists_the_runs_not_yet_in_the_csv_and_makes_none(bench, tmp_path, monkeypatch, capsys):
    out = tmp_path / "runs.csv"
    argv = ["bench", "--plans", "1", "--seeds", "2", "--strategies", "nbv_pg,frontier", "--csv", str(out)]
    monkeypatch.setattr("sys.argv", [*argv, "--dry-run"])
    assert bench.main() == 0
    assert "4 runs to do (0 already in" in capsys.readouterr().err and not out.exists()
    plan = Path(bench.plans(1)[0]).stem[:12]
    out.write_text(f"world,strategy,seed\n{plan},nbv_pg,1\n{plan},nbv_pg,2\n")
    assert bench.main() == 0
    err = capsys.readouterr().err
    assert "2 runs to do (2 already in" in err and f"{plan} frontier: 2 seeds" in err
    assert len(out.read_text().splitlines()) == 3  # nothing run, nothing written
