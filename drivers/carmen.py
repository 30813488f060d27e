"""CARMEN log files (``.clf``): FLASER / ROBOTLASER1 scans, ODOM odometry, PARAM parameters.

One message per line, space-separated, ``#`` starts a comment; every message ends with
``ipc_timestamp ipc_hostname logger_timestamp`` (the Intel Research Lab log's own header):

- ``FLASER num_readings r_1 .. r_n x y theta odom_x odom_y odom_theta ipc_timestamp hostname logger_ts``
  (old format, ``n + 11`` fields). Beam angles are not recorded; the CARMEN front-laser convention is a
  180 deg sweep from right to left, ``angle_i = -pi/2 + i * pi/180`` for 180 readings (see
  :class:`CarmenReader` for the options). The sensor pose is ``odom * (robot_frontlaser_offset, 0, 0)``.
- ``ROBOTLASER1 laser_type start_angle fov angular_resolution max_range accuracy remission_mode
  num_readings r_1 .. r_n num_remissions rem_1 .. rem_m laser_pose_x laser_pose_y laser_pose_theta
  robot_pose_x robot_pose_y robot_pose_theta laser_tv laser_rv forward_safety_dist side_safety_dist
  turn_axis ipc_timestamp hostname logger_ts`` (``n + m + 24`` fields, angles in rad). The sensor pose is
  ``laser_pose`` (CARMEN's robot module has already applied the laser offset to the odometry).
- ``ODOM x y theta tv rv accel ipc_timestamp hostname logger_ts`` (10 fields): :func:`read_carmen_odometry`.
- ``PARAM name value hostname logger_ts``: ``robot_frontlaser_offset`` (m ahead of the robot origin).

Other messages (RLASER, TRUEPOS, SYNC, ...) are ignored and counted in ``reader.unknown``.
"""

from __future__ import annotations

import bz2
import gzip
import math
import warnings
import zlib
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Literal

import numpy as np

from drivers.log_source import (
    MAX_LASER_OFFSET,
    LogError,
    LogRecord,
    LogWarning,
    OdometryJumps,
    ReorderBuffer,
    StreamingReader,
    odometry_problem,
)
from drivers.scan import MAX_ANGLE, Scan, ScanError
from drivers.se2 import compose

__all__ = ["CarmenOdometry", "CarmenReader", "read_carmen_odometry"]

InvalidPolicy = Literal["error", "no_return"]
ErrorPolicy = Literal["raise", "skip"]

HANDLED = frozenset({"FLASER", "ROBOTLASER1", "PARAM", "ODOM"})
SKIPPED_LINES_KEPT = 10
# rad: ROBOTLASER1 angular_resolution below this (0.006 deg) is no 2-D scanner's (1e-300 put every beam
# in one direction)
MIN_ANGULAR_RESOLUTION = 1e-4


def open_text(path: Path) -> IO[str]:
    """Open a text log, transparently decompressing ``.gz`` / ``.bz2``."""
    suffix = path.suffix.lower()
    if suffix == ".gz":
        return gzip.open(path, "rt", encoding="utf-8", errors="replace")
    if suffix == ".bz2":
        return bz2.open(path, "rt", encoding="utf-8", errors="replace")
    return open(path, encoding="utf-8", errors="replace")


def _lines(fh: IO[str], path: Path) -> Iterator[tuple[int, str]]:
    """``(lineno, line)`` of a text log; a compressed file that does not decompress is a LogError."""
    lineno = 0
    try:
        for lineno, line in enumerate(fh, 1):
            yield lineno, line
    except EOFError:
        raise LogError(
            f"the compressed data ends early, after line {lineno} (a truncated {path.suffix} file?)", path
        ) from None
    except (OSError, zlib.error) as err:  # gzip.BadGzipFile is an OSError; bz2: "Invalid data stream"
        what = f"after line {lineno}" if lineno else "at the start"
        raise LogError(
            f"not {path.suffix[1:]}-compressed data {what} ({err}): the name says {path.suffix}, the "
            "content does not match",
            path,
        ) from None


def _floats(f: list[str], start: int, stop: int, path: Path, lineno: int) -> np.ndarray:
    """Fields ``f[start:stop]`` as float64; a non-number is named with its 1-based field number."""
    try:
        return np.array(f[start:stop], dtype=float)
    except ValueError:
        for k in range(start, stop):
            try:
                float(f[k])
            except ValueError:
                raise LogError(
                    f"{f[0]} field {k + 1} of {len(f)} is {f[k]!r}, not a number", path, lineno
                ) from None
        raise  # pragma: no cover - numpy refused what float() accepts


def _count(f: list[str], k: int, what: str, path: Path, lineno: int) -> int:
    """Field ``f[k]`` as a count >= 0."""
    if k >= len(f):
        raise LogError(f"{f[0]} has {len(f)} fields, ends before {what}", path, lineno)
    try:
        n = int(f[k])
    except ValueError:
        raise LogError(f"{f[0]} {what} is {f[k]!r}, not an integer", path, lineno) from None
    if n < 0:
        raise LogError(f"{f[0]} {what} is {n}, must be >= 0", path, lineno)
    return n


def _check_fields(f: list[str], expected: int, detail: str, path: Path, lineno: int) -> None:
    if len(f) != expected:
        raise LogError(f"{f[0]} has {len(f)} fields, expected {expected} ({detail})", path, lineno)


class CarmenReader(StreamingReader):
    """Stream the scans of a CARMEN log as :class:`LogRecord` s sorted by ``ipc_timestamp``.

    Args:
        path: the ``.clf`` / ``.log`` file (``.gz`` / ``.bz2`` are decompressed on the fly).
        fov: FLASER field of view (rad), default pi.
        angle_min: FLASER angle of the first reading (rad), default ``-fov / 2``.
        angle_increment: FLASER beam spacing (rad); default ``fov / n`` for an even number of readings
            (180 -> 1 deg, the last beam at +89 deg) and ``fov / (n - 1)`` for an odd one (181 -> both ends).
        range_max: FLASER sensor maximum range (m); ROBOTLASER1 carries its own ``max_range``.
        max_valid_range: readings ``>=`` this (m) are "no return" (Intel writes 81.83 m for it); readings
            ``>=`` the sensor's maximum range are too. ``None``: only the sensor's maximum applies. The
            scan's ``range_max`` is the smaller of the two.
        invalid: a zero, negative or NaN reading is an ``"error"`` (LogError, default) or ``"no_return"``
            (+inf, counted in ``invalid_readings``); never shifted or clipped.
        on_error: a malformed line raises LogError naming file and line (``"raise"``, default) or is
            skipped with a :class:`LogWarning` (``"skip"``; counted in ``skipped``, first line numbers in
            ``skipped_lines``). Fields are never re-aligned.
        reorder_window: the log is not strictly time-ordered (Intel: 631 FLASER messages earlier than
            the one before, by at most 0.90 s). Records are held in a heap until the newest timestamp is
            ``reorder_window`` seconds (default 2 s) beyond them, so the output is sorted while only that
            many seconds of scans are in memory; a scan more than the window older than the newest one
            read, or with the ``ipc_timestamp`` of an earlier scan (a line logged twice?), is a malformed
            line (``on_error``). ``None``: file order, unsorted and unchecked.
        laser_offset: front-laser mounting offset (m along the robot's x, or a pose (x, y, theta)),
            overriding the log's ``PARAM robot_frontlaser_offset``; at most ``MAX_LASER_OFFSET`` (10 m)
            either way, as PARAM's.
        max_warnings: how many skipped lines are warned about one by one (then one summary at the end).

    Odometry is checked in time order (:class:`~drivers.log_source.OdometryJumps`): a pose beyond 1e7 m
    or rad, or a step of more than 1 m at more than 20 m/s since the scan before, is a malformed line
    (``on_error``), naming the line and the bound.

    Counters (attributes): ``records``, ``counts`` (messages by name), ``unknown`` (names not handled),
    ``skipped``, ``skipped_lines``, ``invalid_readings``, ``no_returns``, ``reordered`` (scans earlier
    than the one before them in the file), ``params`` (every PARAM, as text).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        fov: float = math.pi,
        angle_min: float | None = None,
        angle_increment: float | None = None,
        range_max: float = 80.0,
        max_valid_range: float | None = 80.0,
        invalid: InvalidPolicy = "error",
        on_error: ErrorPolicy = "raise",
        reorder_window: float | None = 2.0,
        laser_offset: float | tuple[float, float, float] | None = None,
        max_warnings: int = 5,
    ) -> None:
        if invalid not in ("error", "no_return"):
            raise ValueError(f"invalid must be 'error' or 'no_return', got {invalid!r}")
        if on_error not in ("raise", "skip"):
            raise ValueError(f"on_error must be 'raise' or 'skip', got {on_error!r}")
        if not (math.isfinite(fov) and 0 < fov <= 2 * math.pi):
            raise ValueError(f"fov must be in (0, 2 pi], got {fov}")
        if not (math.isfinite(range_max) and range_max > 0):
            raise ValueError(f"range_max must be > 0, got {range_max}")
        if max_valid_range is not None and not max_valid_range > 0:
            raise ValueError(f"max_valid_range must be > 0 or None, got {max_valid_range}")
        if angle_increment is not None and not angle_increment > 0:
            raise ValueError(f"angle_increment must be > 0, got {angle_increment}")
        if angle_min is not None and not abs(angle_min) <= MAX_ANGLE:
            raise ValueError(
                f"angle_min must be within a turn of 0 (|angle_min| <= 2 pi + 0.01), got {angle_min}"
            )
        self.path = Path(path)
        if not self.path.is_file():
            raise LogError("no such file", self.path)
        self.fov = float(fov)
        self.angle_min = -self.fov / 2 if angle_min is None else float(angle_min)
        self.angle_increment = angle_increment
        self.range_max = float(range_max)
        self.max_valid_range = None if max_valid_range is None else float(max_valid_range)
        self.invalid = invalid
        self.on_error = on_error
        self.max_warnings = int(max_warnings)
        self._offset_option = laser_offset
        self._offset = self._offset_pose(laser_offset if laser_offset is not None else 0.0)
        # (record, line, message name, robot odometry): the jump check runs on the robot's pose, in time order
        self._buffer: ReorderBuffer[tuple[LogRecord, int, str, np.ndarray]] = ReorderBuffer(
            reorder_window, unique=True
        )
        self._jumps = OdometryJumps()
        self.reorder_window = reorder_window
        self.records = 0
        self.counts: Counter[str] = Counter()
        self.skipped = 0
        self.skipped_lines: list[int] = []
        self.invalid_readings = 0
        self.no_returns = 0
        self.params: dict[str, str] = {}
        self._it: Iterator[LogRecord] | None = None

    # -- iterator protocol ---------------------------------------------------------------------------

    @property
    def unknown(self) -> Counter[str]:
        """Messages of types this reader does not handle, by name (ignored)."""
        return Counter({k: v for k, v in self.counts.items() if k not in HANDLED})

    @property
    def reordered(self) -> int:
        return self._buffer.reordered

    @property
    def buffered(self) -> int:
        """Records held in the reorder buffer right now (bounded by the window)."""
        return len(self._buffer)

    @property
    def laser_offset(self) -> np.ndarray:
        """Sensor pose in the robot frame used for FLASER (from PARAM or the option)."""
        return self._offset.copy()

    # -- parsing -------------------------------------------------------------------------------------

    def _records(self) -> Iterator[LogRecord]:
        with open_text(self.path) as fh:
            for lineno, line in _lines(fh, self.path):
                if "\x00" in line:  # CARMEN logs are text; a NUL byte is a binary file given a log's name
                    raise LogError("binary data (a NUL byte): not a CARMEN text log", self.path, lineno)
                f = line.split()
                if not f or f[0].startswith("#"):
                    continue
                name = f[0]
                self.counts[name] += 1
                try:
                    if name == "FLASER":
                        rec, odom = self._flaser(f, lineno)
                    elif name == "ROBOTLASER1":
                        rec, odom = self._robotlaser(f, lineno)
                    else:
                        if name == "PARAM":
                            self._param(f, lineno)
                        continue
                    ready = self._buffer.push(rec.timestamp, (rec, lineno, name, odom), self.path, lineno)
                except LogError as err:
                    if self.on_error == "raise":
                        raise
                    self._skip(err, lineno)
                    continue
                yield from self._released(ready)
        yield from self._released(self._buffer.flush())
        if self.skipped > self.max_warnings:
            warnings.warn(
                f"{self.path}: skipped {self.skipped} malformed lines (first at lines "
                f"{', '.join(map(str, self.skipped_lines))})",
                LogWarning,
                stacklevel=2,
            )

    def _released(self, ready: list[tuple[LogRecord, int, str, np.ndarray]]) -> Iterator[LogRecord]:
        """The records the reorder buffer released (in time order) whose odometry step is possible."""
        for rec, lineno, name, odom in ready:
            problem = self._jumps.check(rec.timestamp, odom, f"line {lineno}")
            if problem is not None:
                err = LogError(f"{name} {problem}", self.path, lineno)
                if self.on_error == "raise":
                    raise err
                self._skip(err, lineno)
                continue
            self.records += 1
            yield rec

    def _skip(self, err: LogError, lineno: int) -> None:
        self.skipped += 1
        if len(self.skipped_lines) < SKIPPED_LINES_KEPT:
            self.skipped_lines.append(lineno)
        if self.skipped <= self.max_warnings:
            warnings.warn(f"{err} (line skipped)", LogWarning, stacklevel=3)

    def _param(self, f: list[str], lineno: int) -> None:
        if len(f) < 3:
            raise LogError(f"PARAM has {len(f)} fields, expected 'PARAM name value ...'", self.path, lineno)
        self.params[f[1]] = f[2]
        if f[1] == "robot_frontlaser_offset" and self._offset_option is None:
            try:
                value = float(f[2])
            except ValueError:
                value = math.nan
            if not math.isfinite(value):
                raise LogError(f"PARAM robot_frontlaser_offset is {f[2]!r}, not a number", self.path, lineno)
            try:
                self._offset = self._offset_pose(value)
            except ValueError as err:
                raise LogError(f"PARAM robot_frontlaser_offset: {err}", self.path, lineno) from None

    @staticmethod
    def _offset_pose(offset: float | tuple[float, float, float]) -> np.ndarray:
        pose = np.zeros(3)
        if np.ndim(offset) == 0:
            pose[0] = float(offset)  # type: ignore[arg-type]
        else:
            pose[:] = np.asarray(offset, dtype=float).reshape(3)
        if not np.isfinite(pose).all():
            raise ValueError(f"laser offset must be finite, got {offset!r}")
        if np.hypot(pose[0], pose[1]) > MAX_LASER_OFFSET or abs(pose[2]) > MAX_ANGLE:
            what = f"{pose[0]:g} m" if np.ndim(offset) == 0 else f"{pose.tolist()}"
            raise ValueError(
                f"laser offset {what}: a laser sits at most {MAX_LASER_OFFSET:g} m from the robot's origin, "
                "turned at most a turn (a value in mm or cm?)"
            )
        return pose

    def _flaser(self, f: list[str], lineno: int) -> LogRecord:
        n = _count(f, 1, "num_readings", self.path, lineno)
        if n < 1:
            raise LogError("FLASER has num_readings 0", self.path, lineno)
        _check_fields(f, n + 11, f"num_readings {n} + 11", self.path, lineno)
        vals = _floats(f, 2, n + 9, self.path, lineno)  # ranges, x y theta, odom x y theta, ipc_ts
        _floats(f, n + 10, n + 11, self.path, lineno)  # logger_timestamp
        if self.angle_increment is not None:
            inc = self.angle_increment
        else:
            inc = self.fov / n if n % 2 == 0 or n == 1 else self.fov / (n - 1)
        odom = vals[n + 3 : n + 6]
        self._check_odometry(f, odom, n + 5, lineno)
        pose = compose(odom, self._offset) if self._offset.any() else odom
        rec = self._record(f, vals[:n], self.angle_min, inc, self.range_max, pose, n + 8, lineno)
        return rec, odom

    def _robotlaser(self, f: list[str], lineno: int) -> LogRecord:
        n = _count(f, 8, "num_readings", self.path, lineno)
        m = _count(f, 9 + n, "num_remissions", self.path, lineno)
        if n < 1:
            raise LogError("ROBOTLASER1 has num_readings 0", self.path, lineno)
        _check_fields(f, n + m + 24, f"num_readings {n} + num_remissions {m} + 24", self.path, lineno)
        cfg = _floats(f, 2, 6, self.path, lineno)  # start_angle fov angular_resolution max_range
        ranges = _floats(f, 9, 9 + n, self.path, lineno)
        tail = _floats(f, 10 + n + m, 22 + n + m, self.path, lineno)  # 2 poses, 5 values, ipc_timestamp
        _floats(f, len(f) - 1, len(f), self.path, lineno)  # logger_timestamp
        start, fov, res, max_range = cfg
        if not abs(start) <= MAX_ANGLE:
            raise LogError(
                f"ROBOTLASER1 start_angle is {start:g}, not an angle within a turn of 0 (|start_angle| <= "
                "2 pi + 0.01 rad)",
                self.path,
                lineno,
            )
        if not (math.isfinite(fov) and 0 < fov <= MAX_ANGLE):
            raise LogError(
                f"ROBOTLASER1 fov is {fov:g}, not a field of view in (0, 2 pi + 0.01] rad", self.path, lineno
            )
        if not (math.isfinite(res) and res > 0):
            raise LogError(f"ROBOTLASER1 angular_resolution is {res}, must be > 0", self.path, lineno)
        if res < MIN_ANGULAR_RESOLUTION:
            raise LogError(
                f"ROBOTLASER1 angular_resolution is {res:g} rad, below the {MIN_ANGULAR_RESOLUTION:g} rad "
                "of any 2-D scanner",
                self.path,
                lineno,
            )
        if not (math.isfinite(max_range) and max_range > 0):
            raise LogError(f"ROBOTLASER1 max_range is {max_range}, must be > 0", self.path, lineno)
        laser_pose, robot_pose = tail[:3], tail[3:6]
        self._check_odometry(f, laser_pose, 10 + n + m, lineno, "laser_pose")
        self._check_odometry(f, robot_pose, 13 + n + m, lineno, "robot_pose")
        rec = self._record(
            f, ranges, float(start), float(res), float(max_range), laser_pose, len(f) - 3, lineno
        )
        return rec, robot_pose

    def _check_odometry(
        self, f: list[str], pose: np.ndarray, first: int, lineno: int, prefix: str = "odom"
    ) -> None:
        """LogError naming the field of a pose (fields ``first`` .. ``first + 2``, 0-based) that is not
        finite or beyond :data:`~drivers.log_source.MAX_ODOMETRY`."""
        names = tuple(f"{prefix}_{c} (field {first + k + 1})" for k, c in enumerate(("x", "y", "theta")))
        problem = odometry_problem(pose, names)  # type: ignore[arg-type]
        if problem is not None:
            raise LogError(f"{f[0]} {problem.removeprefix('odometry ')}", self.path, lineno)

    def _record(
        self,
        f: list[str],
        r: np.ndarray,
        a0: float,
        inc: float,
        sensor_max: float,
        pose: np.ndarray,
        ts_field: int,
        lineno: int,
    ) -> LogRecord:
        stamp = f[ts_field]
        ts = float(stamp)
        if not math.isfinite(ts):
            raise LogError(f"{f[0]} ipc_timestamp is {stamp!r}", self.path, lineno)
        if not np.isfinite(pose).all():
            raise LogError(f"{f[0]} pose {pose.tolist()} is not finite", self.path, lineno)
        bad = ~(r > 0)  # zero, negative, NaN, -inf
        if bad.any():
            if self.invalid == "error":
                k = int(np.flatnonzero(bad)[0])
                raise LogError(
                    f"{f[0]} reading {k} is {r[k]}: ranges must be > 0 ([log] invalid_readings = "
                    "\"no_return\", invalid='no_return' in Python, reads zero / negative / NaN readings "
                    "as no return)",
                    self.path,
                    lineno,
                )
            self.invalid_readings += int(bad.sum())
        limit = sensor_max if self.max_valid_range is None else min(sensor_max, self.max_valid_range)
        none = bad | (r >= limit)
        self.no_returns += int(none.sum())
        ranges = np.where(none, np.inf, r)
        source = f"{self.path}:{lineno}"
        try:
            scan = Scan(ranges, a0, inc, limit, ts, source=source)
        except ScanError as err:  # the LogError names the file and line: once
            raise LogError(f"{f[0]} {str(err).replace(f' ({source})', '')}", self.path, lineno) from None
        return LogRecord(ts, scan, pose, stamp)


@dataclass(frozen=True)
class CarmenOdometry:
    """The ODOM stream of a CARMEN log, sorted by ``ipc_timestamp`` (stable).

    Attributes:
        timestamps: (n,) s. poses: (n, 3) robot odometry (x, y, theta). velocities: (n, 3) tv (m/s),
        rv (rad/s), accel. stamp_text: timestamps as written. skipped_lines: malformed lines skipped.
    """

    timestamps: np.ndarray
    poses: np.ndarray
    velocities: np.ndarray
    stamp_text: tuple[str, ...]
    skipped_lines: tuple[int, ...] = ()


def read_carmen_odometry(path: str | Path, on_error: ErrorPolicy = "raise") -> CarmenOdometry:
    """All ``ODOM x y theta tv rv accel ipc_timestamp hostname logger_ts`` messages of a CARMEN log."""
    if on_error not in ("raise", "skip"):
        raise ValueError(f"on_error must be 'raise' or 'skip', got {on_error!r}")
    path = Path(path)
    if not path.is_file():
        raise LogError("no such file", path)
    rows: list[np.ndarray] = []
    stamps: list[str] = []
    skipped: list[int] = []
    with open_text(path) as fh:
        for lineno, line in _lines(fh, path):
            if not line.startswith("ODOM"):
                continue
            f = line.split()
            if f[0] != "ODOM":
                continue
            try:
                _check_fields(
                    f, 10, "ODOM x y theta tv rv accel ipc_timestamp hostname logger_timestamp", path, lineno
                )
                v = _floats(f, 1, 8, path, lineno)
                _floats(f, 9, 10, path, lineno)
                if not np.isfinite(v).all():
                    raise LogError(f"ODOM has a non-finite value in {f[1:8]}", path, lineno)
                problem = odometry_problem(v[:3])
                if problem is not None:
                    raise LogError(f"ODOM {problem}", path, lineno)
            except LogError as err:
                if on_error == "raise":
                    raise
                skipped.append(lineno)
                if len(skipped) <= 5:
                    warnings.warn(f"{err} (line skipped)", LogWarning, stacklevel=2)
                continue
            rows.append(v)
            stamps.append(f[7])
    a = np.array(rows).reshape(-1, 7)
    order = np.argsort(a[:, 6], kind="stable")
    a = a[order]
    return CarmenOdometry(
        timestamps=a[:, 6].copy(),
        poses=a[:, :3].copy(),
        velocities=a[:, 3:6].copy(),
        stamp_text=tuple(stamps[i] for i in order),
        skipped_lines=tuple(skipped),
    )
