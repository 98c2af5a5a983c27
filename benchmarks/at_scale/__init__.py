"""The stoppers-at-scale grid, in four parts, each one job: ``arms`` (the arms and the cells'
configs), ``rows`` (a finished cell's summary, as committed), ``grid`` (running and verifying
cells) and ``tables`` (the savings and false-stop tables, from the rows alone). The command and
the method: ``benchmarks/stoppers_at_scale.py``.

The grid shares its worlds, arms and savings method with the sibling benchmark
``benchmarks/body_stoppers.py``, imported by name: this package puts its directory on the path.
"""

from __future__ import annotations

import sys
from pathlib import Path

#: benchmarks/, and the repository above it (the base configs are read from there)
HERE = Path(__file__).resolve().parents[1]
ROOT = HERE.parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))
