"""The Kümmerle et al. 2009 relations metric (hybridmap.relations).

The last tests score the Intel raw odometry (FLASER odom fields of /work/shared/data/real/intel.clf)
against intel.relations; they are skipped when those files are absent."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from drivers.carmen import CarmenReader
from drivers.se2 import between, compose
from hybridmap.relations import evaluate_relations, main, read_relations, read_trajectory
from hybridmap.tum import read_tum

REAL = Path("/work/shared/data/real")
INTEL_CLF, INTEL_REL = REAL / "intel.clf", REAL / "intel.relations"


def random_trajectory(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = 1000.0 + np.cumsum(rng.uniform(0.05, 0.2, n))
    poses = [np.zeros(3)]
    for _ in range(n - 1):
        poses.append(compose(poses[-1], [rng.uniform(0, 0.5), rng.normal(0, 0.05), rng.normal(0, 0.3)]))
    return t, np.array(poses)


def relations_of(t: np.ndarray, poses: np.ndarray, pairs) -> np.ndarray:
    return np.array([(t[i], t[j], *between(poses[i], poses[j])) for i, j in pairs])


def test_trajectory_built_from_relations_scores_zero():
    t, truth = random_trajectory(60)
    rng = np.random.default_rng(1)
    chain = [(k, k + 1) for k in range(59)]
    loops = [tuple(sorted(rng.choice(60, 2, replace=False))) for _ in range(40)]
    rel = relations_of(t, truth, chain + loops)
    # rebuild the trajectory from the consecutive relations alone, in another start frame
    est = [np.array([5.0, -3.0, 2.0])]
    for r in rel[:59]:
        est.append(compose(est[-1], r[2:]))
    res = evaluate_relations(rel, t, np.array(est))
    assert res.n_relations == 99 and res.n_matched == 99 and res.n_unmatched == 0
    assert res.abs_translational[0] < 1e-9 and res.abs_rotational[0] < 1e-7
    assert res.sqr_translational[0] < 1e-18


def test_known_perturbation_hand_computed():
    t = np.array([1.0, 2.0, 3.0, 4.0])
    est = np.array([[0.0, 0.0, 0.0], [1.1, 0.2, 0.1], [0.0, 0.0, np.pi / 2], [-0.1, 1.0, np.pi + 0.05]])
    rel = np.array(
        [
            [1.0, 2.0, 1.0, 0.0, 0.0],  # d_hat = (1.1, 0.2, 0.1): e = (0.1, 0.2, 0.1)
            [3.0, 4.0, 1.0, 0.0, np.pi / 2],  # d_hat = (1, 0.1, pi/2 + 0.05): e = R(-pi/2)(0, 0.1) = (0.1, 0)
        ]
    )
    res = evaluate_relations(rel, t, est)
    np.testing.assert_allclose(res.translational, [math.sqrt(0.05), 0.1], atol=1e-12)
    np.testing.assert_allclose(res.rotational, np.degrees([0.1, 0.05]), atol=1e-9)
    a, b = math.sqrt(0.05), 0.1
    assert res.abs_translational == pytest.approx(((a + b) / 2, abs(a - b) / math.sqrt(2)))
    assert res.sqr_translational == pytest.approx(((a * a + b * b) / 2, abs(a * a - b * b) / math.sqrt(2)))
    ra, rb = math.degrees(0.1), math.degrees(0.05)
    assert res.abs_rotational == pytest.approx(((ra + rb) / 2, abs(ra - rb) / math.sqrt(2)))
    assert res.sqr_rotational == pytest.approx(((ra**2 + rb**2) / 2, abs(ra**2 - rb**2) / math.sqrt(2)))
    # Cartographer's e = d_hat * d*^-1: same rotation, translation t_hat - R(0.05) t* for the second one
    carto = evaluate_relations(rel, t, est, convention="cartographer")
    np.testing.assert_allclose(carto.rotational, res.rotational)
    assert carto.translational[1] == pytest.approx(math.hypot(1 - math.cos(0.05), 0.1 - math.sin(0.05)))
    text = res.summary()
    first = f"Abs translational error {(a + b) / 2:.5f} +/- {abs(a - b) / math.sqrt(2):.5f} m"
    assert text.splitlines()[0] == first
    names = [ln.split(" error")[0] for ln in text.splitlines()[:4]]
    assert names == ["Abs translational", "Sqr translational", "Abs rotational", "Sqr rotational"]
    assert res.as_dict()["abs_rotational_mean_deg"] == pytest.approx((ra + rb) / 2)


def test_rotation_error_wraps():
    t = np.array([0.0, 1.0])
    est = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -3.1]])
    res = evaluate_relations(np.array([[0.0, 1.0, 0.0, 0.0, 3.1]]), t, est)
    assert res.rotational[0] == pytest.approx(math.degrees(2 * math.pi - 6.2))


def test_unmatched_counted_and_tolerance():
    t, truth = random_trajectory(10)
    rel = relations_of(t, truth, [(0, 1), (2, 5), (3, 4)])
    rel[0, 0] += 5e-7  # within the default 1e-6 s
    rel[1, 1] += 2e-6  # not
    rel[2, 0] = 5.0  # not in the trajectory at all
    order = np.random.default_rng(0).permutation(10)  # trajectory order does not matter
    res = evaluate_relations(rel, t[order], truth[order])
    assert (res.n_relations, res.n_matched, res.n_unmatched) == (3, 1, 2)
    assert res.matched.tolist() == [True, False, False]
    assert evaluate_relations(rel, t, truth, tolerance=1e-5).n_matched == 2
    empty = evaluate_relations(rel, [], np.empty((0, 3)))
    assert empty.n_matched == 0 and math.isnan(empty.abs_translational[0])


def test_read_relations_and_errors(tmp_path):
    p = tmp_path / "x.relations"
    p.write_text("# comment\n\n976052905.167303 976052911.885496 -0.056990 -0.128430 0 0 0 -1.682210\n")
    rel = read_relations(p)
    assert rel.shape == (1, 5)
    assert rel[0].tolist() == [976052905.167303, 976052911.885496, -0.05699, -0.12843, -1.68221]
    p.write_text("1 2 3 4 0 0 0 5\n1 2 3 4 0 0 5\n")
    with pytest.raises(ValueError, match=r"x\.relations:2: 7 fields, expected 8"):
        read_relations(p)
    p.write_text("1 2 3 4 0 0 0 abc\n")
    with pytest.raises(ValueError, match=r"x\.relations:1: 'abc' is not a number"):
        read_relations(p)
    p.write_text("1 2 3 4 0 0.2 0 1\n")
    with pytest.raises(ValueError, match=r"x\.relations:1: not a planar relation"):
        read_relations(p)
    p.write_text("1 2 nan 4 0 0 0 1\n")
    with pytest.raises(ValueError, match=r"x\.relations:1: non-finite"):
        read_relations(p)


def test_read_trajectory(tmp_path):
    p = tmp_path / "traj.tum"
    yaw = 2.5
    qz, qw = 2 * math.sin(yaw / 2), 2 * math.cos(yaw / 2)
    p.write_text(f"# t x y z qx qy qz qw\n10.000001 1 2 0 0 0 {qz} {qw}\n")
    t, poses = read_trajectory(p)  # the quaternion is normalised
    assert t.tolist() == [10.000001]
    np.testing.assert_allclose(poses, [[1.0, 2.0, yaw]])
    p.write_text("1 2 3 0 0 0 1\n")
    with pytest.raises(ValueError, match=r"traj\.tum:1: 7 fields, expected 8"):
        read_trajectory(p)
    p.write_text("1 2 3 0 0 0 0 0\n")
    with pytest.raises(ValueError, match=r"traj\.tum:1: zero quaternion"):
        read_trajectory(p)


@pytest.mark.skipif(not INTEL_REL.is_file(), reason="intel.relations not in /work/shared/data/real")
def test_intel_relations_file():
    rel = read_relations(INTEL_REL)
    assert rel.shape == (2984, 5)
    assert rel[0].tolist() == [976052905.167303, 976052911.885496, -0.05699, -0.12843, -1.68221]


@pytest.mark.skipif(not (INTEL_CLF.is_file() and INTEL_REL.is_file()), reason="Intel data not present")
def test_intel_raw_odometry_score(capsys):
    """Raw odometry (FLASER odom fields) against the 2,984 Kümmerle relations.

    Measured: Abs translational 7.370 +/- 14.352 m, Sqr 260.2 +/- 781.4 m^2, Abs rotational
    39.17 +/- 53.80 deg, Sqr 4427 +/- 7490 deg^2. The issue's 7.37 m is the mean ABSOLUTE translational
    error; it is dominated by the relations spanning loop closures (|dt| up to 2,327 s): on the 1,683
    relations with |dt| <= 3 s the mean is 0.021 m."""
    recs = [(r.timestamp, r.odom_pose) for r in CarmenReader(INTEL_CLF)]
    t = np.array([r[0] for r in recs])
    poses = np.array([r[1] for r in recs])
    rel = read_relations(INTEL_REL)
    res = evaluate_relations(rel, t, poses)
    assert res.n_matched == 2984 and res.n_unmatched == 0
    assert res.abs_translational[0] == pytest.approx(7.370, abs=0.001)
    assert res.abs_translational[1] == pytest.approx(14.352, abs=0.001)
    assert res.sqr_translational[0] == pytest.approx(260.22, abs=0.01)
    assert res.abs_rotational[0] == pytest.approx(39.166, abs=0.001)
    assert res.sqr_rotational[0] == pytest.approx(4427.4, abs=0.1)
    short = np.abs(rel[:, 1] - rel[:, 0]) <= 3.0
    assert short.sum() == 1683
    assert res.translational[short].mean() == pytest.approx(0.0213, abs=1e-3)
    # the command line prints the same figures
    assert main([str(INTEL_REL), str(INTEL_CLF)]) == 0
    out = capsys.readouterr().out
    assert "Abs translational error 7.37024 +/- 14.35153 m" in out
    assert "relations matched 2984 of 2984 (0 unmatched)" in out


def test_relations_that_match_no_pose_are_an_error_naming_both_files(tmp_path, capsys):
    """A relations file and a trajectory that do not belong together: the statistics print as null in
    JSON (not NaN, which is no JSON), and both command lines end with exit status 2 naming the files."""
    import json

    from hybridmap.cli import main as cli_main

    t, truth = random_trajectory(6)
    traj = tmp_path / "traj.tum"
    traj.write_text(
        "".join(
            f"{s:.6f} {x} {y} 0 0 0 {math.sin(a / 2)} {math.cos(a / 2)}\n"
            for s, (x, y, a) in zip(t, truth, strict=True)
        )
    )
    rel = tmp_path / "x.relations"
    rel.write_text(
        "".join(
            f"{a + 500:.6f} {b + 500:.6f} {x} {y} 0 0 0 {a_}\n"
            for a, b, x, y, a_ in relations_of(t, truth, [(0, 2), (1, 3)])
        )
    )
    assert cli_main(["eval", "relations", str(rel), str(traj), "--json"]) == 2
    captured = capsys.readouterr()

    def no_constant(name):
        raise ValueError(f"{name} is not JSON")

    out = json.loads(captured.out, parse_constant=no_constant)  # valid JSON: no NaN
    assert out["matched"] == 0 and out["abs_translational_mean_m"] is None
    assert f"no relation of {rel} matched a pose of {traj} (stamps {t[0]:.3f}-{t[-1]:.3f} s" in captured.err
    assert main([str(rel), str(traj)]) == 2
    assert "no relation of" in capsys.readouterr().err
    # the same files shifted back in time match, and both commands succeed
    rel.write_text(
        "".join(
            f"{a:.6f} {b:.6f} {x} {y} 0 0 0 {a_}\n"
            for a, b, x, y, a_ in relations_of(t, truth, [(0, 2), (1, 3)])
        )
    )
    assert cli_main(["eval", "relations", str(rel), str(traj), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["matched"] == 2


# -- bad trajectories and relations through ``hybridmap eval relations``: one line, file:line, exit 2 -------


def _tum_line(t: str, x: float = 0.0, y: float = 0.0, q=(0.0, 0.0, 0.0, 1.0)) -> str:
    return f"{t} {x} {y} 0 {q[0]} {q[1]} {q[2]} {q[3]}"


TRAJ = [_tum_line(f"{10 + k}.000000", 0.1 * k) for k in range(4)]
RELS = ["10.000000 11.000000 0.1 0 0 0 0 0", "11.000000 12.000000 0.1 0 0 0 0 0"]


@pytest.mark.parametrize(
    ("traj", "rels", "where", "needle"),
    [
        (  # scored without complaint: which pose of the two?
            [*TRAJ, _tum_line("11.000000", 100.0)],
            RELS,
            "t.tum:5",
            "timestamp 11.000000 has a pose at line 2 already, a different one ([0.1, 0.0, 0.0] and "
            "[100.0, 0.0, 0.0]): one pose per timestamp",
        ),
        (  # roll 90 deg was projected to yaw silently
            [TRAJ[0], _tum_line("11.000000", 0.1, q=(0.7071, 0.0, 0.0, 0.7071)), *TRAJ[2:]],
            RELS,
            "t.tum:2",
            "quaternion (0.7071, 0, 0, 0.7071) tilts the pose 90.00 deg out of the plane",
        ),
        (  # printed a 300-digit error "+/- inf" with numpy RuntimeWarnings
            [_tum_line("10.000000", 1e308), *TRAJ[1:]],
            RELS,
            "t.tum:1",
            "position (1e+308, 0) is beyond 1e+07 m",
        ),
        (TRAJ, ["10.000000 10.000000 0.1 0 0 0 0 0"], "r.relations:1", "timestamp1 equals timestamp2"),
        (TRAJ, ["10.000000 11.000000 1e308 0 0 0 0 0"], "r.relations:1", "translation (1e+308, 0) is beyond"),
        (TRAJ, ["10.000000 11.000000 0.1 0 0 0 0 1e300"], "r.relations:1", "yaw 1e+300 is not an angle"),
    ],
    ids=["repeated-stamp", "roll-90", "x-1e308", "t1-eq-t2", "rel-x-1e308", "rel-yaw-1e300"],
)
def test_bad_input_to_eval_relations_is_one_line(tmp_path, capsys, traj, rels, where, needle):
    from hybridmap.cli import main

    (tmp_path / "t.tum").write_text("\n".join(traj) + "\n", encoding="utf-8")
    (tmp_path / "r.relations").write_text("\n".join(rels) + "\n", encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy RuntimeWarning reaches the user
        code = main(["eval", "relations", str(tmp_path / "r.relations"), str(tmp_path / "t.tum")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"hybridmap: error: {tmp_path / where}: {needle}"), err[0]


def test_exact_repeats_and_small_tilts_are_accepted(tmp_path, capsys):
    """A pose logged twice unchanged, and a tilt of 0.1 deg (float noise of a 3-D tool), still score."""
    from hybridmap.cli import main

    half = math.radians(0.1) / 2
    traj = [TRAJ[0], TRAJ[1], TRAJ[1], _tum_line("12.000000", 0.2, q=(math.sin(half), 0, 0, math.cos(half)))]
    (tmp_path / "t.tum").write_text("\n".join(traj) + "\n", encoding="utf-8")
    (tmp_path / "r.relations").write_text("\n".join(RELS) + "\n", encoding="utf-8")
    assert main(["eval", "relations", str(tmp_path / "r.relations"), str(tmp_path / "t.tum")]) == 0
    assert "relations matched 2 of 2" in capsys.readouterr().out
    t, _ = read_tum(tmp_path / "t.tum")  # hybridmap.tum's reader applies the same rules
    assert t.size == 4
    (tmp_path / "d.tum").write_text("\n".join([*TRAJ, _tum_line("11.000000", 5.0)]) + "\n", encoding="utf-8")
    with pytest.raises(ValueError, match=r"d\.tum:5: timestamp 11\.000000 has a pose at line 2 already"):
        read_tum(tmp_path / "d.tum")
