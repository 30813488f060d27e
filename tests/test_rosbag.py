"""ROS bag reader (drivers.rosbag): bags written here with rosbags' own writers, ROS 1 and ROS 2."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from drivers.carmen import CarmenReader
from drivers.log_source import LogError, detect_format, open_log
from drivers.rosbag import ODOM_TYPE, SCAN_TYPE, RosbagReader, write_rosbag

HEAD = Path(__file__).parent / "data" / "intel_head.clf"
KINDS = [(1, "sqlite3", "x.bag"), (2, "sqlite3", "x_sqlite"), (2, "mcap", "x_mcap")]


def truth(t: float) -> np.ndarray:
    """The synthetic odometry trajectory: linear in x, y and heading, so interpolation is exact."""
    return np.array([0.5 * t, -0.25 * t, float((0.7 * t + np.pi) % (2 * np.pi) - np.pi)])


class BagWriter:
    """Synthetic LaserScan + Odometry messages through rosbags' writer (ROS 1 or ROS 2)."""

    def __init__(
        self,
        path: Path,
        ros: int,
        storage: str = "sqlite3",
        scan_topic: str = "/scan",
        odom_topic: str = "/odom",
    ) -> None:
        self.ros = ros
        self.store = get_typestore(Stores.ROS1_NOETIC if ros == 1 else Stores.LATEST)
        if ros == 1:
            self.w = Writer1(path)
        else:
            plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
            self.w = Writer2(path, version=9, storage_plugin=plugin)
        self.w.open()
        self.sc = self.w.add_connection(scan_topic, SCAN_TYPE, typestore=self.store)
        self.oc = self.w.add_connection(odom_topic, ODOM_TYPE, typestore=self.store)

    def _ser(self, msg, typ):
        return self.store.serialize_ros1(msg, typ) if self.ros == 1 else self.store.serialize_cdr(msg, typ)

    def _header(self, ns: int, frame: str, stamp: tuple[int, int] | None = None):
        T = self.store.types
        sec, nsec = divmod(ns, 1_000_000_000) if stamp is None else stamp
        stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
        extra = {"seq": 0} if self.ros == 1 else {}
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame, **extra)

    def scan(
        self,
        stamp_ns: int,
        ranges,
        angle_min=-1.0,
        inc=0.5,
        rmin=0.1,
        rmax=10.0,
        bag_ns=None,
        angle_max=None,
        stamp=None,
    ):
        T = self.store.types
        r = np.asarray(ranges, dtype=np.float32)
        msg = T[SCAN_TYPE](
            header=self._header(stamp_ns, "laser", stamp),
            angle_min=angle_min,
            angle_max=angle_min + inc * (r.size - 1) if angle_max is None else angle_max,
            angle_increment=inc,
            time_increment=0.0,
            scan_time=0.1,
            range_min=rmin,
            range_max=rmax,
            ranges=r,
            intensities=np.empty(0, np.float32),
        )
        self.w.write(self.sc, stamp_ns if bag_ns is None else bag_ns, self._ser(msg, SCAN_TYPE))

    def odom(self, stamp_ns: int, pose, stamp=None, quat=None) -> None:
        T = self.store.types
        x, y, th = pose
        qx, qy, qz, qw = (0.0, 0.0, math.sin(th / 2), math.cos(th / 2)) if quat is None else quat
        v3 = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        msg = T[ODOM_TYPE](
            header=self._header(stamp_ns, "odom", stamp),
            child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
                ),
                covariance=np.zeros(36),
            ),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=v3, angular=v3), covariance=np.zeros(36)
            ),
        )
        self.w.write(self.oc, stamp_ns, self._ser(msg, ODOM_TYPE))

    def close(self) -> None:
        self.w.close()


def synthetic(path: Path, ros: int, storage: str = "sqlite3", **topics) -> Path:
    """Odometry at 50 Hz from t=1.00 to 3.00 s; scans at 10 Hz from 0.95 s to 3.05 s (offset 3 ms)."""
    w = BagWriter(path, ros, storage, **topics)
    for k in range(101):
        ns = 1_000_000_000 + 20_000_000 * k
        w.odom(ns, truth(ns * 1e-9))
    for k in range(22):
        ns = 950_000_000 + 100_000_000 * k + 3_000_000
        w.scan(ns, [1.0 + 0.25 * k, 2.0, np.nan, np.inf, -np.inf, 0.05, 11.0, 0.0, 10.0])
    w.close()
    return path


@pytest.mark.parametrize(("ros", "storage", "name"), KINDS)
def test_synthetic_bag_values_rep117_and_interpolation(tmp_path, ros, storage, name):
    path = synthetic(tmp_path / name, ros, storage)
    reader = open_log(path)
    assert isinstance(reader, RosbagReader)
    recs = list(reader)
    # scans at 0.953 s (before the first odometry, 47 ms away) and 3.053 s are within max_odom_gap 0.5 s
    # of an end: nearest end pose, never extrapolated
    assert len(recs) == 22 and reader.no_odometry == 0
    for k, rec in enumerate(recs):
        ns = 950_000_000 + 100_000_000 * k + 3_000_000
        assert rec.stamp_text == f"{ns // 10**9}.{ns % 10**9:09d}"
        assert rec.timestamp == float(rec.stamp_text)
        t = ns * 1e-9
        expect = truth(min(max(t, 1.0), 3.0))
        np.testing.assert_allclose(rec.odom_pose, expect, atol=1e-9)
        # REP 117: NaN -> no return, +inf no return, -inf too close -> range_min, outside [min, max] dropped
        r = rec.scan.ranges
        assert r[0] == np.float32(1.0 + 0.25 * k) and r[1] == 2.0
        assert np.isinf(r[[2, 3]]).all() and r[4] == np.float32(0.1)
        assert np.isinf(r[[5, 6, 7]]).all() and r[8] == 10.0
        assert rec.scan.angle_min == -1.0 and rec.scan.angle_increment == 0.5 and rec.scan.range_max == 10.0
    assert reader.nan_readings == 22 and reader.too_close_readings == 22 and reader.out_of_range == 66


def test_nearest_mode_gap_and_missing_odometry(tmp_path):
    path = synthetic(tmp_path / "b.bag", 1)
    rec = list(RosbagReader(path, odom="nearest"))[5]  # scan at 1.453 s: nearest odometry at 1.46 s
    np.testing.assert_allclose(rec.odom_pose, truth(1.46), atol=1e-9)
    reader = RosbagReader(path, max_odom_gap=0.01)
    recs = list(reader)
    assert reader.no_odometry == 2 and len(recs) == 20  # the two scans outside the odometry span
    with pytest.raises(LogError, match=r"b\.bag: message 0 on /scan: no odometry within 0\.01 s"):
        list(RosbagReader(path, max_odom_gap=0.01, missing_odom="error"))


def test_too_close_policies(tmp_path):
    path = synthetic(tmp_path / "c.bag", 1)
    assert np.isinf(next(RosbagReader(path, too_close="no_return")).scan.ranges[4])
    with pytest.raises(LogError, match="closer than range_min"):
        next(RosbagReader(path, too_close="error"))


def test_topics_configurable_and_checked(tmp_path):
    path = synthetic(tmp_path / "d", 2, scan_topic="/front/scan", odom_topic="/wheel/odom")
    assert detect_format(path) == "ros2"
    with pytest.raises(LogError, match=r"no topic '/scan' in the bag \(topics: /front/scan"):
        next(RosbagReader(path))
    recs = list(RosbagReader(path, scan_topic="/front/scan", odom_topic="/wheel/odom"))
    assert len(recs) == 22
    with pytest.raises(LogError, match="has type nav_msgs/msg/Odometry, expected sensor_msgs/msg/LaserScan"):
        next(RosbagReader(path, scan_topic="/wheel/odom", odom_topic="/wheel/odom"))
    # no odometry topic: the pose is the laser offset
    rec = next(RosbagReader(path, scan_topic="/front/scan", odom_topic=None, laser_offset=(0.2, 0.0, 0.0)))
    np.testing.assert_array_equal(rec.odom_pose, [0.2, 0.0, 0.0])


def test_laser_offset_composed(tmp_path):
    path = synthetic(tmp_path / "e.bag", 1)
    rec = list(RosbagReader(path, laser_offset=(0.3, 0.1, np.pi)))[10]
    base = truth(1.953)
    c, s = math.cos(base[2]), math.sin(base[2])
    shift = np.array([0.3 * c - 0.1 * s, 0.3 * s + 0.1 * c])
    np.testing.assert_allclose(rec.odom_pose[:2], base[:2] + shift, atol=1e-9)
    assert rec.odom_pose[2] == pytest.approx(float((base[2] + 2 * np.pi) % (2 * np.pi) - np.pi), abs=1e-9)


def test_clockwise_scan_reversed_and_unordered_stamps(tmp_path):
    w = BagWriter(tmp_path / "f.bag", 1)
    for k in range(21):
        w.odom(100_000_000 * k, (0.0, 0.0, 0.0))
    # bag order 1.0, 1.2, 1.1 (s) by header stamp; a clockwise scanner (negative increment)
    for k, stamp in enumerate((1_000_000_000, 1_200_000_000, 1_100_000_000)):
        w.scan(stamp, [1.0, 2.0, 3.0], angle_min=0.5, inc=-0.25, bag_ns=1_500_000_000 + k)
    w.close()
    reader = RosbagReader(tmp_path / "f.bag")
    recs = list(reader)
    assert [r.stamp_text for r in recs] == ["1.000000000", "1.100000000", "1.200000000"]
    assert reader.reordered == 1
    s = recs[0].scan
    assert s.angle_min == 0.0 and s.angle_increment == 0.25
    np.testing.assert_array_equal(s.ranges, [3.0, 2.0, 1.0])  # beam at 0.5 rad (range 1.0) is last


def test_zero_header_stamp_uses_bag_time(tmp_path):
    w = BagWriter(tmp_path / "g.bag", 1)
    w.scan(0, [1.0], bag_ns=5_250_000_000)
    w.close()
    rec = next(RosbagReader(tmp_path / "g.bag", odom_topic=None))
    assert rec.stamp_text == "5.250000000" and rec.timestamp == 5.25


@pytest.mark.parametrize(("ros", "storage", "name"), KINDS)
def test_intel_round_trip(tmp_path, ros, storage, name):
    """CARMEN records -> bag -> records: timestamps, poses and (float32) ranges come back."""
    recs = list(itertools.islice(CarmenReader(HEAD), 60))
    path = write_rosbag(tmp_path / name, recs, ros_version=ros, storage=storage)
    back = list(open_log(path))
    assert len(back) == 60
    for a, b in zip(recs, back, strict=True):
        assert b.timestamp == a.timestamp
        assert b.stamp_text == a.stamp_text + "000"  # exact nanoseconds from the 6-decimal text
        np.testing.assert_allclose(b.odom_pose, a.odom_pose, atol=1e-12)
        np.testing.assert_array_equal(b.scan.ranges, a.scan.ranges.astype(np.float32))
        assert b.scan.range_max == a.scan.range_max
        # LaserScan's angle fields are float32
        assert b.scan.angle_min == np.float32(a.scan.angle_min)
        assert b.scan.angle_increment == np.float32(a.scan.angle_increment)


def test_bare_mcap_file_and_bad_bag(tmp_path):
    recs = list(itertools.islice(CarmenReader(HEAD), 5))
    folder = write_rosbag(tmp_path / "h", recs, storage="mcap")
    (mcap,) = folder.glob("*.mcap")
    assert detect_format(mcap) == "ros2"
    assert [r.stamp_text for r in open_log(mcap)] == [r.stamp_text + "000" for r in recs]
    bad = tmp_path / "broken.bag"
    bad.write_bytes(b"#ROSBAG V2.0\nnot really")
    with pytest.raises(LogError, match=r"broken\.bag: cannot open bag"):
        next(open_log(bad))
    r2 = tmp_path / "r2"
    r2.mkdir()
    (r2 / "metadata.yaml").write_text("rosbag2_bagfile_information: [broken\n")
    with pytest.raises(LogError) as e:
        next(open_log(r2))
    assert str(e.value).startswith(f"{r2}: cannot open bag: ") and "metadata.yaml" in str(e.value)
    assert "\n" not in str(e.value)  # the YAML parser's message spans lines; the CLI prints one


# -- bags that open but hold bad messages: a LogError naming the bag, the topic and the message ----------


def odometry_bag(path: Path, n: int = 31) -> BagWriter:
    """A ROS 1 bag with odometry every 0.1 s from t = 0 (standing still), scans to be added."""
    w = BagWriter(path, 1)
    for k in range(n):
        w.odom(100_000_000 * k, (0.0, 0.0, 0.0))
    return w


def test_header_stamp_out_of_range(tmp_path):
    """nanosec >= 1e9 was read as text "1.1500000000", i.e. t = 1.15 s instead of 2.5 s (a wrong pose)."""
    w = odometry_bag(tmp_path / "s.bag")
    w.scan(1_000_000_000, [1.0, 2.0])
    w.scan(0, [1.0, 2.0], stamp=(1, 1_500_000_000), bag_ns=1_100_000_000)
    w.close()
    with pytest.raises(LogError, match=r"s\.bag: message 1 on /scan: header\.stamp sec=1 nanosec=1500000000"):
        list(RosbagReader(tmp_path / "s.bag"))
    w = BagWriter(tmp_path / "o.bag", 1)
    w.odom(1_000_000_000, (0.0, 0.0, 0.0))
    w.odom(1_100_000_000, (0.0, 0.0, 0.0), stamp=(1, 2_000_000_000))
    w.scan(1_000_000_000, [1.0, 2.0])
    w.close()
    with pytest.raises(LogError, match=r"o\.bag: message 1 on /odom: header\.stamp sec=1 nanosec=2000000000"):
        list(RosbagReader(tmp_path / "o.bag"))


@pytest.mark.parametrize(
    ("pose", "what"),
    [
        ((np.nan, 0.0, 0.0), r"non-finite position \(nan, 0\.0\)"),
        ((0.0, np.inf, 0.0), r"non-finite position \(0\.0, inf\)"),
        ((0.0, 0.0, np.nan), r"non-finite quaternion"),  # was "zero quaternion"
    ],
)
def test_non_finite_odometry_names_the_message(tmp_path, pose, what):
    w = BagWriter(tmp_path / "n.bag", 1)
    w.odom(900_000_000, (0.0, 0.0, 0.0))
    w.odom(1_000_000_000, pose)
    w.scan(1_000_000_000, [1.0, 2.0])
    w.close()
    with pytest.raises(LogError, match=r"n\.bag: message 1 on /odom \(t=1\.000000000\): " + what):
        next(RosbagReader(tmp_path / "n.bag"))


def test_ranges_disagreeing_with_the_angles(tmp_path):
    """angle_max says 100 beams, the message holds 5: which of angle_increment and the ranges is wrong is
    unknown, so the scan is refused (it was mapped with the increment). One beam off is tolerated."""
    w = odometry_bag(tmp_path / "ok.bag")
    w.scan(1_000_000_000, [1.0] * 5, angle_max=-1.0 + 0.5 * 5)  # off by one: accepted
    w.close()
    assert [r.scan.n for r in RosbagReader(tmp_path / "ok.bag")] == [5]
    w = odometry_bag(tmp_path / "a.bag")
    w.scan(1_000_000_000, [1.0] * 5)
    w.scan(1_100_000_000, [1.0] * 5, angle_max=-1.0 + 0.5 * 99)
    w.close()
    reader = RosbagReader(tmp_path / "a.bag")
    with pytest.raises(
        LogError, match=r"a\.bag:message 1 on /scan: 5 ranges, but angle_min -1\.0 to angle_max 48\.5"
    ):
        list(reader)
    w = odometry_bag(tmp_path / "nan.bag")
    w.scan(1_000_000_000, [1.0] * 5, angle_max=np.nan)
    w.close()
    with pytest.raises(LogError, match=r"message 0 on /scan: 5 ranges, but .* angle_max nan"):
        next(RosbagReader(tmp_path / "nan.bag"))


def test_beams_spanning_more_than_a_turn(tmp_path):
    """5 beams 3 rad apart (12 rad): the first scan made the CLI fail with a traceback (the sensor model's
    fov check), a later one was mapped."""
    w = odometry_bag(tmp_path / "f.bag")
    w.scan(1_000_000_000, [1.0] * 5, inc=3.0)
    w.close()
    with pytest.raises(LogError, match=r"5 beams 3\.0 rad apart span 12\.0000 rad, more than a full turn "):
        next(RosbagReader(tmp_path / "f.bag"))
    with pytest.raises(LogError, match=r"f\.bag:message 0 on /scan"):
        next(RosbagReader(tmp_path / "f.bag"))


def test_full_circle_with_a_float32_increment_is_mapped(tmp_path):
    """400 beams over 360 deg: float32(2 pi / 400) * 400 exceeds 2 pi by 3e-7, which the sensor model's
    fov check refused (the CLI failed with a traceback on a valid bag)."""
    from hybridmap.cli import main

    n = 400
    inc = float(np.float32(2 * np.pi / n))
    a = -np.pi + inc * np.arange(n)
    r = 3.0 / np.maximum(np.abs(np.cos(a)), np.abs(np.sin(a)))  # a 6 m square room
    w = odometry_bag(tmp_path / "c.bag")
    for k in range(5):
        w.scan(100_000_000 + 200_000_000 * k, r, angle_min=-np.pi, inc=inc, rmin=0.05)
    w.close()
    assert next(RosbagReader(tmp_path / "c.bag")).scan.fov > 2 * np.pi
    config = Path(__file__).resolve().parents[1] / "configs" / "intel_log.toml"
    args = [
        "run",
        str(config),
        "--out",
        str(tmp_path / "out"),
        "--quiet",
        "--set",
        f'log.path="{tmp_path / "c.bag"}"',
    ]
    assert main(args) == 0


def test_reorder_error_names_the_message(tmp_path):
    w = BagWriter(tmp_path / "r.bag", 1)
    for k, stamp in enumerate((5_000_000_000, 5_100_000_000, 1_000_000_000)):
        w.scan(stamp, [1.0, 2.0], bag_ns=6_000_000_000 + k)
    w.close()
    with pytest.raises(
        LogError, match=r"r\.bag: message 2 on /scan: message at t=1\.000000 arrives 4\.100 s"
    ):
        list(RosbagReader(tmp_path / "r.bag", odom_topic=None))


def test_no_scan_with_odometry_is_an_error(tmp_path):
    """An odometry topic without messages (or far from every scan) skipped every scan: the bag read as
    empty, and the CLI said it "holds no scan"."""
    w = BagWriter(tmp_path / "e.bag", 1)
    for k in range(3):
        w.scan(1_000_000_000 + 100_000_000 * k, [1.0, 2.0])
    w.close()
    with pytest.raises(
        LogError,
        match=r"e\.bag: none of the 3 scans on /scan has odometry within 0\.5 s \(/odom: no message\)",
    ):
        list(RosbagReader(tmp_path / "e.bag"))
    w = odometry_bag(tmp_path / "far.bag", n=3)  # odometry from 0 to 0.2 s
    w.scan(5_000_000_000, [1.0, 2.0])
    w.close()
    with pytest.raises(
        LogError, match=r"none of the 1 scans .* \(/odom: 3 messages from t=0\.000 to 0\.200\)"
    ):
        list(RosbagReader(tmp_path / "far.bag"))


# -- messages a driver got wrong -----------------------------------------------------------------------


def test_repeated_scan_stamp_names_both_messages(tmp_path):
    """A scan stamped like another one was delivered twice: trajectory.tum got two lines with one time.
    Refused naming both messages, whether the first is still held for sorting or already released."""
    w = odometry_bag(tmp_path / "q.bag")
    for stamp in (1_000_000_000, 1_100_000_000, 1_100_000_000):
        w.scan(stamp, [1.0, 2.0])
    w.close()
    expected = r"q\.bag: message 2 on /scan: message at t=1\.100000 has the timestamp of message 1 on /scan "
    for window in (2.0, 0.0):
        with pytest.raises(LogError, match=expected):
            list(RosbagReader(tmp_path / "q.bag", reorder_window=window))


def test_odometry_with_one_stamp_and_two_poses(tmp_path):
    """Two odometry messages with one stamp and different poses: the pose at that time switched between
    them (interpolation from either side). Refused; an exact repeat is harmless and read."""
    w = odometry_bag(tmp_path / "o.bag", n=11)  # messages 0..10, standing still at the origin
    w.odom(500_000_000, (0.3, 0.0, 0.0))  # t = 0.5 s as message 5: message 6 in bag order
    w.scan(500_000_000, [1.0, 2.0])
    w.close()
    with pytest.raises(
        LogError,
        match=r"o\.bag: messages 5 and 6 on /odom have the same stamp t=0\.500000 but different poses "
        r"\[0\.0, 0\.0, 0\.0\] and \[0\.3, 0\.0, 0\.0\]",
    ):
        list(RosbagReader(tmp_path / "o.bag"))
    w = odometry_bag(tmp_path / "same.bag", n=11)
    w.odom(500_000_000, (0.0, 0.0, 0.0))
    w.scan(500_000_000, [1.0, 2.0])
    w.close()
    (rec,) = list(RosbagReader(tmp_path / "same.bag"))
    np.testing.assert_array_equal(rec.odom_pose, [0.0, 0.0, 0.0])


def scaled(th: float, n2: float) -> tuple[float, float, float, float]:
    """The quaternion of yaw ``th`` scaled to squared norm ``n2``."""
    k = math.sqrt(n2)
    return (0.0, 0.0, k * math.sin(th / 2), k * math.cos(th / 2))


@pytest.mark.parametrize(
    ("quat", "what"),
    [
        (scaled(0.4, 1.011), r"quaternion \(0\.0, 0\.0, 0\.19.*\) is not a rotation: \|q\|\^2 = 1\.011, tf2"),
        (
            scaled(0.4, 0.985),
            r"quaternion .* not a rotation: \|q\|\^2 = 0\.985, tf2 accepts \| \|q\|\^2 - 1 \| < 0\.01 only",
        ),
        (scaled(0.4, 4.0), r"quaternion .* is not a rotation: \|q\|\^2 = 4,"),
        ((0.0, 0.0, 0.0, 0.0), r"zero quaternion \(0, 0, 0, 0\): the orientation was never set"),
    ],
    ids=["1.011", "0.985", "doubled", "zero"],
)
def test_quaternion_beyond_tf2_tolerance_names_the_message(tmp_path, quat, what):
    """tf2 refuses a quaternion with | |q|^2 - 1 | >= 0.01 (TF_DENORMALIZED_QUATERNION); it was normalised
    silently, whatever its norm."""
    w = BagWriter(tmp_path / "n.bag", 1)
    w.odom(900_000_000, (0.0, 0.0, 0.0))
    w.odom(1_000_000_000, (0.0, 0.0, 0.0), quat=quat)
    w.scan(1_000_000_000, [1.0, 2.0])
    w.close()
    with pytest.raises(LogError, match=r"n\.bag: message 1 on /odom \(t=1\.000000000\): " + what):
        next(RosbagReader(tmp_path / "n.bag"))


def test_quaternion_within_tf2_tolerance_is_normalised(tmp_path):
    w = BagWriter(tmp_path / "ok.bag", 1)
    w.odom(900_000_000, (0.0, 0.0, 0.4), quat=scaled(0.4, 0.991))
    w.odom(1_000_000_000, (0.0, 0.0, 0.4), quat=scaled(0.4, 1.009))
    w.scan(950_000_000, [1.0, 2.0])
    w.close()
    (rec,) = list(RosbagReader(tmp_path / "ok.bag"))
    assert rec.odom_pose[2] == pytest.approx(0.4, abs=1e-12)


@pytest.mark.parametrize(
    ("angles", "what"),
    [
        ((1e18, 0.5), r"message 0 on /scan: angle_min 1e\+18 rad is not a beam angle"),
        ((-7.0, 0.5), r"message 0 on /scan: angle_min -7 rad is not a beam angle"),
        ((6.0, 0.5), r"message 0 on /scan: angle_max 8 rad is not a beam angle \(\|angle_max\| <= 2 pi"),
        ((-6.0, -0.5), r"message 0 on /scan: angle_max -8 rad is not a beam angle"),
    ],
    ids=["angle_min-1e18", "angle_min-7", "angle_max-8", "clockwise-angle_max--8"],
)
def test_scan_angles_beyond_a_turn_name_the_message(tmp_path, angles, what):
    """angle_min 1e18 was accepted: float32 has no direction left in it (steps of 7e10 rad)."""
    a0, inc = angles
    w = odometry_bag(tmp_path / "a.bag")
    w.scan(1_000_000_000, [1.0] * 5, angle_min=a0, inc=inc)
    w.close()
    with pytest.raises(LogError, match=r"a\.bag:" + what):
        next(RosbagReader(tmp_path / "a.bag"))


def test_scan_angles_within_a_turn_are_read(tmp_path):
    """[0, 2 pi] with angle_max one beam too far at float32(2 pi), just above 2 pi; clockwise from pi."""
    n = 360
    inc = float(np.float32(2 * np.pi / n))
    w = odometry_bag(tmp_path / "ok.bag")
    w.scan(1_000_000_000, [2.0] * n, angle_min=0.0, inc=inc, angle_max=float(np.float32(2 * np.pi)))
    w.scan(1_100_000_000, [2.0] * n, angle_min=np.pi, inc=-inc)
    w.close()
    a, b = RosbagReader(tmp_path / "ok.bag")
    assert a.scan.angle_min == 0.0 and a.scan.n == n
    assert b.scan.angle_min == pytest.approx(np.float32(np.pi) - (n - 1) * inc) and b.scan.n == n


@pytest.mark.parametrize(
    ("write", "what"),
    [
        (lambda w: w.odom(1_000_000_000, (0.0, 0.0, 0.0), quat=(0.0,) * 4), "/odom (t=1.000000000): zero qu"),
        (lambda w: w.scan(1_100_000_000, [1.0] * 5, angle_min=1e18), "/scan: angle_min 1e+18 rad"),
        (lambda w: w.scan(2_000_000_000, [1.0] * 5), "/scan: message at t=2.000000 has the timestamp of"),
    ],
    ids=["zero-quaternion", "angle_min", "repeated-stamp"],
)
def test_bad_bag_is_one_line_from_the_cli(tmp_path, capsys, write, what):
    """Each of these errors ends `hybridmap run` with one line naming the bag and exit status 2."""
    from hybridmap.cli import main

    w = odometry_bag(tmp_path / "b.bag")
    for k in range(5):
        w.scan(1_000_000_000 + 250_000_000 * k, [1.0] * 5)
    write(w)
    w.close()
    config = Path(__file__).resolve().parents[1] / "configs" / "intel_log.toml"
    args = ["run", str(config), "--out", str(tmp_path / "out"), "--quiet", "--set"]
    code = main([*args, f'log.path="{tmp_path / "b.bag"}"'])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"hybridmap: error: {tmp_path / 'b.bag'}") and what in err[0]


# -- impossible odometry and empty scans through the command line: one line naming the bag and message -----


def _head_bag(tmp_path: Path, name: str, pose_of=None, ranges_of=None) -> Path:
    """The excerpt's first 40 records as a ROS 1 bag, with record k's pose / ranges replaced."""
    from drivers.log_source import LogRecord
    from drivers.scan import Scan

    recs = []
    for k, r in enumerate(itertools.islice(CarmenReader(HEAD), 40)):
        pose = r.odom_pose if pose_of is None else pose_of(k, r.odom_pose)
        s = r.scan
        ranges = s.ranges if ranges_of is None else ranges_of(k, s.ranges)
        scan = Scan(ranges, s.angle_min, s.angle_increment, s.range_max, s.timestamp, s.source)
        recs.append(LogRecord(r.timestamp, scan, pose, r.stamp_text))
    return write_rosbag(tmp_path / name, recs, ros_version=1)


def _run_bag(tmp_path: Path, capsys, bag: Path) -> tuple[int, list[str]]:
    from hybridmap.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text(
        f"[run]\nmode = 'log'\ntime_budget_s = 60\n[log]\npath = '{bag}'\n[sensor]\nr_max = 25.0\n",
        encoding="utf-8",
    )
    code = main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"])
    return code, capsys.readouterr().err.strip().splitlines()


@pytest.mark.parametrize(
    ("pose_of", "needle"),
    [
        (  # OverflowError in the motion model (the 6th odometry message's x = 1e300)
            lambda k, p: np.array([1e300, p[1], p[2]]) if k == 5 else p,
            "message 5 on /odom (t=976052858.109126000): position (1e+300, 0) is beyond the "
            "1e+07 m an odometry pose can reach",
        ),
        (
            lambda k, p: p + np.array([100.0, 0.0, 0.0]) if k == 5 else p,
            "message 5 on /odom (t=976052858.109126): odometry moves 100 m in 0.207 s since message 4 "
            "(483 m/s): more than the 20 m/s over more than 1 m",
        ),
    ],
    ids=["x-1e300", "jump-100m"],
)
def test_impossible_bag_odometry_is_one_line(tmp_path, capsys, pose_of, needle):
    bag = _head_bag(tmp_path, "o.bag", pose_of=pose_of)
    code, err = _run_bag(tmp_path, capsys, bag)
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"hybridmap: error: {bag}: {needle}"), err[0]


def test_bag_whose_scans_have_no_return_is_an_error(tmp_path, capsys):
    """All +inf ranges: exit 0 with an empty map (safe_area_m2 0) before."""
    bag = _head_bag(tmp_path, "inf.bag", ranges_of=lambda k, r: np.full_like(r, np.inf))
    code, err = _run_bag(tmp_path, capsys, bag)
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"hybridmap: error: {bag}: none of the 40 scans read has a return within 25 m")


def test_laser_offset_option_bounded(tmp_path):
    with pytest.raises(ValueError, match="laser_offset must be finite and at most 10 m"):
        RosbagReader(HEAD, laser_offset=(1000.0, 0.0, 0.0))
