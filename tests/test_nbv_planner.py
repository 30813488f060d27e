"""Planner behaviour on small hand-made maps (Sections 4 and 6)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

import nbv
from nbv.baselines import VIEW_MIN_GAIN_M2
from nbv.gain import gain_per_ray
from nbv.raycast import cast_rays

SENSOR = nbv.SensorModel.from_degrees(6.0, 70.0)
R = 0.3


def l_corridor() -> nbv.MapSnapshot:
    """An L-shaped corridor, 2 m wide: east along y in [0, 2], then north along x in [10, 12]; the north
    end (y = 12) is a frontier."""
    ring = [(0, 0), (12, 0), (12, 12), (10, 12), (10, 2), (0, 2)]
    return nbv.MapSnapshot.from_labelled_rings([ring], [[True, True, False, True, True, True]])


def test_corridor_candidates_gather_at_the_frontier_and_path_turns_the_corner():
    snap = l_corridor()
    res = nbv.make_planner("nbv", nbv.PlannerConfig(seed=3)).plan(snap, (1.0, 1.0, 0.0), SENSOR, R)
    assert res.stop_reason is None
    frontier = shapely.LineString([(10, 12), (12, 12)])
    pos = np.array([c.position for c in res.candidates])
    assert len(pos) > 10
    assert (shapely.distance(frontier, shapely.points(pos)) <= SENSOR.r_max + 1e-9).all()
    assert res.goal[1] > 8.0  # near the frontier end of the corridor
    # the path goes down the corridor and around the inner corner's mitred offset (10 + R, 2 - R)
    assert np.allclose(res.path[0], (1, 1))
    # the path turns the corner (10, 2) on the arc of radius R of the exact erosion
    corner_d = np.hypot(*(res.path[1:-1] - (10, 2)).T)
    assert len(corner_d) >= 1 and np.allclose(corner_d, R, atol=2e-3)
    assert np.allclose(res.path[-1], res.goal)
    assert nbv.free_space(snap, R).shrunk.buffer(1e-6).covers(shapely.LineString(res.path))
    best = res.candidates[0]
    assert pytest.approx(np.hypot(*np.diff(res.path, axis=0).T).sum()) == best.L
    assert best.g == pytest.approx(best.A * np.exp(-nbv.PlannerConfig().lam * best.L))
    assert set(res.timings) >= {"termination", "candidates", "overlap", "paths", "gain", "total"}


def test_same_seed_same_decision():
    snap = l_corridor()
    a = nbv.make_planner("nbv", nbv.PlannerConfig(seed=11)).plan(snap, (1, 1, 0), SENSOR, R)
    b = nbv.make_planner("nbv", nbv.PlannerConfig(seed=11)).plan(snap, (1, 1, 0), SENSOR, R)
    assert a.goal == b.goal and a.candidates == b.candidates


def open_square(solid_from: float, solid_to: float) -> nbv.MapSnapshot:
    """A 10 x 10 m square whose boundary is all frontier except a piece of its west wall."""
    ring = [(0, 0), (10, 0), (10, 10), (0, 10), (0, solid_to), (0, solid_from)]
    return nbv.MapSnapshot.from_labelled_rings([ring], [[False, False, False, False, True, False]])


def test_overlap_threshold_filters_candidates_that_see_no_wall():
    snap = open_square(4.5, 5.5)  # only 1 m of wall anywhere
    cfg = nbv.PlannerConfig(seed=0, min_overlap=2.0)
    res = nbv.make_planner("nbv", cfg).plan(snap, (5, 5, 0), SENSOR, R)
    assert res.goal is None
    assert res.stop_reason == nbv.StopReason.NO_CANDIDATE == "no reachable candidate with enough overlap"
    assert res.counts["evaluated"] > 0 and res.counts["enough_overlap"] == 0
    # without the constraint the paper's score still picks a goal
    res = nbv.make_planner("nbv_no_overlap", cfg).plan(snap, (5, 5, 0), SENSOR, R)
    assert res.goal is not None
    assert min(c.zeta for c in res.candidates) < 0.5
    # a lower threshold keeps exactly the candidates that see enough of the wall
    cfg = nbv.PlannerConfig(seed=0, min_overlap=0.5)
    res = nbv.make_planner("nbv", cfg).plan(snap, (5, 5, 0), SENSOR, R)
    assert res.goal is not None
    assert all(c.zeta >= 0.5 for c in res.candidates)
    assert res.counts["enough_overlap"] < res.counts["evaluated"]
    far = [c for c in res.candidates if c.position[0] > SENSOR.r_max]
    assert not far  # nothing farther than r_max from the wall can see it


def test_relaxed_overlap_goes_on_where_the_strict_threshold_stops():
    """1 m of wall and ``min_overlap`` 2 m: the paper's planner stops; with ``relax_overlap`` the
    thresholds are halved (1 m: the whole wall, which hardly any candidate sees all of), then quartered,
    and every candidate kept sees at least the relaxed length."""
    snap = open_square(4.5, 5.5)
    strict = nbv.make_planner("nbv", nbv.PlannerConfig(seed=0, min_overlap=2.0))
    strict = strict.plan(snap, (5, 5, 0), SENSOR, R)
    assert strict.goal is None and strict.counts["overlap_scale"] == 1.0
    cfg = nbv.PlannerConfig(seed=0, min_overlap=2.0, relax_overlap=True)
    res = nbv.make_planner("nbv", cfg).plan(snap, (5, 5, 0), SENSOR, R)
    assert res.goal is not None
    scale = res.counts["overlap_scale"]
    assert scale in (0.5, 0.25)
    assert all(c.zeta >= scale * 2.0 - 1e-9 for c in res.candidates)
    assert any("relaxed" in n for n in res.notes)
    # no wall at all: nothing to relax towards, the planner still stops
    bare = open_square(5.0, 5.0 + 1e-3)
    res = nbv.make_planner("nbv", cfg).plan(bare, (5, 5, 0), SENSOR, R)
    assert res.goal is None and res.stop_reason == nbv.StopReason.NO_CANDIDATE


def test_blind_view_goes_on_where_no_candidate_has_any_overlap():
    """No wall to speak of (1 mm), every threshold relaxed to a quarter still unmet: with ``blind_view``
    the candidates are taken without overlap, and the result says so; the best is still eq. 1's."""
    bare = open_square(5.0, 5.0 + 1e-3)
    cfg = nbv.PlannerConfig(seed=0, min_overlap=2.0, relax_overlap=True, blind_view=True)
    res = nbv.make_planner("nbv", cfg).plan(bare, (5, 5, 0), SENSOR, R)
    assert res.goal is not None and res.counts["overlap_scale"] == 0.0
    assert any("blind view" in n for n in res.notes)
    assert all(c.zeta < 0.25 * 2.0 for c in res.candidates)  # none would have passed the relaxed test
    g = [c.g for c in res.candidates]
    assert g[0] == max(g) and g[0] == pytest.approx(
        res.candidates[0].A * np.exp(-cfg.lam * res.candidates[0].L)
    )
    # where a candidate has overlap, blind_view changes nothing
    snap = open_square(4.5, 5.5)
    a = nbv.make_planner("nbv", nbv.PlannerConfig(seed=0, relax_overlap=True)).plan(
        snap, (5, 5, 0), SENSOR, R
    )
    b = nbv.make_planner("nbv", nbv.PlannerConfig(seed=0, relax_overlap=True, blind_view=True)).plan(
        snap, (5, 5, 0), SENSOR, R
    )
    assert a.goal == b.goal and b.counts["overlap_scale"] > 0


def room_and_hall() -> nbv.MapSnapshot:
    """A 4 x 4 m room, every wall seen but a 0.1 m gap in its north wall (x 1.0-1.1), opening east
    (y 1-3) onto a 5 x 10 m hall seen from the doorway, whose whole boundary is frontier and whose nearest
    seen wall (the room's) is farther than ``r_max`` = 1.2 m from the hall's far side."""
    ring = [
        (0, 0), (4, 0), (4, 1), (4.1, 1), (4.1, -3), (9, -3), (9, 7), (4.1, 7), (4.1, 3), (4, 3), (4, 4),
        (1.1, 4), (1.0, 4), (0, 4),
    ]  # fmt: skip
    labels = [True, True, True, False, False, False, False, False, True, True, True, False, True, True]
    return nbv.MapSnapshot.from_labelled_rings([ring], [labels])


def test_overlap_is_relaxed_while_the_views_that_meet_it_see_too_little():
    """The views that overlap the map are in the room and see through its 0.1 m gap (well under 1 m2);
    the hall's frontier is seen only from views without overlap. With ``useful_gain`` 1 m2 and
    ``blind_view`` the robot goes into the hall; without it (or without a blind view to relax to) it goes
    to the gap."""
    snap, robot = room_and_hall(), (2.0, 2.0, 0.0)
    sensor = nbv.SensorModel.from_degrees(1.2, 80.0)
    base = dict(seed=4, min_overlap=1.5, relax_overlap=True, free_edge_threshold=0.05, max_rounds=1)

    def plan(**kw):
        return nbv.make_planner("nbv", nbv.PlannerConfig(**base, **kw)).plan(snap, robot, sensor, 0.15)

    gap = plan(blind_view=True)  # useful_gain 0: the first level with candidates
    assert gap.goal[0] < 4 and gap.counts["overlap_scale"] == 1.0
    assert max(c.A for c in gap.candidates) < 1.0
    hall = plan(blind_view=True, useful_gain=1.0)
    assert hall.goal[0] > 4.1 and hall.counts["overlap_scale"] == 0.0
    assert hall.candidates[0].A >= 1.0 and any("blind view" in n for n in hall.notes)
    # no level has a useful candidate: the first level that had any is kept, the thresholds unrelaxed
    kept = plan(useful_gain=1.0)
    assert kept.goal == gap.goal and kept.counts["overlap_scale"] == 1.0
    assert not any("relaxed" in n for n in kept.notes)


def test_nearest_frontier_goes_to_the_closest_frontier():
    # a 20 x 4 m hall: a 1 m doorway frontier in the north wall near the robot, the whole east end far away
    ring = [(0, 0), (20, 0), (20, 4), (5, 4), (4, 4), (0, 4)]
    snap = nbv.MapSnapshot.from_labelled_rings([ring], [[True, False, True, False, True, True]])
    res = nbv.make_planner("nearest_frontier").plan(snap, (2, 2, 0), SENSOR, R)
    assert res.stop_reason is None
    x, y = res.goal
    assert 4 <= x <= 5 and y == pytest.approx(4 - R, abs=2e-3)
    L = [c.L for c in res.candidates]
    assert sorted(L) == L
    assert pytest.approx(np.hypot(x - 2, y - 2)) == res.candidates[0].L
    assert max(c.position[0] for c in res.candidates) > 19  # the far frontier was a candidate too
    assert all(c.g == -c.L for c in res.candidates)


def test_nearest_frontier_looks_into_a_gap_it_cannot_enter():
    """A 4 x 4 m room with a slot 0.55 m wide and 1.5 m deep in its east wall, open at the far end: the
    robot (R = 0.3) gets no nearer than 1.5 m to that frontier, so it views it from the room, in line
    with the slot, instead of ending the exploration."""
    ring = [(0, 0), (4, 0), (4, 1.725), (5.5, 1.725), (5.5, 2.275), (4, 2.275), (4, 4), (0, 4)]
    labels = [True, True, True, False, True, True, True, True]
    snap = nbv.MapSnapshot.from_labelled_rings([ring], [labels])
    res = nbv.make_planner("nearest_frontier").plan(snap, (1, 2, 0), SENSOR, R)
    assert res.stop_reason is None
    x, y = res.goal
    # on the shrunk region's rim at the slot's mouth (the erosion bulges 0.18 m into it there)
    assert 4 - R - 1e-3 <= x <= 4 - np.sqrt(R**2 - 0.275**2) + 1e-3 and 1.725 <= y <= 2.275
    assert res.counts["pulled_near"] == 0


def test_nearest_frontier_views_a_frontier_whose_nearest_points_are_blacklisted():
    """The same room and slot: once the slot's mouth is blacklisted (the robot sensed from there and the
    frontier stayed), every point pulled to the frontier lies in that disc and ``plan`` finds nothing.
    ``plan_view`` then gives the nearest reachable view from which at least ``VIEW_MIN_GAIN_M2`` of
    unexplored area is in sight, drawn as the NBV's candidates: outside the disc, away from the robot,
    in sight of the frontier; with the whole room blacklisted, NO_CANDIDATE."""
    ring = [(0, 0), (4, 0), (4, 1.725), (5.5, 1.725), (5.5, 2.275), (4, 2.275), (4, 4), (0, 4)]
    labels = [True, True, True, False, True, True, True, True]
    snap = nbv.MapSnapshot.from_labelled_rings([ring], [labels])
    planner = nbv.make_planner("nearest_frontier", nbv.PlannerConfig(seed=3))
    mouth = planner.plan(snap, (1, 2, 0), SENSOR, R).goal
    bl = nbv.Blacklist(radius=0.6)
    bl.add(mouth)
    stuck = planner.plan(snap, (1, 2, 0), SENSOR, R, blacklist=bl)
    assert stuck.stop_reason == nbv.StopReason.NO_CANDIDATE and stuck.counts["not_blacklisted"] == 0
    res = planner.plan_view(snap, (1, 2, 0), SENSOR, R, blacklist=bl)
    assert res.stop_reason is None
    x, y = res.goal
    assert np.hypot(x - mouth[0], y - mouth[1]) > 0.6 and np.hypot(x - 1, y - 2) > R
    assert all(c.A >= VIEW_MIN_GAIN_M2 for c in res.candidates)
    assert [c.L for c in res.candidates] == sorted(c.L for c in res.candidates)
    assert pytest.approx(np.hypot(x - 1, y - 2), abs=1e-6) == res.candidates[0].L
    # the frontier (x = 5.5) is in sight of the view, through the slot
    room = shapely.Polygon(ring)
    ends = [(5.5 - 1e-6, yf) for yf in np.linspace(1.73, 2.27, 55)]
    assert shapely.covers(room, shapely.linestrings([[(x, y), e] for e in ends])).any()
    everywhere = nbv.Blacklist(radius=10.0)
    everywhere.add((2.0, 2.0))
    none = planner.plan_view(snap, (1, 2, 0), SENSOR, R, blacklist=everywhere)
    assert none.stop_reason == nbv.StopReason.NO_CANDIDATE


def test_blacklisted_goals_are_not_proposed_again():
    snap = l_corridor()
    planner = nbv.make_planner("nbv", nbv.PlannerConfig(seed=5))
    first = planner.plan(snap, (1, 1, 0), SENSOR, R)
    bl = nbv.Blacklist(radius=1.0)
    bl.add(first.goal)
    again = planner.plan(snap, (1, 1, 0), SENSOR, R, blacklist=bl)
    assert again.goal is not None
    for c in again.candidates:
        assert np.hypot(*(np.asarray(c.position) - first.goal)) > 1.0
    assert first.goal in bl and len(bl) == 1


def test_robot_slightly_outside_shrunk_region_is_connected_first():
    snap = l_corridor()
    robot = (1.0, 0.1)  # 0.2 m from the wall, inside the safe region but in the shrunk-away margin
    res = nbv.make_planner("nbv", nbv.PlannerConfig(seed=1)).plan(snap, (*robot, 0.0), SENSOR, R)
    assert res.goal is not None
    assert res.start.snapped and res.start.offset == pytest.approx(0.2, abs=2e-3)
    assert np.allclose(res.path[0], robot) and np.allclose(res.path[1], (1.0, R), atol=2e-3)
    assert any("outside the shrunk region" in n for n in res.notes)
    assert nbv.free_space(snap, R).shrunk.buffer(1e-6).covers(shapely.LineString(res.path[1:]))


def test_robot_far_outside_the_region_stops_with_a_reason():
    res = nbv.make_planner("nbv").plan(l_corridor(), (-3.0, -3.0, 0.0), SENSOR, R)
    assert res.goal is None and res.stop_reason == nbv.StopReason.ROBOT_OUTSIDE
    assert any("farther than" in n for n in res.notes), res.notes
    # a robot wider than every passage of the map: the note says there is no room for it at all
    res = nbv.make_planner("nbv").plan(l_corridor(), (1.0, 1.0, 0.0), SENSOR, 5.0)
    assert res.goal is None and res.stop_reason == nbv.StopReason.ROBOT_OUTSIDE
    assert any("shrunk by the robot radius 5 m is empty" in n for n in res.notes), res.notes


def test_a_robot_behind_a_wall_is_not_joined_to_the_map_through_it():
    """With a wide ``max_start_offset`` (1 m) a robot 0.3 m south of the corridor's south wall (outside
    the map, behind a solid edge) had its first leg joined through the wall; now no start is found, while
    a robot the same distance outside across open space (a free edge) is still joined."""
    cfg = nbv.PlannerConfig(seed=1, max_start_offset=1.0)
    res = nbv.make_planner("nbv", cfg).plan(l_corridor(), (5.0, -0.3, 0.0), SENSOR, R)
    assert res.goal is None and res.stop_reason == nbv.StopReason.ROBOT_OUTSIDE
    res = nbv.make_planner("nbv", cfg).plan(l_corridor(), (11.0, 12.3, 0.0), SENSOR, R)  # past the frontier
    assert res.start is not None and res.start.snapped and 0.3 < res.start.offset < 1.0


def two_rooms_across_unknown() -> nbv.MapSnapshot:
    """Room A (west) with a frontier as east wall; 2 m of unknown; room B (east), all walls solid."""
    a = [(0, 0), (4, 0), (4, 4), (0, 4)]
    b = [(6, 0), (10, 0), (10, 4), (6, 4)]
    return nbv.MapSnapshot.from_labelled_rings([a, b], [[True, False, True, True], [True] * 4])


def test_solid_wall_between_candidate_and_unknown_gains_nothing_through_it():
    snap = two_rooms_across_unknown()
    n, r_max = 72, 10.0
    q = np.array([[2.0, 2.0]])
    hits = cast_rays(q, snap.boundary.segments, n, r_max)
    per_ray = gain_per_ray(hits, snap.boundary.is_solid, "area")[0]
    dth = 2 * np.pi / n
    # east: out through the frontier at x = 4 (t = 2), cut by room B's solid west wall at x = 6 (t = 4)
    assert per_ray[0] == pytest.approx(0.5 * (4**2 - 2**2) * dth)
    assert gain_per_ray(hits, snap.boundary.is_solid, "length")[0, 0] == pytest.approx(2.0)
    # every ray whose first crossing is a solid wall gains nothing
    first = hits.first()[1][0]
    assert (per_ray[snap.boundary.is_solid[first]] == 0).all()
    assert per_ray[n // 2] == 0  # west: room A's solid wall
    # a candidate in room B sees no unknown space at all: everything around it is behind solid walls
    hits_b = cast_rays(np.array([[8.0, 2.0]]), snap.boundary.segments, n, r_max)
    assert nbv.visibility_gain(hits_b, snap.boundary.is_solid)[0] == 0


def test_pillar_forces_path_around_it():
    room = [(0, 0), (10, 0), (10, 6), (0, 6)]
    pillar = [(4, 1), (4, 5), (6, 5), (6, 1)]
    snap = nbv.MapSnapshot.from_labelled_rings([room, pillar], [[True, False, True, True], [True] * 4])
    space = nbv.free_space(snap, R)
    start = nbv.locate_start(space, (1, 3), R)
    tree = nbv.shortest_paths(space, start)
    L, via = tree.connect(np.array([[9.0, 3.0]]))
    path = tree.path(np.array([9.0, 3.0]), int(via[0]))
    assert L[0] > 8.0 + 1e-6  # cannot go straight through the pillar
    # it bends round the two near corners of the pillar, on the arcs of the grown pillar (radius R)
    bends = path[1:-1]
    assert len(bends) >= 2
    d = shapely.distance(shapely.Polygon(pillar), shapely.points(bends))
    assert np.allclose(d, R, atol=2e-3)
    assert space.shrunk.buffer(1e-6).covers(shapely.LineString(path))


def test_unknown_strategy_and_bad_config_are_rejected():
    with pytest.raises(ValueError, match="unknown strategy"):
        nbv.make_planner("random")
    with pytest.raises(ValueError, match="sigma"):
        nbv.PlannerConfig(sigma=-1)
    with pytest.raises(ValueError, match="n_rays"):
        nbv.PlannerConfig(n_rays=3)
    with pytest.raises(ValueError, match="pose"):
        nbv.make_planner("nbv").plan(l_corridor(), (1, np.nan, 0), SENSOR, R)
    with pytest.raises(ValueError, match="robot radius"):
        nbv.make_planner("nbv").plan(l_corridor(), (1, 1, 0), SENSOR, -1)


def test_candidates_lie_in_visibility_regions_of_free_curve_points():
    from nbv.candidates import generate_candidates

    snap = l_corridor()
    curves = nbv.free_curves(snap)
    rng = np.random.default_rng(0)
    s = generate_candidates(snap, curves, curves.longer_than(0.5), 6.0, 2.0, 3.0, 180, rng)
    assert len(s.base) == 4  # sigma * 2 m of frontier
    assert shapely.contains_xy(snap.region, s.points[:, 0], s.points[:, 1]).all()
    d = np.hypot(*(s.points - s.base[s.parent]).T)
    assert (d <= 6.0 + 1e-9).all()
    # rho * area(V(p)) points per free-curve point, area of a corridor end seen from its frontier ~ 2 x 6 m
    assert s.base_area == pytest.approx(np.full(4, 12.0), rel=0.1)
    assert len(s.points) == pytest.approx(3.0 * s.base_area.sum(), abs=4)


def test_sampling_goes_on_until_enough_candidates_qualify():
    """Section 4.5 step 3 samples "until N_sam contains m candidates". In a corridor 0.7 m wide the
    shrunk region (R = 0.3) is a strip 0.1 m wide, so one draw of Section 6.1 (rho per m^2 of V(p))
    rarely puts a candidate in it and the exploration would end there; further, denser rounds find them."""
    ring = [(0, 0), (6, 0), (6, 0.7), (0, 0.7)]
    snap = nbv.MapSnapshot.from_labelled_rings([ring], [[True, False, True, True]])
    once, rounds = [], []
    for seed in range(10):
        single = nbv.PlannerConfig(seed=seed, rho=0.5, sigma=2.0, max_rounds=0)
        res = nbv.make_planner("nbv", single).plan(snap, (0.5, 0.35, 0.0), SENSOR, R)
        once.append(res.goal is not None)
        assert res.counts["rounds"] == 1
        res = nbv.make_planner("nbv", nbv.PlannerConfig(seed=seed, rho=0.5, sigma=2.0)).plan(
            snap, (0.5, 0.35, 0.0), SENSOR, R
        )
        rounds.append(res.goal is not None)
        assert res.goal is not None, res.counts
        assert res.counts["rounds"] > 1
        assert len(res.candidates) == res.counts["reachable"] >= 20 or res.counts["rounds"] == 5
        assert abs(res.goal[1] - 0.35) <= 0.05 + 1e-9  # in the strip
    assert sum(once) <= 5 and all(rounds), (once, rounds)  # measured: a single draw failed on 6 of 10


def test_cross_overlap_keeps_candidates_whose_walls_pin_both_directions():
    """A corridor 9 m long, closed at x = 0 and open at x = 9: out of range of the closed end a view sees
    only the two parallel walls (ALIGN would slide along them), so ``min_cross_overlap`` drops it."""
    from nbv.overlap import visible_solid_scatter, weakest_overlap

    ring = [(0, 0), (9, 0), (9, 1.5), (0, 1.5)]
    snap = nbv.MapSnapshot.from_labelled_rings([ring], [[True, False, True, True]])
    plain = nbv.make_planner("nbv", nbv.PlannerConfig(seed=4, min_overlap=1.0)).plan(
        snap, (1.0, 0.75, 0.0), SENSOR, R
    )
    cross = nbv.make_planner("nbv", nbv.PlannerConfig(seed=4, min_overlap=1.0, min_cross_overlap=0.5)).plan(
        snap, (1.0, 0.75, 0.0), SENSOR, R
    )
    assert plain.goal is not None and cross.goal is not None
    pos = np.array([c.position for c in cross.candidates])
    first = nbv.cast_rays(pos, snap.boundary.segments, 360, SENSOR.r_max).first()[1]
    weak = weakest_overlap(visible_solid_scatter(snap, pos, SENSOR.r_max, SENSOR.tau, first))
    assert (weak >= 0.5 - 0.05).all()
    assert pos[:, 0].max() < SENSOR.r_max  # the end wall x = 0 must be in range
    assert max(c.position[0] for c in plain.candidates) > SENSOR.r_max


@settings(max_examples=40, deadline=None)
@given(st.floats(0.3, 4.0), st.floats(2.0, 8.0), st.floats(30.0, 85.0))
def test_solid_angle_of_a_long_wall_is_what_range_and_incidence_leave(h, r_max, tau_deg):
    """A solid wall 40 m long at distance ``h``: the part seen under Definition 2.1 spans
    ``|s| <= min(sqrt(r_max^2 - h^2), h tan tau)`` along it, which subtends ``2 atan(half / h)``; the
    ray-cast measure matches it to two rays."""
    from nbv.overlap import visible_solid_angle

    ring = [(-20, 0), (20, 0), (20, 2 * h), (-20, 2 * h)]
    snap = nbv.MapSnapshot.from_labelled_rings([ring], [[True, False, False, False]])
    q = np.array([[0.0, h]])
    tau = np.deg2rad(tau_deg)
    n_rays = 720
    dist, piece = nbv.cast_rays(q, snap.boundary.segments, n_rays, r_max).first()
    got = visible_solid_angle(snap, dist, piece, r_max, tau)[0]
    half = min(np.sqrt(max(r_max**2 - h**2, 0.0)), h * np.tan(tau))
    want = 2 * np.arctan2(half, h)
    assert abs(got - want) <= 2 * (2 * np.pi / n_rays) + 1e-9


def test_overlap_angle_drops_views_whose_known_walls_fill_too_little_of_the_scan():
    """An 8 x 8 m hall mapped only along its south wall: views far from it see the wall under a few
    degrees (few scan points on the map, ALIGN's pairs); ``min_overlap_angle`` keeps only the views
    that see it under at least that angle, and the plain planner proposes farther ones."""
    from nbv.overlap import visible_solid_angle

    ring = [(0, 0), (8, 0), (8, 8), (0, 8)]
    snap = nbv.MapSnapshot.from_labelled_rings([ring], [[True, False, False, False]])
    wide = nbv.SensorModel.from_degrees(8.0, 85.0)
    limit = np.deg2rad(60.0)
    plain = nbv.make_planner("nbv", nbv.PlannerConfig(seed=2, min_overlap=1.0)).plan(snap, (4, 1, 0), wide, R)
    strict = nbv.make_planner("nbv", nbv.PlannerConfig(seed=2, min_overlap=1.0, min_overlap_angle=limit))
    res = strict.plan(snap, (4, 1, 0), wide, R)
    assert plain.goal is not None and res.goal is not None
    pos = np.array([c.position for c in res.candidates])
    dist, piece = nbv.cast_rays(pos, snap.boundary.segments, strict.config.n_rays, wide.r_max).first()
    assert (visible_solid_angle(snap, dist, piece, wide.r_max, wide.tau) >= limit - 1e-9).all()
    # 60 deg of a wall 8 m long means within 4 / tan(30 deg) = 6.9 m of it near the middle
    assert pos[:, 1].max() < 7.0
    assert max(c.position[1] for c in plain.candidates) > pos[:, 1].max()


def test_min_gain_drops_candidates_that_see_little_while_others_see_more():
    """``min_gain``: candidates seeing less unexplored area than it are dropped while any sees that much;
    the same seed draws the same candidates, so the kept ones are exactly those of the unfiltered plan
    with ``A >= min_gain``, and the goal is the best of them.  Above every candidate's gain all are kept."""
    ring = [(0, 0), (20, 0), (20, 4), (5, 4), (4, 4), (0, 4)]
    snap = nbv.MapSnapshot.from_labelled_rings([ring], [[True, False, True, False, True, True]])

    def plan(min_gain: float) -> nbv.PlanResult:
        planner = nbv.make_planner("nbv", nbv.PlannerConfig(seed=5, min_gain=min_gain))
        return planner.plan(snap, (2, 2, 0), SENSOR, R)

    plain = plan(0.0)
    gains = np.array([c.A for c in plain.candidates])
    m = float(np.median(gains))
    assert len(gains) > 10 and gains.min() < m < gains.max()
    big = [c for c in plain.candidates if m <= c.A]
    res = plan(m)
    assert sorted(c.position for c in res.candidates) == sorted(c.position for c in big)
    assert res.goal == max(big, key=lambda c: c.g).position
    assert res.counts["below_min_gain"] == int((gains < m).sum())
    over = plan(2 * gains.max())
    assert over.goal == plain.goal and len(over.candidates) == len(plain.candidates)
    assert any("all kept" in n for n in over.notes)
    with pytest.raises(ValueError, match="min_gain"):
        nbv.PlannerConfig(min_gain=-1.0)
