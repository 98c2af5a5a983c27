"""Analysis of finished runs, read only from their stores: reports, attainment curves, shadow
replays, and :func:`load` (runs as pandas DataFrames, the ``analysis`` extra)."""

from gesp_evo.analysis.frames import Frames, load

__all__ = ["Frames", "load"]
