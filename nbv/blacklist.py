"""Goals that proved unreachable, excluded for the rest of an exploration run."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

Array = np.ndarray


class Blacklist:
    """Blacklisted goals; any point within ``radius`` of one is dropped as a candidate.

    Args:
        radius: exclusion radius (m) around every blacklisted goal.
        goals: optional initial goals ``(k, 2)``.
    """

    def __init__(self, radius: float = 0.5, goals: Iterable[Iterable[float]] | None = None) -> None:
        if not (np.isfinite(radius) and radius >= 0):
            raise ValueError(f"blacklist radius must be >= 0, got {radius}")
        self.radius = float(radius)
        self._goals = np.zeros((0, 2))
        for g in goals or ():
            self.add(g)

    def add(self, goal: Iterable[float]) -> None:
        """Blacklist a goal ``(x, y)``."""
        xy = np.asarray(list(goal), dtype=float).reshape(-1)[:2]
        if xy.size != 2 or not np.isfinite(xy).all():
            raise ValueError(f"a blacklisted goal must be a finite (x, y), got {goal!r}")
        self._goals = np.vstack([self._goals, xy[None]])

    @property
    def goals(self) -> Array:
        """``(k, 2)`` blacklisted goals (a copy)."""
        return self._goals.copy()

    def __len__(self) -> int:
        return len(self._goals)

    def __contains__(self, point: object) -> bool:
        return bool(self.blocked(np.asarray(point, dtype=float).reshape(1, 2))[0])

    def blocked(self, points: Array) -> Array:
        """Boolean mask: which of ``points (n, 2)`` lie within ``radius`` of a blacklisted goal."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        if len(self._goals) == 0 or len(pts) == 0:
            return np.zeros(len(pts), bool)
        d2 = ((pts[:, None, :] - self._goals[None, :, :]) ** 2).sum(axis=2)
        return (d2 <= self.radius**2).any(axis=1)
