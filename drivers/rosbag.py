"""ROS bags with ``sensor_msgs/LaserScan`` and ``nav_msgs/Odometry``: ROS 1 ``.bag``, ROS 2 sqlite3 / MCAP.

Read with the ``rosbags`` library (the ``bags`` extra: ``pip install -e ".[bags]"``), which needs no ROS
installation. Ranges follow REP 117:

- ``+inf``: no object within ``range_max`` -> no return (+inf).
- ``NaN``: an invalid / erroneous measurement -> no return (+inf), counted in ``nan_readings``.
- ``-inf``: an object closer than ``range_min`` -> ``too_close`` policy (default: a return at
  ``range_min``, the conservative reading for a mapper: something is there).
- finite readings below ``range_min`` (zero and negative included) or above ``range_max`` are outside the
  valid interval and discarded -> no return, counted in ``out_of_range``.

A scan with a negative ``angle_increment`` (a clockwise scanner) is reversed so that angles increase, as
:class:`~drivers.scan.Scan` requires. The odometry pose (``pose.pose`` of ``nav_msgs/Odometry``: x, y and
the yaw of the quaternion) is interpolated at the scan's ``header.stamp`` (or the nearest one is taken),
and composed with ``laser_offset`` (the sensor pose in the odometry child frame, default identity; TF is
not read).

A message that cannot be used raises :class:`~drivers.log_source.LogError` naming the bag, the topic and
the message index: non-finite angles or ones beyond a turn (``|angle_min|``, ``|angle_max| <= 2 pi`` +
0.01 rad), unusable ``range_min`` / ``range_max``, ranges whose count disagrees with ``angle_min`` /
``angle_max`` / ``angle_increment`` by more than one beam, beams spanning more than a turn, a header stamp
that is not a time (``nanosec >= 1e9``), a scan stamped like another scan or later than the reorder
window allows, a non-finite odometry position or one beyond 1e7 m, an odometry step of more than 1 m at more
than 20 m/s (:class:`~drivers.log_source.OdometryJumps`), an odometry quaternion that is not a rotation (tf2's
rule: ``| |q|^2 - 1 | < 0.01``, normalised within it; zero and non-finite ones refused), two odometry
messages with one stamp and different poses. So does a bag in which no scan has odometry (an empty
odometry topic). Odometry is sorted by header stamp as a whole (it is read first), so its bag order does
not matter.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np

from drivers.log_source import (
    MAX_LASER_OFFSET,
    MAX_ODOMETRY,
    LogError,
    LogRecord,
    OdometryJumps,
    ReorderBuffer,
    StreamingReader,
)
from drivers.scan import MAX_ANGLE, Scan, ScanError
from drivers.se2 import compose, wrap_angle

__all__ = ["ODOM_TYPE", "SCAN_TYPE", "RosbagReader", "write_rosbag"]

SCAN_TYPE = "sensor_msgs/msg/LaserScan"
ODOM_TYPE = "nav_msgs/msg/Odometry"

_DECIMAL = re.compile(r"\d+(\.\d{1,9})?")
# tf2's QUATERNION_NORMALIZATION_TOLERANCE (buffer_core.cpp, "10e-3"): a transform whose quaternion has
# | |q|^2 - 1 | not below it is refused; within it, a quaternion is normalised
QUATERNION_TOLERANCE = 10e-3

OdomMode = Literal["interpolate", "nearest"]
TooClose = Literal["range_min", "no_return", "error"]


def _rosbags() -> Any:
    try:
        import rosbags  # noqa: F401
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("reading ROS bags needs the 'rosbags' package: pip install -e '.[bags]'") from None
    from rosbags import highlevel

    return highlevel


def _stamp(header: Any, bag_ns: int) -> tuple[float, str]:
    """``header.stamp`` as seconds and as exact ``sec.nanosec`` text; the bag time if the stamp is zero.
    ValueError for a stamp outside ``sec >= 0``, ``0 <= nanosec < 1e9`` (its text would be another time)."""
    sec, nsec = int(header.stamp.sec), int(header.stamp.nanosec)
    if sec < 0 or not 0 <= nsec < 1_000_000_000:
        raise ValueError(
            f"header.stamp sec={sec} nanosec={nsec} is not a time (sec >= 0, 0 <= nanosec < 1e9)"
        )
    if sec == 0 and nsec == 0:
        sec, nsec = divmod(int(bag_ns), 1_000_000_000)
    text = f"{sec}.{nsec:09d}"
    return float(text), text


def stamp_ns(timestamp: float, text: str = "") -> int:
    """Nanoseconds of a timestamp, exact from its decimal text when there is one (``"976052857.337530"``)."""
    if _DECIMAL.fullmatch(text):
        whole, _, frac = text.partition(".")
        return int(whole) * 1_000_000_000 + int((frac + "000000000")[:9])
    return round(timestamp * 1e9)


def yaw_of(q: Any) -> float:
    """Yaw (rad) of a quaternion with fields x, y, z, w, normalised first. ValueError, as tf2 refuses it
    (``TF_DENORMALIZED_QUATERNION``), unless ``| |q|^2 - 1 | < QUATERNION_TOLERANCE``; a non-finite or zero
    one (an orientation never set) likewise."""
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    if not all(math.isfinite(v) for v in (x, y, z, w)):
        raise ValueError(f"non-finite quaternion ({x}, {y}, {z}, {w})")
    n2 = x * x + y * y + z * z + w * w
    if n2 == 0:
        raise ValueError("zero quaternion (0, 0, 0, 0): the orientation was never set")
    if not abs(n2 - 1.0) < QUATERNION_TOLERANCE:
        raise ValueError(
            f"quaternion ({x}, {y}, {z}, {w}) is not a rotation: |q|^2 = {n2:.6g}, tf2 accepts "
            f"| |q|^2 - 1 | < {QUATERNION_TOLERANCE:g} only"
        )
    norm = math.sqrt(n2)
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _check_angle(a: float, name: str, source: str) -> None:
    """LogError unless ``a`` is within a turn of 0 (ROS scanners: [-pi, pi] or [0, 2 pi])."""
    if not abs(a) <= MAX_ANGLE:
        raise LogError(
            f"{source}: {name} {a:g} rad is not a beam angle (|{name}| <= 2 pi + 0.01 rad; ROS scanners "
            "report [-pi, pi] or [0, 2 pi])"
        )


def _one_line(err: BaseException) -> str:
    """A third-party error's message on one line (a YAML parser's spans several, with a caret)."""
    return " ".join(str(err).split())


class RosbagReader(StreamingReader):
    """Stream the ``LaserScan`` s of a ROS 1 / ROS 2 bag as :class:`LogRecord` s sorted by header stamp.

    Args:
        path: a ``.bag`` file, a ROS 2 bag folder (``metadata.yaml``), or a ``.db3`` / ``.mcap`` file.
        scan_topic, odom_topic: topic names (``/scan``, ``/odom``). ``odom_topic=None``: no odometry,
            every pose is the identity (``laser_offset``).
        odom: ``"interpolate"`` (linear in x, y and in the wrapped yaw between the two odometry messages
            around the scan stamp) or ``"nearest"``.
        max_odom_gap: a scan whose nearest odometry message is more than this many seconds away has no
            pose: it is skipped and counted in ``no_odometry`` (``missing_odom="skip"``) or raises LogError
            (``"error"``). Scans before the first / after the last odometry are never extrapolated.
        laser_offset: sensor pose (x, y, theta) in the odometry child frame (``base_link``).
        too_close: what ``-inf`` becomes: ``"range_min"``, ``"no_return"`` or ``"error"``.
        reorder_window: header stamps may run slightly out of bag order; records are sorted through a
            bounded buffer of this many seconds (see :class:`~drivers.log_source.ReorderBuffer`); a scan
            later than that, or stamped like another scan, raises LogError. ``None``: bag order,
            unchecked.

    Odometry (3 numbers a message) is read in a first pass and kept; scans are streamed in a second.
    Counters: ``records``, ``nan_readings``, ``too_close_readings``, ``out_of_range``, ``no_odometry``,
    ``reordered``.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        scan_topic: str = "/scan",
        odom_topic: str | None = "/odom",
        odom: OdomMode = "interpolate",
        max_odom_gap: float = 0.5,
        laser_offset: Any = (0.0, 0.0, 0.0),
        too_close: TooClose = "range_min",
        missing_odom: Literal["skip", "error"] = "skip",
        reorder_window: float | None = 2.0,
    ) -> None:
        if odom not in ("interpolate", "nearest"):
            raise ValueError(f"odom must be 'interpolate' or 'nearest', got {odom!r}")
        if too_close not in ("range_min", "no_return", "error"):
            raise ValueError(f"too_close must be 'range_min', 'no_return' or 'error', got {too_close!r}")
        if missing_odom not in ("skip", "error"):
            raise ValueError(f"missing_odom must be 'skip' or 'error', got {missing_odom!r}")
        if not max_odom_gap >= 0:
            raise ValueError(f"max_odom_gap must be >= 0, got {max_odom_gap}")
        self.path = Path(path)
        if not self.path.exists():
            raise LogError("no such file or directory", self.path)
        self.scan_topic = scan_topic
        self.odom_topic = odom_topic
        self.odom = odom
        self.max_odom_gap = float(max_odom_gap)
        self.laser_offset = np.asarray(laser_offset, dtype=float).reshape(3)
        if not (
            np.isfinite(self.laser_offset).all() and np.hypot(*self.laser_offset[:2]) <= MAX_LASER_OFFSET
        ):
            raise ValueError(
                f"laser_offset must be finite and at most {MAX_LASER_OFFSET:g} m from the robot's origin, "
                f"got {laser_offset!r}"
            )
        self.too_close = too_close
        self.missing_odom = missing_odom
        self._buffer: ReorderBuffer[LogRecord] = ReorderBuffer(reorder_window, unique=True)
        self.records = 0
        self.nan_readings = 0
        self.too_close_readings = 0
        self.out_of_range = 0
        self.no_odometry = 0
        self.odom_times = np.empty(0)
        self.odom_poses = np.empty((0, 3))
        self._it: Iterator[LogRecord] | None = None

    @property
    def reordered(self) -> int:
        return self._buffer.reordered

    # -- reading -------------------------------------------------------------------------------------

    def _open(self) -> Any:
        highlevel = _rosbags()
        from rosbags.typesys import Stores, get_typestore

        if self.path.is_file() and self.path.suffix not in (".bag", ".db3", ".mcap"):
            raise LogError(
                "rosbags recognises bags by their suffix: name the file .bag, .db3 or .mcap", self.path
            )
        try:
            reader = highlevel.AnyReader([self.path], default_typestore=get_typestore(Stores.LATEST))
            reader.open()
        except Exception as err:  # rosbags raises several unrelated types for unreadable bags
            raise LogError(f"cannot open bag: {_one_line(err)}", self.path) from None
        return reader

    def _connections(self, reader: Any, topic: str, msgtype: str) -> list[Any]:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            have = ", ".join(sorted(f"{c.topic} ({c.msgtype})" for c in reader.connections)) or "none"
            raise LogError(f"no topic {topic!r} in the bag (topics: {have})", self.path)
        wrong = [c.msgtype for c in conns if c.msgtype != msgtype]
        if wrong:
            raise LogError(f"topic {topic!r} has type {wrong[0]}, expected {msgtype}", self.path)
        return conns

    def _records(self) -> Iterator[LogRecord]:
        reader = self._open()
        try:
            scans = self._connections(reader, self.scan_topic, SCAN_TYPE)
            if self.odom_topic is not None:
                self._read_odometry(reader, self._connections(reader, self.odom_topic, ODOM_TYPE))
            for k, (conn, bag_ns, raw) in enumerate(reader.messages(connections=scans)):
                where = f"message {k} on {conn.topic}"
                try:
                    msg = reader.deserialize(raw, conn.msgtype)
                except Exception as err:
                    raise LogError(f"{where}: cannot deserialize: {_one_line(err)}", self.path) from None
                rec = self._record(msg, bag_ns, where)
                if rec is None:
                    continue
                try:
                    ready = self._buffer.push(rec.timestamp, rec, self.path, where=where)
                except LogError as err:
                    raise LogError(f"{where}: {err.what}", self.path) from None
                for r in ready:
                    self.records += 1
                    yield r
        finally:
            reader.close()
        for r in self._buffer.flush():
            self.records += 1
            yield r
        if self.records == 0 and self.no_odometry > 0:
            ts = self.odom_times
            span = f"{ts.size} messages from t={ts[0]:.3f} to {ts[-1]:.3f}" if ts.size else "no message"
            raise LogError(
                f"none of the {self.no_odometry} scans on {self.scan_topic} has odometry within "
                f"{self.max_odom_gap} s ({self.odom_topic}: {span})",
                self.path,
            )

    def _read_odometry(self, reader: Any, conns: Iterable[Any]) -> None:
        rows = []
        for k, (conn, bag_ns, raw) in enumerate(reader.messages(connections=list(conns))):
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as err:
                raise LogError(
                    f"message {k} on {conn.topic}: cannot deserialize: {_one_line(err)}", self.path
                ) from None
            where = f"message {k} on {conn.topic}"
            try:
                t, text = _stamp(msg.header, bag_ns)
            except ValueError as err:
                raise LogError(f"{where}: {err}", self.path) from None
            p = msg.pose.pose
            x, y = float(p.position.x), float(p.position.y)
            try:
                if not (math.isfinite(x) and math.isfinite(y)):
                    raise ValueError(f"non-finite position ({x}, {y})")
                if max(abs(x), abs(y)) > MAX_ODOMETRY:
                    raise ValueError(
                        f"position ({x:g}, {y:g}) is beyond the {MAX_ODOMETRY:g} m an odometry pose can "
                        "reach (a corrupted message?)"
                    )
                rows.append((t, x, y, yaw_of(p.orientation), k))
            except ValueError as err:
                raise LogError(f"{where} (t={text}): {err}", self.path) from None
        a = np.array(rows, dtype=float).reshape(-1, 5)
        a = a[np.argsort(a[:, 0], kind="stable")]
        self._refuse_conflicting_odometry(a)
        self._refuse_jumps(a)
        self.odom_times, self.odom_poses = a[:, 0].copy(), a[:, 1:4].copy()

    def _refuse_jumps(self, a: np.ndarray) -> None:
        """LogError for an odometry step (rows t, x, y, yaw, index sorted by t) no robot makes."""
        jumps = OdometryJumps()
        for t, x, y, _yaw, k in a:
            problem = jumps.check(t, (x, y), f"message {int(k)}")
            if problem is not None:
                where = f"message {int(k)} on {self.odom_topic} (t={t:.6f})"
                raise LogError(f"{where}: {problem}", self.path)

    def _refuse_conflicting_odometry(self, a: np.ndarray) -> None:
        """LogError for two odometry messages (rows t, x, y, yaw, index sorted by t) with one stamp and
        different poses: which one holds at that time is unknown (an exact repeat is harmless)."""
        same = (np.diff(a[:, 0]) == 0) & (np.diff(a[:, 1:4], axis=0) != 0).any(axis=1)
        if same.any():
            i = int(np.flatnonzero(same)[0])
            (j, k), t = sorted((int(a[i, 4]), int(a[i + 1, 4]))), a[i, 0]
            raise LogError(
                f"messages {j} and {k} on {self.odom_topic} have the same stamp t={t:.6f} but different "
                f"poses {np.round(a[i, 1:4], 6).tolist()} and {np.round(a[i + 1, 1:4], 6).tolist()}",
                self.path,
            )

    def pose_at(self, t: float) -> np.ndarray | None:
        """Odometry (x, y, theta) of the child frame at time ``t``, or None when none is close enough."""
        ts = self.odom_times
        if ts.size == 0:
            return None
        i = int(np.searchsorted(ts, t))
        lo, hi = max(i - 1, 0), min(i, ts.size - 1)
        near = lo if abs(t - ts[lo]) <= abs(ts[hi] - t) else hi
        if abs(ts[near] - t) > self.max_odom_gap:
            return None
        if self.odom == "nearest" or lo == hi or not (ts[lo] <= t <= ts[hi]) or ts[hi] == ts[lo]:
            return self.odom_poses[near].copy()
        a = (t - ts[lo]) / (ts[hi] - ts[lo])
        p0, p1 = self.odom_poses[lo], self.odom_poses[hi]
        xy = p0[:2] + a * (p1[:2] - p0[:2])
        th = float(wrap_angle(p0[2] + a * float(wrap_angle(p1[2] - p0[2]))))
        return np.array([xy[0], xy[1], th])

    def _record(self, msg: Any, bag_ns: int, where: str) -> LogRecord | None:
        try:
            t, text = _stamp(msg.header, bag_ns)
        except ValueError as err:
            raise LogError(f"{where}: {err}", self.path) from None
        if self.odom_topic is None:
            pose = self.laser_offset.copy()
        else:
            odom = self.pose_at(t)
            if odom is None:
                if self.missing_odom == "error":
                    raise LogError(
                        f"{where}: no odometry within {self.max_odom_gap} s of t={text}", self.path
                    )
                self.no_odometry += 1
                return None
            pose = compose(odom, self.laser_offset) if self.laser_offset.any() else odom
        scan = self._scan(msg, t, f"{self.path}:{where}")
        return LogRecord(t, scan, pose, text)

    def _scan(self, msg: Any, t: float, source: str) -> Scan:
        r = np.asarray(msg.ranges, dtype=float).copy()
        a0, inc = float(msg.angle_min), float(msg.angle_increment)
        rmin, rmax = float(msg.range_min), float(msg.range_max)
        if r.size == 0:
            raise LogError(f"{source}: LaserScan with no ranges")
        if not (math.isfinite(inc) and inc != 0) or not math.isfinite(a0):
            raise LogError(f"{source}: angle_min {a0} / angle_increment {inc} unusable")
        a1 = float(msg.angle_max)
        _check_angle(a0, "angle_min", source)
        beams = (a1 - a0) / inc + 1  # what angle_min, angle_max and angle_increment describe
        if not abs(beams - r.size) <= 1.5:  # drivers are often off by one beam
            raise LogError(
                f"{source}: {r.size} ranges, but angle_min {a0} to angle_max {a1} in steps of {inc} make "
                f"{beams:.1f} beams"
            )
        if not (math.isfinite(rmax) and rmax > 0) or not (math.isfinite(rmin) and 0 <= rmin < rmax):
            raise LogError(f"{source}: range_min {rmin} / range_max {rmax} unusable")
        nan = np.isnan(r)
        close = r == -np.inf
        finite = np.isfinite(r)
        outside = finite & ((r < rmin) | (r <= 0) | (r > rmax))
        self.nan_readings += int(nan.sum())
        self.too_close_readings += int(close.sum())
        self.out_of_range += int(outside.sum())
        r[nan | outside] = np.inf
        if close.any():
            if self.too_close == "error":
                raise LogError(
                    f"{source}: -inf (object closer than range_min) at beam {int(np.flatnonzero(close)[0])}"
                )
            if self.too_close == "range_min" and rmin > 0:
                r[close] = rmin
            elif self.too_close == "range_min":
                raise LogError(f"{source}: -inf reading but range_min is 0; choose too_close='no_return'")
            else:
                r[close] = np.inf
        if inc < 0:  # clockwise scanner: reverse so that angles increase (angle_max's beam comes first)
            _check_angle(a1, "angle_max", source)
            a0, inc, r = a0 + inc * (r.size - 1), -inc, r[::-1].copy()
        try:
            scan = Scan(r, a0, inc, rmax, t, source=source)
        except ScanError as err:
            raise LogError(str(err)) from None
        _check_angle(a1, "angle_max", source)  # after the span check, which says more
        return scan


def write_rosbag(
    path: str | Path,
    records: Iterable[LogRecord],
    *,
    ros_version: Literal[1, 2] = 2,
    storage: Literal["sqlite3", "mcap"] = "sqlite3",
    scan_topic: str = "/scan",
    odom_topic: str | None = "/odom",
    frame_id: str = "laser",
    odom_frame: str = "odom",
    range_min: float = 0.0,
) -> Path:
    """Write records as ``LaserScan`` (+inf for no return) and ``Odometry`` (the sensor pose, child frame
    ``frame_id``) messages, both stamped with the record timestamp, to a new ROS 1 ``.bag`` or ROS 2 bag
    folder (sqlite3 or MCAP). Returns the path."""
    _rosbags()
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    store = get_typestore(Stores.ROS1_NOETIC if ros_version == 1 else Stores.LATEST)
    T = store.types
    if ros_version == 1:
        from rosbags.rosbag1 import Writer as Writer1

        writer: Any = Writer1(path)

        def serialize(msg: Any, typ: str) -> bytes:
            return bytes(store.serialize_ros1(msg, typ))
    else:
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as Writer2

        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)

        def serialize(msg: Any, typ: str) -> bytes:
            return bytes(store.serialize_cdr(msg, typ))

    def header(ns: int, frame: str, seq: int) -> Any:
        sec, nsec = divmod(ns, 1_000_000_000)
        stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
        if ros_version == 1:
            return T["std_msgs/msg/Header"](seq=seq, stamp=stamp, frame_id=frame)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    with writer:
        sconn = writer.add_connection(scan_topic, SCAN_TYPE, typestore=store)
        oconn = writer.add_connection(odom_topic, ODOM_TYPE, typestore=store) if odom_topic else None
        for seq, rec in enumerate(records):
            s = rec.scan
            ns = stamp_ns(rec.timestamp, rec.stamp_text)
            scan = T[SCAN_TYPE](
                header=header(ns, frame_id, seq),
                angle_min=s.angle_min,
                angle_max=s.angle_min + s.angle_increment * (s.n - 1),
                angle_increment=s.angle_increment,
                time_increment=0.0,
                scan_time=0.0,
                range_min=range_min,
                range_max=s.range_max,
                ranges=s.ranges.astype(np.float32),
                intensities=np.empty(0, np.float32),
            )
            writer.write(sconn, ns, serialize(scan, SCAN_TYPE))
            if oconn is not None:
                writer.write(
                    oconn,
                    ns,
                    serialize(_odometry(T, header(ns, odom_frame, seq), frame_id, rec.odom_pose), ODOM_TYPE),
                )
    return path


def _odometry(T: Any, header: Any, child: str, pose: np.ndarray) -> Any:
    x, y, th = (float(v) for v in pose)
    cov = np.zeros(36)
    return T[ODOM_TYPE](
        header=header,
        child_frame_id=child,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                orientation=T["geometry_msgs/msg/Quaternion"](
                    x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2)
                ),
            ),
            covariance=cov,
        ),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](
                linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            ),
            covariance=cov.copy(),
        ),
    )
