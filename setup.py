"""Build the one compiled part: the 2D world's per-frame servo loop (optional).

Everything else is in pyproject.toml. The extension is optional: without a C compiler the
install still succeeds and the world runs its pure-Python servo loop (bit-identical, slower).
"""

import sys

from setuptools import Extension, setup

flags = [] if sys.platform == "win32" else ["-O2", "-ffp-contract=off"]

setup(
    ext_modules=[
        Extension(
            "gesp_evo.environments.modular2d._servo",
            ["gesp_evo/environments/modular2d/_servo.c"],
            extra_compile_args=flags,
            optional=True,
        )
    ]
)
