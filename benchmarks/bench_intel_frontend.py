"""Incremental scan-to-submap front end (slam.scan_matcher) on the whole Intel Research Lab log, scored with
the Kümmerle et al. 2009 relations metric; odometry only, no loop closure, no pose graph.

    .venv/bin/python benchmarks/bench_intel_frontend.py [--log PATH] [--relations PATH] [--out FILE.tum]
        [--keyframe-dist 0.2] [--keyframe-angle 5] [--submap 20] [--every 1] [--limit N] [--loops]

Reads ``/work/shared/data/real/intel.clf`` and ``intel.relations`` (or ``../shared/data/real`` next to the
repository, or ``--log`` / ``--relations``); when they are absent it says so and exits 0 (nothing to time).

Every scan is matched against a submap of the last ``--submap`` keyframes, with the odometry increment
since the previous scan as the prior (ICP first, the correlative search of Olson 2009 when ICP fails). A
scan becomes a keyframe when it is ``--keyframe-dist`` m or ``--keyframe-angle`` deg from the last one. A
scan whose match is not ok keeps the odometry prediction. The pose of every scan is written to a TUM
file (timestamps exactly as in the log) and scored with ``hybridmap.relations.evaluate_relations``; the
raw odometry's score is printed for comparison, with the total wall time and the time per match.

``--loops`` also tries loop-closure matches (no pose graph), with ground truth: for the relations that span
more than ``--loop-min-dt`` s (the robot came back), the later scan is matched, with the correlative search
over a wide window (``--loop-xy`` m, ``--loop-theta`` deg) around its drifted front-end pose, against a
submap of the keyframes around the earlier scan; an accepted match is a true closure when the relative
pose it implies is within ``--loop-tol`` of the relation, else a false one. (The candidate pairs come from
the relations, so this scores the matcher's verification, not a candidate search.)
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from drivers.carmen import CarmenReader
from drivers.se2 import between, compose
from hybridmap.relations import evaluate_relations, read_relations
from hybridmap.tum import read_tum, write_tum
from slam.scan_matcher import MatchParams, match_scan, scan_points
from slam.submap import PointSubmap, SubmapParams

REPO = Path(__file__).resolve().parents[1]
DATA_DIRS = [Path("/work/shared/data/real"), REPO.parent / "shared" / "data" / "real"]


def find(name: str, explicit: str | None) -> Path | None:
    if explicit:
        return Path(explicit)
    for d in DATA_DIRS:
        if (d / name).is_file():
            return d / name
    return None


def front_end(records, args, params: MatchParams, sub_params: SubmapParams):
    """Run the incremental front end; returns poses (n, 3), keyframe indices, match stats."""
    n = len(records)
    poses = np.zeros((n, 3))
    submap = PointSubmap(sub_params, max_keyframes=args.submap)
    kf_idx: list[int] = []
    kf_pts: list[np.ndarray] = []
    times: list[float] = []
    n_fail = n_search = n_degenerate = 0
    reasons: dict[str, int] = {}
    last_kf = None
    for i, rec in enumerate(records):
        pts = scan_points(rec.scan, params.min_range, params.max_range)
        if i == 0:
            poses[0] = rec.odom_pose
        else:
            prior = compose(poses[i - 1], between(records[i - 1].odom_pose, rec.odom_pose))
            if args.every > 1 and i % args.every and last_kf is not None:
                poses[i] = prior
                continue
            t0 = time.perf_counter()
            r = match_scan(pts, submap, prior, params=params)
            times.append(time.perf_counter() - t0)
            poses[i] = r.pose
            n_search += r.searched
            n_degenerate += r.degenerate
            if not r.ok:
                n_fail += 1
                key = r.reason.split(":")[0]
                reasons[key] = reasons.get(key, 0) + 1
        d = None if last_kf is None else between(last_kf, poses[i])
        if (
            d is None
            or np.hypot(d[0], d[1]) >= args.keyframe_dist
            or abs(d[2]) >= np.deg2rad(args.keyframe_angle)
        ):
            submap.add_keyframe(poses[i], pts, key=i)
            last_kf = poses[i].copy()
            kf_idx.append(i)
            kf_pts.append(pts)
    stats = {
        "times": np.array(times),
        "fail": n_fail,
        "search": n_search,
        "degenerate": n_degenerate,
        "reasons": reasons,
    }
    return poses, kf_idx, kf_pts, stats


def loop_closures(records, poses, kf_idx, kf_pts, rel, args, sub_params: SubmapParams):
    """Loop-closure matches scored against the loop-spanning relations (|dt| > ``loop_min_dt`` s).

    For each such relation (t1, t2) (every ``loop_every``-th), the scan at t2 is matched, with the wide
    correlative search, against a submap of the keyframes around t1 (``--submap`` of them, front-end
    poses, locally consistent), the prior being t2's front-end pose (drifted). The matched relative pose
    ``between(pose(t1), match)`` is a true closure when within ``loop_tol`` m / deg of the relation."""
    params = MatchParams(
        search="always",
        search_xy=args.loop_xy,
        search_theta=np.deg2rad(args.loop_theta),
        min_inlier_fraction=0.6,
        min_search_score=0.4,
        max_rmse=0.04,
    )
    stamps = np.array([r.timestamp for r in records])
    index = {t: k for k, t in enumerate(stamps)}
    kf = np.asarray(kf_idx)
    long = rel[np.abs(rel[:, 1] - rel[:, 0]) > args.loop_min_dt][:: args.loop_every]
    tried = accepted = true = 0
    times, errs = [], []
    for t1, t2, x, y, yaw in long:
        i, j = index.get(t1), index.get(t2)
        if i is None or j is None:
            continue
        c = int(np.searchsorted(kf, i))
        sel = np.arange(max(0, c - args.submap // 2), min(kf.size, c + args.submap // 2))
        sub = PointSubmap.from_keyframes(poses[kf[sel]], [kf_pts[k] for k in sel], sub_params)
        pts = scan_points(records[j].scan, params.min_range, params.max_range)
        t0 = time.perf_counter()
        r = match_scan(pts, sub, poses[j], params=params)
        times.append(time.perf_counter() - t0)
        tried += 1
        if not r.ok:
            continue
        accepted += 1
        e = between(np.array([x, y, yaw]), between(poses[i], r.pose))
        err = (float(np.hypot(e[0], e[1])), float(np.rad2deg(abs(e[2]))))
        errs.append(err)
        true += err[0] < args.loop_tol[0] and err[1] < args.loop_tol[1]
    return tried, accepted, true, np.array(times), np.array(errs).reshape(-1, 2)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", default=None)
    ap.add_argument("--relations", default=None)
    ap.add_argument("--out", default=None, help="TUM file to write (default: a temporary file)")
    ap.add_argument("--keyframe-dist", type=float, default=0.2)
    ap.add_argument("--keyframe-angle", type=float, default=5.0)
    ap.add_argument("--submap", type=int, default=20, help="keyframes in the local submap")
    ap.add_argument("--every", type=int, default=1, help="match every n-th scan (others: odometry)")
    ap.add_argument("--limit", type=int, default=None, help="only the first N scans")
    ap.add_argument("--search", choices=("fallback", "always", "never"), default="fallback")
    ap.add_argument("--loops", action="store_true", help="also try loop-closure matches")
    ap.add_argument("--loop-every", type=int, default=4, help="every n-th loop-spanning relation")
    ap.add_argument("--loop-min-dt", type=float, default=30.0)
    ap.add_argument("--loop-xy", type=float, default=2.5)
    ap.add_argument("--loop-theta", type=float, default=10.0)
    ap.add_argument("--loop-tol", type=float, nargs=2, default=(0.1, 1.0), help="true closure: m, deg")
    args = ap.parse_args(argv)

    log = find("intel.clf", args.log)
    rel_path = find("intel.relations", args.relations)
    if log is None or not log.is_file() or rel_path is None or not rel_path.is_file():
        print("the Intel log /work/shared/data/real/intel.clf (and intel.relations) is absent: skipped")
        return 0
    t_start = time.perf_counter()
    records = list(CarmenReader(log))
    if args.limit:
        records = records[: args.limit]
    t_read = time.perf_counter() - t_start
    params = MatchParams(search=args.search)
    sub_params = SubmapParams()
    t0 = time.perf_counter()
    poses, kf_idx, kf_pts, st = front_end(records, args, params, sub_params)
    t_fe = time.perf_counter() - t0

    stamps = np.array([r.timestamp for r in records])
    out = Path(args.out) if args.out else Path("/tmp/bench_intel_frontend.tum")
    write_tum(out, stamps, poses, [r.stamp_text for r in records])
    t_ref, p_ref = read_tum(out)
    rel = read_relations(rel_path)
    res = evaluate_relations(rel, t_ref, p_ref)
    odo = evaluate_relations(rel, stamps, np.array([r.odom_pose for r in records]))
    t_total = time.perf_counter() - t_start

    tm = st["times"] * 1e3
    print(f"log: {log} ({len(records)} scans, read in {t_read:.1f} s)")
    print(
        f"front end: keyframes every {args.keyframe_dist} m / {args.keyframe_angle} deg "
        f"({len(kf_idx)} keyframes), submap of the last {args.submap}, search={args.search}"
    )
    print(
        f"matches: {tm.size}, not ok {st['fail']} ({st['reasons']}), correlative search run "
        f"{st['search']}, degenerate {st['degenerate']}"
    )
    if tm.size:
        print(
            f"time per match: median {statistics.median(tm):.2f} ms, mean {tm.mean():.2f} ms, "
            f"p95 {np.percentile(tm, 95):.2f} ms, max {tm.max():.1f} ms"
        )
    print(f"front end {t_fe:.1f} s; total wall time (read + front end + eval) {t_total:.1f} s")
    print(f"trajectory: {out}")
    print("== front end (odometry only, no loop closure) ==")
    print(res.summary())
    print("== raw odometry ==")
    print(odo.summary())

    if args.loops:
        tried, accepted, true, lt, le = loop_closures(records, poses, kf_idx, kf_pts, rel, args, sub_params)
        print(
            f"== loop closures (relations with |dt| > {args.loop_min_dt:g} s, every {args.loop_every}th; "
            f"window +-{args.loop_xy} m / +-{args.loop_theta} deg) =="
        )
        print(
            f"tried {tried}, accepted {accepted}: true {true}, false {accepted - true} "
            f"(true = within {args.loop_tol[0]} m / {args.loop_tol[1]} deg of the relation)"
        )
        if le.size:
            print(
                f"accepted closures' error vs relation: median {np.median(le[:, 0]):.3f} m / "
                f"{np.median(le[:, 1]):.2f} deg, max {le[:, 0].max():.3f} m / {le[:, 1].max():.2f} deg"
            )
        if lt.size:
            print(f"time per loop match: median {np.median(lt) * 1e3:.1f} ms, max {lt.max() * 1e3:.0f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
