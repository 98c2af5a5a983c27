"""What a test needs from outside the package: a system program (Chromium) or an optional extra
(MuJoCo, Super Mario, Ray).

On a machine with Python and pip only, the README's test command has to pass: a test whose
program or extra is absent is skipped, and the reason says how to install it. Under CI
(``CI=true``, which CI services set and ``.ci/run`` exports) the same absence fails the test,
with the same hint, because CI installs everything and a test it skipped is a test nobody ran.
Every such test asks through these two functions, so the rule lives in one place.
"""

from __future__ import annotations

import importlib
import os
import shutil
from types import ModuleType
from typing import NoReturn

import pytest


def in_ci() -> bool:
    """True where every test must run: CI services set ``CI=true``."""
    return os.environ.get("CI", "").strip().lower() in ("true", "1")


def missing(reason: str) -> NoReturn:
    """Skip the calling test with ``reason``, or fail it with ``reason`` under CI."""
    if in_ci():
        pytest.fail(f"{reason}; CI=true, so a test that cannot run is a failure", pytrace=False)
    pytest.skip(reason)


def require_program(*names: str, hint: str) -> str:
    """The path of the first of ``names`` found on PATH; skip (fail under CI) if none is, with
    ``hint`` (how to install it) in the reason."""
    for name in names:
        found = shutil.which(name)
        if found:
            return found
    missing(f"{names[0]} is not installed ({hint})")


def require_module(name: str, extra: str) -> ModuleType:
    """The module ``name``, imported; skip (fail under CI) if it cannot be imported, naming the
    package extra that provides it and the command that installs it."""
    try:
        return importlib.import_module(name)
    except ImportError:
        pass  # reported outside the handler: the ImportError's traceback says nothing more
    missing(f'the {extra} extra is not installed (pip install -e ".[{extra}]")')
