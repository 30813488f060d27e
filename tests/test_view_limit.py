"""The limit on sensing operations (``[run] max_views``): a run never makes more, and no path is planned
or driven after the last one (Section 4.5's loop senses at the end of every motion)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hybridmap.config import load_config
from hybridmap.explore import explore

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


@pytest.mark.parametrize("max_views", [3, 4, 7])
def test_a_run_makes_at_most_max_views_and_drives_nothing_after_the_last(max_views: int) -> None:
    """Measured before: max_views 4 and 7 made 5 and 8 sensing operations (the sensing operation after
    a large first turn, inside the move, went past the limit), and every run at the limit planned and
    drove one more leg after its last sensing operation (in path_length_m, seen by no view)."""
    cfg = load_config(CONFIGS / "default.toml", [f"run.max_views={max_views}"])
    res = explore(cfg)
    assert res.report["sensing_operations"] == res.mapper.n <= max_views
    assert res.report["termination"] == "limit on sensing operations"
    last = res.steps[-1]
    assert last.stop_reason == "limit on sensing operations" and last.goal is None
    # the robot stands where it sensed last: the tracker followed no motion after the last keyframe
    assert not res.mapper._tracked.get(res.mapper.n - 1)


@pytest.mark.parametrize("max_views", [2, 5])
def test_the_limit_counts_sensing_operations_of_four_quarters_too(max_views: int) -> None:
    """With ``[sensor] quarters`` (Figure 10: a 180-deg sensor turned to four headings) a sensing operation
    is four scans: the limit and the report count operations, ``scans`` the scans (measured before:
    max_views 5 made 8 scans, two operations, and reported 8 sensing operations)."""
    over = ["sensor.fov_deg=180", "sensor.n_beams=181", "sensor.quarters=true", f"run.max_views={max_views}"]
    res = explore(load_config(CONFIGS / "default.toml", over))
    assert res.report["sensing_operations"] == max_views
    assert res.report["scans"] == res.mapper.n == 4 * max_views
    assert res.report["termination"] == "limit on sensing operations"
