"""A mapper whose ALIGN is off on purpose, for tests of what the pose graph does with a wrong ALIGN."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from drivers.se2 import compose
from hybridmap.mapper import Mapper

OFF = 3  # the keyframe whose ALIGN pose is turned
TURN_DEG = 2.0  # by this much: beyond the scan links' 1 deg gate, so no link holds that keyframe


class TurnedAlignMapper(Mapper):
    """ALIGN's pose of keyframe ``OFF`` turned by ``TURN_DEG`` (loop closures, which align later,
    untouched)."""

    def _align(self, local, prior, prior_cov, map_segments=None):
        res = super()._align(local, prior, prior_cov, map_segments)
        if len(self.keyframes) == OFF and res.ok:
            res = replace(res, pose=compose(res.pose, [0.0, 0.0, np.deg2rad(TURN_DEG)]))
        return res
