"""A leg the guard refuses after its turn on the spot and that turn's sensing operation (Section 4.5's
loop, ``[run] sense_after_turn_deg``, ``[run] leg_guard``): the next plan starts from that sensing
operation, the last one, and the run's ending is recorded on it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from free_space_world import free_space_world

import nbv
from hybridmap.config import load_config
from hybridmap.explore import explore

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _two_rooms(tmp_path: Path) -> str:
    """Two 4 x 4 m rooms joined by a 0.6 m door in a 0.1 m wall at x = 4."""
    ring = [[0, 0], [4, 0], [4, 1.7], [4.1, 1.7], [4.1, 0], [8.1, 0], [8.1, 4], [4.1, 4], [4.1, 2.3]]
    ring += [[4, 2.3], [4, 4], [0, 4], [0, 0]]
    return free_space_world(tmp_path, "two_rooms", ring)


class _IntoTheWallBehind:
    """A planner whose first path runs through the wall behind the robot (as a misregistered map could
    give); afterwards it records where it was asked to plan from and finds nothing."""

    name = "into_the_wall"

    def __init__(self) -> None:
        self.calls = 0
        self.poses: list[np.ndarray] = []  # where it was asked to plan from after the first

    def plan(self, snap, pose, sensor, radius, blacklist=None) -> nbv.PlanResult:
        pose = np.asarray(pose, dtype=float)
        self.calls += 1
        if self.calls == 1:
            goal = (-1.0, float(pose[1]))
            return nbv.PlanResult(goal, np.array([pose[:2], goal]), [], None, self.name)
        self.poses.append(pose.copy())
        return nbv.PlanResult(None, None, [], nbv.StopReason.NO_CANDIDATE, self.name)


def test_after_a_refused_leg_the_plan_starts_from_the_turns_sensing_operation(tmp_path):
    """The robot stands 0.26 m from the wall behind it; the path through that wall needs a 180 deg turn,
    made on the spot and followed by a sensing operation, after which the guard confirms nothing of it.
    The loop planned again from the pose of the sensing operation before the turn (heading 180 deg off)
    and recorded the run's ending on that one, not on the last."""
    over = [f"world.path={_two_rooms(tmp_path)}", "world.start=[0.26, 2.0, 0.0]"]
    planner = _IntoTheWallBehind()
    res = explore(load_config(CONFIGS / "default.toml", over), planner=planner)
    assert res.report["guard_blocks"] == 1 and res.mapper.n == 2  # the start and the turn's
    assert res.report["path_length_m"] == 0.0
    last = res.mapper.poses[-1]
    assert abs(np.cos(last[2] - np.pi)) > 0.99  # turned round
    assert planner.poses and np.allclose(planner.poses[0], last)
    assert res.steps[-1].index == res.mapper.n - 1
    assert res.steps[-1].stop_reason == str(nbv.StopReason.NO_CANDIDATE)
