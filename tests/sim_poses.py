"""Poses for tests on simulated scans: a free pose near another one in a world, a random walk of them."""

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


def random_walk(world: World, rng: np.random.Generator, steps: int, dist: float = 0.4) -> list[np.ndarray]:
    """A start with 0.6 m clearance (``World.auto_start_pose``) and ``steps`` poses each
    :func:`free_pose_near` the one before."""
    poses = [world.auto_start_pose(rng, min_clearance=0.6)]
    for _ in range(steps):
        poses.append(free_pose_near(world, poses[-1], rng, dist))
    return poses
