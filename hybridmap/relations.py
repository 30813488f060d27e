"""The relative-pose SLAM metric of Kümmerle et al., "On measuring the accuracy of SLAM algorithms"
(Autonomous Robots 27(4), 2009), on planar trajectories.

Ground truth is a set of relations ``(t1, t2, d*)``: the pose at ``t2`` expressed in the frame of the pose
at ``t1`` (Freiburg ``.relations`` files: ``timestamp1 timestamp2 x y z roll pitch yaw``, one per line,
as Cartographer's ``relations_text_file.h`` reads them). For each relation whose two timestamps are in the
estimated trajectory, the estimated relative pose is ``d_hat = x_1^-1 * x_2`` and the error
``e = d_hat ⊖ d* = d*^-1 * d_hat``; the translational error is ``|e_xy|`` (m) and the rotational error
``|e_theta|`` (wrapped, degrees). The mean and (sample) standard deviation of the absolute and squared
errors are reported, as in the paper's tables and as Cartographer's ``compute_relations_metrics`` prints
them (``convention="cartographer"`` uses its ``e = d_hat * d*^-1``; the rotational error is the same).

    python -m hybridmap.relations intel.relations TRAJECTORY.tum|LOG.clf
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from drivers.scan import MAX_ANGLE

from .tum import MAX_POSITION, planar_pose, refuse_repeated_stamps

__all__ = ["RelationsResult", "evaluate_relations", "read_relations", "read_trajectory"]

Convention = Literal["kummerle", "cartographer"]


def _numbers(fields: list[str], path: Path, lineno: int) -> list[float]:
    try:
        vals = [float(v) for v in fields]
    except ValueError:
        bad = next(v for v in fields if not _is_float(v))
        raise ValueError(f"{path}:{lineno}: {bad!r} is not a number") from None
    if not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{path}:{lineno}: non-finite value in {' '.join(fields)!r}")
    return vals


def _is_float(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


def _data_lines(path: Path) -> Any:
    with open(path, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            s = line.strip()
            if s and not s.startswith("#"):
                yield lineno, s.split()


def read_relations(path: str | Path, planar_tol: float = 1e-6) -> np.ndarray:
    """``(n, 5)`` array of ``(t1, t2, x, y, yaw)`` from a ``t1 t2 x y z roll pitch yaw`` relations file.

    A relation with ``|z|``, ``|roll|`` or ``|pitch|`` above ``planar_tol`` is refused (the metric is
    planar), and so is one with ``t1 == t2`` (no motion to score), a translation beyond 1e7 m or a yaw
    beyond a turn; errors name the file and line."""
    path = Path(path)
    rows = []
    for lineno, f in _data_lines(path):
        if len(f) != 8:
            raise ValueError(
                f"{path}:{lineno}: {len(f)} fields, expected 8 'timestamp1 timestamp2 x y z roll pitch yaw'"
            )
        t1, t2, x, y, z, roll, pitch, yaw = _numbers(f, path, lineno)
        if max(abs(z), abs(roll), abs(pitch)) > planar_tol:
            raise ValueError(f"{path}:{lineno}: not a planar relation (z {z}, roll {roll}, pitch {pitch})")
        if t1 == t2:
            raise ValueError(
                f"{path}:{lineno}: timestamp1 equals timestamp2 ({f[0]}): a relation relates two poses"
            )
        if max(abs(x), abs(y)) > MAX_POSITION:
            raise ValueError(f"{path}:{lineno}: translation ({x:g}, {y:g}) is beyond {MAX_POSITION:g} m")
        if abs(yaw) > MAX_ANGLE:
            raise ValueError(f"{path}:{lineno}: yaw {yaw:g} is not an angle within a turn (rad)")
        rows.append((t1, t2, x, y, yaw))
    return np.array(rows, dtype=float).reshape(-1, 5)


def read_trajectory(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``(timestamps, (n, 3) poses)`` from a TUM file (``timestamp x y z qx qy qz qw``; yaw of the
    normalised quaternion). Errors name the file and line: a position beyond 1e7 m, a quaternion tilted
    out of the plane (:func:`hybridmap.tum.planar_pose`), a timestamp given two different poses."""
    path = Path(path)
    ts, poses, lines = [], [], []
    for lineno, f in _data_lines(path):
        if len(f) != 8:
            raise ValueError(f"{path}:{lineno}: {len(f)} fields, expected 8 'timestamp x y z qx qy qz qw'")
        t, x, y, _z, qx, qy, qz, qw = _numbers(f, path, lineno)
        ts.append(t)
        poses.append(planar_pose(x, y, (qx, qy, qz, qw), f"{path}:{lineno}"))
        lines.append(lineno)
    t_arr, p_arr = np.array(ts, dtype=float), np.array(poses, dtype=float).reshape(-1, 3)
    refuse_repeated_stamps(t_arr, p_arr, lines, path)
    return t_arr, p_arr


def _mean_std(v: np.ndarray) -> tuple[float, float]:
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else math.nan


@dataclass(frozen=True)
class RelationsResult:
    """Per-relation errors and their statistics.

    Attributes:
        matched: (n_relations,) True where both timestamps were found in the trajectory.
        translational: (n_matched,) |e_xy| (m), in relation order.
        rotational: (n_matched,) |e_theta| (deg).
        convention: ``"kummerle"`` (``e = d*^-1 d_hat``) or ``"cartographer"`` (``e = d_hat d*^-1``).
    """

    matched: np.ndarray
    translational: np.ndarray
    rotational: np.ndarray
    convention: str = "kummerle"

    @property
    def n_relations(self) -> int:
        return int(self.matched.size)

    @property
    def n_matched(self) -> int:
        return int(self.matched.sum())

    @property
    def n_unmatched(self) -> int:
        return self.n_relations - self.n_matched

    @property
    def abs_translational(self) -> tuple[float, float]:
        """Mean and standard deviation of |e_xy| (m)."""
        return _mean_std(self.translational)

    @property
    def sqr_translational(self) -> tuple[float, float]:
        """Mean and standard deviation of |e_xy|^2 (m^2)."""
        return _mean_std(self.translational**2)

    @property
    def abs_rotational(self) -> tuple[float, float]:
        """Mean and standard deviation of |e_theta| (deg)."""
        return _mean_std(self.rotational)

    @property
    def sqr_rotational(self) -> tuple[float, float]:
        """Mean and standard deviation of |e_theta|^2 (deg^2)."""
        return _mean_std(self.rotational**2)

    def as_dict(self) -> dict[str, float | int | None]:
        out: dict[str, float | int | None] = {
            "relations": self.n_relations,
            "matched": self.n_matched,
            "unmatched": self.n_unmatched,
        }
        for name, unit in (
            ("abs_translational", "m"),
            ("sqr_translational", "m2"),
            ("abs_rotational", "deg"),
            ("sqr_rotational", "deg2"),
        ):
            mean, std = getattr(self, name)
            # JSON has no NaN: a statistic over no matched relation is null
            out[f"{name}_mean_{unit}"] = mean if np.isfinite(mean) else None
            out[f"{name}_std_{unit}"] = std if np.isfinite(std) else None
        return out

    def summary(self) -> str:
        """The four lines of Cartographer's ``compute_relations_metrics`` plus the match counts."""

        def line(name: str, v: tuple[float, float], unit: str) -> str:
            return f"{name} {v[0]:.5f} +/- {v[1]:.5f} {unit}"

        return "\n".join(
            [
                line("Abs translational error", self.abs_translational, "m"),
                line("Sqr translational error", self.sqr_translational, "m^2"),
                line("Abs rotational error", self.abs_rotational, "deg"),
                line("Sqr rotational error", self.sqr_rotational, "deg^2"),
                f"relations matched {self.n_matched} of {self.n_relations} ({self.n_unmatched} unmatched)",
            ]
        )


def _match(sorted_t: np.ndarray, t: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Index into ``sorted_t`` of the nearest stamp to each ``t`` and whether it is within ``tol``."""
    if sorted_t.size == 0:
        return np.zeros(t.shape, int), np.zeros(t.shape, bool)
    hi = np.clip(np.searchsorted(sorted_t, t), 0, sorted_t.size - 1)
    lo = np.clip(hi - 1, 0, sorted_t.size - 1)
    pick = np.where(np.abs(sorted_t[lo] - t) <= np.abs(sorted_t[hi] - t), lo, hi)
    return pick, np.abs(sorted_t[pick] - t) <= tol


def _between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise ``a^-1 * b`` for (n, 3) poses (gtsam.Pose2.between)."""
    c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
    dx, dy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    dth = (b[:, 2] - a[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return np.column_stack((c * dx + s * dy, -s * dx + c * dy, dth))


def evaluate_relations(
    relations: Any,
    timestamps: Any,
    poses: Any,
    tolerance: float = 1e-6,
    convention: Convention = "kummerle",
) -> RelationsResult:
    """Score a trajectory ``(timestamps, (m, 3) poses)`` against ``(n, 5)`` relations ``(t1, t2, x, y, yaw)``.

    A relation counts when both of its timestamps equal trajectory timestamps up to ``tolerance`` (s);
    the others are reported as unmatched, not guessed by interpolation."""
    rel = np.asarray(relations, dtype=float).reshape(-1, 5)
    t = np.asarray(timestamps, dtype=float).reshape(-1)
    p = np.asarray(poses, dtype=float).reshape(-1, 3)
    if t.size != len(p):
        raise ValueError(f"{t.size} timestamps for {len(p)} poses")
    if convention not in ("kummerle", "cartographer"):
        raise ValueError(f"convention must be 'kummerle' or 'cartographer', got {convention!r}")
    order = np.argsort(t, kind="stable")
    ts, ps = t[order], p[order]
    i, ok1 = _match(ts, rel[:, 0], tolerance)
    j, ok2 = _match(ts, rel[:, 1], tolerance)
    matched = ok1 & ok2
    d_hat = _between(ps[i[matched]], ps[j[matched]])
    d_ref = rel[matched][:, 2:5]
    if convention == "kummerle":
        e = _between(d_ref, d_hat)  # d*^-1 * d_hat
    else:  # d_hat * d*^-1 = (d* * d_hat^-1)^-1: same norm and |angle| as between(d_hat^-1, d*^-1)
        zero = np.zeros_like(d_hat)
        e = _between(_between(d_ref, zero), _between(d_hat, zero))
    trans = np.hypot(e[:, 0], e[:, 1])
    rot = np.degrees(np.abs((e[:, 2] + np.pi) % (2 * np.pi) - np.pi))
    return RelationsResult(matched=matched, translational=trans, rotational=rot, convention=convention)


def _trajectory(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """A TUM file, or the sensor odometry of a log (CARMEN / ROS bag): the raw-odometry baseline."""
    if path.suffix.lower() in (".tum", ".txt"):
        return read_trajectory(path)
    from drivers.log_source import open_log

    recs = [(r.timestamp, r.odom_pose) for r in open_log(path)]
    return np.array([r[0] for r in recs]), np.array([r[1] for r in recs]).reshape(-1, 3)


def nothing_matched(
    res: RelationsResult, rel: np.ndarray, t: np.ndarray, relations: str | Path, trajectory: str | Path
) -> str | None:
    """The error when no relation matched a pose (statistics over nothing: the two files do not belong
    together), naming both files and their time spans; None when some matched."""
    if res.n_matched:
        return None
    if not len(rel):
        return f"{relations} holds no relation"
    where = f"stamps {np.min(t):.3f}-{np.max(t):.3f} s" if len(t) else "no pose"
    return (
        f"no relation of {relations} matched a pose of {trajectory} ({where}; relations "
        f"{rel[:, :2].min():.3f}-{rel[:, :2].max():.3f} s)"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hybridmap.relations", description=__doc__.splitlines()[0])
    ap.add_argument("relations")
    ap.add_argument("trajectory", help="TUM file (.tum / .txt) or a log whose odometry is scored")
    ap.add_argument("--tolerance", type=float, default=1e-6)
    ap.add_argument("--convention", choices=("kummerle", "cartographer"), default="kummerle")
    args = ap.parse_args(argv)
    t, p = _trajectory(Path(args.trajectory))
    rel = read_relations(args.relations)
    res = evaluate_relations(rel, t, p, args.tolerance, args.convention)
    print(res.summary())
    error = nothing_matched(res, rel, t, args.relations, args.trajectory)
    if error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
