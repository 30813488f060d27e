"""SLAM back end of hybridmap: ALIGN (Section 5.3), the GTSAM pose graph, loop closures, pose tracking,
the point matcher and the scan-matching graph for real logs.

The only package of the project that imports GTSAM (in ``slam.pose_graph``, and ``slam.scan_graph`` that
uses it). Names are imported lazily, so ``slam.align``, ``slam.pose_tracker`` or ``slam.scan_matcher``
come without GTSAM.
"""

from __future__ import annotations

import importlib
from typing import Any

_WHERE = {
    "AlignParams": "slam.align",
    "AlignResult": "slam.align",
    "align": "slam.align",
    "LoopCandidate": "slam.loop_closure",
    "LoopClosureVerifier": "slam.loop_closure",
    "loop_closure_candidates": "slam.loop_closure",
    "FactorKind": "slam.pose_graph",
    "PoseGraph": "slam.pose_graph",
    "UnderconstrainedGraphError": "slam.pose_graph",
    "PoseTracker": "slam.pose_tracker",
    "MatchParams": "slam.scan_matcher",
    "MatchResult": "slam.scan_matcher",
    "match_scan": "slam.scan_matcher",
    "PointSubmap": "slam.submap",
    "ScanGraph": "slam.scan_graph",
    "ScanGraphParams": "slam.scan_graph",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'slam' has no attribute {name!r}")
