"""Hypothesis profiles. Locally every run draws new examples (and keeps failing ones in .hypothesis/);
CI (``HYPOTHESIS_PROFILE=ci``, set by .ci/run) draws the same examples every time, so that its verdict is
the code's, not the draw's: a property that fails only on some draws is found locally and then pinned
as an explicit example (see tests/test_safe_region_properties.py)."""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
