"""``nbv`` plans from geometry only: importing it must not pull in gtsam, OpenCV or the other packages."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ALLOWED_THIRD_PARTY = {"numpy", "shapely", "scipy", "nbv"}


def test_import_nbv_loads_neither_gtsam_nor_cv2():
    code = (
        "import nbv, sys; "
        "bad = [m for m in ('gtsam', 'cv2', 'hybridmap', 'slam', 'drivers') "
        "if any(k == m or k.startswith(m + '.') for k in sys.modules)]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr


def test_nbv_sources_import_only_numpy_shapely_scipy_and_the_stdlib():
    for path in sorted((ROOT / "nbv").glob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                allowed = top in ALLOWED_THIRD_PARTY or top in sys.stdlib_module_names
                assert allowed, f"{path.name} imports {name}"


def test_plan_only_example_runs_and_prints_a_goal():
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "plan_only.py")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert "== nbv ==" in out.stdout and "goal: (" in out.stdout and "path: (1.00, 1.00) ->" in out.stdout
    assert "refused" in out.stdout  # the operator goal next to a wall


def test_plan_only_env_script_is_valid_bash():
    script = ROOT / "ci" / "plan_only_env.sh"
    if not script.exists():
        pytest.skip("ci/plan_only_env.sh not present")
    out = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_only_the_pose_graph_brings_gtsam():
    """slam/ alone imports GTSAM, and only where the graph is: the mapper, ALIGN, the tracker and the
    point matcher load without it; asking for the graph loads it."""
    code = (
        "import sys, hybridmap.mapper, slam.align, slam.pose_tracker, slam.scan_matcher; "
        "before = 'gtsam' in sys.modules; import slam; slam.PoseGraph; "
        "print(before, 'gtsam' in sys.modules); sys.exit(0 if (not before and 'gtsam' in sys.modules) else 1)"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    for pkg in ("hybridmap", "drivers", "nbv"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            assert "import gtsam" not in path.read_text(), f"{path} imports gtsam"
