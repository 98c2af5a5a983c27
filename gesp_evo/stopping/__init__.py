"""Environment-agnostic stopping criteria: GESP, problem-specific stoppers, body-level pruners.

Nothing here imports a simulator or any other part of the project but its error tree
(``gesp_evo.errors``).
"""

from gesp_evo.errors import StopperError
from gesp_evo.stopping.base import (
    COMPLETED,
    FAILED,
    STOPPED,
    TERMINATED,
    Direction,
    FinishedEvaluation,
    NeverStop,
    Outcome,
    Stopper,
    sign,
    usable,
)
from gesp_evo.stopping.body import Median, NoGain, Percentile, Rungs
from gesp_evo.stopping.compose import AnyOf
from gesp_evo.stopping.gesp import GESP, resolve_grace
from gesp_evo.stopping.no_movement import NoMovement
from gesp_evo.stopping.problem_specific import NoProgress, ProgressRate, Threshold

__all__ = [
    "COMPLETED",
    "FAILED",
    "STOPPED",
    "TERMINATED",
    "GESP",
    "AnyOf",
    "Direction",
    "FinishedEvaluation",
    "Median",
    "NeverStop",
    "NoGain",
    "NoMovement",
    "NoProgress",
    "Outcome",
    "Percentile",
    "ProgressRate",
    "Rungs",
    "Stopper",
    "StopperError",
    "Threshold",
    "resolve_grace",
    "sign",
    "usable",
]
