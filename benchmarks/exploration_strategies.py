"""The exploration benchmark's strategies: each one's config overrides (``STRATEGIES``, run by default,
and ``SWEEP``, run only when asked for), the runs each is set against (``PAIRED``, :func:`frontier_for`)
and what each variant's suffix changes (``VARIANT_NOTES``)."""

from __future__ import annotations

STRATEGIES = {
    "nbv": ["planner.strategy=nbv", "slam.pose_graph=false"],
    "nbv_pg": ["planner.strategy=nbv", "slam.pose_graph=true"],
    "frontier": ["planner.strategy=nearest_frontier", "slam.pose_graph=true"],
    "nbv_no_overlap": ["planner.strategy=nbv_no_overlap", "slam.pose_graph=true"],
    # the paper's overlap test alone (zeta, a length), without the angle of known wall in view and
    # without relaxing it when no candidate qualifies: what the 30 deg angle buys
    "nbv_pg_zeta": [
        "planner.strategy=nbv",
        "slam.pose_graph=true",
        "planner.min_overlap_angle_deg=0",
        "planner.relax_overlap=false",
        "planner.blind_view=false",
        "planner.useful_gain=0",
    ],
    # nbv_pg keeping its goal across the legs of a long path (run.commit_to_goal) instead of deciding
    # anew after every leg
    "nbv_pg_commit": ["planner.strategy=nbv", "slam.pose_graph=true", "run.commit_to_goal=true"],
}
#: run only when asked for with --strategies: nbv_pg with other lambdas than the default 0.5 /m
SWEEP = {
    f"nbv_pg_lam{name}": ["planner.strategy=nbv", "slam.pose_graph=true", f"planner.lam={lam}"]
    for name, lam in (("02", 0.2), ("1", 1.0), ("3", 3.0))
}
#: run only when asked for: nbv_pg dropping candidates that see under 1 m^2 of unexplored area while any
#: sees more (planner.min_gain), alone and with the goal kept across legs
SWEEP["nbv_pg_mingain"] = ["planner.strategy=nbv", "slam.pose_graph=true", "planner.min_gain=1.0"]
SWEEP["nbv_pg_mingain_commit"] = [*SWEEP["nbv_pg_mingain"], "run.commit_to_goal=true"]
#: run only when asked for: frontiers that an unproductive sensing operation had in sight marked
#: exhausted (run.exhaust_frontiers), for nbv_pg and for nearest frontier alike
SWEEP["nbv_pg_exhaust"] = [*STRATEGIES["nbv_pg"], "run.exhaust_frontiers=true"]
SWEEP["frontier_exhaust"] = [*STRATEGIES["frontier"], "run.exhaust_frontiers=true"]
#: run only when asked for: nbv_pg stopping where no candidate has even the quartered overlap, as the
#: paper does, instead of taking a view without overlap (planner.blind_view, the default since session 14)
SWEEP["nbv_pg_noblind"] = [*STRATEGIES["nbv_pg"], "planner.blind_view=false"]
#: run only when asked for: nbv_pg with the walls that end at a frontier continued for the gain
#: (planner.wall_continuation, nbv.wall_continuation)
SWEEP["nbv_pg_cont"] = [*STRATEGIES["nbv_pg"], "planner.wall_continuation=0.5"]
#: run only when asked for: the leg guard's bump only on a wall the map does not hold
#: (run.guard_bump_unmapped_only: a seen door jamb no longer closes its door for the planner)
SWEEP["nbv_pg_gbump"] = [*STRATEGIES["nbv_pg"], "run.guard_bump_unmapped_only=true"]
SWEEP["frontier_gbump"] = [*STRATEGIES["frontier"], "run.guard_bump_unmapped_only=true"]
#: run only when asked for: ALIGN's factor of a keyframe no scan link holds tied to the keyframe whose
#: walls it matched, not to the predecessor, and its covariance's data part times 25
#: (slam.align_factor = "anchored", slam.align_factor_inflation; hybridmap.align_anchor)
SWEEP["nbv_pg_anchored"] = [
    *STRATEGIES["nbv_pg"],
    "slam.align_factor=anchored",
    "slam.align_factor_inflation=25",
]
#: run only when asked for: a keyframe no scan link holds from ALIGN's pose is linked again from the
#: odometry's prediction (slam.relink_from_odometry)
SWEEP["nbv_pg_relink"] = [*STRATEGIES["nbv_pg"], "slam.relink_from_odometry=true"]
#: run only when asked for: scan links compare the directions of normals that face their sensors, not
#: their lines (slam.signed_normals)
SWEEP["nbv_pg_signed"] = [*STRATEGIES["nbv_pg"], "slam.signed_normals=true"]
#: run only when asked for: the goal is the first stop of a short open tour through every free curve's best
#: view, not the best g (planner.tour, nbv.tour)
SWEEP["nbv_pg_tour"] = [*STRATEGIES["nbv_pg"], "planner.tour=true"]
#: run only when asked for: the score is the unexplored area per metre of path, A / (L + 1 m), not
#: eq. 1's A exp(-lambda L) (planner.score_form)
SWEEP["nbv_pg_rate"] = [*STRATEGIES["nbv_pg"], "planner.score_form=rate"]
#: run only when asked for: the goal is the best view two steps ahead (its eq. 1 score plus the best second
#: view's after it, less what both see) among the 10 best by g and every free curve's best view
#: (planner.lookahead, nbv.lookahead)
SWEEP["nbv_pg_look"] = [*STRATEGIES["nbv_pg"], "planner.lookahead=10"]
#: run only when asked for: a leg ends where its sensing operation sees the planner's overlap of mapped
#: wall, not every max_leg_m (run.leg_stops_in_view): no keyframe placed by the odometry alone in the open
SWEEP["nbv_pg_legview"] = [*STRATEGIES["nbv_pg"], "run.leg_stops_in_view=true"]
SWEEP["frontier_legview"] = [*STRATEGIES["frontier"], "run.leg_stops_in_view=true"]
#: run only when asked for: twice the safety margin, 0.1 m (robot.safety_margin): the planner's disc and
#: with it the reachable space that coverage is measured on (gaps under 0.6 m cut off)
SWEEP["nbv_pg_margin10"] = [*STRATEGIES["nbv_pg"], "robot.safety_margin=0.1"]
SWEEP["frontier_margin10"] = [*STRATEGIES["frontier"], "robot.safety_margin=0.1"]
#: run only when asked for: paths bend round convex corners up to 0.1 m farther than the planning radius
#: where there is room (planner.corner_clearance, nbv.paths.keep_clear)
SWEEP["nbv_pg_clear"] = [*STRATEGIES["nbv_pg"], "planner.corner_clearance=0.1"]
SWEEP["frontier_clear"] = [*STRATEGIES["frontier"], "planner.corner_clearance=0.1"]
#: run only when asked for: ALIGN's heading factor of a keyframe no scan link holds gives way to the
#: tracker's prediction where the two differ by more than 2 combined sigma (slam.align_gate_sigma)
SWEEP["nbv_pg_gate"] = [*STRATEGIES["nbv_pg"], "slam.align_gate_sigma=2"]
SWEEP["frontier_gate"] = [*STRATEGIES["frontier"], "slam.align_gate_sigma=2"]
#: run only when asked for: nbv_pg whose gain A(q) is the true visible area outside the safe region, an
#: oracle (benchmarks/oracle_gain.py): what of the gap to the goal is the gain's estimate
SWEEP["nbv_pg_oracle"] = list(STRATEGIES["nbv_pg"])
ORACLES = {"nbv_pg_oracle"}
#: the leg guard's tolerance (run.guard_tolerance) became 0.025 m by default in session 24. Every variant
#: above was measured before, with 0 (as were nbv_pg_zeta and nbv_pg_commit): each is defined with it,
#: and paired with its base strategy as it then was, nbv_pg_gtol0 or frontier_gtol0 (the base with 0)
BEFORE_GUARD_TOLERANCE = {"nbv_pg": "nbv_pg_gtol0", "frontier": "frontier_gtol0"}


def _measured_before(option: str, bases: dict[str, str]) -> None:
    """A default changed: every strategy defined so far (the opt-in variants, ``nbv_pg_zeta`` and
    ``nbv_pg_commit``) was measured with the old value, so it is defined with ``option`` (the override
    that restores it), and each base of ``bases`` (base -> name) as it then was, under its name."""
    for name in ("nbv_pg_zeta", "nbv_pg_commit"):
        STRATEGIES[name] = [*STRATEGIES[name], option]
    for name in SWEEP:
        SWEEP[name] = [*SWEEP[name], option]
    for base, name in bases.items():
        SWEEP[name] = [*STRATEGIES[base], option]


_measured_before("run.guard_tolerance=0", BEFORE_GUARD_TOLERANCE)
#: run only when asked for: nbv_pg whose candidates also hold the spots next to every frontier that
#: nearest frontier drives to (planner.frontier_candidates, nbv.candidates.approach_points)
SWEEP["nbv_pg_approach"] = [*STRATEGIES["nbv_pg"], "planner.frontier_candidates=true"]
#: run only when asked for: a leg started nearer than the guard's disc to a wall may stay that near only
#: for its first 0.5 m (run.guard_near_start_m)
SWEEP["nbv_pg_nearstart"] = [*STRATEGIES["nbv_pg"], "run.guard_near_start_m=0.5"]
SWEEP["frontier_nearstart"] = [*STRATEGIES["frontier"], "run.guard_near_start_m=0.5"]
#: run only when asked for: nbv_pg drawing its candidates four times as densely, from twice as many points
#: of the free curves (planner.rho, planner.sigma), evaluating up to 1200: is eq. 1's best view missed?
SWEEP["nbv_pg_dense"] = [
    *STRATEGIES["nbv_pg"],
    "planner.rho=8",
    "planner.sigma=2",
    "planner.max_candidates=1200",
]
#: run only when asked for: the walls of keyframes placed by the odometry alone are no reference for ALIGN
#: where anchored walls hold the view, which then ties the keyframe to them (slam.reanchor)
SWEEP["nbv_pg_reanchor"] = [*STRATEGIES["nbv_pg"], "slam.reanchor=true"]
SWEEP["frontier_reanchor"] = [*STRATEGIES["frontier"], "slam.reanchor=true"]
#: run only when asked for: the oracle again with the guard's tolerance (nbv_pg as it now is, the true
#: gain A(q)): what of today's gap to the goal is the gain's estimate
SWEEP["nbv_pg_oracle2"] = list(STRATEGIES["nbv_pg"])
ORACLES.add("nbv_pg_oracle2")
#: run only when asked for: the lambda sweep made again with the guard's tolerance (session 26), on either
#: side of the default 0.5 /m
SWEEP_TOL = {"nbv_pg_lam025_tol": 0.25, "nbv_pg_lam1_tol": 1.0}
for _name, _lam in SWEEP_TOL.items():
    SWEEP[_name] = [*STRATEGIES["nbv_pg"], f"planner.lam={_lam}"]
#: run only when asked for: a wall's extension into the next beam gap also bounded by the spiral from its
#: last return (mapping.spiral_bounds_extension, hybridmap.safe_region._line_or_spiral), every strategy
SPIRAL = {s: f"{s}_spiral" for s in ("nbv", "nbv_pg", "frontier", "nbv_no_overlap")}
for _base, _name in SPIRAL.items():
    SWEEP[_name] = [*STRATEGIES[_base], "mapping.spiral_bounds_extension=true"]
#: the leg guard checks every tracking scan on the way by default since session 27 (run.guard_on_track).
#: Every strategy above was measured before, without it: each is defined without it and paired with its
#: base as it then was, nbv_pg_notrack or frontier_notrack (the base without it; the runs of the four
#: bases made before are kept under these names)
NOTRACK = {s: f"{s}_notrack" for s in ("nbv", "nbv_pg", "frontier", "nbv_no_overlap")}
_measured_before("run.guard_on_track=false", NOTRACK)
#: opt-in variants measured with today's defaults, one option apart from nbv_pg and frontier: each family
#: (base -> variant) is paired with today's bases and compared with its own frontier variant
TODAY_FAMILIES: list[dict[str, str]] = []
#: variant -> the one option it adds to its base
TODAY_OPTION: dict[str, str] = {}


def _today_family(suffix: str, option: str) -> dict[str, str]:
    """``nbv_pg_<suffix>`` and ``frontier_<suffix>``: today's bases with ``option`` (SWEEP entries)."""
    family = {s: f"{s}_{suffix}" for s in ("nbv_pg", "frontier")}
    for base, name in family.items():
        SWEEP[name] = [*STRATEGIES[base], option]
        TODAY_OPTION[name] = option
    TODAY_FAMILIES.append(family)
    return family


#: run only when asked for: the spiral bound with the guard on the tracking scans (today's default): does
#: the guard take away the contacts the spiral added?
SPIRAL_GUARD = _today_family("spiralguard", "mapping.spiral_bounds_extension=true")
#: run only when asked for (session 28): a relocalisation (where ALIGN failed) too far from the
#: tracker's prior is refused (slam.relocalise_gate_sigma, 4 combined standard deviations)
RELOC_GATE = _today_family("relocgate", "slam.relocalise_gate_sigma=4")
#: run only when asked for (session 28): a relocalisation whose position lies beyond 3 combined standard
#: deviations of the tracker's prior keeps its heading only (slam.relocalise_position_gate_sigma)
RELOC_XY = _today_family("relocxy", "slam.relocalise_position_gate_sigma=3")
#: run only when asked for (session 30): the scan links' covariance is ICP's Gauss-Newton one times 1, not
#: 4 (slam.scan_link_covariance_scale): at 4 the links' bulk is over-conservative (median d2 0.45 against
#: the chi-square 2.37, docs/factor_calibration.md); over 42 nbv_pg runs of the calibration benchmark the
#: maps over 0.5 % outside after the fit went 6 -> 3
LINK_COV1 = _today_family("linkcov1", "slam.scan_link_covariance_scale=1")
#: the same with the default's 4 set explicitly: today's bases re-made on this session's machine and code,
#: which _linkcov1 is compared with run by run (the bases' own rows were made on another machine)
LINK_COV4 = _today_family("linkcov4", "slam.scan_link_covariance_scale=4")
#: run only when asked for (session 29): the gain's rays stop where the view's own safe region would end,
#: at Theorem 3.1's spirals from the walls the map predicts it would see (planner.spiral_gain,
#: nbv.spiral_gain). Nearest frontier does not rank by the gain: no frontier variant, paired with today's
#: nbv and nbv_pg
SPIRAL_GAIN = {s: f"{s}_spiralgain" for s in ("nbv", "nbv_pg")}
SPIRAL_GAIN_OPTION = "planner.spiral_gain=true"
for _base, _name in SPIRAL_GAIN.items():
    SWEEP[_name] = [*STRATEGIES[_base], SPIRAL_GAIN_OPTION]
#: the four bases as session 27's code made them (the CSV's code column), before session 31's review fixes
#: (the path to 95 % read off the path driven, contacts on turns counted, max_views a limit, the shrunk
#: region's padding, lone-return chords, fusion not compounded): the same config, other code. Every
#: variant above was measured before and is paired with these; they are paired with today's bases
BEFORE_S31 = {s: f"{s}_s27" for s in ("nbv", "nbv_pg", "frontier", "nbv_no_overlap")}
for _base, _name in BEFORE_S31.items():
    SWEEP[_name] = list(STRATEGIES[_base])
STRATEGIES_ALL = {**STRATEGIES, **SWEEP}
#: the issue's four strategies, (a)-(d): the report's first table, per-plan table and figure
ISSUE_STRATEGIES = {
    "nbv": "(a) the paper's NBV",
    "nbv_pg": "(b) NBV with the pose graph",
    "frontier": "(c) nearest frontier",
    "nbv_no_overlap": "(d) NBV without the overlap constraint",
}


def frontier_for(strategy: str) -> str:
    """The nearest-frontier runs ``strategy`` is compared with: ``frontier_gtol0`` for a strategy measured
    with the leg guard's tolerance 0 (every variant measured before session 24), ``frontier_spiral`` for
    one with the spiral bound on extensions (:data:`SPIRAL`: the same safe region), ``frontier_notrack``
    for any other measured without the guard on the tracking scans (before session 27), ``frontier_s27``
    for any other measured before session 31's fixes (:data:`BEFORE_S31`), else ``frontier``."""
    options = STRATEGIES_ALL.get(strategy, ())
    if "run.guard_tolerance=0" in options:
        return BEFORE_GUARD_TOLERANCE["frontier"]
    if strategy in SPIRAL.values():
        return SPIRAL["frontier"]
    for family in TODAY_FAMILIES:
        if strategy in family.values():
            return family["frontier"]
    if "run.guard_on_track=false" in options:
        return NOTRACK["frontier"]
    # every strategy but today's bases was measured before session 31's fixes; the known-map bound's rows
    # (not a strategy: benchmarks/known_map_bound.py, made anew with today's measure) against today's
    if strategy in BEFORE_S31 or strategy not in STRATEGIES_ALL:
        return "frontier"
    return BEFORE_S31["frontier"]


#: opt-in variants and the strategy each differs from by one option (paired by plan and seed)
PAIRED = {
    variant: BEFORE_GUARD_TOLERANCE[base]
    for variant, base in {
        "nbv_pg_commit": "nbv_pg",
        "nbv_pg_mingain": "nbv_pg",
        "nbv_pg_exhaust": "nbv_pg",
        "frontier_exhaust": "frontier",
        "nbv_pg_noblind": "nbv_pg",
        "nbv_pg_cont": "nbv_pg",
        "nbv_pg_gbump": "nbv_pg",
        "frontier_gbump": "frontier",
        "nbv_pg_anchored": "nbv_pg",
        "nbv_pg_relink": "nbv_pg",
        "nbv_pg_signed": "nbv_pg",
        "nbv_pg_tour": "nbv_pg",
        "nbv_pg_rate": "nbv_pg",
        "nbv_pg_look": "nbv_pg",
        "nbv_pg_legview": "nbv_pg",
        "frontier_legview": "frontier",
        "nbv_pg_margin10": "nbv_pg",
        "frontier_margin10": "frontier",
        "nbv_pg_clear": "nbv_pg",
        "frontier_clear": "frontier",
        "nbv_pg_gate": "nbv_pg",
        "frontier_gate": "frontier",
        "nbv_pg_oracle": "nbv_pg",
    }.items()
}
#: and the guard's tolerance itself: the bases without it against the bases
PAIRED.update({old: base for base, old in BEFORE_GUARD_TOLERANCE.items()})
#: the variants measured since, against the bases with the tolerance
PAIRED_SINCE_GUARD_TOLERANCE = {
    "nbv_pg_dense": "nbv_pg",
    "nbv_pg_approach": "nbv_pg",
    "nbv_pg_nearstart": "nbv_pg",
    "frontier_nearstart": "frontier",
    "nbv_pg_reanchor": "nbv_pg",
    "frontier_reanchor": "frontier",
    "nbv_pg_oracle2": "nbv_pg",
    "nbv_pg_lam025_tol": "nbv_pg",
    "nbv_pg_lam1_tol": "nbv_pg",
}
PAIRED.update({variant: NOTRACK[base] for variant, base in PAIRED_SINCE_GUARD_TOLERANCE.items()})
#: the variants measured since session 27, against today's bases
PAIRED_SINCE_S27 = {name: NOTRACK[base] for base, name in SPIRAL.items()}
for _family in [*TODAY_FAMILIES, SPIRAL_GAIN]:
    PAIRED_SINCE_S27.update({name: base for base, name in _family.items()})
#: the scan links' covariance scale 1 against the default's 4 made with it, on the same machine and code
PAIRED_SINCE_S27.update({LINK_COV1[base]: LINK_COV4[base] for base in LINK_COV1})
PAIRED.update(PAIRED_SINCE_S27)
#: and the guard on the tracking scans itself: the bases without it against the bases
PAIRED.update({old: base for base, old in NOTRACK.items()})
#: all of them measured before session 31's fixes: against the bases as they were; those against today's
PAIRED = {variant: BEFORE_S31.get(base, base) for variant, base in PAIRED.items()}
PAIRED.update({old: base for base, old in BEFORE_S31.items()})
#: run only when asked for (session 31): after a contact the robot drives straight back without turning
#: round (run.back_off = "reverse", ROS nav2's back-up); measured against today's bases
BACK_OFF_REVERSE = _today_family("reverse", "run.back_off=reverse")
STRATEGIES_ALL.update({name: SWEEP[name] for name in BACK_OFF_REVERSE.values()})
PAIRED.update({name: base for base, name in BACK_OFF_REVERSE.items()})


#: what each variant's suffix changes, for the run-by-run section (only those with rows are listed)
VARIANT_NOTES = {
    "_lam025_tol": "`planner.lam` 0.25 /m instead of 0.5, with the guard's tolerance (session 26)",
    "_lam1_tol": "`planner.lam` 1 /m, the same",
    "_exhaust": (
        "`[run] exhaust_frontiers` (frontiers an unproductive sensing operation saw from about as close "
        "as the robot can get are no longer explored, `nbv.exhaustion`)"
    ),
    "_noblind": (
        "`planner.blind_view` false (no candidate meets even the quartered overlap: stop, rather than a "
        "view without overlap)"
    ),
    "_cont": (
        "`planner.wall_continuation` 0.5 m (the gain's rays stop where they cross, in unexplored space, "
        "the line of a straight wall that ends at a free edge, `nbv.wall_continuation`: an unseen room "
        "corner is credited with the corner, not with the outside of the building)"
    ),
    "_gbump": (
        "`[run] guard_bump_unmapped_only` (a leg the guard stops at once leaves a bump only on a wall "
        "that lies inside the map's safe region, and one just covering it: a 0.1 m disc on each jamb of a"
        " seen 0.55 m door had shut it for the planner)"
    ),
    "_anchored": (
        '`slam.align_factor` "anchored" and `slam.align_factor_inflation` 25 (ALIGN\'s factor of a '
        "keyframe no scan link holds is tied to the earlier keyframe whose walls hold the scan, "
        "`hybridmap.align_anchor`, not to the predecessor, whose own error it carried, and its "
        "covariance's data part is inflated for the points along one wall sharing that wall's model "
        "error)"
    ),
    "_relink": (
        "`slam.relink_from_odometry` (a keyframe that no scan link holds from ALIGN's pose is linked "
        "again from the odometry's prediction, and ALIGN, off by more than the links' gate, gives no "
        "factor where links hold)"
    ),
    "_signed": (
        "`slam.signed_normals` (scan links compare the directions of normals that face their sensors, not"
        " their lines: a wall's face does not pair with its other face seen from the next room)"
    ),
    "_tour": (
        "`planner.tour` (the goal is the first stop of a short open tour from the robot through the "
        "largest-gain view of every free curve, `nbv.tour`)"
    ),
    "_rate": (
        '`planner.score_form` "rate" (the score is the unexplored area per metre of path, A / (L + 1 m), '
        "not eq. 1)"
    ),
    "_look": (
        "`planner.lookahead` 10 (the goal is the view of best two-step value, its eq. 1 score plus that "
        "of the best second view after it less what both see, among the 10 best by g and every free "
        "curve's best view, `nbv.lookahead`)"
    ),
    "_legview": (
        "`[run] leg_stops_in_view` (a leg ends where its sensing operation sees the planner's overlap of "
        "mapped wall, not every 2 m: `hybridmap.legs.leg_length_in_view`)"
    ),
    "_margin10": (
        "`robot.safety_margin` 0.1 m instead of 0.05 (the planner's disc, and with it the reachable space"
        " coverage is measured on)"
    ),
    "_clear": (
        "`planner.corner_clearance` 0.1 m (the paths' bends moved up to 0.1 m away from the corners they "
        "wrap where the shrunk region leaves room, `nbv.paths.keep_clear`; the margin and coverage's "
        "space unchanged)"
    ),
    "_gate": (
        "`slam.align_gate_sigma` 2 (the heading factor ALIGN gives a keyframe no scan link holds takes "
        "the pose tracker's predicted heading and variance where ALIGN's lies more than 2 combined "
        "standard deviations from it: an innovation gate)"
    ),
    "_oracle": (
        "not a strategy, an oracle: the gain A(q) is the area a view at q would truly see outside the "
        "safe region, among the world's walls (`benchmarks/oracle_gain.py`)"
    ),
    "_oracle2": "the same made again in session 25 with the guard's tolerance",
    "_dense": (
        "candidates drawn four times as densely (`planner.rho` 8) from twice as many points of the free "
        "curves (`planner.sigma` 2), up to 1200 evaluated (`planner.max_candidates`): whether the "
        "sampling misses eq. 1's best view"
    ),
    "_approach": (
        "`planner.frontier_candidates` (the candidates also hold the spots next to every frontier that "
        "nearest frontier drives to, `nbv.candidates.approach_points`, scored by eq. 1)"
    ),
    "_nearstart": (
        "`[run] guard_near_start_m` 0.5 (a leg started nearer than the guard's disc to a wall it sees may"
        " stay that near for its first 0.5 m only, then the whole disc must be clear)"
    ),
    "_reanchor": (
        "`slam.reanchor` (the walls of keyframes placed by the odometry alone, and of those tied only to "
        "such, are no reference for ALIGN where the other walls hold the view; a keyframe tied only to "
        "such ones that ALIGN so holds gets ALIGN's factor, Huber, from the keyframe whose walls hold it)"
    ),
    "_spiral": (
        "`[mapping] spiral_bounds_extension` (a wall's extension into the next beam gap is bounded by the "
        "larger of its line moved in by eps + noise and the spiral from its last return, "
        "`hybridmap.safe_region._line_or_spiral`: no pinch of the region at a sensor on the line of a wall "
        "seen at grazing incidence, but the region hugs the wall where it goes on unseen; session 27, every"
        " strategy, each `_spiral` set against `frontier_spiral`)"
    ),
    "_spiralguard": (
        "the same spiral bound with the guard on the tracking scans (today's default), against today's "
        "bases and `frontier_spiralguard`"
    ),
    "_relocgate": (
        "`slam.relocalise_gate_sigma` 4 (where ALIGN failed, a relocalisation whose correction lies more "
        "than 4 combined standard deviations from the pose tracker's prior is refused: 4abce96d9d6f "
        "frontier s2 had one move a good prior 16 cm sideways on 41 points, and its map ended 6.8 % "
        "outside the free space; session 28, against today's bases and `frontier_relocgate`)"
    ),
    "_relocxy": (
        "`slam.relocalise_position_gate_sigma` 3 (where ALIGN failed, a relocalisation whose position lies"
        " more than 3 combined standard deviations from the pose tracker's prior keeps its heading and "
        "the prior's position: its heading is what it gets right, its position is where it is weak; "
        "session 28, against today's bases and `frontier_relocxy`)"
    ),
    "_linkcov1": (
        "`slam.scan_link_covariance_scale` 1 instead of 4 (the scan links' covariance is ICP's "
        "Gauss-Newton one, plus the floor: at 4 their bulk was over-conservative, median d2 0.45 against "
        "the chi-square 2.37; session 30, against `_linkcov4`, the default made on the same machine and "
        "code, and `frontier_linkcov1`)"
    ),
    "_reverse": (
        '`run.back_off` "reverse": after a contact the robot drives 0.15 m straight back instead of '
        "turning round on the spot next to the wall (whose alpha4 shift touched it again: 5 of the 6 "
        "contacts traced in session 31 were turns on the spot); session 31, against today's bases"
    ),
    "_linkcov4": (
        "`slam.scan_link_covariance_scale` 4, the default, set explicitly: today's bases made again on "
        "session 30's machine and code (the collinear fusion's hole fix), against which `_linkcov1` is "
        "paired; against `nbv_pg` and `frontier` themselves it measures another machine and that fix"
    ),
    "_spiralgain": (
        "`planner.spiral_gain` (the gain's rays into unexplored space stop where the view's own safe "
        "region would end, at the spirals of Theorem 3.1 from the walls the map predicts it would see, "
        "`nbv.spiral_gain`, not at r_max; with the Figure 13 sensor, tau 50 deg, it took `configs/"
        "fig13.toml` from 3 of 6 seeds to 6 of 6 reaching 95 %; session 29, against today's `nbv` and "
        "`nbv_pg`, and `frontier`)"
    ),
    "_notrack": (
        "`[run] guard_on_track` false, the default before session 27 (the leg guard checked the path "
        "against the leg's first scan only, not again on the tracking scans on the way); every variant "
        "above was measured then and is paired with these, or with the `_gtol0` bases"
    ),
    "_gtol0": (
        "`[run] guard_tolerance` 0, the default before session 24 (the leg guard kept the planner's whole"
        " disc clear of the walls the robot sees, and refused legs whose path passed a few mm nearer to a"
        " scan's wall than to the map's); every other variant was measured then, with 0, and is paired "
        "with its base as it was, `nbv_pg_gtol0` or `frontier_gtol0`"
    ),
}
