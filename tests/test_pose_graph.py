"""Pose graph (slam/pose_graph.py) and loop closures (slam/loop_closure.py) against ground truth.

The main scenario: two laps of a 5 m square, a keyframe every 0.5 m (81 nodes), wheel odometry at 10x the
keyframe rate with Thrun-style noise run through the pose tracker, and 36 loop closures from the second lap
to the first (ALIGN-like accuracy). The false-closure variants add 4 closures (10% of all) between random
nodes with random relative poses and the same covariance as the good ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.se2 import between, compose, wrap_angle
from slam.loop_closure import LoopClosureVerifier, loop_closure_candidates
from slam.pose_graph import (
    MIN_VARIANCE,
    FactorKind,
    PoseGraph,
    UnderconstrainedGraphError,
    _underconstrained,
    floor_covariance,
    pose_key,
)
from slam.pose_tracker import PoseTracker, odometry_covariance

ALPHAS = (0.002, 0.0005, 0.0002, 0.0001)  # Thrun-style odometry noise (see odometry_covariance)
LOOP_COV = np.diag([0.03**2, 0.03**2, 0.01**2])  # an ALIGN-like loop-closure covariance
STEPS_PER_SIDE = 10  # 5 m sides, a keyframe every 0.5 m
READINGS_PER_KEYFRAME = 10  # odometry rate / keyframe rate
LAP = 4 * STEPS_PER_SIDE
SEEDS = (0, 1, 2, 3)


# ---------------------------------------------------------------- scenario
def _thrun_sample(u, rng) -> np.ndarray:
    """Noisy odometry reading of a true increment u: perturbed rot1, trans, rot2."""
    a1, a2, a3, a4 = ALPHAS
    rot1, trans = np.arctan2(u[1], u[0]), np.hypot(u[0], u[1])
    rot2 = wrap_angle(u[2] - rot1)
    rot1_n = rot1 + rng.normal(0.0, np.sqrt(a1 * abs(rot1) + a2 * trans))
    trans_n = trans + rng.normal(0.0, np.sqrt(a3 * trans + a4 * (abs(rot1) + abs(rot2))))
    rot2_n = rot2 + rng.normal(0.0, np.sqrt(a1 * abs(rot2) + a2 * trans))
    return np.array([trans_n * np.cos(rot1_n), trans_n * np.sin(rot1_n), wrap_angle(rot1_n + rot2_n)])


@dataclass
class Run:
    truth: np.ndarray  # (n, 3) keyframe poses
    odometry: list[tuple[np.ndarray, np.ndarray]]  # per keyframe step: (delta, covariance) from the tracker
    good: list[tuple[int, int, np.ndarray]]
    false: list[tuple[int, int, np.ndarray]]

    @property
    def dead_reckoning(self) -> np.ndarray:
        poses = [self.truth[0]]
        for delta, _ in self.odometry:
            poses.append(compose(poses[-1], delta))
        return np.array(poses)


def _square_run(seed: int, n_false: int = 0, laps: int = 2) -> Run:
    """Truth, odometry factors (through PoseTracker) and loop closures for `laps` laps of the square."""
    rng = np.random.default_rng(seed)
    truth = [np.zeros(3)]
    tracker = PoseTracker(truth[0], np.zeros((3, 3)))
    odometry = []
    for step in range(laps * LAP):
        corner = step % STEPS_PER_SIDE == STEPS_PER_SIDE - 1
        reading_truth = np.array([0.5, 0.0, np.pi / 2 if corner else 0.0]) / READINGS_PER_KEYFRAME
        pose = truth[-1]
        for _ in range(READINGS_PER_KEYFRAME):
            pose = compose(pose, reading_truth)
            reading = _thrun_sample(reading_truth, rng)
            tracker.predict(reading, odometry_covariance(reading, ALPHAS))
        truth.append(pose)
        odometry.append(tracker.mark_keyframe())
    truth = np.array(truth)
    noise = rng.multivariate_normal(np.zeros(3), LOOP_COV, size=36)
    good = [
        (j - LAP, j, compose(between(truth[j - LAP], truth[j]), noise[j - LAP]))
        for j in range(LAP, min(LAP + 36, len(truth)))
    ]
    liar = np.random.default_rng(1000 + seed)  # false closures do not disturb the good ones' noise
    false = []
    for _ in range(n_false):
        j = int(liar.integers(LAP, len(truth)))
        i = int(liar.integers(0, j - 5))
        false.append(
            (i, j, np.array([liar.uniform(-2, 2), liar.uniform(-2, 2), liar.uniform(-np.pi, np.pi)]))
        )
    return Run(truth, odometry, good, false)


def _ate(estimate: np.ndarray, truth: np.ndarray) -> float:
    """RMS absolute trajectory (position) error; both trajectories share the first pose, no re-alignment."""
    return float(np.sqrt(np.mean(np.sum((estimate[:, :2] - truth[:, :2]) ** 2, axis=1))))


def _incremental_graph(run: Run, kernel: str | None = "cauchy") -> tuple[PoseGraph, list[int]]:
    """Build the graph as the robot would: a node per keyframe, its closures, then an iSAM2 update.

    kernel=None adds the closures as plain Gaussian factors (``add_alignment``) for comparison.
    """
    closures = [(*c, False) for c in run.good] + [(*c, True) for c in run.false]
    graph = PoseGraph()
    graph.add_node(run.truth[0])
    estimate = graph.estimate()
    false_ids = []
    for j, (delta, cov) in enumerate(run.odometry, start=1):
        graph.add_node(compose(estimate[j - 1], delta))
        graph.add_odometry(j - 1, j, delta, cov)
        for i, _, measured, is_false in (c for c in closures if c[1] == j):
            if kernel is None:
                index = graph.add_alignment(i, j, measured, LOOP_COV)
            else:
                index = graph.add_loop_closure(i, j, measured, LOOP_COV, kernel=kernel)
            if is_false:
                false_ids.append(index)
        estimate = graph.update()
    return graph, false_ids


# ---------------------------------------------------------------- the square loop
@pytest.fixture(scope="module")
def clean_runs():
    results = {}
    for seed in SEEDS:
        run = _square_run(seed)
        graph, _ = _incremental_graph(run)
        results[seed] = (run, graph, graph.estimate())
    return results


def test_loop_closures_remove_most_of_the_odometry_drift(clean_runs):
    odometry_error = np.array([_ate(run.dead_reckoning, run.truth) for run, _, _ in clean_runs.values()])
    optimised_error = np.array([_ate(est, run.truth) for run, _, est in clean_runs.values()])
    assert np.all(odometry_error > 0.3)  # the noise is real drift: tens of centimetres
    assert optimised_error.sum() < odometry_error.sum() / 3
    assert np.all(optimised_error < 0.6 * odometry_error)


def test_isam2_agrees_with_batch_levenberg_marquardt(clean_runs):
    for run, graph, incremental in clean_runs.values():
        batch = graph.optimize_batch()  # from the dead-reckoned initial guesses
        assert np.abs(incremental[:, :2] - batch[:, :2]).max() < 1e-3
        assert np.abs(wrap_angle(incremental[:, 2] - batch[:, 2])).max() < 1e-3
        assert len(batch) == len(run.truth) == 2 * LAP + 1


def test_factor_kinds_are_recorded(clean_runs):
    _, graph, _ = clean_runs[SEEDS[0]]
    assert graph.factor_counts() == {"prior": 1, "odometry": 2 * LAP, "align": 0, "loop": 36, "scan": 0}
    loops = [f for f in graph.factors if f.kind == FactorKind.LOOP]
    assert all(f.kernel == "cauchy" and f.j - f.i == LAP for f in loops)
    assert np.allclose(loops[0].covariance, LOOP_COV)


def test_false_closures_wreck_a_non_robust_graph():
    """Sanity check of the scenario: the same false closures without a robust kernel are ruinous."""
    run = _square_run(SEEDS[0], n_false=4)
    clean = _ate(_incremental_graph(_square_run(SEEDS[0]), kernel=None)[0].estimate(), run.truth)
    dirty = _ate(_incremental_graph(run, kernel=None)[0].estimate(), run.truth)
    assert dirty > 5 * clean


def test_cauchy_kernel_keeps_the_error_within_1_2_of_the_clean_result(clean_runs):
    """Acceptance criterion: 10% false loop closures cost at most 20% of trajectory accuracy."""
    for seed in SEEDS:
        run, _, clean_estimate = clean_runs[seed]
        dirty_run = _square_run(seed, n_false=4)
        assert len(dirty_run.false) / (len(dirty_run.good) + len(dirty_run.false)) == pytest.approx(0.1)
        dirty_graph, _ = _incremental_graph(dirty_run, kernel="cauchy")
        assert _ate(dirty_graph.estimate(), run.truth) <= 1.2 * _ate(clean_estimate, run.truth)
        assert _ate(dirty_graph.optimize_batch(), run.truth) <= 1.2 * _ate(clean_estimate, run.truth)


def test_gnc_flags_the_false_closures_and_removing_them_restores_the_clean_result(clean_runs):
    for seed in SEEDS[:2]:
        run, _, clean_estimate = clean_runs[seed]
        clean_error = _ate(clean_estimate, run.truth)
        dirty_run = _square_run(seed, n_false=4)
        graph, false_ids = _incremental_graph(dirty_run)
        gnc = graph.optimize_gnc()
        assert len(false_ids) == 4 and not any(gnc.loop_inliers[k] for k in false_ids)
        assert sum(gnc.loop_inliers.values()) >= 34  # at most a couple of good closures doubted
        assert _ate(gnc.estimate, run.truth) <= 1.2 * clean_error
        graph.remove_factors([k for k, inlier in gnc.loop_inliers.items() if not inlier])
        assert graph.factor_counts()["loop"] == sum(gnc.loop_inliers.values())
        assert _ate(graph.update(), run.truth) <= 1.1 * clean_error


# ---------------------------------------------------------------- corridor: ALIGN constrains only across
def _corridor_graph(along_variance: float) -> PoseGraph:
    graph = PoseGraph()
    graph.add_node(np.zeros(3))
    odometry_cov = np.diag([0.05**2, 0.05**2, 0.02**2])  # per 1 m step
    align_cov = np.diag([along_variance, 0.01**2, 0.002**2])  # walls fix y and theta, nothing fixes x
    for j in range(1, 21):
        graph.add_node(np.array([float(j), 0.0, 0.0]))
        graph.add_odometry(j - 1, j, np.array([1.0, 0.0, 0.0]), odometry_cov)
        graph.add_alignment(j - 1, j, np.array([1.0, 0.0, 0.0]), align_cov)
    graph.update()
    return graph


def test_corridor_alignment_constrains_the_graph_only_across():
    corridor = _corridor_graph(along_variance=1e4)
    odometry_only = PoseGraph()
    odometry_only.add_node(np.zeros(3))
    for j in range(1, 21):
        odometry_only.add_node(np.array([float(j), 0.0, 0.0]))
        odometry_only.add_odometry(j - 1, j, np.array([1.0, 0.0, 0.0]), np.diag([0.05**2, 0.05**2, 0.02**2]))
    odometry_only.update()
    end, odo_end = corridor.marginal_covariance(20), odometry_only.marginal_covariance(20)
    along = [corridor.marginal_covariance(j)[0, 0] for j in range(1, 21)]
    across = [corridor.marginal_covariance(j)[1, 1] for j in range(1, 21)]
    assert np.all(np.diff(along) > 0) and along[-1] > 20 * 0.05**2 * 0.95  # grows as odometry's
    assert end[0, 0] == pytest.approx(odo_end[0, 0], rel=0.01)  # ALIGN adds nothing along the corridor
    assert end[1, 1] < 0.05 * odo_end[1, 1]  # ... but pins it across
    assert across[-1] < 0.25 * along[-1]  # what is left across is the slow drift of the ALIGN heading chain
    # an isotropic ALIGN covariance would have reduced the along-corridor variance as well
    assert _corridor_graph(along_variance=0.01**2).marginal_covariance(20)[0, 0] < 0.1 * end[0, 0]


# ---------------------------------------------------------------- under-constrained inputs
def test_zero_covariance_is_floored_not_singular():
    graph = PoseGraph(prior_covariance=np.zeros((3, 3)))
    graph.add_node(np.zeros(3))
    graph.add_node(np.array([1.0, 0.0, 0.0]))
    index = graph.add_odometry(0, 1, np.array([1.0, 0.0, 0.0]), np.zeros((3, 3)))
    assert np.linalg.eigvalsh(graph.factors[index].covariance).min() >= MIN_VARIANCE * (1 - 1e-9)
    assert np.linalg.eigvalsh(graph.factors[0].covariance).min() >= MIN_VARIANCE * (1 - 1e-9)
    estimate = graph.update()
    assert np.allclose(estimate[1], [1.0, 0.0, 0.0], atol=1e-9)
    assert np.all(np.isfinite(graph.marginal_covariance(1)))


def test_floor_covariance_symmetrises_and_clamps():
    asymmetric = np.array([[1.0, 0.2, 0.0], [0.0, -1e-3, 0.0], [0.0, 0.0, 0.0]])
    floored = floor_covariance(asymmetric)
    assert np.allclose(floored, floored.T)
    assert np.linalg.eigvalsh(floored).min() >= MIN_VARIANCE * (1 - 1e-9)
    assert np.allclose(floor_covariance(np.diag([1e-2, 2e-2, 3e-3])), np.diag([1e-2, 2e-2, 3e-3]))
    with pytest.raises(ValueError, match="finite 3x3"):
        floor_covariance(np.diag([1.0, np.nan, 1.0]))
    with pytest.raises(ValueError, match="finite 3x3"):
        floor_covariance(np.eye(2))


def test_the_first_node_always_gets_the_gauge_prior():
    graph = PoseGraph()  # the caller never adds a prior
    graph.add_node(np.array([2.0, 3.0, 0.5]))
    graph.add_node(np.array([3.0, 3.0, 0.5]))
    graph.add_odometry(0, 1, np.array([1.0, 0.0, 0.0]), np.diag([0.01, 0.01, 0.001]))
    assert graph.factor_counts()["prior"] == 1
    estimate = graph.update()
    assert np.allclose(estimate[0], [2.0, 3.0, 0.5], atol=1e-9)
    assert np.all(np.linalg.eigvalsh(graph.marginal_covariance(0)) < 1e-5)
    with pytest.raises(ValueError, match="prior cannot be removed"):
        graph.remove_factors([0])


def test_a_disconnected_node_is_named_not_passed_to_gtsam():
    graph = PoseGraph()
    for x in range(3):
        graph.add_node(np.array([float(x), 0.0, 0.0]))
    graph.add_odometry(0, 1, np.array([1.0, 0.0, 0.0]), np.diag([0.01, 0.01, 0.001]))
    for solve in (graph.update, graph.optimize_batch, graph.optimize_gnc):
        with pytest.raises(UnderconstrainedGraphError, match="x2") as error:
            solve()
        assert error.value.nodes == (2,)
    with pytest.raises(UnderconstrainedGraphError, match="call update"):
        graph.marginal_covariance(1)
    graph.add_odometry(1, 2, np.array([1.0, 0.0, 0.0]), np.diag([0.01, 0.01, 0.001]))
    assert np.allclose(graph.update()[:, 0], [0.0, 1.0, 2.0], atol=1e-9)


def test_gtsam_indeterminant_system_becomes_an_error_naming_the_node():
    """GTSAM's own exception (from a prior-less graph built by hand) is translated, node named."""
    raw_graph = gtsam.NonlinearFactorGraph()
    noise = gtsam.noiseModel.Diagonal.Sigmas(np.array([0.1, 0.1, 0.01]))
    raw_graph.add(gtsam.BetweenFactorPose2(pose_key(3), pose_key(4), gtsam.Pose2(1, 0, 0), noise))
    values = gtsam.Values()
    values.insert(pose_key(3), gtsam.Pose2())
    values.insert(pose_key(4), gtsam.Pose2(1, 0, 0))
    with pytest.raises(RuntimeError) as raw:
        gtsam.Marginals(raw_graph, values)
    error = _underconstrained(raw.value, "marginals")
    assert isinstance(error, UnderconstrainedGraphError)
    assert error.nodes in ((3,), (4,)) and f"x{error.nodes[0]}" in str(error)


def test_bad_factor_inputs_are_rejected():
    graph = PoseGraph()
    graph.add_node(np.zeros(3))
    with pytest.raises(ValueError, match="node 1"):
        graph.add_odometry(0, 1, np.zeros(3), np.eye(3))
    with pytest.raises(ValueError, match="itself"):
        graph.add_loop_closure(0, 0, np.zeros(3), np.eye(3))
    graph.add_node(np.ones(3))
    with pytest.raises(ValueError, match="kernel"):
        graph.add_loop_closure(0, 1, np.zeros(3), np.eye(3), kernel="tukey")
    with pytest.raises(ValueError, match="finite"):
        graph.add_alignment(0, 1, np.array([np.inf, 0.0, 0.0]), np.eye(3))


# ---------------------------------------------------------------- which nodes moved
def test_moved_nodes_after_a_loop_closure():
    run = _square_run(SEEDS[0], laps=1)
    graph = PoseGraph()
    graph.add_node(run.truth[0])
    for j, (delta, cov) in enumerate(run.odometry, start=1):
        graph.add_node(compose(graph.estimate()[j - 1], delta))
        graph.add_odometry(j - 1, j, delta, cov)
    before = graph.update()
    assert len(graph.moved_nodes(before)) == 0
    graph.add_node(compose(before[-1], np.array([0.5, 0.0, 0.0])))
    graph.add_odometry(LAP, LAP + 1, np.array([0.5, 0.0, 0.0]), np.diag([1e-4, 1e-4, 1e-4]))
    graph.add_loop_closure(0, LAP, between(run.truth[0], run.truth[LAP]), LOOP_COV)
    graph.update()
    moved = graph.moved_nodes(before, tol_xy=0.01, tol_theta=0.005)
    assert LAP + 1 in moved  # a new node counts as moved
    assert 0 not in moved and 1 not in moved  # held by the prior
    assert LAP in moved and LAP - 1 in moved  # the loop's far end moved the most
    after = graph.estimate()[: LAP + 1]
    shift = np.hypot(*(after[:, :2] - before[:, :2]).T)
    turn = np.abs(wrap_angle(after[:, 2] - before[:, 2]))
    old_moved = moved[moved <= LAP]
    still = np.setdiff1d(np.arange(LAP + 1), old_moved)
    assert np.all((shift[old_moved] > 0.01) | (turn[old_moved] > 0.005))
    assert np.all(shift[still] <= 0.01) and np.all(turn[still] <= 0.005)


# ---------------------------------------------------------------- loop-closure candidates and verification
def test_candidates_use_the_widened_radius_and_skip_recent_nodes(clean_runs):
    _, graph, estimate = clean_runs[SEEDS[0]]
    current = LAP + 20  # second lap, opposite corner: truth coincides with node 20
    n = current + 1
    marginals = np.array([graph.marginal_covariance(i) for i in range(n)])
    found = loop_closure_candidates(estimate[:n], current, marginals, search_radius=1.0, exclude_recent=10)
    nodes = [c.node for c in found]
    assert 20 in nodes and all(c.node < current - 10 for c in found)
    assert [c.distance for c in found] == sorted(c.distance for c in found)
    assert all(c.distance <= c.radius for c in found)
    # the joint-marginal variant gives a tighter (correlations included) but still sufficient search region
    joint = loop_closure_candidates(
        estimate[:n], current, graph.relative_position_covariance, search_radius=1.0, exclude_recent=10
    )
    assert 20 in [c.node for c in joint]
    assert len(joint) <= len(found)
    # limit=1: the same nearest candidate, with far fewer covariance queries
    queried = []

    def counting(i, j):
        queried.append(i)
        return graph.relative_position_covariance(i, j)

    first = loop_closure_candidates(
        estimate[:n], current, counting, search_radius=1.0, exclude_recent=10, limit=1
    )
    assert [c.node for c in first] == [joint[0].node]
    assert len(queried) < (current - 10) / 4
    # max_queries bounds the work: a zero radius and no sigma widening admit no node, so every node needs
    # its covariance, and the search stops after the nearest three
    queried.clear()
    none = loop_closure_candidates(
        estimate[:n], current, counting, 0.0, exclude_recent=10, n_sigma=0.0, limit=1, max_queries=3
    )
    assert none == [] and len(queried) == 3


# ---------------------------------------------------------------- relative position covariance
TIGHT_PRIOR = np.diag([1e-8, 1e-8, 1e-8])  # sigma 1e-4: node 0 is (nearly) known


def _rot(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def _odometry_cov(sx: float, sy: float, st_: float, rxy: float, ryt: float) -> np.ndarray:
    """An SPD (x, y, theta) covariance with x-y and y-theta correlations (rxy^2 + ryt^2 < 1)."""
    corr = np.array([[1.0, rxy, 0.0], [rxy, 1.0, ryt], [0.0, ryt, 1.0]])
    d = np.diag([sx, sy, st_])
    return d @ corr @ d


@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(
    theta0=st.floats(-np.pi, np.pi),
    delta=st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(-np.pi, np.pi)),
    sigmas=st.tuples(st.floats(0.005, 0.3), st.floats(0.005, 0.3), st.floats(0.005, 0.2)),
    rxy=st.floats(-0.6, 0.6),
    ryt=st.floats(-0.6, 0.6),
)
def test_relative_position_covariance_of_one_step_is_its_covariance_in_map_axes(
    theta0, delta, sigmas, rxy, ryt
):
    """Node 0 fixed at heading ``theta0`` (tight prior), one odometry factor ``delta`` with covariance C
    (GTSAM: body frame at the measurement, x_1 = x_0 * delta * Exp(xi), xi ~ N(0, C)). Then, to first
    order, p_1 - p_0 = R(theta0) t_delta + R(theta_1) xi_t, so its map-frame covariance is
    ``R(theta_1) C[:2, :2] R(theta_1)^T`` with theta_1 = theta0 + delta_theta (node 0's own uncertainty
    adds at most |t|^2 1e-8)."""
    C = _odometry_cov(*sigmas, rxy, ryt)
    graph = PoseGraph(prior_covariance=TIGHT_PRIOR)
    x0 = np.array([1.0, -2.0, theta0])
    graph.add_node(x0)
    graph.add_node(compose(x0, delta))
    graph.add_odometry(0, 1, delta, C)
    graph.update()
    R1 = _rot(theta0 + delta[2])
    expected = R1 @ C[:2, :2] @ R1.T
    got = graph.relative_position_covariance(0, 1)
    assert got.shape == (2, 2)
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=2e-7)
    # the covariance of p_0 - p_1 is the same
    np.testing.assert_allclose(graph.relative_position_covariance(1, 0), expected, rtol=1e-5, atol=2e-7)


def _se2_exp_batch(xi: np.ndarray) -> np.ndarray:
    """(N, 3) tangent vectors -> (N, 3) poses, SE(2) exponential (GTSAM's Pose2.Expmap)."""
    t = xi[:, 2]
    small = np.abs(t) < 1e-9
    ts = np.where(small, 1.0, t)
    a = np.where(small, 1.0 - t**2 / 6, np.sin(ts) / ts)
    b = np.where(small, t / 2, (1.0 - np.cos(ts)) / ts)
    return np.column_stack((a * xi[:, 0] - b * xi[:, 1], b * xi[:, 0] + a * xi[:, 1], t))


def _compose_batch(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
    return np.column_stack(
        (p[:, 0] + c * q[:, 0] - s * q[:, 1], p[:, 1] + s * q[:, 0] + c * q[:, 1], p[:, 2] + q[:, 2])
    )


def test_relative_position_covariance_matches_monte_carlo_along_a_chain():
    """Three nodes x0 -> x1 -> x2 by two odometry factors, headings far from 0, anisotropic and correlated
    covariances: ``relative_position_covariance(1, 2)`` against the sample covariance of p_2 - p_1 over
    200000 chains sampled as GTSAM models them (x_j = x_i * delta * Exp(xi)). Node 1's heading noise
    swings the second step, so the answer involves both nodes' headings and their correlation. The noise
    is small enough (heading sigmas 1.5-2.5 deg) for the first-order answer to hold within 1%."""
    rng = np.random.default_rng(0)
    x0 = np.array([0.5, 1.0, 0.7])
    steps = [np.array([1.0, 0.3, 0.9]), np.array([0.8, -0.4, -0.5])]
    covs = [_odometry_cov(0.04, 0.01, 0.025, 0.4, -0.3), _odometry_cov(0.015, 0.05, 0.015, -0.5, 0.2)]
    graph = PoseGraph(prior_covariance=TIGHT_PRIOR)
    graph.add_node(x0)
    for k, (delta, cov) in enumerate(zip(steps, covs, strict=True)):
        graph.add_node(compose(graph.estimate()[k], delta))
        graph.add_odometry(k, k + 1, delta, cov)
    graph.update()
    n = 200_000
    poses = [np.tile(x0, (n, 1))]
    for delta, cov in zip(steps, covs, strict=True):
        xi = rng.multivariate_normal(np.zeros(3), cov, size=n)
        poses.append(_compose_batch(_compose_batch(poses[-1], np.tile(delta, (n, 1))), _se2_exp_batch(xi)))
    sample = np.cov((poses[2][:, :2] - poses[1][:, :2]).T)
    got = graph.relative_position_covariance(1, 2)
    # whitened by the sample covariance, the reported one is the identity to within sampling error
    w = np.linalg.cholesky(np.linalg.inv(sample))
    lam = np.linalg.eigvalsh(w.T @ got @ w)
    assert np.all(np.abs(lam - 1.0) < 0.03), lam
    # and it differs from the one-step answer (second step's covariance in node 2's axes) by node 1's
    # heading noise: a check that the chain really exercises the lever arm
    R2 = _rot(x0[2] + steps[0][2] + steps[1][2])
    one_step = R2 @ covs[1][:2, :2] @ R2.T
    assert np.linalg.norm(got - one_step) > 0.1 * np.linalg.norm(one_step)


def test_uncertainty_widens_the_search_radius():
    estimate = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [10.0, 0.0, 0.0], [1.5, 0.0, 0.0]])
    sure = np.array([np.diag([1e-6, 1e-6, 1e-6])] * 4)
    unsure = sure.copy()
    unsure[3] = np.diag([0.04, 0.04, 0.01])  # sigma 0.2 m: 1.0 + 3 * 0.2 > 1.5
    assert loop_closure_candidates(estimate, 3, sure, search_radius=1.0, exclude_recent=0) == []
    found = loop_closure_candidates(estimate, 3, unsure, search_radius=1.0, exclude_recent=0)
    assert [c.node for c in found] == [0]
    assert found[0].radius == pytest.approx(1.0 + 3 * np.sqrt(0.04 + 1e-6), rel=1e-6)
    assert loop_closure_candidates(estimate, 3, unsure, search_radius=1.0, exclude_recent=3) == []


@dataclass(frozen=True)
class _Outcome:
    ok: bool
    pose: np.ndarray
    covariance: np.ndarray
    matched_length: float
    residual: float
    degenerate: bool = False
    reason: str = ""


def test_verifier_accepts_on_overlap_and_residual_and_measures_the_relative_pose():
    node_i, node_j = np.array([1.0, 2.0, 0.3]), np.array([1.4, 2.5, 2.0])
    good = _Outcome(True, node_j, np.diag([1e-4, 4e-4, 1e-5]), matched_length=6.0, residual=0.02)
    outcomes = {
        (0, 9): good,
        (1, 9): _Outcome(True, node_j, good.covariance, matched_length=1.0, residual=0.02),
        (2, 9): _Outcome(True, node_j, good.covariance, matched_length=6.0, residual=0.2),
        (3, 9): _Outcome(False, node_j, good.covariance, 0.0, 0.0, reason="no pair"),
        (4, 9): _Outcome(True, node_j, good.covariance, 6.0, 0.02, degenerate=True),
        (5, 9): _Outcome(True, node_j, np.zeros((3, 3)), 6.0, 0.02),
    }
    verifier = LoopClosureVerifier(
        align=lambda i, j: outcomes[(i, j)], min_matched_length=4.0, max_residual=0.05
    )
    closure, reason = verifier.verify(0, 9, anchor_pose=node_i)
    assert reason == "accepted" and (closure.i, closure.j) == (0, 9)
    assert np.allclose(compose(node_i, closure.delta), node_j)
    assert np.allclose(closure.covariance, good.covariance)
    for i, why in [
        (1, "overlap"),
        (2, "residual"),
        (3, "no pair"),
        (4, "degenerate"),
        (5, "positive-definite"),
    ]:
        closure, reason = verifier.verify(i, 9, anchor_pose=node_i)
        assert closure is None and why in reason


def test_verified_closure_feeds_the_graph():
    """End to end: a verified closure from an exact alignment pulls a drifted loop back onto the truth."""
    run = _square_run(SEEDS[1], laps=1)
    graph = PoseGraph()
    graph.add_node(run.truth[0])
    for j, (delta, cov) in enumerate(run.odometry, start=1):
        graph.add_node(compose(graph.estimate()[j - 1], delta))
        graph.add_odometry(j - 1, j, delta, cov)
    estimate = graph.update()
    aligned = _Outcome(True, compose(estimate[0], between(run.truth[0], run.truth[LAP])), LOOP_COV, 8.0, 0.01)
    verifier = LoopClosureVerifier(align=lambda i, j: aligned)
    candidates = loop_closure_candidates(estimate, LAP, graph.relative_position_covariance, search_radius=1.0)
    assert 0 in [c.node for c in candidates]
    closure, _ = verifier.verify(0, LAP, anchor_pose=estimate[0])
    graph.add_loop_closure(closure.i, closure.j, closure.delta, closure.covariance)
    corrected = graph.update()
    assert np.hypot(*(corrected[LAP, :2] - run.truth[LAP, :2])) < 0.1
    assert _ate(corrected, run.truth) < 0.6 * _ate(estimate, run.truth)


class _FailingOnce:
    """An iSAM2 whose next update raises GTSAM's numerical failure (an indeterminant system), as one did
    in a benchmark run on a connected graph (7d66e6a53e8a frontier_relocgate s1, node x297)."""

    def __init__(self, isam):
        self.isam, self.failed = isam, False

    def update(self, *args):
        if not self.failed:
            self.failed = True
            raise RuntimeError(
                "Indeterminant linear system detected while working near variable 12 (Symbol: x12)."
            )
        return self.isam.update(*args)

    def __getattr__(self, name):
        return getattr(self.isam, name)


def test_isam2_failing_on_a_connected_graph_is_restarted_from_the_batch_solution():
    run = _square_run(SEEDS[0])
    reference, _ = _incremental_graph(run)
    graph = PoseGraph()
    graph.add_node(run.truth[0])
    estimate = graph.estimate()
    for j, (delta, cov) in enumerate(run.odometry, start=1):
        graph.add_node(compose(estimate[j - 1], delta))
        graph.add_odometry(j - 1, j, delta, cov)
        for i, _, measured in (c for c in run.good if c[1] == j):
            graph.add_loop_closure(i, j, measured, LOOP_COV)
        if j == LAP + 12:  # the second lap, closures already in: the update fails once
            graph._isam = _FailingOnce(graph._isam)
        estimate = graph.update()
    assert graph.resets == 1 and reference.resets == 0
    # and the graph goes on incrementally from there: the same solution as without the failure
    final = graph.estimate()
    assert np.abs(final[:, :2] - reference.estimate()[:, :2]).max() < 1e-3
    assert np.abs(wrap_angle(final[:, 2] - reference.estimate()[:, 2])).max() < 1e-3
    loops = [f.index for f in graph.factors if f.kind == FactorKind.LOOP]
    graph.remove_factors(loops[:3])  # slots of the restarted iSAM2 are known: factors can be removed
    graph.update()
    assert graph.factor_counts()["loop"] == len(loops) - 3


def test_isam2_failing_and_its_restart_failing_is_reported_naming_the_node(monkeypatch):
    graph = PoseGraph()
    graph.add_node(np.zeros(3))
    graph.add_node(np.array([1.0, 0.0, 0.0]))
    graph.add_odometry(0, 1, np.array([1.0, 0.0, 0.0]), np.diag([0.01, 0.01, 0.001]))
    graph._isam = _FailingOnce(graph._isam)

    def restart_fails():
        raise RuntimeError("Indeterminant linear system (Symbol: x1).")

    monkeypatch.setattr(graph, "_restart_isam", restart_fails)
    with pytest.raises(UnderconstrainedGraphError, match="x12"):
        graph.update()
