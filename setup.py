"""Build the one compiled part: the 2D world's per-frame servo loop (optional).

Everything else is in pyproject.toml. The extension is optional: without a C compiler the
install still succeeds and the world runs its pure-Python servo loop (bit-identical but
slower, docs/benchmarks.md; it says so once per process). Binary wheels must carry it: with
``GESP_EVO_REQUIRE_COMPILED=1`` (cibuildwheel sets it) a failed compile fails the build.
"""

import os
import sys

from setuptools import Extension, setup

flags = [] if sys.platform == "win32" else ["-O2", "-ffp-contract=off"]
required = os.environ.get("GESP_EVO_REQUIRE_COMPILED", "") not in ("", "0")

setup(
    ext_modules=[
        Extension(
            "gesp_evo.environments.modular2d._servo",
            ["gesp_evo/environments/modular2d/_servo.c"],
            extra_compile_args=flags,
            optional=not required,
        )
    ]
)
