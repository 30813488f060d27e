"""SLAM back end of hybridmap: ALIGN (Section 5.3), the GTSAM pose graph, loop closures, pose tracking.

The only package of the project that imports GTSAM (in ``slam.pose_graph``); ``slam.align`` needs only
numpy and scipy.
"""

from slam.align import AlignParams, AlignResult, align
from slam.loop_closure import LoopCandidate, LoopClosureVerifier, loop_closure_candidates
from slam.pose_graph import FactorKind, PoseGraph, UnderconstrainedGraphError
from slam.pose_tracker import PoseTracker

__all__ = [
    "AlignParams",
    "AlignResult",
    "FactorKind",
    "LoopCandidate",
    "LoopClosureVerifier",
    "PoseGraph",
    "PoseTracker",
    "UnderconstrainedGraphError",
    "align",
    "loop_closure_candidates",
]
