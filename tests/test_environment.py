"""The environment the tests run in sees only what the README's install put there.

``.ci/run`` runs the README's test command inside a virtual environment made for the run
without ``--system-site-packages`` and sets ``GESP_EVO_CI_ISOLATED=1``. Under that flag this
test holds the run to it: the interpreter is a venv's, and nothing on ``sys.path`` is a
site-packages directory of the base interpreter. A developer's machine whose base Python holds
packages from earlier installs then cannot make CI green where a fresh machine would fail (a
missing dependency in ``pyproject.toml``, or a test that reaches the base, as ``test_wheel``
once did through ``--system-site-packages``). Outside CI the layout is the user's own choice, so
the test only says why it does not apply.
"""

from __future__ import annotations

import os
import sys
import sysconfig
from pathlib import Path

import pytest


def _base_site_packages() -> set[Path]:
    paths = sysconfig.get_paths(vars={"base": sys.base_prefix, "platbase": sys.base_prefix})
    return {Path(paths["purelib"]).resolve(), Path(paths["platlib"]).resolve()}


def test_the_ci_run_sees_no_package_outside_its_venv():
    if os.environ.get("GESP_EVO_CI_ISOLATED") != "1":
        pytest.skip("not a .ci/run run (GESP_EVO_CI_ISOLATED unset): the environment is the user's")
    assert sys.prefix != sys.base_prefix, "the tests run in the base interpreter, not in a venv"
    reached = {Path(p).resolve() for p in sys.path if p}
    assert not reached & _base_site_packages(), (
        f"the venv reaches the base interpreter's packages: {sorted(map(str, reached))}")


def test_the_base_site_packages_are_found_where_the_base_keeps_them():
    """The helper above points at a real directory of the base interpreter (so the check above
    compares against the right place, not a path that never exists)."""
    sites = _base_site_packages()
    assert all(p.is_relative_to(Path(sys.base_prefix).resolve()) for p in sites)
    assert any(p.is_dir() for p in sites), sites
