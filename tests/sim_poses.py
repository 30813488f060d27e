"""Poses for tests on simulated scans: a free pose near another one in a world."""

from __future__ import annotations

import numpy as np

from drivers.se2 import compose
from drivers.world import World


def free_pose_near(world: World, a: np.ndarray, rng: np.random.Generator, dist: float) -> np.ndarray:
    """A pose within ``dist`` (each axis) and 1 rad of ``a`` whose position lies in the free space with
    0.3 m clearance; ``a`` itself when 200 draws find none."""
    for _ in range(200):
        b = compose(a, [rng.uniform(-dist, dist), rng.uniform(-dist, dist), rng.uniform(-1.0, 1.0)])
        if bool(world.contains(b[:2])) and float(world.clearance(b[:2])) > 0.3:
            return b
    return a.copy()
