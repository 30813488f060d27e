"""Walls continued past the end of what was seen, for the gain (nbv.wall_continuation): a room's unseen
corner is credited with the corner, not with the outside of the building; a door keeps its gain."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import nbv
from nbv.planner import gain_of
from nbv.raycast import cast_rays, ray_directions
from nbv.wall_continuation import continuation_segments, stops_in_unexplored

R_MAX, N_RAYS = 5.5, 360


def corner_room(c: float = 1.0) -> tuple[list[np.ndarray], list[list[bool]]]:
    """A 4 x 4 m room whose top right corner was not seen: the chord from (4, 4 - c) to (4 - c, 4) is free."""
    ring = np.array([(0, 0), (4, 0), (4, 4 - c), (4 - c, 4), (0, 4)], float)
    return [ring], [[True, True, False, True, True]]


def door_and_corridor() -> tuple[list[np.ndarray], list[list[bool]]]:
    """A corridor (y in [0, 2]) whose far end (x = 6) is free, with a door (x in [2, 3]) in its lower wall
    through which a wedge of the room below was seen (free shadow edges from the jambs)."""
    ring = np.array([(0, 2), (0, 0), (2, 0), (1.25, -2.25), (3.75, -2.25), (3, 0), (6, 0), (6, 2)], float)
    return [ring], [[True, True, False, False, False, True, False, True]]


def frame(angle: float, shift, pts) -> np.ndarray:
    """``pts`` rotated by ``angle`` and shifted by ``shift``."""
    c, s = np.cos(angle), np.sin(angle)
    return np.asarray(pts, float) @ np.array([[c, -s], [s, c]]).T + shift


def snapshot(rings, labels, angle: float = 0.0, shift=(0.0, 0.0)) -> nbv.MapSnapshot:
    return nbv.MapSnapshot.from_labelled_rings([frame(angle, shift, r) for r in rings], labels)


def gains(snap: nbv.MapSnapshot, q: np.ndarray, min_wall: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """The paper's gain and the gain with continued walls, per ray, from the points ``q``."""
    hits = cast_rays(q, snap.boundary.segments, N_RAYS, R_MAX)
    walls = continuation_segments(snap.boundary, R_MAX, min_wall)
    stops = stops_in_unexplored(hits, cast_rays(q, walls, N_RAYS, R_MAX))
    return nbv.gain_per_ray(hits, snap.boundary.is_opaque), nbv.gain_per_ray(
        hits, snap.boundary.is_opaque, stops=stops
    )


def reference_gain(snap: nbv.MapSnapshot, walls: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Per ray, one shapely ray at a time: cut at the first solid edge and at the first point of a
    continued wall lying outside the region; the area of the outside pieces before the cut."""
    solid = shapely.MultiLineString([list(map(tuple, e)) for e in snap.solid])
    lines = [shapely.LineString(w) for w in walls]
    dth = 2 * np.pi / N_RAYS
    out = np.zeros(N_RAYS)
    for k, d in enumerate(ray_directions(N_RAYS)):
        ray = shapely.LineString([q, q + R_MAX * d])
        cut = R_MAX
        hit = ray.intersection(solid)
        if not hit.is_empty:
            cut = min(cut, float(np.min(np.hypot(*(shapely.get_coordinates(hit) - q).T))))
        for line in lines:
            for p in shapely.get_coordinates(ray.intersection(line)):
                if not snap.region.buffer(1e-9).contains(shapely.Point(p)):
                    cut = min(cut, float(np.hypot(*(p - q))))
        outside = shapely.LineString([q, q + cut * d]).difference(snap.region)
        for part in shapely.get_parts(outside):
            if not part.is_empty and part.length > 0:
                s = np.hypot(*(shapely.get_coordinates(part) - q).T)
                out[k] += 0.5 * (s.max() ** 2 - s.min() ** 2) * dth
    return out


def test_the_walls_meeting_an_unseen_corner_are_continued_along_themselves():
    snap = snapshot(*corner_room())
    walls = continuation_segments(snap.boundary, R_MAX)
    assert walls.shape == (2, 2, 2)
    starts = {tuple(np.round(w[0], 2)) for w in walls}
    assert starts == {(4.0, 3.0), (3.0, 4.0)}
    for w in walls:
        d = (w[1] - w[0]) / np.hypot(*(w[1] - w[0]))
        expected = (0.0, 1.0) if w[0][0] > 3.5 else (1.0, 0.0)  # the right wall goes up, the top one right
        np.testing.assert_allclose(d, expected, atol=1e-9)
        assert np.hypot(*(w[1] - w[0])) > R_MAX - 0.01


def test_a_view_into_an_unseen_corner_is_credited_with_the_corner_only():
    snap = snapshot(*corner_room())
    plain, cont = gains(snap, np.array([[2.95, 2.97]]))
    # through the 1.4 m chord the paper's rays run on to r_max, outside the room
    assert plain.sum() > 5.0
    # with the walls continued only the triangle behind the chord is left: 0.5 m^2 (ray discretisation)
    assert abs(cont.sum() - 0.5) < 0.05
    assert (cont <= plain + 1e-12).all()


def test_a_short_wall_stub_is_not_continued():
    snap = snapshot(*corner_room())
    assert len(continuation_segments(snap.boundary, R_MAX, min_wall=5.0)) == 0
    plain, cont = gains(snap, np.array([[2.95, 2.97]]), min_wall=5.0)
    np.testing.assert_array_equal(plain, cont)


def test_a_door_seen_through_keeps_its_gain():
    snap = snapshot(*door_and_corridor())
    q = np.array([[1.0, 1.0]])
    plain, cont = gains(snap, q)
    # the lower wall's line runs through the doorway, inside the region: the rays into the room behind
    # the jambs (between the directions to the two jambs) are not stopped there
    ang = np.arctan2(*(np.array([[2.0, 0.0], [3.0, 0.0]]) - q[0])[:, ::-1].T) % (2 * np.pi)
    k = np.arange(N_RAYS) * 2 * np.pi / N_RAYS
    through_door = (k > ang.min() + 0.02) & (k < ang.max() - 0.02)
    assert through_door.sum() > 5 and plain[0, through_door].sum() > 1.0
    np.testing.assert_allclose(cont[0, through_door], plain[0, through_door])
    # rays through the corridor's free end that would leave the corridor's band are stopped at the
    # continued corridor walls: less gain there, none added anywhere
    assert cont.sum() < plain.sum() and (cont <= plain + 1e-12).all()


def test_the_planner_gain_is_the_paper_s_unless_asked():
    snap = snapshot(*corner_room())
    q = np.array([[2.95, 2.97], [1.0, 1.0]])
    hits = cast_rays(q, snap.boundary.segments, N_RAYS, R_MAX)
    paper = gain_of(snap, q, hits, nbv.PlannerConfig(n_rays=N_RAYS))
    np.testing.assert_allclose(paper, nbv.visibility_gain(hits, snap.boundary.is_opaque))
    cont = gain_of(snap, q, hits, nbv.PlannerConfig(n_rays=N_RAYS, wall_continuation=0.5))
    assert cont[0] < 0.2 * paper[0] and abs(cont[0] - 0.5) < 0.05


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.floats(0.0, 2 * np.pi),
    st.floats(-50.0, 50.0),
    st.floats(-50.0, 50.0),
    st.floats(0.3, 2.5),
    st.sampled_from(["corner", "door"]),
    st.integers(0, 2**16),
)
def test_the_continued_gain_matches_a_per_ray_reference_in_any_frame(angle, dx, dy, c, which, seed):
    rings, labels = corner_room(c) if which == "corner" else door_and_corridor()
    snap = snapshot(rings, labels, angle, (dx, dy))
    rng = np.random.default_rng(seed)
    lo, hi = np.array([0.2, 0.2]), np.array([3.5, 1.8])
    local = lo + (hi - lo) * rng.random((2, 2))
    q = frame(angle, (dx, dy), local)
    q = q[shapely.contains_xy(snap.region, q[:, 0], q[:, 1])]
    walls = continuation_segments(snap.boundary, R_MAX)
    assert len(walls) == (2 if which == "corner" else 4)
    plain, cont = gains(snap, q)
    assert (cont <= plain + 1e-9).all() and (cont >= 0).all()
    for i in range(len(q)):
        np.testing.assert_allclose(cont[i], reference_gain(snap, walls, q[i]), rtol=1e-6, atol=1e-6)
