"""TUM RGB-D trajectory files: one line ``timestamp x y z qx qy qz qw`` per pose (z = 0, yaw in q).

The readers are planar and strict: a position beyond :data:`MAX_POSITION` (1e7 m), a quaternion that is
not a rotation about z (tilted by more than :data:`MAX_TILT`), or one timestamp with two different poses
is an error naming the file and line (the metric would otherwise score a projection, or whichever pose
a sort kept).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["MAX_POSITION", "MAX_TILT", "planar_pose", "read_tum", "refuse_repeated_stamps", "write_tum"]

MAX_POSITION = 1e7  # m: |x|, |y| of a planar trajectory (UTM reaches 1e7; 1e308 overflowed the statistics)
# rad (15 deg): the roll / pitch a planar pose's quaternion may carry (a ground robot's 3-D estimate on a
# ramp; a pose rolled over is no planar pose)
MAX_TILT = float(np.deg2rad(15.0))


def write_tum(path: str | Path, timestamps, poses, stamp_text=None) -> Path:
    """Write planar poses (x, y, theta) with their timestamps (seconds, 6 decimals); ``stamp_text``, when
    given, are the timestamps exactly as a log wrote them and are copied unchanged."""
    t = np.asarray(timestamps, dtype=float).reshape(-1)
    p = np.asarray(poses, dtype=float).reshape(-1, 3)
    if len(t) != len(p):
        raise ValueError(f"{len(t)} timestamps for {len(p)} poses")
    half = 0.5 * p[:, 2]
    texts = (
        [f"{ti:.6f}" for ti in t]
        if stamp_text is None
        else [s or f"{ti:.6f}" for s, ti in zip(stamp_text, t, strict=True)]
    )
    lines = [
        f"{ts} {x:.6f} {y:.6f} 0.000000 0.000000 0.000000 {qz:.9f} {qw:.9f}"
        for ts, x, y, qz, qw in zip(texts, p[:, 0], p[:, 1], np.sin(half), np.cos(half), strict=True)
    ]
    path = Path(path)
    path.write_text("\n".join(lines) + ("\n" if lines else ""), encoding="utf-8")
    return path


def planar_pose(
    x: float, y: float, q: tuple[float, float, float, float], where: str
) -> tuple[float, float, float]:
    """``(x, y, yaw)`` of a TUM pose; ValueError naming ``where`` (``"file:line"``) for a position beyond
    :data:`MAX_POSITION`, a zero quaternion or one tilted out of the plane by more than :data:`MAX_TILT`."""
    if max(abs(x), abs(y)) > MAX_POSITION:
        raise ValueError(
            f"{where}: position ({x:g}, {y:g}) is beyond {MAX_POSITION:g} m: not a trajectory in metres"
        )
    qx, qy, qz, qw = q
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if norm < 1e-12:
        raise ValueError(f"{where}: zero quaternion")
    qx, qy, qz, qw = qx / norm, qy / norm, qz / norm, qw / norm
    tilt = 2 * math.asin(min(1.0, math.hypot(qx, qy)))  # angle between the pose's z axis and the world's
    if tilt > MAX_TILT:
        raise ValueError(
            f"{where}: quaternion ({q[0]:g}, {q[1]:g}, {q[2]:g}, {q[3]:g}) tilts the pose "
            f"{math.degrees(tilt):.2f} deg out of the plane (roll / pitch; at most "
            f"{math.degrees(MAX_TILT):.2f} deg): the metric is planar"
        )
    return x, y, math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))


def refuse_repeated_stamps(t: np.ndarray, poses: np.ndarray, lines: list[int], path: str | Path) -> None:
    """ValueError naming both lines when two poses share a timestamp but differ (an exact repeat is
    harmless): which one a relation meant is unknown."""
    order = np.argsort(t, kind="stable")
    ts, ps = t[order], poses[order]
    same = (np.diff(ts) == 0) & (np.diff(ps, axis=0) != 0).any(axis=1)
    if same.any():
        i = int(np.flatnonzero(same)[0])
        a, b = sorted((lines[order[i]], lines[order[i + 1]]))
        raise ValueError(
            f"{path}:{b}: timestamp {ts[i]:.6f} has a pose at line {a} already, a different one "
            f"({np.round(ps[i], 6).tolist()} and {np.round(ps[i + 1], 6).tolist()}): one pose per timestamp"
        )


def read_tum(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a TUM file back as (timestamps, (n, 3) poses); errors name the file and line."""
    path = Path(path)
    ts, poses, lines = [], [], []
    for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        f = line.split()
        if len(f) != 8:
            raise ValueError(
                f"{path}:{lineno}: expected 8 fields 'timestamp x y z qx qy qz qw', got {len(f)}"
            )
        try:
            t, x, y, _z, qx, qy, qz, qw = map(float, f)
        except ValueError:
            raise ValueError(f"{path}:{lineno}: not a number in {line!r}") from None
        if not all(math.isfinite(v) for v in (t, x, y, qx, qy, qz, qw)):
            raise ValueError(f"{path}:{lineno}: non-finite value in {line.strip()!r}")
        ts.append(t)
        poses.append(planar_pose(x, y, (qx, qy, qz, qw), f"{path}:{lineno}"))
        lines.append(lineno)
    t_arr, p_arr = np.asarray(ts, dtype=float), np.asarray(poses, dtype=float).reshape(-1, 3)
    refuse_repeated_stamps(t_arr, p_arr, lines, path)
    return t_arr, p_arr
