"""The numba cache is keyed per module: an edit recompiles only the functions that can depend on it (issue 20).

A copy of the package in a temporary folder is imported by fresh interpreters (``XDG_CACHE_HOME`` there too),
which call three compiled functions and report, for each, whether it loaded from the cache or compiled:
``kinematics.wheel_speeds``; ``dynamics.wheel_step`` (``dynamics`` imports ``kinematics``); and
``fuzzy.membership`` (``fuzzy`` imports neither).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import omr_core
from omr_core import _cache

PACKAGE = Path(omr_core.__file__).parent

CHILD = """
import json
import numpy as np
from omr_core import dynamics, fuzzy, kinematics
out = np.empty(4)
kinematics.wheel_speeds(np.zeros(3), 0.05, 0.4, out)
dynamics.wheel_step(np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4), np.eye(4), 1e-4)
fuzzy.membership(0.1, 0.0, 1.0)
print(json.dumps({
    d.py_func.__module__.split(".")[-1]: "compiled" if d.stats.cache_misses else "cached"
    for d in (kinematics.wheel_speeds, dynamics.wheel_step, fuzzy.membership)
}))
"""


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    """A copy of the package (sources only) under ``tmp_path/src``."""
    shutil.copytree(PACKAGE, tmp_path / "src" / "omr_core", ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path / "src"


def _run(tree: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(PYTHONPATH=str(tree), XDG_CACHE_HOME=str(tree.parent / "cache"))
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, cwd=tree, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _touch(path: Path) -> None:
    path.write_text(path.read_text() + "\n# an edit\n")


def test_an_edit_recompiles_only_the_modules_that_import_it(tree):
    assert _run(tree) == {"kinematics": "compiled", "dynamics": "compiled", "fuzzy": "compiled"}
    assert _run(tree) == {"kinematics": "cached", "dynamics": "cached", "fuzzy": "cached"}
    _touch(tree / "omr_core" / "metrics.py")  # imported by none of the three
    assert _run(tree) == {"kinematics": "cached", "dynamics": "cached", "fuzzy": "cached"}
    _touch(tree / "omr_core" / "kinematics.py")
    assert _run(tree) == {"kinematics": "compiled", "dynamics": "compiled", "fuzzy": "cached"}


def test_the_stamp_covers_what_a_module_imports_and_nothing_else(tree):
    pkg = tree / "omr_core"
    names = {p.relative_to(pkg).as_posix() for p in _cache.dependencies(pkg / "_kernel.py")}
    assert names == {
        "_kernel.py", "control.py", "dynamics.py", "fuzzy.py", "kinematics.py", "preview.py", "trajectories.py",
    }  # fmt: skip
    assert {p.name for p in _cache.dependencies(pkg / "tuning" / "sweep.py")} >= {"engine.py", "margin.py"}
    before = {name: _cache.module_stamp(pkg / name) for name in ("_kernel.py", "margin.py", "fuzzy.py")}
    _touch(pkg / "metrics.py")
    assert {name: _cache.module_stamp(pkg / name) for name in before} == before
    _touch(pkg / "fuzzy.py")
    after = {name: _cache.module_stamp(pkg / name) for name in before}
    assert all(after[name] != before[name] for name in before)
    _touch(pkg / "margin.py")
    assert _cache.module_stamp(pkg / "_kernel.py") == after["_kernel.py"]


def test_the_package_functions_use_the_module_stamp():
    import numba

    from omr_core import kinematics

    locator = kinematics.wheel_speeds._cache._impl.locator
    assert isinstance(locator, _cache.ModuleStampLocator)
    assert locator.get_source_stamp() == _cache.module_stamp(PACKAGE / "kinematics.py")
    assert locator.get_cache_path().startswith(numba.config.CACHE_DIR)
