"""A simulated disc robot with wheel odometry and a laser, in a :class:`~drivers.world.World`.

The robot keeps two poses: the TRUE pose (ground truth, for evaluation only) and the ODOMETRY pose (what
its wheel encoders integrate, the only pose a mapper may use). Motions are commanded in the odometry
frame; the true pose receives a noisy version of every commanded increment (:class:`OdometryModel`), so
odometry drifts from the truth with distance and rotation, as the paper's robot does between sensing
operations (the error ALIGN corrects, Section 5.3). The true disc motion is checked against walls and
glass; on contact the robot stops just before it and reports the collision.

At a sensing position the robot takes one 360-degree scan, or four 180-degree scans turning by 90 deg
between them (Figure 10, the paper's SICK set-up), each with the odometry pose it was taken at.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from drivers.laser import LaserModel
from drivers.odometry import OdometryModel, compose_covariance
from drivers.scan import Scan
from drivers.se2 import between, compose, wrap_angle
from drivers.world import World

SensingMode = Literal["full", "quarters"]


@dataclass(frozen=True)
class MotionResult:
    """Outcome of one motion command.

    Attributes:
        odom_start, odom_end: odometry poses (x, y, theta) before and after.
        odom_delta: ``between(odom_start, odom_end)``: the odometry increment (robot frame at the start).
        odom_covariance: 3x3 first-order covariance of ``odom_delta``'s error, propagated over every
            executed step, in the GTSAM convention (``true = odom_delta * Exp(xi)``): the noise model of a
            ``BetweenFactorPose2`` for this motion (includes the model's ``min_std`` floor once).
        true_start, true_end: true poses before and after (evaluation only).
        distance: true distance driven (m).
        rotation: total commanded rotation, absolute (rad).
        collided: True if the robot stopped on contact with a wall or glass.
        waypoints_reached: how many waypoints were reached.
        duration: simulated time spent (s).
    """

    odom_start: np.ndarray
    odom_end: np.ndarray
    odom_delta: np.ndarray
    odom_covariance: np.ndarray
    true_start: np.ndarray
    true_end: np.ndarray
    distance: float
    rotation: float
    collided: bool
    waypoints_reached: int
    duration: float


@dataclass(frozen=True)
class SensorReading:
    """A scan with the odometry pose of the SENSOR when it was taken (and the true one, for evaluation)."""

    scan: Scan
    odom_pose: np.ndarray
    true_pose: np.ndarray


class SimulatedRobot:
    """A disc robot of ``radius`` in ``world``, starting at the true ``pose``; reproducible from ``seed``.

    Args:
        world: the ground-truth world.
        pose: true start pose (x, y, theta); the odometry frame coincides with the world frame at the start
            unless ``odom_pose`` is given.
        radius: disc radius (m) used for collision checks (the SuperScout is about 0.2 m).
        odometry_model: motion noise (default :class:`OdometryModel()`).
        laser: the range sensor (default :class:`LaserModel()`).
        seed: seed of the robot's random generator (motion and sensing noise).
        sensing: ``"full"`` (one scan with the laser's own fov) or ``"quarters"`` (Figure 10).
        laser_offset: sensor pose in the robot frame.
        linear_speed, angular_speed: for the simulated clock (m/s, rad/s).
        scan_period: time per scan (s); the paper's SICK took 32 ms.
        contact_margin: how far (m) before contact the robot stops after a collision.
    """

    def __init__(
        self,
        world: World,
        pose: Any,
        radius: float = 0.2,
        odometry_model: OdometryModel | None = None,
        laser: LaserModel | None = None,
        seed: int | None = 0,
        *,
        sensing: SensingMode = "full",
        odom_pose: Any = None,
        laser_offset: Any = (0.0, 0.0, 0.0),
        linear_speed: float = 0.3,
        angular_speed: float = 0.8,
        scan_period: float = 0.032,
        contact_margin: float = 0.005,
    ) -> None:
        pose = np.asarray(pose, dtype=float).reshape(3)
        if radius < 0:
            raise ValueError(f"radius must be >= 0, got {radius}")
        if not bool(world.contains(pose[:2])) or float(world.clearance(pose[:2])) <= radius:
            raise ValueError(
                f"start pose {pose.tolist()} puts the robot (radius {radius} m) in collision "
                f"or outside the free space of world '{world.name}'"
            )
        if sensing not in ("full", "quarters"):
            raise ValueError(f"sensing must be 'full' or 'quarters', got {sensing!r}")
        self.world = world
        self.radius = float(radius)
        self.odometry_model = odometry_model if odometry_model is not None else OdometryModel()
        self.laser = laser if laser is not None else LaserModel()
        self.sensing: SensingMode = sensing
        self.laser_offset = np.asarray(laser_offset, dtype=float).reshape(3)
        self.linear_speed = float(linear_speed)
        self.angular_speed = float(angular_speed)
        self.scan_period = float(scan_period)
        self.contact_margin = float(contact_margin)
        self.rng = np.random.default_rng(seed)
        self._true = pose.copy()
        self._odom = pose.copy() if odom_pose is None else np.asarray(odom_pose, dtype=float).reshape(3)
        self.time = 0.0
        self.collisions = 0
        self._cov = np.zeros((3, 3))

    # -- state ---------------------------------------------------------------------------------------

    @property
    def true_pose(self) -> np.ndarray:
        """Ground truth (x, y, theta); for evaluation, never for mapping."""
        return self._true.copy()

    @property
    def odom_pose(self) -> np.ndarray:
        """What the wheel encoders integrated (x, y, theta)."""
        return self._odom.copy()

    def sensor_pose(self, true: bool = True) -> np.ndarray:
        return compose(self._true if true else self._odom, self.laser_offset)

    # -- motion --------------------------------------------------------------------------------------

    def turn(self, angle: float) -> MotionResult:
        """Turn in place by ``angle`` (rad, odometry frame). The true turn is noisy and may shift the robot
        slightly (``alpha4``); that shift is collision-checked like any motion."""
        o0, t0, time0 = self._begin()
        moved, collided = self._step(float(angle), 0.0)
        return self._result(o0, t0, time0, moved, abs(float(angle)), collided, 0)

    def reverse(self, distance: float) -> MotionResult:
        """Drive ``distance`` (m) straight backwards, without turning: ROS nav2's back-up behaviour. Its
        noise is a drive's (a negative translation, Table 5.6), collision-checked like any motion."""
        o0, t0, time0 = self._begin()
        moved, collided = self._step(0.0, -abs(float(distance)))
        return self._result(o0, t0, time0, moved, 0.0, collided, int(not collided))

    def move_along(self, path_xy: Any, final_heading: float | None = None) -> MotionResult:
        """Follow waypoints ``(k, 2)`` given in the ODOMETRY frame: for each, turn toward it and drive
        straight. Stops at the first contact (``collided``); optionally turns to ``final_heading``
        (odometry frame) at the end."""
        pts = np.asarray(path_xy, dtype=float).reshape(-1, 2)
        o0, t0, time0 = self._begin()
        dist = rot = 0.0
        reached = 0
        collided = False
        for wp in pts:
            d = wp - self._odom[:2]
            trans = float(np.hypot(*d))
            if trans < 1e-9:
                reached += 1
                continue
            rot1 = float(wrap_angle(np.arctan2(d[1], d[0]) - self._odom[2]))
            moved, collided = self._step(rot1, trans)
            dist += moved
            rot += abs(rot1)
            if collided:
                break
            reached += 1
        if final_heading is not None and not collided:
            r = float(wrap_angle(final_heading - self._odom[2]))
            moved, collided = self._step(r, 0.0)
            dist += moved
            rot += abs(r)
        return self._result(o0, t0, time0, dist, rot, collided, reached)

    def _begin(self) -> tuple[np.ndarray, np.ndarray, float]:
        self._cov = np.zeros((3, 3))
        return self._odom.copy(), self._true.copy(), self.time

    def _step(self, rot1: float, trans: float) -> tuple[float, bool]:
        """Execute the commanded (rot1, trans): noisy true motion, collision check, odometry update.

        Returns the true distance driven and whether the robot stopped on contact."""
        # Thrun's decomposition of the commanded step, as OdometryModel.decompose does it: a pure turn is
        # (0, 0, rot2), so its translation noise (alpha4) is applied before the turn, as in covariance();
        # a negative trans drives backwards (reverse)
        cmd = (rot1, trans, 0.0) if trans != 0 else (0.0, 0.0, rot1)
        n_rot1, n_trans, n_rot2 = self.odometry_model.sample_decomposed(*cmd, self.rng)
        x, y, th = self._true
        th1 = th + n_rot1
        start = np.array([x, y])
        end = start + n_trans * np.array([np.cos(th1), np.sin(th1)])
        frac = 1.0
        collided = False
        if abs(n_trans) > 0:  # a pure turn may also translate a little (alpha4)
            frac = self.world.sweep_fraction(start, end, self.radius)
            if frac < 1.0:
                collided = True
                frac = max(0.0, frac - self.contact_margin / abs(n_trans))
                self.collisions += 1
        pos = start + frac * (end - start)
        heading = th1 + n_rot2
        self._true = np.array([pos[0], pos[1], float(wrap_angle(heading))])
        # the encoders count what the wheels did, without the noise: commanded rotation, executed fraction
        odo_frac = frac if trans != 0 else 1.0
        step = OdometryModel.compose_motion(rot1, odo_frac * trans, 0.0)
        self._odom = compose(self._odom, step)
        # the covariance of the motion made (a turn by more than pi is not its wrapped increment's)
        made = (rot1, odo_frac * trans, 0.0) if trans != 0 else cmd
        cov = self.odometry_model.decomposed_covariance(*made, floor=False)
        self._cov = compose_covariance(self._cov, step, cov)
        moved = frac * abs(n_trans)
        self.time += float(abs(rot1) / self.angular_speed + odo_frac * abs(trans) / self.linear_speed)
        return moved, collided

    def _result(
        self,
        o0: np.ndarray,
        t0: np.ndarray,
        time0: float,
        dist: float,
        rot: float,
        collided: bool,
        reached: int,
    ) -> MotionResult:
        return MotionResult(
            odom_start=o0,
            odom_end=self._odom.copy(),
            odom_delta=between(o0, self._odom),
            odom_covariance=self._cov + np.diag(np.square(self.odometry_model.min_std)),
            true_start=t0,
            true_end=self._true.copy(),
            distance=float(dist),
            rotation=float(rot),
            collided=collided,
            waypoints_reached=reached,
            duration=float(self.time - time0),
        )

    # -- sensing -------------------------------------------------------------------------------------

    def sense(self) -> list[SensorReading]:
        """Scan(s) at the true pose, each with the odometry pose of the sensor when it was taken.

        ``sensing="full"``: one scan with the laser's field of view. ``"quarters"``: four 180-degree scans,
        turning in place by +90 deg (noisy, like any turn) between them (Figure 10); the robot ends turned by
        270 deg."""
        if self.sensing == "full":
            return [self._read(self.laser)]
        half = self.laser.with_fov(np.pi)
        out = []
        for k in range(4):
            if k:
                self.turn(np.pi / 2)
            out.append(self._read(half))
        return out

    def _read(self, laser: LaserModel) -> SensorReading:
        true_sensor = self.sensor_pose(true=True)
        odom_sensor = self.sensor_pose(true=False)
        scan = laser.scan(self.world, true_sensor, self.rng, timestamp=self.time)
        self.time += self.scan_period
        return SensorReading(scan=scan, odom_pose=odom_sensor, true_pose=true_sensor)
