"""The gain bounded by the free curve the view would draw (nbv.spiral_gain, planner.spiral_gain): a door
seen at a slant with a strict incidence limit is credited with what the view's safe region would add."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import nbv
from drivers.laser import LaserModel
from drivers.world import World
from hybridmap.config import load_config
from hybridmap.from_config import planner_config
from hybridmap.local_model import LocalModelParams, build_local_model
from nbv.planner import gain_of
from nbv.raycast import cast_rays
from nbv.spiral_gain import predicted_returns, spiral_stops

N_RAYS = 720
ROOM = shapely.box(0.0, 0.0, 4.0, 3.0)
DOOR = (1.6, 2.4)  # x span of a door in the room's top wall (y = 3), into a hall 20 m across


def room_snapshot() -> nbv.MapSnapshot:
    """The room mapped, its door a free edge: the hall behind it is unexplored."""
    ring = np.array([(0, 0), (4, 0), (4, 3), (DOOR[1], 3), (DOOR[0], 3), (0, 3)], float)
    return nbv.MapSnapshot.from_labelled_rings([ring], [[True, True, True, False, True, True]])


def room_and_hall() -> World:
    """The true world: the room, the door in a wall 2 cm thick (jambs the map has not seen hardly show)
    and a hall whose walls lie beyond every range used here."""
    door = shapely.box(DOOR[0], 2.99, DOOR[1], 3.03)
    return World.from_geometry(
        "room_and_hall", shapely.union_all([ROOM, door, shapely.box(-8, 3.02, 12, 23)])
    )


def realised_gain(q, tau_deg: float, r_max: float) -> float:
    """The area a noise-free scan at ``q`` adds outside the room: its local safe region (Theorem 3.1)."""
    laser = LaserModel(r_max=r_max, tau=np.deg2rad(tau_deg), n_beams=N_RAYS, range_sigma=0.0)
    scan = laser.scan(room_and_hall(), (q[0], q[1], 0.0), np.random.default_rng(0))
    local = build_local_model(scan, laser.sensor_model(), LocalModelParams(eps=0.01, noise_bound=0.0))
    region = shapely.affinity.translate(local.region.polygon, q[0], q[1])
    return float(region.difference(ROOM).area)


def gains(q, tau_deg: float, r_max: float) -> tuple[float, float]:
    """The paper's gain and the spiral-bounded one at ``q``."""
    snap = room_snapshot()
    pts = np.asarray([q], float)
    hits = cast_rays(pts, snap.boundary.segments, N_RAYS, r_max)
    sensor = nbv.SensorModel.from_degrees(r_max, tau_deg)
    paper = gain_of(snap, pts, hits, nbv.PlannerConfig(n_rays=N_RAYS), sensor)[0]
    bounded = gain_of(snap, pts, hits, nbv.PlannerConfig(n_rays=N_RAYS, spiral_gain=True), sensor)[0]
    return float(paper), float(bounded)


@pytest.mark.parametrize("q", [(0.8, 2.2), (3.3, 2.0), (2.0, 1.0), (2.0, 2.6)])
@pytest.mark.parametrize("tau_deg, r_max", [(50.0, 2.75), (70.0, 4.0), (85.0, 5.5)])
def test_the_gain_is_about_what_the_view_s_safe_region_adds(q, tau_deg, r_max):
    """With the paper's Figure 13 sensor (tau 50 deg) the paper's gain is 2-70 times what the view adds
    through the door; the spiral-bounded gain is within 15 % of it at every tau here."""
    paper, bounded = gains(q, tau_deg, r_max)
    realised = realised_gain(q, tau_deg, r_max)
    assert paper > 1.2 * realised
    assert bounded <= paper
    assert bounded == pytest.approx(realised, rel=0.15, abs=0.05)
    assert abs(bounded - realised) < 0.5 * abs(paper - realised)
    if tau_deg == 50.0:
        assert paper > 2.0 * realised


def test_a_ray_returns_at_a_wall_seen_within_tau_and_not_beyond_it():
    snap = room_snapshot()
    q = np.array([[2.0, 1.5]])
    n, tau = 16, np.deg2rad(40)  # rays every 22.5 deg
    hits = cast_rays(q, snap.boundary.segments, n, 5.5)
    rng, returns = predicted_returns(hits, snap.boundary.is_solid, snap.boundary.segments, tau)
    # 0 and 22.5 deg meet the right wall at 0 and 22.5 deg incidence; 45 deg meets the top wall at 45 deg
    # incidence (beyond 40); 67.5 deg meets it beside the door at 22.5 deg; 90 deg leaves by the door
    assert returns[0, :6].tolist() == [True, True, False, True, False, True]
    np.testing.assert_allclose(rng[0, [0, 3]], [2.0, 1.5 / np.sin(np.deg2rad(67.5))])
    stops = spiral_stops(hits, snap.boundary.is_solid, snap.boundary.segments, tau).reshape(1, n)
    np.testing.assert_allclose(stops[0, returns[0]], rng[0, returns[0]])
    step = np.tan(tau) * 2 * np.pi / n
    # the door's ray is next to a return on either side: the wall may close in across that gap
    np.testing.assert_allclose(stops[0, 4], rng[0, 3] * np.exp(-step))
    # 45 deg: next to the return at 22.5 deg (2 / cos(22.5 deg)) and at 67.5 deg: the nearer one wins
    np.testing.assert_allclose(stops[0, 2], min(rng[0, 1], rng[0, 3]) * np.exp(-step))


def test_without_any_return_in_sight_no_ray_is_stopped():
    snap = room_snapshot()
    q = np.array([[2.0, 1.5]])
    hits = cast_rays(q, snap.boundary.segments, 16, 5.5)
    stops = spiral_stops(hits, np.zeros(len(snap.boundary.segments), bool), snap.boundary.segments, 1.0)
    assert np.isinf(stops).all()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.floats(0.3, 3.7),
    st.floats(0.3, 2.7),
    st.floats(5.0, 89.0),
    st.floats(1.0, 6.0),
)
def test_the_bound_never_adds_gain_and_leaves_the_rays_that_return_alone(x, y, tau_deg, r_max):
    snap = room_snapshot()
    q = np.array([[x, y]])
    hits = cast_rays(q, snap.boundary.segments, 360, r_max)
    paper = nbv.gain_per_ray(hits, snap.boundary.is_opaque)
    stops = spiral_stops(hits, snap.boundary.is_solid, snap.boundary.segments, np.deg2rad(tau_deg))
    bounded = nbv.gain_per_ray(hits, snap.boundary.is_opaque, stops=stops)
    assert (bounded <= paper + 1e-12).all()
    _, returns = predicted_returns(hits, snap.boundary.is_solid, snap.boundary.segments, np.deg2rad(tau_deg))
    np.testing.assert_array_equal(bounded[returns], paper[returns])
    assert np.isfinite(stops).all() or not returns.any()


def test_the_option_needs_the_sensor_and_is_read_from_the_config(tmp_path):
    snap = room_snapshot()
    q = np.array([[2.0, 1.0]])
    hits = cast_rays(q, snap.boundary.segments, 360, 5.5)
    with pytest.raises(ValueError, match="sensor"):
        gain_of(snap, q, hits, nbv.PlannerConfig(spiral_gain=True))
    path = tmp_path / "c.toml"
    path.write_text('[world]\npath = "apartment"\n[planner]\nspiral_gain = true\n')
    assert planner_config(load_config(path)).spiral_gain
    assert not planner_config(load_config(path, ["planner.spiral_gain=false"])).spiral_gain
