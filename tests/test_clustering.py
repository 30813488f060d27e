"""Section 5.1 step 1: a scan is cut into clusters where two neighbouring returns cannot lie on one wall.

The bound (``join_limit``) is Definition 2.1's: on a flat wall seen at incidence at most ``tau`` from both
beams, the far return is at most ``cos(tau - d) / cos(tau)`` times the near one. Laxer, a cluster bridges a
jump between two walls and the polyline across it cuts a corner standing in front of the chord: the local
safe region then holds a wall (a contact in the exploration benchmark, HouseExpo db88164d9803 frontier
seed 2, came from such a chord).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from drivers.laser import LaserModel
from drivers.scan import Scan
from drivers.world import World
from hybridmap.local_model import LocalModelParams, build_local_model
from hybridmap.polylines import cluster_beams, join_limit
from hybridmap.safe_region import ring_edges

DATA = Path(__file__).parent / "data"


@settings(max_examples=60, deadline=None)
@given(
    p=st.floats(0.2, 4.0),
    tau_deg=st.floats(46.0, 89.0),
    n_beams=st.sampled_from([360, 720, 1440]),
    sigma=st.sampled_from([0.0, 0.01]),
    heading=st.floats(-np.pi, np.pi),
    seed=st.integers(0, 2**16),
)
def test_a_flat_wall_seen_up_to_tau_is_one_cluster(p, tau_deg, n_beams, sigma, heading, seed) -> None:
    """Neighbouring returns on a long straight wall, down to grazing incidence tau, are never split."""
    tau = np.deg2rad(tau_deg)
    r_max = min(60.0, 1.05 * p / np.cos(tau))  # far enough to reach the incidence limit (or 60 m)
    world = World.from_geometry("corridor", shapely.box(-400.0, 0.0, 400.0, p + 3.0), source="test")
    laser = LaserModel(r_max=r_max, tau=tau, n_beams=n_beams, range_sigma=sigma)
    pose = np.array([0.0, p, heading])
    scan = laser.scan(world, pose, np.random.default_rng(seed))
    hit_y = p + np.where(scan.valid, scan.ranges, 0.0) * np.sin(scan.angles + heading)
    on_wall = np.flatnonzero(scan.valid & (np.abs(hit_y) < 0.05))
    pairs = on_wall[:-1][np.diff(on_wall) == 1]  # neighbouring returns both on the wall
    assert pairs.size >= 1
    cluster_of = np.full(scan.n, -1)
    for k, c in enumerate(cluster_beams(scan, laser.noise_bound(), tau)):
        cluster_of[c] = k
    split = pairs[cluster_of[pairs] != cluster_of[pairs + 1]]
    assert split.size == 0, f"the wall was split after beams {split.tolist()}"


def _clusters(r0: float, r1: float, d: float, noise_bound: float, tau: float) -> int:
    """Clusters of a scan whose only returns are two neighbouring beams ``d`` apart at ranges r0, r1."""
    ranges = np.full(round(2 * np.pi / d), np.inf)
    ranges[10:12] = (r0, r1)
    scan = Scan(ranges=ranges, angle_min=-np.pi, angle_increment=d, range_max=60.0)
    return len(cluster_beams(scan, noise_bound, tau))


def test_the_bound_is_the_model_bound() -> None:
    """At the limit incidence the far return is exactly cos(tau - d) / cos(tau) times the near one: joined;
    the least bit more (1 + 1e-6) is cut, and so is a 1.25x jump at 85 deg and 1 deg beams (which the
    former bound, 1.33x, joined). With range noise bounded by nb the extreme pair of one wall is the near
    return nb short and the far one nb long: joined at exactly that jump, (k - 1) r + (k + 1) nb in the
    measured near range r, cut just above it."""
    tau, d = np.deg2rad(85.0), np.deg2rad(1.0)
    near = 4.0
    k = np.cos(tau - d) / np.cos(tau)  # 1.1993...
    far = near * k
    assert far - near == pytest.approx(join_limit(near, d, 0.0, tau))

    def clusters(r0: float, r1: float, nb: float = 0.0) -> int:
        return _clusters(r0, r1, d, nb, tau)

    assert clusters(near, far * (1 - 1e-9)) == 1
    assert clusters(far * (1 - 1e-9), near) == 1  # either order
    assert clusters(near, far * (1 + 1e-6)) == 2  # the bound is tight from above
    assert clusters(far * (1 + 1e-6), near) == 2
    assert clusters(near, 1.25 * near) == 2
    assert clusters(1.25 * near, near) == 2
    # a wall 0.6 m away seen by two beams at incidences tau - d and tau, true ranges p / cos(phi)
    p, nb = 0.6, 0.02
    true_near, true_far = p / np.cos(tau - d), p / np.cos(tau)
    near_nb, far_nb = true_near - nb, true_far + nb
    assert far_nb - near_nb == pytest.approx((k - 1) * near_nb + (k + 1) * nb, rel=1e-12)
    assert clusters(near_nb, far_nb, nb) == 1
    assert clusters(far_nb, near_nb, nb) == 1
    above = near_nb + (far_nb - near_nb) * (1 + 1e-6)
    assert clusters(near_nb, above, nb) == 2
    assert clusters(above, near_nb, nb) == 2
    assert clusters(near_nb, far_nb, 0.0) == 2  # without the noise allowance the pair is cut


@settings(max_examples=60, deadline=None)
@given(
    tau_deg=st.floats(46.0, 88.0),
    d_deg=st.sampled_from([0.25, 0.5, 1.0]),
    p=st.floats(0.2, 5.0),
    nb=st.floats(0.0, 0.05),
)
def test_the_noisy_extreme_pair_of_one_wall_is_joined_and_no_more(tau_deg, d_deg, p, nb) -> None:
    """Section 5.1 step 1 with Definition 2.1's incidence limit: the two returns a flat wall at distance
    p can give furthest apart (beams at incidence tau - d and tau, the near one nb short, the far one nb
    long) are one cluster, and a jump 1e-6 larger (relative) is cut, whatever tau, beam spacing, distance
    and noise bound."""
    tau, d = np.deg2rad(tau_deg), np.deg2rad(d_deg)
    r_near = p / np.cos(tau - d) - nb
    r_far = p / np.cos(tau) + nb
    assume(r_near > 0.05 and r_far < 50.0)
    above = r_near + (r_far - r_near) * (1 + 1e-6)
    assert _clusters(r_near, r_far, d, nb, tau) == 1
    assert _clusters(r_far, r_near, d, nb, tau) == 1
    assert _clusters(r_near, above, d, nb, tau) == 2
    assert _clusters(above, r_near, d, nb, tau) == 2


@pytest.mark.parametrize("seed", range(10))
def test_no_chord_across_a_corner_at_grazing_incidence(seed: int) -> None:
    """A corner of a real plan (HouseExpo db88164d9803): from (1.52, 5.28) the last return on the far wall
    (5.3 m) and the first on the near one (4.0 m) are 1.34x apart; joined, their chord left a wall end
    5 cm inside the local safe region (0.012 m^2 of it outside the free space in 8 of these 10 scans)."""
    free = shapely.from_wkt((DATA / "houseexpo_db88164d9803_corner.wkt").read_text())
    world = World.from_geometry("db88164d9803-corner", free, source=str(DATA))
    laser = LaserModel(r_max=5.5, tau=np.deg2rad(85.0), n_beams=360, range_sigma=0.01)
    noise = laser.noise_bound()
    pose = np.array([1.5218, 5.2809, 1.6835])
    scan = laser.scan(world, pose, np.random.default_rng(seed))
    local = build_local_model(scan, laser.sensor_model(), LocalModelParams(eps=noise, noise_bound=noise))
    region = local.region.transformed(pose).polygon
    outside = region.difference(world.free)
    assert outside.area < 2e-3, f"{outside.area:.4f} m^2 of the safe region outside the free space"
    assert region.area > 9.0  # the room is still seen: the cut costs little of the region


@pytest.mark.parametrize("seed", range(3))
def test_a_doorway_between_two_grazing_returns_stays_open(seed: int) -> None:
    """A 0.6 m doorway in a wall seen at 84-85 deg incidence from 0.45 m falls between the 1-degree beams
    at 4.3 m and 5.2 m (0.86 m apart) that straddle it; on one line and within the incidence bound, they
    were joined, and the solid edge closed the door. ``max_point_gap`` (0.5 m) cuts them apart: the door
    is a free edge for a later view to resolve."""
    free = shapely.union_all(
        [shapely.box(-1, 0, 12, 3), shapely.box(4.5, -0.12, 5.1, 0.0), shapely.box(3.5, -3, 6, -0.12)]
    )
    world = World.from_geometry("wall-with-door", free, source="test")
    laser = LaserModel(r_max=5.5, tau=np.deg2rad(85.0), n_beams=360, range_sigma=0.01)
    noise = laser.noise_bound()
    pose = np.array([0.0, 0.45, 0.0])
    scan = laser.scan(world, pose, np.random.default_rng(seed))
    door = shapely.LineString([(4.55, 0.0), (5.05, 0.0)])

    def door_closed_by(max_gap: float) -> float:
        params = LocalModelParams(eps=noise, noise_bound=noise, max_point_gap=max_gap)
        region = build_local_model(scan, laser.sensor_model(), params).region.transformed(pose)
        assert region.polygon.difference(world.free).area < 2e-3
        solid = shapely.linestrings(ring_edges(region.ring)[region.solid])
        return shapely.union_all(solid).buffer(0.1).intersection(door).length

    assert door_closed_by(np.inf) == pytest.approx(door.length)  # joined: a wall across the door
    assert door_closed_by(0.5) == 0.0
