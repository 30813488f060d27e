"""When the exploration loop does not simply take the planner's next answer (beyond the paper, whose loop of
Section 4.5 plans anew at every sensing operation): a goal kept across the legs of its path rather than
chosen again at each (``[run] commit_to_goal``), and the planner asked once more with a smaller disc when
it found no reachable candidate (``[run] retry_without_margin``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import nbv

from .config import Config

__all__ = ["COMMIT_MIN_GAIN_SHARE", "Commitment", "retry_radius"]

#: a committed goal is dropped once its gain has fallen below this share of the gain it was chosen for
COMMIT_MIN_GAIN_SHARE = 0.5


@dataclass(frozen=True)
class Commitment:
    """A goal chosen at one sensing operation whose path is driven in legs (``[run] max_leg_m``): at
    the sensing operations between the legs it is kept rather than planned anew (``[run]
    commit_to_goal``), as long as it is still a valid goal of the new map (inside the shrunk region,
    reachable, not blacklisted, the overlap it needs) and keeps ``COMMIT_MIN_GAIN_SHARE`` of its gain.
    Re-deciding at every leg sends the robot back and forth: a far goal (A = 40 m2, L = 35 m) loses to
    any sliver of frontier the leg's view left behind (A = 0.3 m2, L = 2 m), since exp(-lambda L)
    weighs 35 m at 1e-8, and after the sliver the far goal wins again (measured on 7d66e6a53e8a)."""

    goal: tuple[float, float]
    min_gain: float  # COMMIT_MIN_GAIN_SHARE of the gain it was chosen for
    require_overlap: bool

    @classmethod
    def of(cls, result: nbv.PlanResult) -> Commitment | None:
        best = result.candidates[0] if result.candidates else None
        if best is None or not np.isfinite(best.A):
            return None
        share = float(best.A) * COMMIT_MIN_GAIN_SHARE
        return cls(tuple(map(float, result.goal)), share, result.strategy == "nbv")

    def keep(
        self,
        snap: nbv.MapSnapshot,
        pose: np.ndarray,
        radius: float,
        sensor: nbv.SensorModel,
        planner: nbv.Strategy,
        blacklist: nbv.Blacklist,
    ) -> nbv.PlanResult | None:
        """The committed goal's new path as a plan result, or None when it no longer qualifies."""
        if np.hypot(*(np.asarray(self.goal) - np.asarray(pose[:2]))) <= radius:
            return None  # reached: the sensing operation there was its purpose
        try:
            check = nbv.validate_goal(
                snap,
                pose,
                self.goal,
                radius,
                sensor=sensor,
                config=planner.config,
                blacklist=blacklist,
                require_overlap=self.require_overlap,
            )
        except nbv.GoalRefused:
            return None
        gain = check.A
        if gain is None or gain < self.min_gain:
            return None
        best = nbv.Candidate(self.goal, gain, check.zeta or 0.0, check.L, float("nan"))
        return nbv.PlanResult(self.goal, check.path, [best], None, planner.name, notes=["committed goal"])


def retry_radius(cfg: Config, result: nbv.PlanResult | None, after_retry: bool = False) -> float | None:
    """The radius to ask the planner again with when it found no reachable candidate (``[run]
    retry_without_margin``), or None. A robot standing outside the region its planning disc (radius plus
    safety margin) may occupy, in a spot tighter than the margin (a door it drove into with the margin),
    gets the bare robot radius, to get out; a robot in the open, or one that a retry led into that spot
    (``after_retry``: no ratchet into ever tighter places), gets half the margin, which opens a door the
    conservative safe region draws a little narrower than it is but not one barely wider than the robot
    (measured: a 0.46 m door and a 0.40 m robot, driven through with the bare radius, gave a contact)."""
    if result is None or not cfg.run.retry_without_margin or cfg.robot.safety_margin <= 0:
        return None
    half = cfg.robot.radius + 0.5 * cfg.robot.safety_margin
    snapped = result.start is not None and result.start.snapped
    if result.stop_reason == nbv.StopReason.ROBOT_OUTSIDE or (
        result.stop_reason == nbv.StopReason.NO_CANDIDATE and snapped
    ):
        return half if after_retry else cfg.robot.radius
    if result.stop_reason == nbv.StopReason.NO_CANDIDATE:
        return half
    return None
