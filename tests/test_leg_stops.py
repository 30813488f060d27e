"""Leg stops in view of the map (``[run] leg_stops_in_view``, ``hybridmap.legs.leg_length_in_view``): a
leg ends where its sensing operation sees the planner's overlap of mapped wall (``nbv.overlap_at``, the
zeta of Section 4.2), else nearer, else farther, else at the goal; where every stop sees enough the legs
are truncate_path's."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

import nbv
from hybridmap.legs import leg_length_in_view, truncate_path

STRAIGHT = np.array([[0.0, 0.0], [10.0, 0.0]])


def by_x(good: Callable[[np.ndarray], np.ndarray]) -> Callable[[np.ndarray], np.ndarray]:
    """An overlap of 3 m where ``good(x)`` holds and none elsewhere, along the straight path."""
    return lambda xy: np.where(good(xy[:, 0]), 3.0, 0.0)


def test_legs_are_truncate_paths_where_every_stop_sees_the_map() -> None:
    length = leg_length_in_view(STRAIGHT, by_x(lambda x: x >= 0), 2.0, 0.25, 1.5)
    assert length == 2.0
    np.testing.assert_array_equal(truncate_path(STRAIGHT, length), truncate_path(STRAIGHT, 2.0, 0.25))


def test_a_path_within_one_leg_is_driven_whole() -> None:
    short = np.array([[0.0, 0.0], [2.2, 0.0]])
    assert leg_length_in_view(short, by_x(lambda x: x < 0), 2.0, 0.25, 1.5) == pytest.approx(2.2)


def test_a_stop_in_the_open_moves_back_to_the_last_point_in_view() -> None:
    """The map in view up to 1.4 m and again from 6 m: the leg ends at 1.25 m, not in the open at 2 m."""
    length = leg_length_in_view(STRAIGHT, by_x(lambda x: (x < 1.4) | (x > 6.0)), 2.0, 0.25, 1.5)
    assert length == pytest.approx(1.25)


def test_no_stop_nearer_than_the_minimum_leg_then_the_first_in_view_beyond() -> None:
    """In view only before 0.9 m (under the 1 m minimum leg) and from 5 m on: the leg runs to 5 m."""
    length = leg_length_in_view(STRAIGHT, by_x(lambda x: (x < 0.9) | (x >= 5.0)), 2.0, 0.25, 1.5)
    assert length == pytest.approx(5.0)


def test_no_stop_in_view_drives_to_the_goal() -> None:
    assert leg_length_in_view(STRAIGHT, by_x(lambda x: x < 0), 2.0, 0.25, 1.5) == pytest.approx(10.0)


def test_stops_are_tried_along_the_paths_arc_length() -> None:
    """An L: 1.5 m east, then north; arc length 3 m lies at (1.5, 1.5)."""
    path = np.array([[0.0, 0.0], [1.5, 0.0], [1.5, 8.0]])
    length = leg_length_in_view(path, lambda xy: np.where(xy[:, 1] >= 1.5, 3.0, 0.0), 2.0, 0.25, 1.5)
    assert length == pytest.approx(3.0)


def test_overlap_at_counts_the_walls_in_sight() -> None:
    """A 4 x 4 m room of solid walls: from its centre all 16 m are in sight within range and incidence;
    with a 1.9 m range none (the nearest wall is 2 m away); a free side (an opening) counts nothing."""
    ring = [(0, 0), (4, 0), (4, 4), (0, 4)]
    closed = nbv.MapSnapshot.from_labelled_rings([ring], [[True] * 4])
    centre = np.array([[2.0, 2.0]])
    assert nbv.overlap_at(closed, centre, nbv.SensorModel.from_degrees(6.0, 85.0))[0] == pytest.approx(
        16.0, abs=0.1
    )
    assert nbv.overlap_at(closed, centre, nbv.SensorModel.from_degrees(1.9, 85.0))[0] == 0.0
    open_east = nbv.MapSnapshot.from_labelled_rings([ring], [[True, False, True, True]])
    assert nbv.overlap_at(open_east, centre, nbv.SensorModel.from_degrees(6.0, 85.0))[0] == pytest.approx(
        12.0, abs=0.1
    )
    assert nbv.overlap_at(closed, np.zeros((0, 2)), nbv.SensorModel.from_degrees(6.0, 85.0)).size == 0
