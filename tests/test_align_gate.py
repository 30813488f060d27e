"""``slam.align_gate_sigma``: an innovation gate on the heading factor ALIGN gives a keyframe that no scan
link holds (``hybridmap.mapper.gate_heading``, ``Mapper.add``). ALIGN's heading more than n combined
standard deviations from the pose tracker's prediction gives way to the prediction's. On simulated scans
of the bundled apartment with exact odometry, ALIGN's pose of one keyframe is turned by 2 deg (beyond the
scan links' 1 deg gate, so ALIGN's factor is that keyframe's only heading measurement besides the
odometry): without the gate its estimate keeps the error, with it the estimate is the odometry's. The
robot does not turn between the views: a turn's heading variance (5 % of it) would make 2 deg no outlier."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from turned_align import OFF, TurnedAlignMapper

from drivers.laser import LaserModel
from drivers.se2 import wrap_angle
from drivers.world_files import bundled_world
from hybridmap.local_model import LocalModelParams
from hybridmap.mapper import Mapper, MapperSettings, gate_heading
from slam.pose_graph import FactorKind

LASER = LaserModel(r_max=5.5, n_beams=360, range_sigma=0.01)
APARTMENT = bundled_world("apartment")


def _straight_run(start: np.ndarray, rng: np.random.Generator, n: int = 6, step: float = 0.4) -> list:
    """``n`` poses ``step`` apart on a straight line from ``start``'s position, all facing along it, in
    a direction where every one of them keeps 0.3 m from the walls."""
    for _ in range(200):
        heading = rng.uniform(-np.pi, np.pi)
        along = np.array([np.cos(heading), np.sin(heading), 0.0])
        poses = [np.array([start[0], start[1], heading]) + k * step * along for k in range(n)]
        if all(APARTMENT.contains(p[:2]) and APARTMENT.clearance(p[:2]) > 0.3 for p in poses):
            return poses
    raise AssertionError("no straight run from the start")


def _run(seed: int, gate: float, cls=TurnedAlignMapper) -> tuple[Mapper, np.ndarray]:
    rng = np.random.default_rng(seed)
    truth = _straight_run(APARTMENT.auto_start_pose(rng, min_clearance=0.6), rng)
    settings = MapperSettings(scan_links=3, loop_closures=False, align_gate_sigma=gate)
    mapper = cls(LASER.sensor_model(), LocalModelParams(eps=0.03), settings)
    for p in truth:
        mapper.add(LASER.scan(APARTMENT, p, rng), p, true_pose=p, first_pose=p)
    return mapper, np.array(truth)


def _heading_error_deg(mapper: Mapper, truth: np.ndarray) -> np.ndarray:
    return np.rad2deg(wrap_angle(mapper.poses[:, 2] - truth[:, 2]))


@pytest.mark.parametrize("seed", [0, 2, 3, 4])
def test_a_turned_align_heading_gives_way_to_the_prediction(seed: int) -> None:
    before, truth = _run(seed, gate=0.0)
    assert any(f.kind == FactorKind.ALIGN and f.j == OFF for f in before.graph.factors)
    assert abs(_heading_error_deg(before, truth)[OFF]) > 0.6 and before.align_gated == 0

    after, _ = _run(seed, gate=2.0)
    align = [f for f in after.graph.factors if f.kind == FactorKind.ALIGN and f.j == OFF]
    assert len(align) == 1 and after.align_gated >= 1
    # the factor now measures the odometry's (exact) heading change, not ALIGN's turned one
    true_turn = wrap_angle(truth[OFF, 2] - truth[OFF - 1, 2])
    assert abs(np.rad2deg(wrap_angle(align[0].measurement[2] - true_turn))) < 0.3
    err = _heading_error_deg(after, truth)
    assert np.abs(err).max() < 0.3, err
    assert np.hypot(*(after.poses[:, :2] - truth[:, :2]).T).max() < 0.02


def test_the_gate_changes_nothing_where_align_agrees_with_the_prediction() -> None:
    """Without the turned pose no ALIGN heading is gated: the same estimates as without the gate."""
    runs = [_run(4, gate, cls=Mapper) for gate in (0.0, 2.0)]
    assert runs[1][0].align_gated == 0
    np.testing.assert_array_equal(runs[0][0].poses, runs[1][0].poses)


@given(
    heading=st.floats(-np.pi, np.pi),
    innovation=st.floats(-0.2, 0.2),
    sd=st.floats(1e-3, 0.05),
    sd_pred=st.floats(0.0, 0.05),
    n_sigma=st.floats(0.5, 5.0),
)
def test_gate_heading_keeps_what_lies_inside_and_takes_the_prediction_outside(
    heading, innovation, sd, sd_pred, n_sigma
) -> None:
    predicted = np.array([1.0, -2.0, heading])
    pose = np.array([1.1, -2.1, float(wrap_angle(heading + innovation))])  # across +-pi too
    cov, pred_cov = np.diag([1e-4, 1e-4, sd**2]), np.diag([4e-4, 4e-4, sd_pred**2])
    out, out_cov, gated = gate_heading(pose, cov, predicted, pred_cov, n_sigma, floor_variance=1e-6)
    bound = n_sigma * np.hypot(sd, sd_pred)
    assume(abs(abs(innovation) - bound) > 1e-9)  # not on the bound itself, where rounding decides
    inside = abs(innovation) <= bound
    assert gated == (not inside)
    np.testing.assert_array_equal(out[:2], pose[:2])  # the position is never touched
    np.testing.assert_array_equal(out_cov[:2, :2], cov[:2, :2])
    if inside:
        np.testing.assert_array_equal(out, pose)
        np.testing.assert_array_equal(out_cov, cov)
    else:
        assert out[2] == predicted[2]
        assert out_cov[2, 2] == pytest.approx(sd_pred**2 + 1e-6)
    # n_sigma 0: no gate at all
    off, off_cov, off_gated = gate_heading(pose, cov, predicted, pred_cov, 0.0)
    assert not off_gated and np.array_equal(off, pose) and np.array_equal(off_cov, cov)
