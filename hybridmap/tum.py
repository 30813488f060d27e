"""TUM RGB-D trajectory files: one line ``timestamp x y z qx qy qz qw`` per pose (z = 0, yaw in q)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["read_tum", "write_tum"]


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


def read_tum(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a TUM file back as (timestamps, (n, 3) poses); errors name the file and line."""
    path = Path(path)
    ts, poses = [], []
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
        yaw = np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        ts.append(t)
        poses.append((x, y, yaw))
    return np.asarray(ts), np.asarray(poses).reshape(-1, 3)
