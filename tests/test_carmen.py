"""CARMEN log reader (drivers.carmen) and the common log interface (drivers.log_source).

Uses tests/data/intel_head.clf (the first 600 lines of the Intel Research Lab log); one test reads the
full log at /work/shared/data/real/intel.clf and is skipped when it is absent.
"""

from __future__ import annotations

import bz2
import gzip
import itertools
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.carmen import CarmenReader, read_carmen_odometry
from drivers.log_source import (
    LogError,
    LogRecord,
    LogSource,
    LogWarning,
    ReorderBuffer,
    as_record,
    detect_format,
    open_log,
)
from drivers.scan import Scan, ScanError

DATA = Path(__file__).parent / "data"
HEAD = DATA / "intel_head.clf"
FULL = Path("/work/shared/data/real/intel.clf")

TRAILER = "nohost 0.0"


def flaser_lines(path: Path) -> list[list[str]]:
    """FLASER lines of a file, split (an independent, naive reading for comparison)."""
    return [ln.split() for ln in path.read_text().splitlines() if ln.startswith("FLASER")]


def flaser(ranges, odom=(0.0, 0.0, 0.0), t="100.000000", n=None) -> str:
    n = len(ranges) if n is None else n
    o = " ".join(f"{v:.6f}" for v in odom)
    return f"FLASER {n} {' '.join(str(r) for r in ranges)} {o} {o} {t} {TRAILER}"


def write_log(tmp_path: Path, *lines: str, name: str = "t.clf") -> Path:
    p = tmp_path / name
    p.write_text("# test log\n" + "\n".join(lines) + "\n")
    return p


# -- the Intel excerpt --------------------------------------------------------------------------------


def test_excerpt_records_sorted_and_exact():
    reader = CarmenReader(HEAD)
    recs = list(reader)
    lines = flaser_lines(HEAD)
    assert len(recs) == len(lines) == 199
    assert reader.records == 199 and reader.counts["ODOM"] == 390 and reader.counts["PARAM"] == 2
    ts = np.array([r.timestamp for r in recs])
    assert np.all(np.diff(ts) >= 0)
    assert reader.reordered == 8  # the excerpt's out-of-order places (by at most 0.60 s)
    # every FLASER line comes out once, values unchanged
    by_stamp = {f[-3]: f for f in lines}
    assert sorted(by_stamp) == sorted(r.stamp_text for r in recs)
    for r in recs:
        f = by_stamp[r.stamp_text]
        raw = np.array(f[2:182], dtype=float)
        assert r.timestamp == float(f[-3])
        assert r.scan.timestamp == r.timestamp
        np.testing.assert_array_equal(r.odom_pose, np.array(f[185:188], dtype=float))
        expect = np.where(raw >= 80.0, np.inf, raw)
        np.testing.assert_array_equal(r.scan.ranges, expect)
    assert reader.no_returns == sum(int((np.array(f[2:182], dtype=float) == 81.83).sum()) for f in lines)


def test_excerpt_beam_layout_and_no_return():
    rec = next(iter(CarmenReader(HEAD)))
    assert rec.scan.n == 180
    np.testing.assert_allclose(rec.scan.angles, -np.pi / 2 + np.arange(180) * np.pi / 180)
    assert rec.scan.range_max == 80.0
    assert np.isinf(rec.scan.ranges).sum() >= 1  # the 81.83 no-return reading
    assert rec.stamp_text == "976052857.337530"
    assert rec.scan.source.endswith("intel_head.clf:15")  # file line of the first FLASER


def test_reorder_buffer_bounded_while_streaming():
    reader = CarmenReader(HEAD, reorder_window=2.0)
    peak = 0
    for _ in reader:
        peak = max(peak, reader.buffered)
    # ~11 scans a second: a 2 s window holds a few dozen scans, never the whole file
    assert 0 < peak < 40
    assert reader.buffered == 0


def test_window_too_small_raises_with_line():
    with pytest.raises(LogError, match=r"intel_head\.clf:\d+: .*reorder window of 0\.1 s") as info:
        list(CarmenReader(HEAD, reorder_window=0.1))
    assert info.value.line is not None and info.value.path.endswith("intel_head.clf")


def test_window_too_small_skip_counts():
    with pytest.warns(LogWarning):
        reader = CarmenReader(HEAD, reorder_window=0.1, on_error="skip")
        recs = list(reader)
    assert reader.skipped > 0 and len(recs) == 199 - reader.skipped
    assert np.all(np.diff([r.timestamp for r in recs]) >= 0)


def test_file_order_without_window():
    recs = list(CarmenReader(HEAD, reorder_window=None))
    assert [r.stamp_text for r in recs] == [f[-3] for f in flaser_lines(HEAD)]


def test_open_log_dispatch_and_compressed(tmp_path):
    assert detect_format(HEAD) == "carmen"
    assert isinstance(open_log(HEAD), LogSource) and isinstance(open_log(HEAD), CarmenReader)
    plain = [r.stamp_text for r in open_log(HEAD)]
    odd = tmp_path / "intel.txt"
    shutil.copy(HEAD, odd)
    assert detect_format(odd) == "carmen"
    assert [r.stamp_text for r in open_log(odd)] == plain
    gz = tmp_path / "intel.clf.gz"
    gz.write_bytes(gzip.compress(HEAD.read_bytes()))
    bz = tmp_path / "intel.clf.bz2"
    bz.write_bytes(bz2.compress(HEAD.read_bytes()))
    assert [r.stamp_text for r in open_log(gz)] == plain
    assert [r.stamp_text for r in open_log(bz)] == plain
    junk = tmp_path / "x.dat"
    junk.write_text("hello world\n")
    with pytest.raises(LogError, match="unknown log format"):
        open_log(junk)


# -- malformed input ------------------------------------------------------------------------------------


def test_wrong_field_count_names_file_and_line(tmp_path):
    good = flaser([1.0] * 180)
    bad = " ".join(good.split()[:175])
    p = write_log(tmp_path, good, bad, name="intel.clf")
    with pytest.raises(LogError, match=r"intel\.clf:3: FLASER has 175 fields, expected 191"):
        list(CarmenReader(p))


def test_non_number_is_named(tmp_path):
    f = flaser([1.0] * 10).split()
    f[5] = "1.2x"
    p = write_log(tmp_path, " ".join(f))
    with pytest.raises(LogError, match=r"t\.clf:2: FLASER field 6 of 21 is '1\.2x', not a number"):
        list(CarmenReader(p))
    p2 = write_log(tmp_path, flaser([1.0] * 3, n=3).replace("FLASER 3", "FLASER three"), name="u.clf")
    with pytest.raises(LogError, match="num_readings is 'three', not an integer"):
        list(CarmenReader(p2))


def test_skip_counts_and_never_shifts(tmp_path):
    lines = [flaser([1.0 + k] * 10, t=f"{100 + k}.000000") for k in range(6)]
    lines[1] = " ".join(lines[1].split()[:-4])  # truncated
    lines[3] = lines[3].replace("FLASER 10", "FLASER 11")  # count disagrees with the fields
    p = write_log(tmp_path, *lines)
    reader = CarmenReader(p, on_error="skip")
    with pytest.warns(LogWarning, match="line skipped"):
        recs = list(reader)
    assert reader.skipped == 2 and reader.skipped_lines == [3, 5]
    assert [r.stamp_text for r in recs] == ["100.000000", "102.000000", "104.000000", "105.000000"]
    for r in recs:  # each record keeps its own values: nothing was re-aligned
        assert np.all(r.scan.ranges == 1.0 + (r.timestamp - 100))


def test_skip_summary_warning(tmp_path):
    lines = [flaser([1.0] * 4, t=f"{100 + k}.0")[:-12] for k in range(8)]  # all truncated
    p = write_log(tmp_path, *lines)
    reader = CarmenReader(p, on_error="skip", max_warnings=2)
    with pytest.warns(LogWarning) as rec:
        assert list(reader) == []
    msgs = [str(w.message) for w in rec]
    assert len(msgs) == 3 and "skipped 8 malformed lines" in msgs[-1]
    assert reader.skipped_lines == list(range(2, 10))


@pytest.mark.parametrize("value", ["0.0", "-0.5", "nan", "-inf"])
def test_invalid_readings(tmp_path, value):
    p = write_log(tmp_path, flaser(["1.0", value, "2.0"]))
    with pytest.raises(LogError, match=r"t\.clf:2: FLASER reading 1 is .*ranges must be > 0"):
        list(CarmenReader(p))
    reader = CarmenReader(p, invalid="no_return")
    (rec,) = list(reader)
    assert reader.invalid_readings == 1
    np.testing.assert_array_equal(rec.scan.ranges, [1.0, np.inf, 2.0])


def test_max_valid_range_option(tmp_path):
    p = write_log(tmp_path, flaser([1.0, 30.0, 79.99, 80.0, 81.83, "inf"]))
    (rec,) = list(CarmenReader(p))
    np.testing.assert_array_equal(rec.scan.ranges, [1.0, 30.0, 79.99, np.inf, np.inf, np.inf])
    (rec,) = list(CarmenReader(p, max_valid_range=25.0))
    np.testing.assert_array_equal(rec.scan.ranges, [1.0] + [np.inf] * 5)
    assert rec.scan.range_max == 25.0
    (rec,) = list(CarmenReader(p, max_valid_range=None, range_max=100.0))
    assert rec.scan.ranges[4] == 81.83


def test_fov_options(tmp_path):
    p = write_log(tmp_path, flaser([1.0] * 181))
    (rec,) = list(CarmenReader(p))  # odd count: both ends of the 180-degree sweep
    np.testing.assert_allclose(rec.scan.angles[[0, 90, 180]], [-np.pi / 2, 0.0, np.pi / 2])
    p = write_log(tmp_path, flaser([1.0] * 100), name="f.clf")
    (rec,) = list(CarmenReader(p, fov=math.radians(100), angle_min=math.radians(-40)))
    assert rec.scan.angle_min == pytest.approx(math.radians(-40))
    assert rec.scan.angle_increment == pytest.approx(math.radians(1))


def test_front_laser_offset_param_and_option(tmp_path):
    lines = ["PARAM robot_frontlaser_offset 0.5 nohost 0", flaser([1.0] * 4, odom=(1.0, 2.0, np.pi / 2))]
    p = write_log(tmp_path, *lines)
    reader = CarmenReader(p)
    (rec,) = list(reader)
    np.testing.assert_allclose(rec.odom_pose, [1.0, 2.5, np.pi / 2], atol=1e-6)  # 6 decimals
    assert reader.params["robot_frontlaser_offset"] == "0.5"
    (rec,) = list(CarmenReader(p, laser_offset=(0.0, 0.0, 0.0)))
    np.testing.assert_allclose(rec.odom_pose, [1.0, 2.0, np.pi / 2], atol=1e-6)
    p2 = write_log(tmp_path, "PARAM robot_frontlaser_offset abc nohost 0", name="b.clf")
    with pytest.raises(LogError, match=r"b\.clf:2: PARAM robot_frontlaser_offset is 'abc'"):
        list(CarmenReader(p2))


def robotlaser(ranges, rem=(), laser_pose=(1.0, 2.0, 0.5), robot_pose=(0.9, 2.0, 0.5), t="200.5") -> str:
    head = f"ROBOTLASER1 0 -1.5 3.0 0.01 10.0 0.01 0 {len(ranges)} " + " ".join(map(str, ranges))
    rems = f" {len(rem)} " + " ".join(map(str, rem))
    poses = " ".join(map(str, (*laser_pose, *robot_pose)))
    return f"{head}{rems} {poses} 0.0 0.0 0.5 0.3 0.0 {t} {TRAILER}"


def test_robotlaser1(tmp_path):
    p = write_log(
        tmp_path, robotlaser([1.0, 12.0, 10.0, 3.0], rem=(0.1, 0.2)), robotlaser([2.0, 2.0], t="199.0")
    )
    recs = list(CarmenReader(p))
    assert [r.stamp_text for r in recs] == ["199.0", "200.5"]
    r = recs[1]
    assert r.scan.angle_min == -1.5 and r.scan.angle_increment == 0.01 and r.scan.range_max == 10.0
    np.testing.assert_array_equal(r.scan.ranges, [1.0, np.inf, np.inf, 3.0])  # >= max_range: no return
    np.testing.assert_array_equal(r.odom_pose, [1.0, 2.0, 0.5])  # laser_pose, offset already applied
    bad = robotlaser([1.0, 2.0], rem=(0.1,)).replace(" 1 0.1 ", " 2 0.1 ")
    p2 = write_log(tmp_path, bad, name="r.clf")
    with pytest.raises(LogError, match=r"r\.clf:2: ROBOTLASER1 has 27 fields, expected 28"):
        list(CarmenReader(p2))


def test_repeated_timestamp_names_both_lines(tmp_path):
    """Two FLASER messages with one ipc_timestamp were both delivered: trajectory.tum got two lines with
    one time. A malformed line now: LogError naming both lines, or skipped with a warning."""
    lines = HEAD.read_text().splitlines()
    k5, k6 = [i for i, ln in enumerate(lines) if ln.startswith("FLASER")][5:7]
    f = lines[k6].split()
    f[-3] = lines[k5].split()[-3]
    lines[k6] = " ".join(f)
    p = tmp_path / "twice.clf"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(
        LogError,
        match=rf"twice\.clf:{k6 + 1}: message at t={f[-3]} has the timestamp of line {k5 + 1} \(a message "
        r"logged twice\?\)",
    ) as info:
        list(CarmenReader(p))
    assert info.value.line == k6 + 1
    reader = CarmenReader(p, on_error="skip")
    with pytest.warns(LogWarning, match=rf"twice\.clf:{k6 + 1}: .* \(line skipped\)"):
        recs = list(reader)
    assert reader.skipped_lines == [k6 + 1] and len(recs) == 198
    assert np.all(np.diff([r.timestamp for r in recs]) > 0)
    # a line scanned again later than the window: the too-late error, as before
    with pytest.raises(LogError, match=r"t\.clf:4: .*reorder window of 2\.0 s"):
        list(CarmenReader(write_log(tmp_path, flaser([1.0]), flaser([1.0], t="103.0"), flaser([1.0]))))


def test_reorder_buffer_unique_keys():
    """``unique=True``: a key equal to one held, or to the last released (the only released key a placeable
    key can equal), is refused naming the first; without it ties are kept in input order."""
    buf: ReorderBuffer[str] = ReorderBuffer(1.0, unique=True)
    assert buf.push(9.0, "a", "x.clf", 1) == []
    assert buf.push(9.5, "b", "x.clf", 2) == []
    with pytest.raises(LogError, match=r"^x\.clf:3: message at t=9\.500000 has the timestamp of line 2 "):
        buf.push(9.5, "c", "x.clf", 3)
    assert buf.push(10.0, "d", "x.clf", 4) == ["a"]  # 9.0 released: 9.0 is 10.0 - window
    with pytest.raises(LogError, match=r"message at t=9\.000000 has the timestamp of line 1 "):
        buf.push(9.0, "e", "x.clf", 5)
    with pytest.raises(LogError, match=r"has the timestamp of message 7 on /scan "):
        b2: ReorderBuffer[str] = ReorderBuffer(0.0, unique=True)
        b2.push(1.0, "a", where="message 7 on /scan")
        b2.push(1.0, "b")
    assert buf.flush() == ["b", "d"]
    ties: ReorderBuffer[str] = ReorderBuffer(1.0)
    assert [*ties.push(5.0, "a"), *ties.push(5.0, "b"), *ties.flush()] == ["a", "b"]


def test_absurd_angles_refused(tmp_path):
    """angle_min 1e18 was read (float precision leaves no direction in it); within a turn either way is."""
    p = write_log(tmp_path, robotlaser([1.0, 2.0]).replace("ROBOTLASER1 0 -1.5 ", "ROBOTLASER1 0 1e18 "))
    with pytest.raises(LogError, match=r"t\.clf:2: ROBOTLASER1 start_angle is 1e\+18, not an angle within"):
        list(CarmenReader(p))
    p = write_log(tmp_path, robotlaser([1.0, 2.0]).replace("ROBOTLASER1 0 -1.5 ", "ROBOTLASER1 0 -6.28 "))
    assert next(CarmenReader(p)).scan.angle_min == -6.28
    with pytest.raises(ValueError, match=r"angle_min must be within a turn of 0"):
        CarmenReader(p, angle_min=7.0)


def test_unknown_messages_counted(tmp_path):
    p = write_log(
        tmp_path,
        "SYNC tag nohost 0",
        "TRUEPOS 1 2 3 1 2 3 5.0 nohost 0",
        "RLASER 2 1.0 1.0 0 0 0 0 0 0 6.0 nohost 0",
        flaser([1.0] * 3, t="7.0"),
    )
    reader = CarmenReader(p)
    assert len(list(reader)) == 1
    assert reader.unknown == {"SYNC": 1, "TRUEPOS": 1, "RLASER": 1}


def test_odometry_stream():
    odo = read_carmen_odometry(HEAD)
    assert odo.timestamps.size == 390 and odo.poses.shape == (390, 3) and odo.velocities.shape == (390, 3)
    assert np.all(np.diff(odo.timestamps) >= 0)
    first = next(ln.split() for ln in HEAD.read_text().splitlines() if ln.startswith("ODOM"))
    assert odo.stamp_text[0] == first[7]
    np.testing.assert_array_equal(odo.poses[0], np.array(first[1:4], dtype=float))


def test_odometry_errors(tmp_path):
    p = write_log(tmp_path, "ODOM 0 0 0 0 0 0 1.0 nohost 0", "ODOM 0 0 0 0 0 1.0 nohost 0")
    with pytest.raises(LogError, match=r"t\.clf:3: ODOM has 9 fields, expected 10"):
        read_carmen_odometry(p)
    with pytest.warns(LogWarning):
        odo = read_carmen_odometry(p, on_error="skip")
    assert odo.timestamps.size == 1 and odo.skipped_lines == (3,)


def test_scan_refuses_non_finite_angle_and_stamp():
    with pytest.raises(ScanError, match=r"angle_min must be finite \(a\.clf:7\), got nan"):
        Scan(np.ones(4), np.nan, 0.5, 5.0, 3.0, source="a.clf:7")
    with pytest.raises(
        ScanError,
        match=r"angle_min must be within a turn of 0 \(\|angle_min\| <= 2 pi \+ 0\.01 rad\) \(a\.clf:7\), "
        r"got 1e\+18",
    ):
        Scan(np.ones(4), 1e18, 0.5, 5.0, 3.0, source="a.clf:7")
    assert (
        Scan(np.ones(4), float(np.float32(-2 * np.pi)), 0.5, 5.0).angle_min < -2 * np.pi
    )  # float32 rounding
    with pytest.raises(ScanError, match=r"timestamp must be finite \(a\.clf:7\), got inf"):
        Scan(np.ones(4), 0.0, 0.5, 5.0, np.inf, source="a.clf:7")
    with pytest.raises(ScanError, match=r"NaN range at beam 0 \(a\.clf:7\)"):
        Scan(np.full(4, np.nan), 0.0, 0.5, 5.0, source="a.clf:7")
    with pytest.raises(ScanError, match=r"empty scan \(a\.clf:7\)"):
        Scan(np.zeros(0), 0.0, 0.5, 5.0, source="a.clf:7")
    # REP 117's -inf is an object too close to measure: never read as "no return" (+inf)
    with pytest.raises(ScanError, match=r"-inf range at beam 1 \(a\.clf:7\): an object closer"):
        Scan(np.array([1.0, -np.inf, np.inf]), 0.0, 0.5, 5.0, source="a.clf:7")
    assert np.isposinf(Scan(np.array([1.0, np.inf, 7.0]), 0.0, 0.5, 5.0).ranges[1:]).all()


def test_record_and_adapter_validation():
    scan = Scan(np.ones(4), -1.0, 0.5, 5.0, 3.0)
    with pytest.raises(ValueError, match="odom_pose"):
        LogRecord(3.0, scan, np.array([0.0, np.nan, 0.0]))

    class Reading:  # the simulator's SensorReading shape
        def __init__(self) -> None:
            self.scan, self.odom_pose = scan, (1.0, 2.0, 3.0)

    rec = as_record(Reading())
    assert rec.timestamp == 3.0 and rec.odom_pose.tolist() == [1.0, 2.0, 3.0]
    assert as_record((scan, (0, 0, 0))).scan is scan
    with pytest.raises(TypeError):
        as_record(42)


@st.composite
def jittered_stream(draw) -> tuple[list[float], float]:
    """A window and a stream of keys: an increasing clock (a few keys per window), each key arriving up to
    ``lag`` late. With ``lag`` within the window (most draws) the stream is out of order but placeable;
    beyond it, some key may come too late. Independent uniform keys (the other strategy) are almost never
    both: 4 of 300 such draws reached the end of the stream out of order."""
    window = draw(st.floats(0.0, 3.0))
    steps = draw(st.lists(st.floats(0.0, 1.0), min_size=4, max_size=60))
    lag = draw(st.sampled_from([0.5, 1.0, 1.0, 1.0, 1.5])) * window
    late = draw(st.lists(st.floats(0.0, 1.0), min_size=len(steps), max_size=len(steps)))
    clock = np.cumsum(steps) * max(window, 1e-3) / 2  # a few keys per window
    return [float(c - lag * d) for c, d in zip(clock, late, strict=True)], window


@settings(max_examples=80, deadline=None)
@given(
    st.one_of(
        st.tuples(st.lists(st.floats(0, 100, allow_nan=False), min_size=1, max_size=60), st.floats(0, 3)),
        jittered_stream(),
        jittered_stream(),
    )
)
def test_reorder_buffer_property(stream):
    """Sorted and complete output when no item is later than the window; a clear error otherwise. The
    buffer holds only the items within the window of the newest key, and releases none before an item
    still to come could precede it."""
    times, window = stream
    buf: ReorderBuffer[int] = ReorderBuffer(window)
    out: list[int] = []
    newest = -math.inf
    for k, t in enumerate(times):
        if t < newest - window:
            with pytest.raises(LogError, match="reorder window"):
                buf.push(t, k)
            return
        newest = max(newest, t)
        released = buf.push(t, k)
        # what is released may no longer be preceded by a placeable key (one >= newest - window)
        assert all(times[j] <= newest - window for j in released)
        out += released
        # what is held is exactly what was pushed and not released, all of it within the window
        held = set(range(k + 1)) - set(out)
        assert len(buf) == len(held)
        assert all(times[j] > newest - window for j in held)
    out += buf.flush()
    assert len(buf) == 0
    assert sorted(out) == list(range(len(times)))
    keys = [(times[k], k) for k in out]
    assert keys == sorted(keys)  # sorted by time, ties in input order
    assert buf.reordered == sum(b < a for a, b in itertools.pairwise(times))


@pytest.mark.skipif(not FULL.is_file(), reason="full Intel log not in /work/shared/data/real")
def test_full_intel_log():
    reader = CarmenReader(FULL)
    n = 0
    last = -math.inf
    for rec in reader:
        assert rec.timestamp >= last
        last = rec.timestamp
        n += 1
    assert n == 13631 and reader.reordered == 631 and reader.no_returns == 68313
    assert reader.counts == {"FLASER": 13631, "ODOM": 26915, "PARAM": 2}
    assert reader.skipped == 0 and reader.unknown == {}
    # the excerpt is the log's beginning, unchanged
    head = HEAD.read_text().splitlines()[2:]
    with open(FULL) as fh:
        assert [next(fh).rstrip("\n") for _ in head] == head


# -- bad input through the command line: one line naming the file and line, exit status 2 ----------------


def _edit_head(tmp_path: Path, edit, name: str = "bad.clf") -> Path:
    """The excerpt with ``edit(lines)`` applied (the 6th FLASER is line 29, its odom_x is field 186)."""
    lines = HEAD.read_text(encoding="utf-8").splitlines()
    edit(lines)
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def _set_field(lines: list[str], lineno: int, field: int, value: str) -> None:
    f = lines[lineno - 1].split()
    f[field - 1] = value
    lines[lineno - 1] = " ".join(f)


def _run_log(tmp_path: Path, capsys, log: Path, extra: str = "") -> tuple[int, list[str]]:
    from hybridmap.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text(
        f"[run]\nmode = 'log'\ntime_budget_s = 60\n[log]\npath = '{log}'\n[sensor]\nr_max = 25.0\n"
        f"tau_deg = 80.0\n{extra}",
        encoding="utf-8",
    )
    code = main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"])
    return code, capsys.readouterr().err.strip().splitlines()


def _assert_one_line(code: int, err: list[str], where: str, needle: str) -> None:
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"hybridmap: error: {where}: "), err[0]
    assert needle in err[0], err[0]


def _param_line(value: str):
    def edit(lines: list[str]) -> None:
        assert lines[11].startswith("PARAM robot_frontlaser_offset")
        _set_field(lines, 12, 3, value)

    return edit


@pytest.mark.parametrize(
    ("edit", "where", "needle"),
    [
        (  # OverflowError in the motion model's variances
            lambda ls: _set_field(ls, 29, 186, "1e300"),
            ":29",
            "FLASER odom_x (field 186) is 1e+300, beyond the 1e+07 m an odometry pose can reach",
        ),
        (  # accepted: the map changed (6 -> 9 keyframes)
            lambda ls: _set_field(ls, 29, 188, "1e300"),
            ":29",
            "FLASER odom_theta (field 188) is 1e+300, beyond the 1e+07 rad",
        ),
        (  # 11 GB and climbing, past the time budget
            lambda ls: _set_field(ls, 29, 186, "100000"),
            ":29",
            "FLASER odometry moves 100000 m in 0.207 s since line 26 (4.83e+05 m/s): more than the 20 m/s "
            "over more than 1 m a robot can move",
        ),
        (  # OverflowError
            _param_line("1e300"),
            ":12",
            "PARAM robot_frontlaser_offset: laser offset 1e+300 m: a laser sits at most 10 m from the "
            "robot's origin",
        ),
        (_param_line("1000"), ":12", "laser offset 1000 m: a laser sits at most 10 m"),  # a 150 MB map
        (_param_line("-12"), ":12", "laser offset -12 m: a laser sits at most 10 m"),
    ],
    ids=["odom-x-1e300", "odom-theta-1e300", "odom-jump-100km", "offset-1e300", "offset-1000", "offset-neg"],
)
def test_impossible_odometry_is_one_line_naming_the_line(tmp_path, capsys, edit, where, needle):
    log = _edit_head(tmp_path, edit)
    code, err = _run_log(tmp_path, capsys, log)
    _assert_one_line(code, err, f"{log}{where}", needle)


def test_plausible_odometry_and_offset_still_read(tmp_path):
    """A 10 m offset and a 0.9 m step between scans (fast but possible) are read as before."""
    log = _edit_head(tmp_path, _param_line("10"))
    reader = CarmenReader(log)
    assert len(list(reader)) == len(list(CarmenReader(HEAD))) and reader.laser_offset[0] == 10.0
    lines = [flaser([1.0] * 4, odom=(0.9 * k, 0, 0), t=f"{100 + 0.1 * k:.6f}") for k in range(5)]
    assert len(list(CarmenReader(write_log(tmp_path, *lines)))) == 5
    lines[3] = flaser([1.0] * 4, odom=(50.0, 0, 0), t="100.300000")  # 48 m in 0.1 s
    with pytest.raises(LogError, match=r"t\.clf:5: FLASER odometry moves 48.2 m in 0\.100 s since line 4"):
        list(CarmenReader(write_log(tmp_path, *lines)))
    # skipped as a malformed line, the next ones are measured from the last good one
    with pytest.warns(LogWarning, match="odometry moves"):
        reader = CarmenReader(write_log(tmp_path, *lines), on_error="skip")
        assert len(list(reader)) == 4 and reader.skipped_lines == [5]
    with pytest.raises(ValueError, match="laser offset 11 m: a laser sits at most 10 m"):
        CarmenReader(HEAD, laser_offset=11.0)


@pytest.mark.parametrize(
    ("name", "content", "needle"),
    [
        ("notgz.clf.gz", None, "not gz-compressed data at the start (Not a gzipped file"),
        ("notbz.clf.bz2", None, "not bz2-compressed data at the start (Invalid data stream)"),
        ("cut.clf.gz", "truncated", "the compressed data ends early, after line "),
    ],
)
def test_fake_or_truncated_compressed_log_is_a_log_error(tmp_path, capsys, name, content, needle):
    """Plain text named .gz / .bz2 and a gzip cut in half: tracebacks (BadGzipFile, OSError, EOFError)."""
    p = tmp_path / name
    text = HEAD.read_bytes()
    p.write_bytes(text if content is None else gzip.compress(text)[: len(gzip.compress(text)) // 2])
    with pytest.raises(LogError, match=re.escape(needle)) as e:
        list(CarmenReader(p))
    assert str(e.value).startswith(f"{p}: ")
    with pytest.raises(LogError, match=re.escape(needle)):
        read_carmen_odometry(p)
    code, err = _run_log(tmp_path, capsys, p)
    _assert_one_line(code, err, str(p), needle)


RL = (
    "ROBOTLASER1 0 -1.5708 {fov} {res} 81.9 0.01 0 180 "
    + " ".join(["2.0"] * 180)
    + " 0 "
    + " ".join(["0"] * 11)
    + " 100.0 host 100.0"
)


@pytest.mark.parametrize(
    ("fov", "res", "needle"),
    [
        ("nan", "0.0175", "ROBOTLASER1 fov is nan, not a field of view in (0, 2 pi + 0.01] rad"),
        ("7", "0.0175", "ROBOTLASER1 fov is 7, not a field of view"),
        ("3.1416", "1e-300", "ROBOTLASER1 angular_resolution is 1e-300 rad, below the 0.0001 rad"),
        # the file:line was printed twice (the scan's source inside the message)
        ("3.1416", "10", "ROBOTLASER1 180 beams 10.0 rad apart span 1790.0000 rad, more than a full turn"),
    ],
)
def test_robotlaser1_bad_fov_and_resolution(tmp_path, capsys, fov, res, needle):
    log = write_log(tmp_path, RL.format(fov=fov, res=res))
    code, err = _run_log(tmp_path, capsys, log)
    _assert_one_line(code, err, f"{log}:2", needle)
    assert err[0].count(str(log)) == 1
    assert len(list(CarmenReader(write_log(tmp_path, RL.format(fov="3.1416", res="0.0175"))))) == 1


def test_reorder_hint_names_the_config_key_that_widens_the_window(tmp_path, capsys):
    """'(increase reorder_window)' named an option the [log] config did not have: the message names
    ``[log] reorder_window_s``, and that key, set to inf, sorts the whole log (the run goes through)."""

    def back(lines: list[str]) -> None:
        k = [i for i, ln in enumerate(lines) if ln.startswith("FLASER")][50]
        f = lines[k].split()
        f[188] = f"{float(f[188]) - 100:.6f}"
        lines[k] = " ".join(f)

    log = _edit_head(tmp_path, back)
    code, err = _run_log(tmp_path, capsys, log)
    assert code == 2 and len(err) == 1, err
    assert "later than the reorder window of 2.0 s allows: the log is not in time order" in err[0]
    assert "sort its messages by timestamp" in err[0] and "[log] reorder_window_s" in err[0]
    from hybridmap.cli import main

    cfg = tmp_path / "c.toml"
    out = tmp_path / "out_sorted"
    assert main(["run", str(cfg), "--out", str(out), "--quiet", "--set", "log.reorder_window_s=inf"]) == 0
    from hybridmap.tum import read_tum

    t, _ = read_tum(out / "trajectory.tum")  # sorted, not passed through in file order
    assert len(t) > 100 and np.all(np.diff(t) > 0)
