"""Planner parameters (Sections 4 and 6)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np


@dataclass(frozen=True)
class PlannerConfig:
    """Parameters of the NEXT-BEST-VIEW planner.

    Attributes:
        sigma: points per metre of free curve picked at random on every qualifying free curve (6.1 step 1);
            at least one point per curve.
        rho: candidates per m^2 of visibility region ``V(p)`` of each free-curve point (6.1 step 2).
        lam: the ``lambda`` of ``g(q) = A(q) exp(-lambda L(q))`` (eq. 1), per metre of path.  The paper
            says "20 cm^-1" (Section 6.3), which is evidently a typo: it would make ``exp(-lambda L)``
            vanish for any motion of more than a millimetre.  The default ``0.5 /m`` halves the score for
            every ~1.4 m of path; it is the best of 0.2, 0.5, 1 and 3 in ``benchmarks/bench_exploration.py``
            (path to 95 % coverage on the median plan, docs/benchmarks.md).
        min_gain: candidates that would see less than this unexplored area ``A(q)`` (m^2, or m with
            ``gain_form="length"``) are dropped while any candidate sees at least this much; when none does,
            all are kept (the exploration still finishes the small remnants).  Not in the paper: with
            ``exp(-lambda L)`` a sliver of frontier 1 m away outscores a whole room 30 m away, and every
            view on the way to the room leaves new slivers behind; 0 (the default) is the paper's eq. 1.
        min_overlap: ``zeta`` threshold (m of visible solid curve) required by ALIGN (4.2 step 2).
        min_cross_overlap: threshold (m) on the smallest eigenvalue of ``sum l n n^T`` over the visible
            solid curves (:func:`nbv.overlap.weakest_overlap`): ALIGN matches pairs of non-parallel
            segments (5.3), and a view of one wall or of a corridor's parallel walls leaves it sliding
            along them; 0 disables the test (the paper's ``zeta`` alone).
        min_overlap_angle: threshold (rad) on the angle of the view filled by known solid curve
            (:func:`nbv.overlap.visible_solid_angle`): the scan's beams that fall on mapped walls, i.e.
            ALIGN's point-to-line pairs, which ``zeta`` (a length) does not count; 0 disables the test.
        relax_overlap: when no candidate meets the overlap thresholds, try them halved, then quartered
            (``counts["overlap_scale"]`` and a note say so) before stopping with ``NO_CANDIDATE``; the
            paper stops (False).
        blind_view: when no candidate meets even the relaxed overlap thresholds, candidates are taken
            without overlap (``counts["overlap_scale"]`` 0 and a note say so): one view on odometry alone
            (its path driven in legs with a sensing operation after each) into a space larger than the
            sensor's range, e.g. a hall beyond a door whose walls are farther than ``r_max``, instead of
            ending the exploration there.  False (the default): stop; the paper has no such view.
        useful_gain: with ``relax_overlap`` (and ``blind_view``), the overlap thresholds are relaxed not
            only when no candidate meets them but also while the best of those that do (eq. 1) would see
            less unexplored area ``A(q)`` than this (m^2, or m with ``gain_form="length"``); when no level's
            best sees that much, the candidates of the first level that had any are kept. Without it,
            views that overlap the map but see a sliver win over the hall beyond a door, which only
            views without overlap see into, and the robot dithers between doorways (measured on
            7d66e6a53e8a: 200 sensing operations without a square metre of new safe region). 0 (the
            default): relax only when no candidate qualifies.
        wall_continuation: not in the paper: straight walls at least this long (m) that end at a free curve
            are taken to go on, and the gain's rays stop where they would cross such a wall's line in
            unexplored space (:mod:`nbv.wall_continuation`): a room's unseen corner is not credited with
            the outside of the building.  0 (the default): the paper's gain.
        spiral_gain: not in the paper: the gain's rays stop where the view's own safe region would end,
            at the free curve of Theorem 3.1 (spirals ``rho exp(tan(tau) |dtheta|)`` from the returns the
            map predicts on either side, :mod:`nbv.spiral_gain`), not at ``r_max``: with a strict
            incidence limit a door seen at a slant adds a sliver, not the room. False (the default): the
            paper's gain.
        score_form: ``"exp"``: eq. 1, ``g = A exp(-lambda L)``; ``"rate"`` (not in the paper): the unexplored
            area per metre of path, ``g = A / (L + 1 m)``, which falls with distance as a power, not
            exponentially: a room 10 m away is not outscored by a sliver beside the robot.
        tour: not in the paper: the goal is the first stop of a short open tour from the robot through the
            view of every free curve that sees the most unexplored area (:mod:`nbv.tour`), not the best
            ``g`` (which ranks the rest): what a choice leaves behind is counted. False (the default): eq. 1.
        lookahead: not in the paper: the goal is the view with the best two-step value
            (:mod:`nbv.lookahead`: its own discounted gain plus that of the best second view after it, less
            what both would see), among the ``lookahead`` best candidates by ``g`` and the largest-gain
            view of every free curve (discounted by eq. 1's ``exp(-lambda L)`` whatever ``score_form``); the
            rest are ranked by ``g``. 0 (the default): eq. 1 alone.
        corner_clearance: not in the paper: the paths bend round convex corners up to this much (m)
            farther than the planning radius where the shrunk region leaves room
            (:func:`nbv.paths.keep_clear`), instead of grazing them at exactly that radius; path lengths
            ``L`` are still the shortest paths'. 0 (the default): the paper's shortest paths.
        frontier_candidates: not in the paper: the first round of candidates also holds the spots next
            to every qualifying free curve that nearest-frontier exploration drives to
            (:func:`nbv.candidates.approach_points`, 0.25 m apart, pulled at most two radii), scored by eq. 1
            like the rest. False (the default): Section 6.1's candidates alone.
        free_edge_threshold: the weak termination test (4.4): exploration stops when no free curve is
            longer than this (m).  Only curves longer than it are sampled for candidates.
        n_rays: rays cast from a candidate to estimate ``A(q)`` (6.3); the same rays are used for ``V(p)``
            and for line-of-sight in the overlap test.
        max_candidates: cap on the candidates evaluated per sampling round (a uniform random subset is
            kept).
        min_candidates: the ``m`` of Section 4.5 step 3 ("repeat until N_sam contains m candidates"): while
            fewer candidates pass the shrunk-region, overlap and path tests, another round draws four
            times as densely in the same visibility regions (a narrow room whose ``V(p)`` hardly meets
            the shrunk region gets candidates instead of ending the exploration).
        max_rounds: at most this many such further rounds (0: the single draw of Section 6.1).
        seed: seed of the planner's random generator (None: fresh entropy).
        overlap_step: sampling step (m) along solid curves when measuring ``zeta``.
        fuse_angle: consecutive free pieces whose directions differ by less than this (rad) count as one
            free curve (default: the whole chain, as a polygonised arc or spiral turns at every vertex);
            free curve for the termination test.
        gain_form: ``"area"``: a ray's outside portion ``[s0, s1]`` contributes ``(s1^2 - s0^2)/2 dtheta``,
            the true area of that sector piece, so ``A`` estimates an area in m^2; ``"length"``: it
            contributes ``s1 - s0`` (the paper's literal sum of lengths, Section 6.3 step 3).
        max_start_offset: if the robot lies outside the shrunk region by at most this (m; None: the
            robot radius), it is first connected to the nearest point of the shrunk region.
    """

    sigma: float = 1.0
    rho: float = 2.0
    lam: float = 0.5
    min_gain: float = 0.0
    min_overlap: float = 2.0
    min_cross_overlap: float = 0.0
    min_overlap_angle: float = 0.0
    relax_overlap: bool = False
    blind_view: bool = False
    useful_gain: float = 0.0
    wall_continuation: float = 0.0
    spiral_gain: bool = False
    score_form: Literal["exp", "rate"] = "exp"
    tour: bool = False
    lookahead: int = 0
    corner_clearance: float = 0.0
    frontier_candidates: bool = False
    free_edge_threshold: float = 0.5
    n_rays: int = 360
    max_candidates: int = 300
    min_candidates: int = 20
    max_rounds: int = 4
    seed: int | None = None
    overlap_step: float = 0.05
    fuse_angle: float = float(np.deg2rad(179.0))
    gain_form: Literal["area", "length"] = "area"
    max_start_offset: float | None = None

    def __post_init__(self) -> None:
        for name in ("sigma", "rho", "overlap_step"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v}")
        non_negative = (
            "lam",
            "min_gain",
            "min_overlap",
            "min_cross_overlap",
            "min_overlap_angle",
            "useful_gain",
            "wall_continuation",
            "corner_clearance",
            "free_edge_threshold",
        )
        for name in (*non_negative, "fuse_angle"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v}")
        if int(self.n_rays) != self.n_rays or self.n_rays < 8:
            raise ValueError(f"n_rays must be an integer >= 8, got {self.n_rays}")
        if int(self.max_candidates) != self.max_candidates or self.max_candidates < 1:
            raise ValueError(f"max_candidates must be an integer >= 1, got {self.max_candidates}")
        for name in ("min_candidates", "max_rounds", "lookahead"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {v}")
        if self.score_form not in ("exp", "rate"):
            raise ValueError(f"score_form must be 'exp' or 'rate', got {self.score_form!r}")
        if self.tour and self.lookahead:
            raise ValueError("tour and lookahead are two ways of choosing the goal: set one of them")
        if self.gain_form not in ("area", "length"):
            raise ValueError(f"gain_form must be 'area' or 'length', got {self.gain_form!r}")
        if self.max_start_offset is not None and not (self.max_start_offset >= 0):
            raise ValueError(f"max_start_offset must be >= 0 or None, got {self.max_start_offset}")
