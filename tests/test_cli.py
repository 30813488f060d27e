"""The command line's bad-input paths: each gets one clear line naming the file and key, a non-zero exit
status, and no half-written output folder without a report saying it failed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hybridmap.cli import main
from hybridmap.config import (
    ConfigError,
    corner_assumption_warnings,
    load_config,
    parse_override,
    sensor_warnings,
)


def _write(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[sensor]\nr_maxx = 5\n", "[sensor] unknown key 'r_maxx'"),
        ("[sensor]\nr_max = 'far'\n", "[sensor] r_max: expected a number"),
        ("[sensors]\nr_max = 5\n", "unknown section [sensors]"),
        ("[sensor]\nr_max = -1\n", "[sensor] r_max: must be > 0"),
        ("[planner]\nlam = -0.5\n", "[planner] lam: must be >= 0"),
        ("[planner]\nrho = 0\n", "[planner] rho: must be > 0"),
        ("[planner]\nmin_overlap_angle_deg = -10\n", "[planner] min_overlap_angle_deg: must be >= 0"),
        ("[planner]\nrelax_overlap = 2\n", "[planner] relax_overlap: expected"),
        ("[planner]\nlookahead = -1\n", "[planner] lookahead: must be >= 0"),
        ("[planner]\ncorner_clearance = -0.1\n", "[planner] corner_clearance: must be >= 0"),
        ("[slam]\nalign_gate_sigma = -2\n", "[slam] align_gate_sigma: must be >= 0"),
        ("[planner]\nlookahead = 4\ntour = true\n", "[planner] lookahead: 4 together with tour"),
        ("[sensor]\ntau_deg = 95\n", "[sensor] tau_deg: must be in (0, 90)"),
        ("[planner]\nstrategy = 'random'\n", "[planner] strategy: must be one of"),
        ("[world]\nstart = [1, 2]\n", "[world] start: expected [x, y, heading_deg]"),
        ("[run]\nmax_views = 2.5\n", "[run] max_views: expected an integer"),
        ("[sensor\nr_max = 5\n", "not valid TOML"),
        ("[sensor]\nr_max = nan\n", "[sensor] r_max: expected a finite number, got nan"),
        ("[sensor]\nr_max = inf\n", "[sensor] r_max: expected a finite number, got inf"),
        ("[robot]\nradius = nan\n", "[robot] radius: expected a finite number, got nan"),
        ("[sensor]\nrange_sigma = nan\n", "[sensor] range_sigma: expected a finite number"),
        ("[world]\nstart = [1.0, nan, 0]\n", "[world] start: expected a string, got [1.0, nan, 0] or [1]:"),
        ("[world]\nstart = [1, 'a', 0]\n", "start: expected a string, got [1, 'a', 0] or [1]: expected a"),
        ("[mapping]\nmax_point_gap = nan\n", "[mapping] max_point_gap: expected a number, got nan"),
        ("[odometry]\nalpha1 = -1\n", "[odometry] alpha1: must be >= 0"),
        ("[slam]\nscan_links = -1\n", "[slam] scan_links: must be >= 0"),
        ("[slam]\nloop_search_radius = -3\n", "[slam] loop_search_radius: must be >= 0"),
        ("[run]\nsense_after_turn_deg = -10\n", "[run] sense_after_turn_deg: must be >= 0"),
        ("[route]\nsense_every = 0\n", "[route] sense_every: must be > 0"),
        # values no robot has, which ran away in time or memory or made no map (review, session 30)
        ("[sensor]\nrange_sigma = 10\n", "[sensor] range_sigma: must be in [0, 1]"),
        ("[sensor]\nrange_sigma = 1.0\n", "[sensor] range_sigma: 1 m: its noise bound (3 sigma)"),
        ("[sensor]\nr_max = 1e-9\n", "[sensor] r_max: must be in [0.05, 1000]"),
        ("[run]\nseed = -5\n", "[run] seed: must be in [0,"),
        ("[occupancy]\nresolution = 1e-5\n", "[occupancy] resolution: must be in [0.005, 10]"),
        ("[run]\ntrack_every_m = 1e-6\n", "[run] track_every_m: 0 (off) or at least 0.05 m"),
        ("[route]\nsense_every = 1e-9\n", "[route] sense_every: must be in [0.05, 1000]"),
        ("[planner]\nsigma = 1e6\n", "[planner] sigma: must be in [0.01, 100]"),
        ("[planner]\nn_rays = 100000000\n", "[planner] n_rays: must be in [8, 7200]"),
        ("[mapping]\neps = 3\n", "[mapping] eps: must be in [0.0001, 0.5]"),
        ("[sensor]\nr_max = 1.0\n[mapping]\neps = 0.3\n", "[mapping] eps: 0.3 m is more than a quarter"),
        ("[robot]\nsafety_margin = 100\n", "[robot] safety_margin: must be in [0, 5]"),
        ("[planner]\nmin_overlap_angle_deg = 1000\n", "[planner] min_overlap_angle_deg: must be in [0, 360]"),
        ("[world]\nstart = [1, 1, 1e300]\n", "[world] start: |x|, |y| <= 1e6 m and |heading_deg| <= 360"),
        ("[output]\ndatum = [45, 9, 1e300]\n", "[output] datum: expected [latitude, longitude, heading_deg]"),
        ("[tcp]\nport = 70000\n", "[tcp] port: must be in [0, 65535]"),
        ("[run]\nmode = 'route'\n[route]\nwaypoints = [[1, 1], [1e300, 0]]\n", "coordinates beyond 1e6 m"),
    ],
)
def test_bad_config_is_one_clear_line(tmp_path, capsys, text, needle):
    cfg = _write(tmp_path, text)
    code = main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    assert needle in err[0]
    assert str(cfg) in err[0]


def test_inf_only_where_it_means_no_limit(tmp_path):
    cfg = load_config(_write(tmp_path, "[mapping]\nmax_point_gap = inf\n[run]\ntime_budget_s = inf\n"))
    assert cfg.mapping.max_point_gap == float("inf") and cfg.run.time_budget_s == float("inf")
    with pytest.raises(ConfigError, match=r"--set sensor\.r_max=nan: \[sensor\] r_max: expected a finite"):
        load_config(None, ["sensor.r_max=nan"])


def test_an_override_is_named_as_the_origin_of_its_value(tmp_path, capsys):
    """A check across keys names the ``--set`` that gave the value, not the config file, which does not
    hold it (it blamed the file)."""
    cfg = _write(tmp_path, "")
    code = main(["run", str(cfg), "--set", "sensor.tau_deg=95", "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    expected = "--set sensor.tau_deg=95: [sensor] tau_deg: must be in (0, 90), got 95.0"
    assert err[0] == f"hybridmap: error: {expected}"
    code = main(["run", str(cfg), "--set", "world.start=[1,2,3", "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[0].startswith("hybridmap: error: --set world.start=[1,2,3: [world] start:"), err


def test_a_robot_too_large_for_the_world_names_its_radius(tmp_path, capsys):
    cfg = _write(tmp_path, "[robot]\nradius = 4.5\n")
    code = main(["run", str(cfg), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert f"{cfg}: [robot] radius: 4.5 m: [world] start = 'auto' needs a free point 9 m" in err[0]


def test_route_waypoints_outside_the_world_are_refused(tmp_path, capsys):
    """They drove into walls (two contacts, exit 0); now one line naming the waypoint."""
    text = "[run]\nmode = 'route'\n[route]\nwaypoints = [[2.0, 2.3], [1000, 1000]]\n"
    cfg = _write(tmp_path, text)
    code = main(["run", str(cfg), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert f"{cfg}: [route] waypoints: waypoint 1 [1000.0, 1000.0] lies outside the free space" in err[0]


def test_config_and_output_paths_that_are_no_files(tmp_path, capsys):
    """A config path that is a folder, an --out that is a file (or lies under one), an eval argument
    that is a folder: one line each, exit 2, no traceback."""
    assert main(["run", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{tmp_path}: a folder, not a config file" in err[0], err
    cfg, afile = _write(tmp_path, ""), tmp_path / "afile"
    afile.write_text("x")
    for out in (afile, afile / "sub"):
        assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"--out {out}: cannot make the output folder" in err[0], err
    traj = tmp_path / "t.tum"
    traj.write_text("0 0 0 0 0 0 0 1\n")
    assert main(["eval", "relations", str(tmp_path), str(traj)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{tmp_path}: cannot read it" in err[0], err


def test_missing_config_file(tmp_path, capsys):
    code = main(["run", str(tmp_path / "nope.toml"), "--quiet"])
    assert code == 2
    assert "config file not found" in capsys.readouterr().err


def test_missing_world_file_names_key_and_file(tmp_path, capsys):
    cfg = _write(tmp_path, "[world]\npath = 'no_such_world.json'\n")
    out = tmp_path / "out"
    code = main(["run", str(cfg), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert "[world] path" in err and "no_such_world.json" in err
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "failed"
    assert "no_such_world.json" in report["error"]


def test_malformed_world_file(tmp_path, capsys):
    (tmp_path / "bad.json").write_text('{"verts": [[0, 0], [1, 0]]', encoding="utf-8")
    cfg = _write(tmp_path, "[world]\npath = 'bad.json'\n")
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.json" in err[0]
    assert json.loads((out / "report.json").read_text())["status"] == "failed"


def test_world_path_that_is_a_folder_names_the_key(tmp_path, capsys):
    cfg = _write(tmp_path, "")
    code = main(["run", str(cfg), "--set", "world.path=", "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    # the value came from --set, and the line says so
    assert f"--set world.path=: [world] path: '{tmp_path}' is a folder, not a world file" in err[0]


LOG_HEAD = Path(__file__).resolve().parent / "data" / "intel_head.clf"


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda f: f[:100], ":{line}: FLASER has 100 fields, expected 191"),
        (lambda f: [*f[:10], "abc", *f[11:]], ":{line}: FLASER field 11 of 191 is 'abc', not a number"),
        (lambda f: [*f[:10], "nan", *f[11:]], ":{line}: FLASER reading 8 is nan: ranges must be > 0"),
        (lambda f: ["FLASER", "181", *f[2:]], ":{line}: FLASER has 191 fields, expected 192"),
    ],
)
def test_malformed_log_is_one_clear_line(tmp_path, capsys, edit, needle):
    """A malformed CARMEN line ends the run with file:line and exit status 2, not a traceback."""
    lines = LOG_HEAD.read_text(encoding="utf-8").splitlines()
    k = [i for i, ln in enumerate(lines) if ln.startswith("FLASER")][5]
    lines[k] = " ".join(edit(lines[k].split()))
    log = tmp_path / "bad.clf"
    log.write_text("\n".join(lines) + "\n", encoding="utf-8")
    cfg = _write(tmp_path, f"[run]\nmode = 'log'\n[log]\npath = '{log.name}'\n")
    out = tmp_path / "out"
    code = main(["run", str(cfg), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    assert f"{log}{needle.format(line=k + 1)}" in err[0]
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "failed" and f"bad.clf:{k + 1}" in report["error"]


def test_repeated_log_timestamp_is_one_clear_line(tmp_path, capsys):
    """Two FLASER lines with one ipc_timestamp were both mapped and written to trajectory.tum."""
    lines = LOG_HEAD.read_text(encoding="utf-8").splitlines()
    j, k = [i for i, ln in enumerate(lines) if ln.startswith("FLASER")][5:7]
    f = lines[k].split()
    f[-3] = lines[j].split()[-3]
    lines[k] = " ".join(f)
    log = tmp_path / "twice.clf"
    log.write_text("\n".join(lines) + "\n", encoding="utf-8")
    cfg = _write(tmp_path, f"[run]\nmode = 'log'\n[log]\npath = '{log.name}'\n")
    code = main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert f"{log}:{k + 1}: message at t={f[-3]} has the timestamp of line {j + 1}" in err[0]


def test_a_binary_file_named_like_a_log_is_not_read_as_an_empty_log(tmp_path, capsys):
    log = tmp_path / "x.clf"
    log.write_bytes(b"# header\n" + bytes(range(256)) * 4)
    cfg = _write(tmp_path, f"[run]\nmode = 'log'\n[log]\npath = '{log.name}'\n")
    code = main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert f"{log}:2: binary data (a NUL byte): not a CARMEN text log" in err[0]


def test_invalid_readings_can_be_read_as_no_return_from_the_config(tmp_path, capsys):
    """[log] invalid_readings = "no_return": the NaN and zero readings that stop the run by default are
    read as no return and counted in the report."""
    lines = LOG_HEAD.read_text(encoding="utf-8").splitlines()
    k = [i for i, ln in enumerate(lines) if ln.startswith("FLASER")][5]
    f = lines[k].split()
    lines[k] = " ".join([*f[:10], "nan", "0", *f[12:]])
    log = tmp_path / "bad.clf"
    log.write_text("\n".join(lines) + "\n", encoding="utf-8")
    base = f"[run]\nmode = 'log'\n[log]\npath = '{log.name}'\n"
    cfg = _write(tmp_path, base + "invalid_readings = 'no_return'\n")
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "ok" and report["invalid_readings"] == 2
    code = main(["run", str(cfg), "--set", "log.invalid_readings=skip", "--quiet"])
    assert code == 2 and "[log] invalid_readings: must be one of error, no_return" in capsys.readouterr().err


def test_bad_override_names_the_override(tmp_path, capsys):
    cfg = _write(tmp_path, "")
    code = main(["run", str(cfg), "--set", "sensor.tau_deg=steep", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert "--set sensor.tau_deg=steep" in err and "expected a number" in err


def test_overrides_parse_toml_values():
    assert parse_override("sensor.r_max=2.75") == ("sensor", "r_max", 2.75)
    assert parse_override("slam.pose_graph=false") == ("slam", "pose_graph", False)
    assert parse_override("world.path=house") == ("world", "path", "house")
    assert parse_override("world.start=[1.0, 2.0, 90]") == ("world", "start", [1.0, 2.0, 90])
    with pytest.raises(ConfigError):
        parse_override("r_max=3")
    cfg = load_config(None, ["sensor.r_max=2.75", "slam.pose_graph=false"])
    assert cfg.sensor.r_max == 2.75 and cfg.slam.pose_graph is False


def test_all_bundled_configs_load():
    root = Path(__file__).resolve().parents[1] / "configs"
    names = sorted(p.name for p in root.glob("*.toml"))
    assert {
        "default.toml",
        "fig13.toml",
        "fig14.toml",
        "small_obstacles.toml",
        "glass_door.toml",
        "fig18_loop.toml",
    } <= set(names)
    for p in root.glob("*.toml"):
        load_config(p)


def test_console_script_is_installed():
    r = subprocess.run([sys.executable, "-m", "hybridmap.cli", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "run" in r.stdout


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[sensor]\ntau_deg = 40\n", "[sensor] tau_deg: 40 <= 45"),
        ("[sensor]\ntau_deg = 46\n", "[sensor] n_beams: 360 beams 1 deg apart can miss"),
        ("[sensor]\ntau_deg = 50\nn_beams = 90\n", "n_beams >= 144"),
    ],
)
def test_a_sensor_outside_section_3_2_s_assumption_is_warned_of(tmp_path, text, needle):
    """Theorem 3.1's region assumes every wall corner is detected (Section 3.2): a tau of 45 deg or less,
    or beams too far apart for the tau, get one warning line naming the key; the run goes on."""
    cfg = load_config(_write(tmp_path, text))
    warnings = corner_assumption_warnings(cfg)
    assert len(warnings) == 1 and needle in warnings[0] and str(cfg.source) in warnings[0]


def test_a_partial_view_sensed_in_one_scan_is_warned_of(tmp_path):
    """The planner rates a view by what it would see all round (nbv.SensorModel): exploring with a
    180-deg sensor in one scan gets a warning naming [sensor] fov_deg; in quarters (Figure 10), or
    replaying a log (no planning), none."""
    cfg = load_config(_write(tmp_path, "[sensor]\nfov_deg = 180\nn_beams = 181\n"))
    (warning,) = sensor_warnings(cfg)
    assert f"{cfg.source}: [sensor] fov_deg: 180 deg in one scan" in warning and "quarters = true" in warning
    assert (
        sensor_warnings(
            load_config(None, ["sensor.fov_deg=180", "sensor.n_beams=181", "sensor.quarters=true"])
        )
        == []
    )
    log = ["sensor.fov_deg=180", "sensor.n_beams=181", "run.mode='log'", "log.path='x.clf'"]
    assert sensor_warnings(load_config(None, log)) == []


def test_the_loop_route_explored_instead_warns_that_its_waypoints_are_not_driven():
    """configs/fig18_loop.toml says to explore its world with --set run.mode=explore: that runs, with a
    warning that the [route] waypoints are not driven (an error refused it for a while)."""
    config = Path(__file__).resolve().parents[1] / "configs" / "fig18_loop.toml"
    (warning,) = sensor_warnings(load_config(config, ["run.mode=explore"]))
    assert warning == "--set run.mode=explore: [run] mode: 'explore': the [route] waypoints are not driven"


def test_the_bundled_sensors_meet_section_3_2_s_assumption(tmp_path, capsys):
    configs = Path(__file__).resolve().parents[1] / "configs"
    for name in ("default", "fig13", "fig14", "small_obstacles", "glass_door", "fig18_loop", "intel_log"):
        assert sensor_warnings(load_config(configs / f"{name}.toml")) == [], name
    # the warning reaches the command line's standard error, and the run goes on
    args = ["--set", "sensor.tau_deg=40", "--set", "run.max_views=1", "--set", "world.path=apartment"]
    code = main(["run", str(configs / "default.toml"), "--out", str(tmp_path / "out"), "--quiet", *args])
    err = capsys.readouterr().err
    assert code == 0 and "hybridmap: warning:" in err and "[sensor] tau_deg: 40 <= 45" in err
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert len(report["sensor_warnings"]) == 1 and "tau_deg: 40 <= 45" in report["sensor_warnings"][0]
