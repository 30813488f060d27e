"""The common interface of the log readers: one loader per format, the same tiny interface.

Like KISS-ICP's dataset loaders, every reader (CARMEN ``.clf`` in :mod:`drivers.carmen`, ROS 1 / ROS 2
bags in :mod:`drivers.rosbag`, the live link in :mod:`drivers.tcp_link`) yields :class:`LogRecord` s: a
:class:`~drivers.scan.Scan` in the sensor frame, the odometry pose of the SENSOR at the scan time, and
the log's own timestamp. Readers stream (a file is never held in memory at once) and yield records
sorted by timestamp, using the bounded :class:`ReorderBuffer` for logs whose messages are slightly out of
order; a scan later than that window allows, or with the timestamp of another, is bad input. Bad input
raises :class:`LogError`, which names the file and the line.

Odometry no real robot produces is bad input too (:func:`odometry_problem`, :class:`OdometryJumps`): a
coordinate beyond :data:`MAX_ODOMETRY` (1e7 m or rad; 1e300 overflowed in the motion model), or a step
between consecutive scans of more than :data:`JUMP_MIN_STEP` (1 m) at more than :data:`MAX_SPEED`
(20 m/s), an outlier or a corrupted field that made the mapper allocate gigabytes.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, Protocol, TypeVar, runtime_checkable

import numpy as np

from drivers.scan import Scan

__all__ = [
    "MAX_LASER_OFFSET",
    "MAX_ODOMETRY",
    "MAX_SPEED",
    "LogError",
    "LogRecord",
    "LogSource",
    "LogWarning",
    "OdometryJumps",
    "ReorderBuffer",
    "as_record",
    "detect_format",
    "odometry_problem",
    "open_log",
]

T = TypeVar("T")

# |x|, |y| (m) and |theta| (rad) an odometry pose may reach: 1000 km, 160000 turns. Beyond, the log is
# corrupt (1e300 overflows the motion model's variances; float64 keeps no millimetres at 1e12 m).
MAX_ODOMETRY = 1e7  # m, or rad: UTM northings reach 1e7 m
# An odometry step between consecutive scans longer than JUMP_MIN_STEP (m) at more than MAX_SPEED (m/s) is
# no robot's motion (wheeled and legged robots: < 5 m/s): an outlier or a corrupted field.
MAX_SPEED = 20.0
JUMP_MIN_STEP = 1.0
# m: a laser mounted further from the robot's origin is no real robot's (a value in mm or cm?)
MAX_LASER_OFFSET = 10.0

CARMEN_SUFFIXES = (".clf", ".log")
COMPRESSED_SUFFIXES = (".gz", ".bz2")
_CARMEN_NAMES = frozenset(
    {
        "PARAM",
        "SYNC",
        "ODOM",
        "FLASER",
        "RLASER",
        "LASER1",
        "LASER2",
        "ROBOTLASER1",
        "ROBOTLASER2",
        "RAWLASER1",
        "RAWLASER2",
        "TRUEPOS",
        "NMEA-GGA",
        "NMEA-RMC",
    }
)


class LogError(ValueError):
    """A log that cannot be read as it claims to be; the message names the file and line.

    Attributes:
        what: the problem, without the location.
        path: the file (as given), or None.
        line: 1-based line number (text logs) or message index (bags), or None.
    """

    def __init__(self, what: str, path: str | Path | None = None, line: int | None = None) -> None:
        super().__init__(what, None if path is None else str(path), line)
        self.what = what
        self.path = None if path is None else str(path)
        self.line = line

    def __str__(self) -> str:
        if self.path is None:
            return self.what
        where = self.path if self.line is None else f"{self.path}:{self.line}"
        return f"{where}: {self.what}"


class LogWarning(UserWarning):
    """A log problem that was tolerated (a malformed line skipped with ``on_error="skip"``)."""


@dataclass(frozen=True, eq=False)
class LogRecord:
    """One scan of a log with the odometry pose of the sensor when it was taken.

    Attributes:
        timestamp: seconds, the log's own timestamp (CARMEN ``ipc_timestamp``, ROS ``header.stamp``).
        scan: the sweep, in the sensor frame.
        odom_pose: (3,) odometry pose (x, y, theta) of the SENSOR at the scan time (laser offset applied),
            in the odometry frame.
        stamp_text: the timestamp exactly as written in the log (``"976052857.337530"``), for output
            without rounding; empty when the source has none.
    """

    timestamp: float
    scan: Scan
    odom_pose: np.ndarray
    stamp_text: str = ""

    def __post_init__(self) -> None:
        pose = np.array(self.odom_pose, dtype=float).reshape(-1)
        if pose.shape != (3,) or not np.isfinite(pose).all():
            raise ValueError(
                f"odom_pose must be 3 finite numbers (x, y, theta), got {self.odom_pose!r}"
                + (f" ({self.scan.source})" if self.scan.source else "")
            )
        pose.setflags(write=False)
        object.__setattr__(self, "odom_pose", pose)
        object.__setattr__(self, "timestamp", float(self.timestamp))


@runtime_checkable
class LogSource(Protocol):
    """What every reader offers: an iterator of :class:`LogRecord` sorted by timestamp, and its path."""

    path: Path

    def __iter__(self) -> Iterator[LogRecord]: ...

    def __next__(self) -> LogRecord: ...


class StreamingReader:
    """The iterator protocol shared by the log readers: records come from the generator ``_records()``,
    started on the first ``next``; ``close()`` (or leaving a ``with`` block) stops it and closes the file."""

    _it: Iterator[LogRecord] | None = None

    def _records(self) -> Iterator[LogRecord]:  # pragma: no cover - each reader defines it
        raise NotImplementedError

    def __iter__(self):
        return self

    def __next__(self) -> LogRecord:
        if self._it is None:
            self._it = self._records()
        return next(self._it)

    def close(self) -> None:
        """Close the file (a partly read reader stops)."""
        if self._it is not None:
            self._it.close()  # type: ignore[attr-defined]

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ReorderBuffer(Generic[T]):
    """Sort a stream whose keys go back by at most ``window``, holding only the items within the window.

    Items are kept in a heap; an item is released once the newest key seen is at least ``window`` beyond
    it, so the output is sorted (ties keep their input order) while memory stays bounded by the number
    of items spanning ``window``. An item whose key is more than ``window`` older than the newest key
    seen cannot be placed any more: :meth:`push` raises :class:`LogError`. With ``unique=True`` so does
    an item whose key equals one pushed before (the log readers: two scans of one sensor never share a
    timestamp, and ``trajectory.tum`` must increase); the error names where the first came from.
    ``window=inf`` holds everything until :meth:`flush` (sorts the whole stream); ``window=None`` passes
    items through unsorted and unchecked.
    """

    def __init__(self, window: float | None, *, unique: bool = False) -> None:
        if window is not None and not window >= 0:  # NaN fails too
            raise ValueError(f"reorder window must be >= 0 seconds (inf: all) or None, got {window}")
        self.window = window
        self.unique = unique
        self.newest = -np.inf
        self.reordered = 0  # items that arrived with a key smaller than the one before them
        self._last_in = -np.inf
        self._heap: list[tuple[float, int, T]] = []
        self._seq = itertools.count()
        # unique keys: where each held item came from, and the last released key (the only released one a
        # placeable key can equal: released keys are <= newest - window <= any placeable key)
        self._where: dict[float, str] = {}
        self._last_out: tuple[float, str] | None = None

    def __len__(self) -> int:
        return len(self._heap)

    def push(
        self,
        key: float,
        item: T,
        path: str | Path | None = None,
        line: int | None = None,
        where: str | None = None,
    ) -> list[T]:
        """Add an item; return the items that are now certain to be next, in order. ``where`` (default
        ``"line N"``) names the item in the error of a later item repeating its key."""
        if key < self._last_in:
            self.reordered += 1
        self._last_in = key
        if self.window is None:
            return [item]
        if key < self.newest - self.window:
            raise LogError(
                f"message at t={key:.6f} arrives {self.newest - key:.3f} s after a message at "
                f"t={self.newest:.6f}, later than the reorder window of {self.window} s allows: the "
                "log is not in time order (a clock jump?); sort its messages by timestamp, or widen the "
                "window ([log] reorder_window_s in a config, inf for the whole log; the reader's "
                "reorder_window= in Python)",
                path,
                line,
            )
        if self.unique:
            self._refuse_repeat(key, path, line)
            self._where[key] = where or ("an earlier message" if line is None else f"line {line}")
        self.newest = max(self.newest, key)
        heapq.heappush(self._heap, (key, next(self._seq), item))
        return self._release(self.newest - self.window)

    def flush(self) -> list[T]:
        """Release everything still held, in order (at the end of the stream)."""
        return self._release(np.inf)

    def _release(self, limit: float) -> list[T]:
        out = []
        while self._heap and self._heap[0][0] <= limit:
            key, _, item = heapq.heappop(self._heap)
            if self.unique:
                self._last_out = (key, self._where.pop(key))
            out.append(item)
        return out

    def _refuse_repeat(self, key: float, path: str | Path | None, line: int | None) -> None:
        first = self._where.get(key)
        if first is None and self._last_out is not None and self._last_out[0] == key:
            first = self._last_out[1]
        if first is not None:
            raise LogError(
                f"message at t={key:.6f} has the timestamp of {first} (a message logged twice?): the "
                "timestamps of a scan stream must differ",
                path,
                line,
            )


def odometry_problem(pose: Any, names: tuple[str, str, str] = ("x", "y", "theta")) -> str | None:
    """What is wrong with an odometry pose (x, y, theta), or None: a value that is not finite or beyond
    :data:`MAX_ODOMETRY` (m for x and y, rad for theta). ``names`` name the three values."""
    for name, v in zip(names, np.asarray(pose, dtype=float).reshape(3), strict=True):
        if not np.isfinite(v):
            return f"odometry {name} is {v}, not a finite number"
        if abs(v) > MAX_ODOMETRY:
            unit = "rad" if name == names[2] else "m"
            return (
                f"odometry {name} is {v:g}, beyond the {MAX_ODOMETRY:g} {unit} an odometry pose can reach "
                "(a corrupted field?)"
            )
    return None


class OdometryJumps:
    """Refuse an odometry step no robot makes between consecutive records (in time order): longer than
    ``min_step`` (m) at more than ``max_speed`` (m/s). :meth:`check` returns the problem or None and
    remembers the pose only when there is none, so one outlier is refused (or skipped) alone."""

    def __init__(self, max_speed: float = MAX_SPEED, min_step: float = JUMP_MIN_STEP) -> None:
        self.max_speed = float(max_speed)
        self.min_step = float(min_step)
        self._last: tuple[float, np.ndarray, str] | None = None

    def check(self, t: float, pose: Any, where: str) -> str | None:
        """The problem of the step from the last accepted record to ``pose`` at time ``t``, or None;
        ``where`` names this record in a later message (``"line 29"``)."""
        xy = np.asarray(pose, dtype=float).reshape(-1)[:2]
        if self._last is not None:
            t0, xy0, where0 = self._last
            step = float(np.hypot(*(xy - xy0)))
            dt = t - t0
            if step > self.min_step and step > self.max_speed * dt:
                speed = f"{step / dt:.3g} m/s" if dt > 0 else "no time"
                return (
                    f"odometry moves {step:.6g} m in {dt:.3f} s since {where0} ({speed}): more than the "
                    f"{self.max_speed:g} m/s over more than {self.min_step:g} m a robot can move (an "
                    "odometry outlier or a corrupted field?)"
                )
        self._last = (float(t), xy.copy(), where)
        return None


def as_record(item: Any) -> LogRecord:
    """A :class:`LogRecord` from what a driver yields: a LogRecord, an object with ``scan`` and
    ``odom_pose`` (the simulator's ``SensorReading``), or a ``(scan, odom_pose)`` pair."""
    if isinstance(item, LogRecord):
        return item
    if hasattr(item, "scan") and hasattr(item, "odom_pose"):
        scan, pose = item.scan, item.odom_pose
    elif isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], Scan):
        scan, pose = item
    else:
        raise TypeError(
            f"cannot make a LogRecord from {type(item).__name__}: expected a LogRecord, an "
            "object with .scan and .odom_pose, or a (Scan, pose) pair"
        )
    ts = float(getattr(item, "timestamp", scan.timestamp))
    return LogRecord(timestamp=ts, scan=scan, odom_pose=pose, stamp_text=getattr(item, "stamp_text", ""))


def detect_format(path: str | Path) -> str:
    """``"carmen"``, ``"ros1"`` or ``"ros2"``, from the suffix, else from the first bytes of the file."""
    p = Path(path)
    if not p.exists():
        raise LogError("no such file or directory", p)
    if p.is_dir():
        if (p / "metadata.yaml").is_file() or any(p.glob("*.db3")) or any(p.glob("*.mcap")):
            return "ros2"
        raise LogError("a directory but not a ROS 2 bag (no metadata.yaml, .db3 or .mcap)", p)
    suffixes = [s.lower() for s in p.suffixes]
    if suffixes and suffixes[-1] in COMPRESSED_SUFFIXES:
        suffixes = suffixes[:-1]
    last = suffixes[-1] if suffixes else ""
    if last in CARMEN_SUFFIXES:
        return "carmen"
    if last == ".bag":
        return "ros1"
    if last in (".db3", ".mcap"):
        return "ros2"
    with open(p, "rb") as fh:
        head = fh.read(4096)
    if head.startswith(b"#ROSBAG V2.0"):
        return "ros1"
    if head.startswith((b"\x89MCAP", b"SQLite format 3\x00")):
        return "ros2"
    for raw in head.splitlines():
        words = raw.split()
        if words and not raw.startswith(b"#"):
            if words[0].decode("ascii", "replace") in _CARMEN_NAMES:
                return "carmen"
            break
    raise LogError("unknown log format (expected a CARMEN .clf/.log, a ROS 1 .bag or a ROS 2 bag)", p)


def open_log(path: str | Path, **options: Any) -> Iterator[LogRecord]:
    """Open a log for streaming, dispatching on its suffix or content.

    ``.clf`` / ``.log`` (optionally ``.gz`` / ``.bz2``) -> :class:`drivers.carmen.CarmenReader`;
    ``.bag`` or a ROS 2 bag (folder, ``.db3``, ``.mcap``) -> :class:`drivers.rosbag.RosbagReader`.
    ``options`` go to the reader. The reader is an iterator of :class:`LogRecord` sorted by timestamp
    and keeps its counters (``skipped``, ...) as attributes.
    """
    kind = detect_format(path)
    if kind == "carmen":
        from drivers.carmen import CarmenReader

        return CarmenReader(path, **options)
    from drivers.rosbag import RosbagReader

    return RosbagReader(path, **options)
