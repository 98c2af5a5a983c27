"""The package's layers (pyproject.toml, [tool.importlinter]) hold, and would catch a breach.

cli > analysis > experiment > evolvers | controllers > encodings > environments > evaluation >
stopping > errors: a module may import only from its own layer or below. ``stopping`` is the
project's heart and loads numpy and nothing else of the third-party world.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONTRACT = "gesp_evo layers"
LINT = shutil.which("lint-imports")

needs_linter = pytest.mark.skipif(LINT is None, reason="import-linter is in the dev extra")


def _lint(package_parent: Path) -> subprocess.CompletedProcess[str]:
    """``lint-imports`` with this repository's contract over the ``gesp_evo`` found in
    ``package_parent``."""
    env = {**os.environ, "PYTHONPATH": str(package_parent)}
    return subprocess.run(
        [str(LINT), str(ROOT / "pyproject.toml"), "--no-cache", "--no-logo"],
        cwd=package_parent, env=env, capture_output=True, text=True, timeout=300,
    )


ACYCLIC = "experiment without import circles"
ACYCLIC_ANALYSIS = "analysis without import circles"


@needs_linter
def test_the_layers_contract_is_kept_by_the_tree():
    done = _lint(ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"{CONTRACT} KEPT" in done.stdout
    assert f"{ACYCLIC} KEPT" in done.stdout and f"{ACYCLIC_ANALYSIS} KEPT" in done.stdout
    assert "3 kept, 0 broken" in done.stdout


def _lint_with(tmp_path: Path, module: str, line: str) -> subprocess.CompletedProcess[str]:
    """The contracts checked on a copy of the package with ``line`` appended to ``module``
    (a path under gesp_evo/); the check must fail."""
    shutil.copytree(ROOT / "gesp_evo", tmp_path / "gesp_evo",
                    ignore=shutil.ignore_patterns("__pycache__", "*.so", "data"))
    planted = tmp_path / "gesp_evo" / module
    planted.write_text(planted.read_text() + f"\n{line}\n")
    done = _lint(tmp_path)
    assert done.returncode != 0
    return done


@needs_linter
def test_an_import_circle_inside_experiment_breaks_the_acyclic_contract(tmp_path):
    done = _lint_with(tmp_path, "experiment/config/strict.py",
                      "import gesp_evo.experiment.registry  # noqa")
    assert f"{ACYCLIC} BROKEN" in done.stdout
    assert f"{CONTRACT} KEPT" in done.stdout


@needs_linter
def test_the_old_nested_report_circle_breaks_the_analysis_contract(tmp_path):
    done = _lint_with(tmp_path, "analysis/nested.py", "import gesp_evo.analysis.report  # noqa")
    assert f"{ACYCLIC_ANALYSIS} BROKEN" in done.stdout
    assert f"{ACYCLIC} KEPT" in done.stdout


@needs_linter
def test_an_upward_import_breaks_the_contract(tmp_path):
    done = _lint_with(tmp_path, "stopping/compose.py", "import gesp_evo.experiment  # noqa: E402")
    assert f"{CONTRACT} BROKEN" in done.stdout
    assert "gesp_evo.stopping is not allowed to import gesp_evo.experiment" in done.stdout
    assert "gesp_evo.stopping.compose -> gesp_evo.experiment" in done.stdout


def _fresh_interpreter(code: str) -> subprocess.CompletedProcess[str]:
    """Run ``code`` in a new Python that imports this checkout's package."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True, timeout=120)


def test_importing_the_stoppers_loads_numpy_and_the_standard_library_only():
    """Measured in a fresh interpreter, against what it had loaded before (site hooks)."""
    code = (
        "import json, sys\n"
        "before = set(sys.modules)\n"
        "import gesp_evo.stopping\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in set(sys.modules) - before})))\n"
    )
    out = _fresh_interpreter(code)
    loaded = set(json.loads(out.stdout))
    assert "gesp_evo" in loaded
    assert not loaded & {"gymnasium", "pymunk", "pybullet", "scipy", "pydantic", "yaml", "PIL"}
    foreign = {m for m in loaded - {"gesp_evo", "numpy"}
               if m not in sys.stdlib_module_names}
    assert foreign == set()


def test_the_gym_ids_are_registered_by_the_environments_package_not_by_gesp_evo():
    """``import gesp_evo`` registers nothing; ``gym.make("gesp_evo.environments:ID")`` imports the
    package that registers the ids, in a fresh interpreter."""
    code = (
        "import gymnasium as gym, gesp_evo\n"
        "assert 'gesp_evo/Modular2D-v0' not in gym.registry\n"
        "env = gym.make('gesp_evo.environments:gesp_evo/Modular2D-v0', t_max=5)\n"
        "print(type(env.unwrapped).__name__, sorted(i for i in gym.registry if i.startswith('gesp_evo/')))\n"
    )
    out = _fresh_interpreter(code)
    assert out.stdout.split(" ", 1) == [
        "Modular2DEnv",
        "['gesp_evo/ExploreArena-v0', 'gesp_evo/Modular2D-v0', 'gesp_evo/SuperMarioTiles-v0']\n",
    ]
