#!/usr/bin/env bash
# Check that the `nbv` planner stands on its own: in a fresh virtual environment holding only numpy,
# shapely and scipy (not the project's own dependencies: no gtsam, no OpenCV), with the repository root
# on PYTHONPATH instead of a `pip install` of the project, run examples/plan_only.py and check that
# neither gtsam nor cv2 (nor the repo's other packages) is importable or got imported.
#
# Usage: ci/plan_only_env.sh            (PYTHON=python3.11 ci/plan_only_env.sh to pick the interpreter)
# Exits non-zero on any failure.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PYTHON="${PYTHON:-python3}"
WORK="$(mktemp -d "${TMPDIR:-/tmp}/nbv-plan-only.XXXXXX")"
trap 'rm -rf "$WORK"' EXIT

echo "[plan-only] creating a bare venv in $WORK with $("$PYTHON" --version 2>&1)"
"$PYTHON" -m venv "$WORK/venv"
VPY="$WORK/venv/bin/python"
"$VPY" -m pip install --quiet --disable-pip-version-check numpy shapely scipy

# run from an empty directory so that only what PYTHONPATH names is importable besides the venv
cd "$WORK"
export PYTHONPATH="$ROOT"
export PYTHONNOUSERSITE=1

echo "[plan-only] checking that gtsam and cv2 are not importable here"
"$VPY" - <<'EOF'
import importlib.util
import sys

present = [m for m in ("gtsam", "cv2") if importlib.util.find_spec(m) is not None]
if present:
    sys.exit(f"plan-only venv unexpectedly provides {present}")
EOF

echo "[plan-only] running examples/plan_only.py"
"$VPY" "$ROOT/examples/plan_only.py" | tee "$WORK/example.out"
grep -q "^goal: (" "$WORK/example.out" || { echo "[plan-only] the example printed no goal" >&2; exit 1; }

echo "[plan-only] checking what 'import nbv' loads"
"$VPY" - <<'EOF'
import sys

import nbv  # noqa: F401

loaded = sorted(m for m in ("gtsam", "cv2", "hybridmap", "slam", "drivers", "matplotlib")
                if any(k == m or k.startswith(m + ".") for k in sys.modules))
if loaded:
    sys.exit(f"import nbv loaded {loaded}")
print("import nbv: ok (numpy, shapely, scipy only)")
EOF

echo "[plan-only] OK"
