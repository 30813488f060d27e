"""A polyline ending on an unsupported chord: the free curve past it is not the chord's extension.

Section 5.1's refit leaves a lone return at a cluster's end as a measured vertex joined to the fitted piece
by a chord no data support (``Polyline.supported`` False). Across a concave corner that chord points into
the wall the lone return lies on, so extending it across the next beam gap (as a wall seen up to its last
return may continue, ``safe_region._end_continuation``) put the local safe region past that wall: found
on a random world (``make_random_world(4141793065)``, tau 57 deg, r_max 11.2 m), reproduced here on a
step of 0.19 m seen near r_max, where 1.8e-3 m^2 of the region lay more than eps + noise inside the step
(up to 4 cm farther).
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import shapely.affinity
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from drivers.laser import LaserModel
from drivers.se2 import transform_points
from drivers.world import World
from hybridmap.polylines import extract_polylines
from hybridmap.safe_region import local_safe_region


def _step_world(step: float, mirror: bool = False) -> World:
    """A wall x = -step above y = 2, a face y = 2 of width ``step``, then a wall x = 0 below y = 2: a concave
    corner at (-step, 2) followed by a convex one at (0, 2). ``mirror``: reflected in x = 0 (the polyline
    on the face then starts, not ends, with the chord)."""
    free = shapely.union_all([shapely.box(-step, 2.0, 10.0, 14.0), shapely.box(0.0, -2.0, 10.0, 2.0)])
    if mirror:
        free = shapely.affinity.scale(free, xfact=-1.0, origin=(0.0, 0.0))
    return World.from_geometry("step", free, source="test")


def _outside(world: World, step: float, pose, laser: LaserModel, spiral: bool, slack: float = 0.0):
    """(area of the local safe region farther than eps + the noise bound + ``slack`` from the free space,
    returns on the step's face y = 2, whether one of them ends a polyline on an unsupported segment,
    whether one ends a polyline on a supported one: absorbed into the wall's fit, within eps of its line)."""
    scan = laser.scan(world, pose, np.random.default_rng(0))
    noise = laser.noise_bound()
    eps = max(0.02, 2 * noise)
    polylines = extract_polylines(scan, eps, noise, laser.tau, max_gap=0.5)
    sensor = laser.sensor_model()
    region = local_safe_region(scan, polylines, sensor, eps, noise, spiral_bounds_extension=spiral)
    poly = region.transformed(pose).polygon
    out = poly.difference(world.free.buffer(eps + noise + slack + 1e-6, quad_segs=4)).area

    def on_face(xy: np.ndarray) -> np.ndarray:
        return (np.abs(xy[..., 1] - 2.0) <= noise + 1e-9) & (np.abs(xy[..., 0]) < step)

    n_face = int(on_face(transform_points(pose, scan.points())).sum())
    chord = absorbed = False
    for p in polylines:
        if not len(p.supported):
            continue
        ends = transform_points(pose, p.points[[0, -1]])
        for e, sup in ((0, p.supported[0]), (1, p.supported[-1])):
            if on_face(ends[e]):
                chord |= not sup
                absorbed |= bool(sup)
    return out, n_face, chord, absorbed


@pytest.mark.parametrize(
    "step, pose, r_max, tau_deg, n_beams",
    [
        (0.193, (6.001429233427, 11.258341288153, 1.657547139157), 11.17919953688, 57.208025335, 469),
        (
            0.142957698990,
            (5.248318386536, 11.887578924012, 5.283141743255),
            11.236870298011,
            68.3837826237,
            360,
        ),
    ],
)
def test_a_lone_return_past_a_concave_corner_is_not_extended_along_its_chord(
    step, pose, r_max, tau_deg, n_beams
) -> None:
    """The case found on the random world, on the step alone, and one the hypothesis test below found: the
    face y = 2 is seen by one beam, its return joined to the wall above by a chord across the concave
    corner (noise-free scans; both settings of ``spiral_bounds_extension``); and the mirror image, whose
    polyline starts with the chord (its beams are the mirror images of the first one's)."""
    laser = LaserModel(r_max=r_max, tau=np.deg2rad(tau_deg), n_beams=n_beams, range_sigma=0.0)
    x, y, heading = pose
    for mirror, at in ((False, np.array(pose)), (True, np.array([-x, y, np.pi - heading]))):
        world = _step_world(step, mirror)
        for spiral in (False, True):
            out, n_face, chord, _ = _outside(world, step, at, laser, spiral)
            assert n_face == 1 and chord  # a lone return on the face, joined by a chord
            assert out < 1e-7, (
                f"{out:.2e} m^2 past eps + noise in the step (mirror {mirror}, spiral {spiral})"
            )


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    step=st.floats(0.12, 0.4),
    elevation=st.floats(35.0, 75.0),
    below_range=st.floats(0.01, 0.15),
    heading=st.floats(0.0, 2 * np.pi),
    r_max=st.floats(4.0, 12.0),
    tau=st.floats(50.0, 85.0),
    n_beams=st.sampled_from([360, 720]),
    sigma=st.sampled_from([0.0, 0.01]),
    spiral=st.booleans(),
)
def test_the_region_stays_off_a_step_seen_near_r_max(
    step, elevation, below_range, heading, r_max, tau, n_beams, sigma, spiral
) -> None:
    """The step's convex corner just inside the range (the wall below it out of range or grazed): when the
    beams catch the short face (a face no beam hits is Definition 2.1's continuous sensor, not a scan),
    and its last return was not fitted into the wall above (next test), the region stays within eps +
    noise of the free space, up to 5 mm (at the convex corner a region reaching eps + noise past both
    faces comes 2-3 mm farther from both; the extended chord went up to 4 cm past the face)."""
    world = _step_world(step)
    d = r_max - below_range
    pose = np.array([d * np.cos(np.deg2rad(elevation)), 2.0 + d * np.sin(np.deg2rad(elevation)), heading])
    laser = LaserModel(r_max=r_max, tau=np.deg2rad(tau), n_beams=n_beams, range_sigma=sigma)
    out, n_face, _, absorbed = _outside(world, step, pose, laser, spiral, slack=0.005)
    assume(n_face >= 1 and not absorbed)
    assert out < 1e-7, f"{out:.2e} m^2 of the safe region beyond eps + noise + 5 mm inside the step"


@pytest.mark.xfail(strict=True, raises=AssertionError, reason="known limitation: see the docstring")
def test_a_return_past_a_concave_corner_fitted_into_the_wall_before_it() -> None:
    """Found by the hypothesis test above (step 0.125 m, r_max 8 m, tau 50 deg, 1-degree beams): the only
    return on the face y = 2 lies 1.8 cm off the line of the wall above it, within eps, so the wall's
    fit takes it as its last point and the end segment is supported; extended across the next gap, that
    wall's line runs down into the step, 2.5 cm past eps + noise. One return cannot tell a corner before
    it from a wall going on; only the shrinking spiral of an untrusted end would bound both."""
    step, elevation, below, heading, r_max = 0.125, 49.75, 0.125, 0.125, 8.0
    d = r_max - below
    pose = np.array([d * np.cos(np.deg2rad(elevation)), 2.0 + d * np.sin(np.deg2rad(elevation)), heading])
    laser = LaserModel(r_max=r_max, tau=np.deg2rad(50.0), n_beams=360, range_sigma=0.0)
    out, n_face, chord, absorbed = _outside(_step_world(step), step, pose, laser, False, slack=0.005)
    assert n_face == 1 and absorbed and not chord
    assert out < 1e-7, f"{out:.2e} m^2 of the safe region beyond eps + noise + 5 mm inside the step"
