"""The factor-calibration benchmark's report (benchmarks/bench_factor_calibration.py): an interrupted
run's factors are left out, the per-kind shares come from the rows, and the runs a variant changed are
listed. Rows are written by hand: the report's arithmetic is under test, not an exploration."""

from __future__ import annotations

import pytest
from bench_modules import load_benchmark


@pytest.fixture(scope="module")
def bench():
    return load_benchmark("bench_factor_calibration")


def _factor(tag, world, seed, kind, d2, dof=3):
    return {
        "tag": tag,
        "world": world,
        "seed": str(seed),
        "kind": kind,
        "i": "0",
        "j": "1",
        "dof": str(dof),
        "d2": str(d2),
    }


def _run(tag, world, seed, views=10, outside=0.001, ate=0.01, machine="m"):
    return {
        "tag": tag,
        "world": world,
        "seed": str(seed),
        "views": str(views),
        "outside_aligned": str(outside),
        "ate_aligned_m": str(ate),
        "coverage": "0.99",
        "machine": machine,
    }


def test_the_table_counts_only_finished_runs(bench):
    # run 1 finished: 100 scan links, 3 of them beyond the 99 % bound of chi2(3) (11.34), 1 beyond 99.99 %
    factors = [_factor("default", "p", 1, "scan", 1.0) for _ in range(97)]
    factors += [_factor("default", "p", 1, "scan", 12.0), _factor("default", "p", 1, "scan", 15.0)]
    factors.append(_factor("default", "p", 1, "scan", 30.0))
    factors += [_factor("default", "p", 2, "scan", 500.0) for _ in range(50)]  # run 2 was interrupted
    lines = bench.calibration_table(factors, [_run("default", "p", 1)])
    row = next(x for x in lines if x.startswith("| default | scan "))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2:4] == ["1", "100"]
    assert cells[6] == "3.00 %" and cells[7] == "1.00 %"


def test_runs_a_variant_changed_are_listed(bench):
    runs = [
        _run("default", "p", 1),
        _run("default", "p", 2),
        _run("relink", "p", 1),
        _run("relink", "p", 2, views=12, outside=0.004),
    ]
    lines = bench.changed_runs(runs)
    assert "`relink` against `default`: 1 of 2 runs differ." in lines
    rows = [x for x in lines if x.startswith("| p |")]
    assert rows == ["| p | 2 | 10 -> 12 | 0.10 -> 0.40 % | 0.01 -> 0.01 | 0.99 -> 0.99 |"]


def test_variants_are_compared_on_the_machine_they_were_made_on(bench):
    """Runs are reproducible on one machine only: on a second machine the variants pair with the base
    made there (``default_<x>``), and the map table is one per machine, over that machine's common runs."""
    runs = [
        _run("default", "p", 1),
        _run("relink", "p", 1, views=11),
        _run("default_b", "p", 1, machine="b"),
        _run("default_b", "p", 2, machine="b"),
        _run("linkcov1", "p", 1, machine="b", outside=0.01),
        _run("linkcov1", "p", 2, machine="b"),
    ]
    lines = bench.changed_runs(runs)
    assert "`relink` against `default`: 1 of 1 runs differ." in lines
    assert "`linkcov1` against `default_b`: 1 of 2 runs differ." in lines
    assert not any("`linkcov1` against `default`" in x for x in lines)
    table = bench.map_table(runs)
    assert "On machine `m`, over the 1 runs (plan, seed) that every variant made there has." in table
    assert "On machine `b`, over the 2 runs (plan, seed) that every variant made there has." in table
    assert "| linkcov1 | 1 | 0.550 / 0.550 % | 0.010 | 0 |" in table


def test_a_compressed_csv_appended_run_by_run_reads_back_whole(bench, tmp_path):
    """Each run's factors go to the .gz file as a gzip member of their own, closed at once: the file
    reads back every row, with one header, after any number of appends."""
    path = tmp_path / "f.csv.gz"
    for seed in (1, 2, 3):
        f, w = bench._writer(path, bench.FACTOR_FIELDS)
        with f:
            w.writerows(
                [
                    {
                        **_factor("t", "p", seed, "scan", 1.0),
                        "ex": 0,
                        "ey": 0,
                        "eth": 0,
                        "sx": 1,
                        "sy": 1,
                        "sth": 1,
                    }
                ]
                * 2
            )
    rows = bench._read(path)
    assert [r["seed"] for r in rows] == ["1", "1", "2", "2", "3", "3"]
    assert bench._runs_csv(path).name == "f_runs.csv"
