"""Mapping from a recorded log (issue: real sensors): keyframes, the run contract, one trajectory line per
scan with the log's own timestamps, and the relations metric from the command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from drivers.carmen import CarmenReader
from hybridmap.cli import main
from hybridmap.tum import read_tum

ROOT = Path(__file__).resolve().parents[1]
EXCERPT = ROOT / "tests" / "data" / "intel_head.clf"


@pytest.mark.parametrize("matcher", ["points", "segments"])
def test_log_replay_writes_the_contract_with_every_scan(tmp_path, matcher):
    out = tmp_path / "intel"
    args = ["run", str(ROOT / "configs" / "intel_log.toml"), "--out", str(out), "--quiet"]
    assert main([*args, "--set", f"slam.matcher={matcher}"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "ok" and report["mode"] == "log" and report["matcher"] == matcher
    for name in ("map.geojson", "map.svg", "occupancy.pgm", "occupancy.yaml", "map.png", "trajectory.tum"):
        assert (out / name).stat().st_size > 0, name
    records = list(CarmenReader(EXCERPT))
    lines = (out / "trajectory.tum").read_text().splitlines()
    assert len(lines) == len(records) == report["scans"]
    # the timestamps are the log's ipc_timestamps, exactly as written
    assert [ln.split()[0] for ln in lines] == [r.stamp_text for r in records]
    t, poses = read_tum(out / "trajectory.tum")
    assert np.all(np.diff(t) >= 0)
    # the robot barely moves in the excerpt: the estimate stays within a few cm of odometry's path length
    odo = np.array([r.odom_pose for r in records])
    assert (
        abs(np.hypot(*np.diff(poses[:, :2], axis=0).T).sum() - np.hypot(*np.diff(odo[:, :2], axis=0).T).sum())
        < 0.5
    )
    assert 2 <= report["keyframes"] < len(records)
    # no tracking between the keyframes of a replay: the path drawn is the keyframes' (the odometry's
    # prediction of each next keyframe had stayed in it, a spike of up to 2 cm at every keyframe)
    gj = json.loads((out / "map.geojson").read_text())
    (path,) = [f["geometry"]["coordinates"] for f in gj["features"] if f["properties"]["role"] == "path"]
    views = [f["geometry"]["coordinates"] for f in gj["features"] if f["properties"]["role"] == "view"]
    assert len(path) == len(views) == report["keyframes"]
    assert np.allclose(path, views, atol=1e-4)


def test_eval_relations_on_a_perturbed_trajectory(tmp_path, capsys):
    # three poses and two relations between them; the trajectory has a 10 cm error on the last pose
    rel = tmp_path / "r.relations"
    rel.write_text("1.000000 2.000000 1.0 0.0 0 0 0 0.0\n2.000000 3.000000 1.0 0.0 0 0 0 0.0\n")
    traj = tmp_path / "t.tum"
    traj.write_text("1.000000 0 0 0 0 0 0 1\n2.000000 1 0 0 0 0 0 1\n3.000000 2.1 0 0 0 0 0 1\n")
    assert main(["eval", "relations", str(rel), str(traj), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["matched"] == 2 and res["unmatched"] == 0
    # errors 0 and 0.1 m: mean 0.05, sample std 0.0707; squared: mean 0.005
    assert abs(res["abs_translational_mean_m"] - 0.05) < 1e-9
    assert abs(res["abs_translational_std_m"] - 0.1 / np.sqrt(2)) < 1e-9
    assert abs(res["sqr_translational_mean_m2"] - 0.005) < 1e-9
    assert res["abs_rotational_mean_deg"] == 0.0


def test_eval_relations_bad_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.relations"
    bad.write_text("1 2 x\n")
    assert main(["eval", "relations", str(bad), str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.relations" in err[0]


SAMPLE = ROOT / "tests" / "data" / "intel_sample.clf"
SAMPLE_RELATIONS = ROOT / "tests" / "data" / "intel_sample.relations"  # intel.relations within the sample


def test_point_matcher_replay_is_accurate_on_real_scans(tmp_path):
    """``[slam] matcher = "points"`` on 169 real Intel scans, scored with the 26 Kuemmerle relations that
    fall inside the excerpt: about a centimetre and a few tenths of a degree, where odometry's heading is
    off by 1.5 degrees."""
    from hybridmap.relations import evaluate_relations, read_relations

    out = tmp_path / "pts"
    args = ["run", str(ROOT / "configs" / "intel_log.toml"), "--out", str(out), "--quiet"]
    args += ["--set", f"log.path={SAMPLE}"]  # the config's matcher: points
    assert main(args) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["matcher"] == "points" and report["alignments_failed"] <= 2
    records = list(CarmenReader(SAMPLE))
    t, poses = read_tum(out / "trajectory.tum")
    assert len(t) == len(records)
    rel = read_relations(SAMPLE_RELATIONS)
    ours = evaluate_relations(rel, t, poses)
    odo = evaluate_relations(rel, t, np.array([r.odom_pose for r in records]))
    assert ours.n_matched == len(rel) == 26
    assert ours.abs_translational[0] < 0.03, ours.summary()
    assert ours.abs_rotational[0] < 0.6, ours.summary()
    # odometry's error over these short relations is mostly its heading (1.5 deg here)
    assert ours.abs_translational[0] < odo.abs_translational[0], (ours.summary(), odo.summary())
    assert ours.abs_rotational[0] < 0.5 * odo.abs_rotational[0], (ours.summary(), odo.summary())


@pytest.mark.parametrize("matcher", ["points", "segments"])
def test_log_whose_scans_have_no_return_is_an_error(tmp_path, capsys, matcher):
    """Every reading at the laser's maximum (81.9 m, no return): exit 0, status ok and an empty map
    (safe_area_m2 0.0, every alignment failed) before; now one line naming the log, exit status 2."""
    lines = EXCERPT.read_text(encoding="utf-8").splitlines()
    for i, ln in enumerate(lines):
        if ln.startswith("FLASER"):
            f = ln.split()
            lines[i] = " ".join(f[:2] + ["81.9"] * int(f[1]) + f[2 + int(f[1]) :])
    log = tmp_path / "allmax.clf"
    log.write_text("\n".join(lines) + "\n", encoding="utf-8")
    cfg = tmp_path / "c.toml"
    cfg.write_text(
        f"[run]\nmode = 'log'\n[log]\npath = '{log.name}'\n[sensor]\nr_max = 25.0\n"
        f"[slam]\nmatcher = '{matcher}'\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(
        f"hybridmap: error: {log}: none of the 199 scans read has a return within 25 m: every reading is at "
        "or beyond the laser's maximum range (80 m)"
    ), err[0]
    assert json.loads((out / "report.json").read_text())["status"] == "failed"
    assert not (out / "map.geojson").exists()
