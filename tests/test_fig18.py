"""The Figure 18 experiment (Section 7.2): round the corridor loop of ``loop_lab``, local alignment only
leaves a mismatch where the loop closes; the GTSAM pose graph with loop closures removes it.

The loop mismatch (``hybridmap.metrics.loop_mismatch``) is the error of the estimated relative pose between
the first view and the view on return nearest to it. The drift is random (odometry noise), so the test
compares medians over five seeds; ``benchmarks/bench_fig18.py`` reports ten.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drivers.se2 import between
from hybridmap.config import load_config
from hybridmap.explore import drive_route
from hybridmap.metrics import loop_mismatch, trajectory_error

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SEEDS = range(1, 6)


def _tour(pose_graph: bool, seed: int) -> dict:
    overrides = [f"slam.pose_graph={str(pose_graph).lower()}", f"run.seed={seed}"]
    cfg = load_config(CONFIGS / "fig18_loop.toml", overrides)
    return drive_route(cfg).report


@pytest.fixture(scope="module")
def tours() -> dict[str, list[dict]]:
    return {"local": [_tour(False, s) for s in SEEDS], "pg": [_tour(True, s) for s in SEEDS]}


def test_pose_graph_removes_the_loop_mismatch(tours) -> None:
    local = np.array([r["loop_mismatch"]["mismatch_m"] for r in tours["local"]])
    pg = np.array([r["loop_mismatch"]["mismatch_m"] for r in tours["pg"]])
    assert all(r["termination"] == "route completed" for r in tours["local"] + tours["pg"])
    # the drift of featureless corridors is there without the graph (the paper: about 30 cm) ...
    assert local.max() > 0.10, local
    # ... the graph brings it under 3 cm on every seed, at least threefold less than local alignment
    assert pg.max() < 0.03, pg
    assert np.median(local) >= 3 * np.median(pg), (local, pg)
    assert all(r["loop_closures"] >= 1 for r in tours["pg"])
    # the absolute error stays bounded, but not lower: drift along a featureless corridor is invisible to
    # any map, and the graph shares the loop's correction out between the corridors
    assert max(r["trajectory_error"]["ate_max_m"] for r in tours["pg"]) < 0.4


def test_loop_mismatch_measures_the_relative_pose_error_at_the_revisit() -> None:
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    truth = np.column_stack((3 * np.cos(t), 2 * np.sin(t), t + np.pi / 2))
    truth = np.vstack((truth, truth[:1] + np.array([0.2, 0.0, 0.0])))  # back 20 cm from the start
    est = truth.copy()
    est[30:] += [0.05, -0.12, 0.02]  # the last part of the loop drifted
    m = loop_mismatch(est, truth, min_gap=15)
    assert m["revisit"] == 40
    e = between(est[0], est[40]) - between(truth[0], truth[40])
    assert m["mismatch_m"] == pytest.approx(np.hypot(e[0], e[1])) and m["mismatch_m"] > 0.1
    assert m["mismatch_deg"] == pytest.approx(np.degrees(0.02))
    # a trajectory that never comes back has no mismatch; a perfect one has none either
    assert loop_mismatch(est[:25], truth[:25])["revisit"] == -1
    assert loop_mismatch(truth, truth)["mismatch_m"] == pytest.approx(0.0, abs=1e-12)
    te = trajectory_error(est, truth)
    assert te["ate_max_m"] == pytest.approx(np.hypot(0.05, 0.12))
    assert te["final_error_m"] == pytest.approx(0.13)
