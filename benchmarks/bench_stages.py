"""Cost and scale (issue #8): the time of every mapping and planning stage against the map's size.

Explores worlds from a small apartment to the largest building maps with the bundled default config
(``configs/default.toml``: ALIGN, GTSAM pose graph, loop closures, the paper's NBV) and records, after every
sensing operation, the size of the global model (boundary edges ``n``, free edges, free curves ``k_f``,
keyframes, road-map nodes) and the time each stage took for that operation:

* ``polylines`` (5.1) and ``safe_region`` (5.2): the two parts of the mapper's ``local_model`` stage, timed
  by wrapping ``extract_polylines`` and ``local_safe_region``; ``local_rest`` is the remainder (small
  obstacles, 5.5);
* ``align`` (5.3), ``relocalise`` (correlative search where ALIGN failed), ``scan_links`` (ICP to the
  nearest keyframes), ``graph`` (pose-graph update), ``loop_closure`` (search and verification), ``merge``
  (5.4), ``track`` (pose tracking on the way): deltas of ``Mapper.timings.seconds`` between sensing
  operations;
* ``snapshot``: the planner's view of the map (``hybridmap.planner_view.snapshot_of``, timed as the
  loop calls it, ``hybridmap.explore.snapshot_of``);
* ``walled``: the free edges behind seen walls that are no frontier (``GlobalMap.walled_free_edges``,
  part of the decision since session 14);
* ``nbv``: the planning decision (all ``plan`` calls of the step), split into ``nbv_roadmap`` (shrunk
  region and reduced visibility graph, 6.2), ``nbv_candidates`` (6.1), ``nbv_raycast``, ``nbv_overlap``,
  ``nbv_paths`` (Dijkstra and connections), ``nbv_gain`` (6.3, eq. 1) and ``nbv_score``.

Worlds: the bundled ``apartment``, ``house``, ``large_house``, ``freiburg52``, and, when
``../shared/data/worlds/raw`` exists (it says so), the largest HouseExpo plan and the largest ipa building
maps; without it only the bundled worlds are run.  One process, one world after the other; resumable:
worlds already in the CSV are skipped.

    .venv/bin/python benchmarks/bench_stages.py                  # all worlds -> docs/stage_costs.csv + report
    .venv/bin/python benchmarks/bench_stages.py --quick          # two small worlds, few views (make bench)
    .venv/bin/python benchmarks/bench_stages.py --report         # docs/stage_costs.md and .png from the CSV

``docs/stage_costs_before.csv`` is a run over the same worlds (fewer views on the three largest) made
before the road-map fix of issue #8 (all node pairs screened, coarse cast from every node); the report
compares the two when that file is there.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data" / "worlds" / "raw"
DOCS = REPO / "docs"
CSV_PATH = DOCS / "stage_costs.csv"

#: name -> (bundled world name or path relative to SHARED, ipa image resolution or None, max views)
WORLDS: dict[str, tuple[str, float | None, int]] = {
    "apartment": ("apartment", None, 40),
    "house": ("house", None, 60),
    "large_house": ("large_house", None, 80),
    "freiburg52": ("freiburg52", None, 80),
    "houseexpo_1400": ("houseexpo/7d66e6a53e8a", None, 200),  # the largest plan (1400 m2), by id prefix
    "ipa_office_e": ("ipa/office_e.png", 0.05, 180),
    "ipa_office_g": ("ipa/office_g.png", 0.05, 240),
}
QUICK = {"apartment": 12, "house": 12}
BUNDLED = ("apartment", "house", "large_house", "freiburg52")

#: the mapper's stages (deltas of Mapper.timings.seconds) and the planner's steps (PlanResult.timings)
MAPPER_STAGES = (
    "local_model",
    "align",
    "relocalise",
    "scan_links",
    "graph",
    "loop_closure",
    "merge",
    "track",
)
NBV_STEPS = {
    "free_space": "nbv_roadmap",
    "candidates": "nbv_candidates",
    "raycast": "nbv_raycast",
    "overlap": "nbv_overlap",
    "paths": "nbv_paths",
    "gain": "nbv_gain",
    "score": "nbv_score",
    "termination": "nbv_termination",
}
STAGES = (
    "polylines",
    "safe_region",
    "local_rest",
    *(s for s in MAPPER_STAGES if s != "local_model"),  # local_model is split into the three above
    "snapshot",
    "walled",
    "nbv",
    *NBV_STEPS.values(),
)
SIZES = (
    "keyframes",
    "edges",
    "solid_edges",
    "free_edges",
    "free_curves",
    "pieces",
    "reflex",
    "roadmap_edges",
)
FIELDS = ("world", "area_m2", "step", *SIZES, "candidates", "replans", *STAGES)


# ---------------------------------------------------------------------------------------------- worlds
def world_source(name: str) -> tuple[str, float | None] | None:
    """The world's bundled name or file, and the image resolution; None when its file is not here."""
    spec, resolution, _ = WORLDS[name]
    if spec in BUNDLED:
        return spec, None
    folder, stem = spec.split("/", 1)
    matches = sorted((SHARED / folder).glob(stem[:12] + "*")) if "." not in stem else [SHARED / spec]
    matches = [m for m in matches if m.is_file()]
    return (str(matches[0]), resolution) if matches else None


def available_worlds(names: list[str]) -> list[str]:
    if SHARED.is_dir():
        print(f"reading the largest plans from {SHARED}", file=sys.stderr)
    else:
        print("../shared/data not found: bundled worlds only", file=sys.stderr)
    out = []
    for n in names:
        if world_source(n) is None:
            print(f"skipping {n}: its file is not available", file=sys.stderr)
        else:
            out.append(n)
    return out


# ---------------------------------------------------------------------------------------------- probes
class Probe:
    """Accumulates the seconds of wrapped calls and the planner's own step timings between two reads."""

    def __init__(self) -> None:
        self.acc: dict[str, float] = defaultdict(float)
        self.info: dict[str, int] = {}

    def timed(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.acc[name] += time.perf_counter() - t0

        return wrapper

    def planner(self, planner: Any) -> Any:
        """Wrap ``planner.plan``: total time, the planner's step split, candidates and road-map size."""
        import nbv

        plan = planner.plan

        def wrapped(snap: Any, pose: Any, sensor: Any, radius: float, **kw: Any) -> Any:
            t0 = time.perf_counter()
            res = plan(snap, pose, sensor, radius, **kw)
            self.acc["nbv"] += time.perf_counter() - t0
            for k, v in res.timings.items():
                if k in NBV_STEPS:
                    self.acc[NBV_STEPS[k]] += v
            self.info["replans"] = self.info.get("replans", 0) + 1
            self.info["candidates"] = int(res.counts.get("evaluated", 0))
            if "in_shrunk_region" in res.counts or res.start is not None:  # the road map was built
                space = nbv.free_space(snap, radius)  # cached on the snapshot: no extra work
                self.info["reflex"] = len(space.nodes)
                self.info["roadmap_edges"] = len(space.edges)
            self.info["pieces"] = len(snap.boundary)
            return res

        planner.plan = wrapped
        return planner

    def take(self) -> tuple[dict[str, float], dict[str, int]]:
        acc, info = dict(self.acc), dict(self.info)
        self.acc.clear()
        self.info.clear()
        return acc, info


@contextmanager
def instrumented(probe: Probe, world: Any) -> Iterator[None]:
    """Patch the exploration's modules for the duration of one run (restored afterwards)."""
    import nbv
    from hybridmap import explore as ex
    from hybridmap import local_model as lm
    from hybridmap.global_map import GlobalMap

    saved = (
        lm.extract_polylines,
        lm.local_safe_region,
        ex.snapshot_of,
        nbv.make_planner,
        ex.load_config_world,
        GlobalMap.walled_free_edges,
    )
    make = nbv.make_planner
    lm.extract_polylines = probe.timed("polylines", lm.extract_polylines)
    lm.local_safe_region = probe.timed("safe_region", lm.local_safe_region)
    ex.snapshot_of = probe.timed("snapshot", ex.snapshot_of)
    GlobalMap.walled_free_edges = probe.timed("walled", GlobalMap.walled_free_edges)
    nbv.make_planner = lambda *a, **k: probe.planner(make(*a, **k))
    ex.load_config_world = lambda cfg: world  # the ipa images need a resolution the config cannot give
    try:
        yield
    finally:
        lm.extract_polylines, lm.local_safe_region, ex.snapshot_of, nbv.make_planner = saved[:4]
        ex.load_config_world, GlobalMap.walled_free_edges = saved[4:]


def progress(total: int, desc: str) -> Any:
    try:
        from tqdm import tqdm

        return tqdm(total=total, desc=desc, unit="view", file=sys.stderr, leave=True)
    except ImportError:  # plain lines

        class Lines:
            n = 0

            def update(self, k: int = 1) -> None:
                self.n += k
                if self.n % 10 == 0:
                    print(f"{desc}: {self.n}/{total} views", file=sys.stderr, flush=True)

            def close(self) -> None:
                print(f"{desc}: done ({self.n} views)", file=sys.stderr)

        return Lines()


# ---------------------------------------------------------------------------------------------- one run
def run_world(name: str, max_views: int, seed: int = 1) -> list[dict[str, Any]]:
    """Explore one world; one row per sensing operation (map size after it, stage times for it)."""
    from drivers.world_files import bundled_world, load_world
    from hybridmap.config import load_config
    from hybridmap.explore import explore

    src = world_source(name)
    assert src is not None
    path, resolution = src
    world = bundled_world(path) if path in BUNDLED else load_world(path, resolution=resolution, name=name)
    cfg = load_config(
        REPO / "configs" / "default.toml",
        [
            f"run.seed={seed}",
            f"run.max_views={max_views}",
            "run.time_budget_s=100000",
            "run.progress=false",
        ],
    )
    probe = Probe()
    rows: list[dict[str, Any]] = []
    last: dict[str, float] = defaultdict(float)
    bar = progress(max_views, name)

    def on_step(step: Any, mapper: Any) -> None:
        model = mapper.global_map()  # merged now or at the next ALIGN anyway: no extra merge
        now = dict(mapper.timings.seconds)
        delta = {k: now.get(k, 0.0) - last[k] for k in MAPPER_STAGES}
        last.update({k: now.get(k, 0.0) for k in MAPPER_STAGES})
        acc, info = probe.take()
        labels = model.labels
        row: dict[str, Any] = {
            "world": name,
            "area_m2": round(world.area, 1),
            "step": len(rows),
            "keyframes": mapper.n,
            "edges": int(labels.size),
            "solid_edges": int(labels.sum()),
            "free_edges": int((~labels).sum()),
            "free_curves": len(model.free_curves()),
            "pieces": info.get("pieces", ""),
            "reflex": info.get("reflex", ""),
            "roadmap_edges": info.get("roadmap_edges", ""),
            "candidates": info.get("candidates", ""),
            "replans": info.get("replans", 0),
        }
        rest = delta["local_model"] - acc.get("polylines", 0.0) - acc.get("safe_region", 0.0)
        times = {**delta, **acc, "local_rest": max(rest, 0.0)}
        for s in STAGES:
            row[s] = f"{times.get(s, 0.0):.6f}"
        rows.append(row)
        bar.update(1)

    t0 = time.perf_counter()
    with instrumented(probe, world):
        res = explore(cfg, on_step)
    bar.close()
    print(
        f"{name}: {len(rows)} views, {rows[-1]['edges']} edges, coverage {res.report['coverage']:.3f}, "
        f"{time.perf_counter() - t0:.0f} s ({res.report['termination']})",
        file=sys.stderr,
    )
    return rows


def done_worlds(path: Path) -> set[str]:
    if not path.exists():
        return set()
    with path.open() as f:
        return {r["world"] for r in csv.DictReader(f)}


# ---------------------------------------------------------------------------------------------- report
def fit_power(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares ``log y = log c + b log x``; returns ``(b, c, r2)`` (NaN when under 5 points)."""
    m = (x > 0) & (y > 0)
    if m.sum() < 5 or np.ptp(np.log(x[m])) < 0.3:
        return float("nan"), float("nan"), float("nan")
    lx, ly = np.log(x[m]), np.log(y[m])
    b, a = np.polyfit(lx, ly, 1)
    r2 = 1 - np.sum((ly - (a + b * lx)) ** 2) / max(np.sum((ly - ly.mean()) ** 2), 1e-300)
    return float(b), float(np.exp(a)), float(r2)


def load_rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def column(rows: list[dict[str, str]], key: str) -> np.ndarray:
    # a CSV written before a stage was timed has no column for it: NaN (the stage is left out)
    return np.array([float(r[key]) if r.get(key) not in ("", None) else np.nan for r in rows])


COST_LINK = (
    "## Cost and scale\n\n"
    "Per-stage timings against map size, from small rooms to the largest building maps, with fitted "
    "power laws: [stage_costs.md](stage_costs.md) (written by `benchmarks/bench_stages.py --report`).\n"
)


def ensure_link(md: Path = DOCS / "benchmarks.md") -> None:
    """docs/benchmarks.md links the cost report (bench_exploration.py --report writes the same section)."""
    text = md.read_text() if md.exists() else "# Benchmarks\n"
    if "stage_costs.md" not in text:
        md.write_text(text.rstrip("\n") + "\n\n" + COST_LINK)


#: what the measurements suggest for the stages outside nbv/ (not changed by this benchmark's issue)
RECOMMENDATIONS = [
    "## The stages outside `nbv/`",
    "",
    "* `loop_closure` (hybridmap/mapper.py, slam/loop_closure.py) grew fastest against the trajectory "
    "(k^2.1 per step): `loop_closure_candidates` asked the pose graph for a joint marginal covariance for "
    "every earlier node within `max_distance`, although the mapper tries only the first candidate.  Now "
    "the nodes are examined nearest first, a node within the search radius needs no covariance, and at "
    "most 10 covariances are queried a step.  Its fit against k is noisy (R^2 below 0.1): the cost is "
    "dominated by the steps that verify a closure (a neighbourhood merge and ALIGN).",
    "* `merge` (hybridmap/mapper.py `_merge`, hybridmap/global_map.py) re-united all k local regions "
    "whenever a pose moved by more than `rebuild_tol` (k^0.81 per step, O(k^2) a run).  Now the rebuild "
    "unites cached partial unions of blocks of 16 consecutive keyframes, re-uniting only the blocks whose "
    "poses moved (k^0.61 per step in the run after it); the final union and labelling of the blocks "
    "remain O(k).  "
    "Profiled in session 28 (ipa_office_e, 150 views, cProfile): of merge's 24 s, the collinear fusion "
    "took 13 s, a Python loop over the 40 200 runs of same-label edges and their splits; it is now one "
    "one-sided Douglas-Peucker over all rings at once, a level of the recursion at a time "
    "(`hybridmap.collinear_fusion`): 2.0 s on a busier machine, the same vertices kept (a hypothesis test "
    "against the recursion; benchmark runs re-made identical).  The labelling (`label_boundary`: points "
    "every 5 cm of the boundary against an STRtree of the solid edges, 11 s) no longer samples an edge "
    "whose two ends lie within tol of one solid segment (the distance to a segment is convex along the "
    "edge): 5.4 s.  Merge in that run: 24.9 s -> 9.8 s, the whole run 148 s -> 128 s.",
    "* `align` (hybridmap/mapper.py `_map_segments_near`) builds LineStrings for all solid edges of the "
    "global map and tests `dwithin` on each of them at every step (O(n)); an STRtree would make it "
    "O(log n + output), but the linear scan takes about 4 ms for 8000 edges (session 15).  Profiled in "
    "session 28 (ipa_office_e, 150 views): ALIGN took 15 s of the run's 148 s, the lookup of the map's "
    "segments 0.8 s of it, the segment matcher's scoring and refits 10.4 s (`score_poses`, `refit_poses`) "
    "and ICP 2.0 s: its time follows the number of map segments within r_max + 1 m of the prior, many "
    "short polygon pieces on this map, not a search over the whole map.",
    "* `snapshot` (hybridmap/planner_view.py `snapshot_of`) is O(n log n) in the MapSnapshot construction "
    "and grows about linearly: acceptable.",
    "",
]


def compare(old: list[dict[str, str]], new: list[dict[str, str]], old_name: str, new_name: str) -> list[str]:
    """Before/after of the road-map fix: the road map's time against its node count N, and per world."""

    def roadmap_fit(rows: list[dict[str, str]]) -> tuple[float, float]:
        nodes, t = column(rows, "reflex"), column(rows, "nbv_roadmap")
        ok = (nodes > 0) & (t > 0)
        return fit_power(nodes[ok], t[ok])[0], fit_power(column(rows, "edges")[ok], t[ok])[0]

    (bn0, be0), (bn1, be1) = roadmap_fit(old), roadmap_fit(new)
    out = [
        "## Before and after the road-map fix",
        "",
        f"`{old_name}` (before: all N^2 node pairs screened, and a 48-ray, 4 m cast from every node as "
        f"a visibility prefilter) against `{new_name}` (after: tangent pairs through Hough cells, exact "
        "test of each).  The explorations differ a little (other stages changed between the runs too), "
        "so the fair comparison is the road map's time against its own node count N.",
        "",
        f"* road map time vs N: N^{bn0:.2f} before, N^{bn1:.2f} after; vs edges n: n^{be0:.2f} before, "
        f"n^{be1:.2f} after.",
        "",
        "| world | views | final nodes N | road map total (s) | NBV total (s) | NBV per decision at the "
        "largest N (ms) |",
        "|---|---|---|---|---|---|",
    ]
    for w in dict.fromkeys(r["world"] for r in new):
        a = [r for r in old if r["world"] == w]
        b = [r for r in new if r["world"] == w]
        if not a or not b:
            continue

        def stats(rows: list[dict[str, str]]) -> tuple[int, int, float, float, float]:
            nodes = [int(r["reflex"]) for r in rows if r["reflex"]]
            t = [float(r["nbv"]) for r in rows if r["reflex"]]
            top = sorted(zip(nodes, t, strict=True))[-5:]
            return (
                len(rows),
                max(nodes, default=0),
                sum(float(r["nbv_roadmap"]) for r in rows),
                sum(float(r["nbv"]) for r in rows),
                1e3 * float(np.median([x[1] for x in top])) if top else float("nan"),
            )

        (v0, n0, r0, t0, d0), (v1, n1, r1, t1, d1) = stats(a), stats(b)
        out.append(
            f"| {w} | {v0} → {v1} | {n0} → {n1} | {r0:.1f} → {r1:.1f} | {t0:.1f} → {t1:.1f} | "
            f"{d0:.0f} → {d1:.0f} |"
        )
    return [*out, ""]


def report(
    path: Path,
    out_md: Path = DOCS / "stage_costs.md",
    out_png: Path = DOCS / "stage_costs.png",
    before: Path | None = DOCS / "stage_costs_before.csv",
) -> int:
    """The exponent table, the gain against O(n log n + n k_f), the fastest stage, and the log-log plot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = load_rows(path)
    if not rows:
        print(f"no rows in {path}", file=sys.stderr)
        return 1
    worlds = list(dict.fromkeys(r["world"] for r in rows))
    n = column(rows, "edges")
    kf = column(rows, "free_curves")
    kfe = column(rows, "free_edges")
    keyf = column(rows, "keyframes")
    refl = column(rows, "reflex")
    fits: dict[str, tuple[float, float, float]] = {}
    lines = [
        "# Cost and scale",
        "",
        f"Generated by `benchmarks/bench_stages.py --report` from `{path.name}`: {len(rows)} sensing "
        f"operations over {len(worlds)} worlds ({', '.join(worlds)}), one process on a shared 2-core "
        "machine, wall-clock time.  Every stage's time *at one sensing operation* is fitted as a power law "
        "`t = c n^b` of the global model's boundary edge count `n` (solid + free) over all operations "
        "where that stage ran; `b` against the keyframe count `k` is given for the stages whose work "
        "depends on the trajectory rather than the map.",
        "",
        "| world | area (m²) | views | final edges | final free edges | free curves | keyframes | "
        "road-map nodes | total mapping (s) | total NBV (s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for w in worlds:
        wr = [r for r in rows if r["world"] == w]
        last = wr[-1]
        mapping = sum(
            float(r[s])
            for r in wr
            for s in ("polylines", "safe_region", "local_rest", "align", "graph", "loop_closure", "merge")
        )
        plan = sum(float(r["nbv"]) + float(r["snapshot"]) + float(r.get("walled") or 0.0) for r in wr)
        nodes = max((int(r["reflex"]) for r in wr if r["reflex"]), default=0)
        lines.append(
            f"| {w} | {last['area_m2']} | {len(wr)} | {last['edges']} | {last['free_edges']} | "
            f"{last['free_curves']} | {last['keyframes']} | {nodes} | {mapping:.1f} | {plan:.1f} |"
        )
    lines += [
        "",
        "| stage | b vs edges n | R² | b vs keyframes k | median (ms) | at the largest maps (ms) |",
        "|---|---|---|---|---|---|",
    ]
    big = n >= np.nanpercentile(n, 90)
    for s in STAGES:
        y = column(rows, s)
        ran = y > 0
        if ran.sum() == 0:
            continue
        fits[s] = fit_power(n[ran], y[ran])
        bk = fit_power(keyf[ran], y[ran])[0]
        b, _, r2 = fits[s]
        lines.append(
            f"| {s} | {b:.2f} | {r2:.2f} | {bk:.2f} | {1e3 * np.median(y[ran]):.1f} | "
            f"{f'{1e3 * np.median(y[ran & big]):.1f}' if (ran & big).any() else '- (did not run)'} |"
        )
    # the gain against the paper's bound O(n log n + n k_f) for the exact ray sweep, per candidate
    g = column(rows, "nbv_gain")
    cand = column(rows, "candidates")
    ok = (g > 0) & (cand > 0)
    model = n * np.log(n) + n * kf
    b_model = fit_power(model[ok], g[ok] / cand[ok])[0]
    b_cand = fit_power(n[ok], g[ok] / cand[ok])[0]
    b_kf = fit_power(n[ok], kf[ok])[0]
    b_kfe = fit_power(n[ok], kfe[ok])[0]
    b_refl = fit_power(n[refl > 0], refl[refl > 0])[0]
    ranked = sorted(
        ((s, f[0]) for s, f in fits.items() if np.isfinite(f[0]) and s != "nbv_termination"),
        key=lambda t: -t[1],
    )
    ranked_k = sorted(
        ((s, fit_power(keyf[column(rows, s) > 0], column(rows, s)[column(rows, s) > 0])[0]) for s in fits),
        key=lambda t: -t[1] if np.isfinite(t[1]) else 0.0,
    )
    lines += [
        "",
        "## Gain computation against the paper's O(n log n + n k_f)",
        "",
        f"Per candidate, the gain step (`nbv_gain`, from the shared ray cast) grows as n^{b_cand:.2f}; "
        f"against the paper's bound m = n log n + n k_f it grows as m^{b_model:.2f} (k_f, the number of "
        f"free curves, grows as n^{b_kf:.2f} here; free edges as n^{b_kfe:.2f}).  The paper's ray sweep "
        "visits the whole boundary from every candidate; here rays are cast only against the pieces within "
        "`r_max` (an STRtree query), so the work per candidate is bounded by the boundary near it and the "
        f"cost stays below the bound: the exponent is {'well under' if b_model < 0.8 else 'near'} the 1 "
        "of a cost proportional to n log n + n k_f.  The ray cast "
        "itself (`nbv_raycast`) shares that locality; its total grows with the number of candidates, "
        "capped at `max_candidates`.",
        "",
        "## Fastest-growing stages",
        "",
        "Exponents against n, largest first: "
        + ", ".join(f"{s} {b:.2f}" for s, b in ranked)
        + f".  Road-map nodes (reflex corners of the shrunk region) grow as n^{b_refl:.2f}.  Against the "
        "keyframe count k (the trajectory, which keeps growing on a map that no longer does), largest first: "
        + ", ".join(f"{s} {b:.2f}" for s, b in ranked_k[:5])
        + ".",
        "",
        f"![stage time against boundary edges]({out_png.name})",
        "",
    ]
    if before is not None and before.exists():
        lines += compare(load_rows(before), rows, before.name, path.name)
    lines += RECOMMENDATIONS
    # plot: one panel per stage, points coloured by world, fitted line
    shown = [s for s in STAGES if s in fits]
    cols = 4
    rws = int(np.ceil(len(shown) / cols))
    fig, axes = plt.subplots(rws, cols, figsize=(4 * cols, 3.2 * rws), dpi=100, squeeze=False)
    for ax, s in zip(axes.ravel(), shown, strict=False):
        y = column(rows, s)
        for i, w in enumerate(worlds):
            m = (np.array([r["world"] for r in rows]) == w) & (y > 0)
            ax.loglog(n[m], 1e3 * y[m], ".", ms=3, color=f"C{i}", label=w, alpha=0.6)
        b, c, _ = fits[s]
        if np.isfinite(b):
            xs = np.geomspace(np.nanmin(n[y > 0]), np.nanmax(n[y > 0]), 20)
            ax.loglog(xs, 1e3 * c * xs**b, "k-", lw=1.2)
        ax.set_title(f"{s}: b = {b:.2f}", fontsize=10)
        ax.grid(alpha=0.3, which="both")
        ax.set_xlabel("boundary edges n", fontsize=8)
        ax.set_ylabel("ms per view", fontsize=8)
    for ax in axes.ravel()[len(shown) :]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_png)
    out_md.write_text("\n".join(lines) + "\n")
    ensure_link()
    print("\n".join(lines))
    return 0


# ---------------------------------------------------------------------------------------------- main
def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default=",".join(WORLDS), help="comma-separated world names")
    ap.add_argument("--max-views", type=int, default=None, help="override every world's limit")
    ap.add_argument("--csv", type=Path, default=None)
    ap.add_argument("--quick", action="store_true", help="two small worlds, few views; docs untouched")
    ap.add_argument("--report", action="store_true", help="write docs/stage_costs.md and .png and stop")
    args = ap.parse_args()
    csv_path = args.csv or (
        REPO / "benchmarks" / "results" / "stage_costs_quick.csv" if args.quick else CSV_PATH
    )
    if args.report:
        return report(csv_path)
    names = list(QUICK) if args.quick else args.worlds.split(",")
    limits = {w: QUICK.get(w, WORLDS[w][2]) if args.quick else WORLDS[w][2] for w in names}
    if args.max_views:
        limits = dict.fromkeys(names, args.max_views)
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    if args.quick and csv_path.exists():
        csv_path.unlink()
    done = done_worlds(csv_path)
    todo = [w for w in available_worlds(names) if w not in done]
    print(f"{len(todo)} worlds to run ({len(done)} already in {csv_path})", file=sys.stderr)
    for w in todo:
        rows = run_world(w, limits[w])
        new = not csv_path.exists()
        with csv_path.open("a", newline="") as f:
            writer = csv.DictWriter(f, FIELDS)
            if new:
                writer.writeheader()
            writer.writerows(rows)
    if args.quick:
        rows = load_rows(csv_path)
        print(f"{'world':>12} {'views':>5} {'edges':>6} " + " ".join(f"{s[:9]:>9}" for s in STAGES[:9]))
        for w in names:
            wr = [r for r in rows if r["world"] == w]
            if wr:
                tot = " ".join(f"{sum(float(r[s]) for r in wr):>9.2f}" for s in STAGES[:9])
                print(f"{w:>12} {len(wr):>5} {wr[-1]['edges']:>6} {tot}")
        return 0
    return report(csv_path)


if __name__ == "__main__":
    sys.exit(main())
