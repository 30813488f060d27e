"""The two-step lookahead (nbv.lookahead, PlannerConfig.lookahead): the ray portions it counts are
exactly those of the gain A(q), its grid of seen cells measures what two views share, the two-step value
is eq. 1 one view further, and the planner with it takes the hall that needs two views over the
corridor's end that eq. 1 prefers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from test_nbv_properties import SETTINGS, maps, random_points
from test_tour import SENSOR, R, corridor_and_hall

import nbv
from nbv.gain import gain_per_ray
from nbv.lookahead import outside_intervals, seen_cells, shared_share, two_step_value
from nbv.raycast import TWO_PI, cast_rays


@SETTINGS
@given(maps, st.floats(3.0, 10.0), st.integers(24, 120))
def test_outside_portions_are_the_gains(m, r_max, n_rays) -> None:
    """Summed as sector pieces, the portions give A(q) ray by ray (the gain sums over crossings without
    finding the portions); they lie within [0, r_max] and do not overlap along a ray."""
    snap, seed = m
    q = random_points(snap.region, 3, np.random.default_rng(seed))
    hits = cast_rays(q, snap.boundary.segments, n_rays, r_max)
    key, t0, t1 = outside_intervals(hits, snap.boundary.is_solid)
    assert ((t0 > 0) & (t0 <= t1) & (t1 <= r_max)).all()
    order = np.lexsort((t0, key))
    same = key[order][1:] == key[order][:-1]
    assert (t0[order][1:][same] >= t1[order][:-1][same]).all()
    area = np.bincount(key, 0.5 * (t1**2 - t0**2) * TWO_PI / n_rays, minlength=len(q) * n_rays)
    expected = gain_per_ray(hits, snap.boundary.is_solid, "area").reshape(-1)
    np.testing.assert_allclose(area, expected, rtol=1e-9, atol=1e-9)


def open_square(free: list[bool]) -> nbv.MapSnapshot:
    """A 4 x 4 m room, its sides (south, east, north, west) solid or free (an opening to the unknown)."""
    ring = [(0, 0), (4, 0), (4, 4), (0, 4)]
    return nbv.MapSnapshot.from_labelled_rings([ring], [[not f for f in free]])


def test_seen_cells_count_the_area_beyond_the_opening() -> None:
    """A room open to the east: from its centre the rays through the opening sweep a sector of the
    unknown out to r_max; the cells they pass through cover about its area (a boundary cell counts
    whole); a view beside it shares most of them, and a view from farther back sees a narrower sector
    that lies within the centre's."""
    snap = open_square([False, True, False, False])
    r_max, cell = 6.0, 0.1
    q = np.array([[2.0, 2.0], [2.0, 2.2], [1.0, 2.0]])
    hits = cast_rays(q, snap.boundary.segments, 720, r_max)
    seen = seen_cells(q, hits, snap.boundary.is_solid, cell)
    A = gain_per_ray(hits, snap.boundary.is_solid, "area").sum(axis=1)
    counted = np.asarray(seen.sum(axis=1)).reshape(-1) * cell**2
    np.testing.assert_allclose(counted, A, rtol=0.08)
    shared = shared_share(seen)
    np.testing.assert_allclose(np.diag(shared), 1.0)
    assert shared[1, 0] > 0.8 and shared[0, 1] > 0.8
    # from farther back the opening subtends less: all of what q2 sees, q0 sees too (nearly)
    assert shared[0, 2] > 0.9 and shared[2, 0] < shared[0, 2]


def test_views_through_opposite_openings_share_nothing() -> None:
    snap = open_square([False, True, False, True])
    q = np.array([[3.0, 2.0], [1.0, 2.0]])
    hits = cast_rays(q, snap.boundary.segments, 360, 1.5)  # too short to see through the far opening
    seen = seen_cells(q, hits, snap.boundary.is_solid, 0.25)
    assert (np.asarray(seen.sum(axis=1)).reshape(-1) > 0).all()
    np.testing.assert_allclose(shared_share(seen), np.eye(2))


def test_two_step_value_is_eq1_one_view_further() -> None:
    A = np.array([10.0, 4.0, 6.0])
    L = np.array([2.0, 1.0, 3.0])
    dist = np.array([[0.0, 1.5, np.inf], [1.5, 0.0, 2.0], [np.inf, 2.0, 0.0]])
    shared = np.array([[1.0, 0.5, 0.0], [0.25, 1.0, 0.0], [0.0, 0.0, 1.0]])
    lam = 0.5
    v = two_step_value(A, L, dist, shared, lam)
    e = np.exp
    expected = [
        e(-lam * 2) * (10 + e(-lam * 1.5) * 0.5 * 4),  # 2 is out of reach from 0
        e(-lam * 1) * (4 + max(e(-lam * 1.5) * 0.75 * 10, e(-lam * 2) * 6)),
        e(-lam * 3) * (6 + e(-lam * 2) * 4),
    ]
    np.testing.assert_allclose(v, expected)
    # one view alone: its eq. 1 score
    np.testing.assert_allclose(two_step_value(A[:1], L[:1], dist[:1, :1], shared[:1, :1], lam), A[0] * e(-1))


def test_planner_takes_the_hall_that_needs_two_views() -> None:
    """10 m along the corridor, lambda 0.1 /m: eq. 1 takes the corridor's end (34 m^2, 9 m away) over the
    hall (three open sides: 80 m^2 from one view, 18 m away); two steps ahead the hall is worth a second
    view from its other side, the corridor's end nothing more, and the lookahead takes the hall."""
    snap = corridor_and_hall()
    robot = (10.0, 1.0, 0.0)
    plan = nbv.make_planner("nbv_no_overlap", nbv.PlannerConfig(seed=4, lam=0.1)).plan
    greedy = plan(snap, robot, SENSOR, R)
    ahead = nbv.make_planner("nbv_no_overlap", nbv.PlannerConfig(seed=4, lam=0.1, lookahead=10)).plan(
        snap, robot, SENSOR, R
    )
    assert greedy.goal[0] < 6.0
    assert ahead.goal[0] > 24.0
    assert ahead.counts["lookahead_views"] >= 10
    assert ahead.candidates[0].position == ahead.goal
    rest = [c.g for c in ahead.candidates[1:]]
    assert rest == sorted(rest, reverse=True)


def test_lookahead_config_is_checked() -> None:
    with pytest.raises(ValueError, match="lookahead"):
        nbv.PlannerConfig(lookahead=-1)
    with pytest.raises(ValueError, match="tour and lookahead"):
        nbv.PlannerConfig(tour=True, lookahead=5)
