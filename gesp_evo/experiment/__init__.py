"""The library's public face: one import line for a script that runs, resumes or extends runs.

    from gesp_evo.experiment import (run_experiment, run_suite, load_experiment, Store,
                                     RunSummary, register_stopper, register_learner,
                                     register_task, register_genome)

Names are loaded on first use (PEP 562), so importing one submodule (the store, say) does not
import the simulators behind the runner.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: public name -> the module that defines it
_HOMES: dict[str, str] = {
    "run_experiment": "gesp_evo.experiment.runner",
    "RunSummary": "gesp_evo.experiment.runner",
    "run_suite": "gesp_evo.experiment.suite",
    "load_experiment": "gesp_evo.experiment.config",
    "validate_experiment": "gesp_evo.experiment.config",
    "ExperimentConfig": "gesp_evo.experiment.config",
    "Store": "gesp_evo.experiment.store",
    "register_stopper": "gesp_evo.experiment.config",
    "register_learner": "gesp_evo.experiment.config",
    "register_task": "gesp_evo.experiment.config",
    "register_genome": "gesp_evo.experiment.config",
    "StopperModel": "gesp_evo.experiment.config",
    "Problem": "gesp_evo.experiment.problems",
}

__all__ = sorted(_HOMES)

if TYPE_CHECKING:
    from gesp_evo.experiment.config import ExperimentConfig as ExperimentConfig
    from gesp_evo.experiment.config import StopperModel as StopperModel
    from gesp_evo.experiment.config import load_experiment as load_experiment
    from gesp_evo.experiment.config import register_genome as register_genome
    from gesp_evo.experiment.config import register_learner as register_learner
    from gesp_evo.experiment.config import register_stopper as register_stopper
    from gesp_evo.experiment.config import register_task as register_task
    from gesp_evo.experiment.config import validate_experiment as validate_experiment
    from gesp_evo.experiment.problems import Problem as Problem
    from gesp_evo.experiment.runner import RunSummary as RunSummary
    from gesp_evo.experiment.runner import run_experiment as run_experiment
    from gesp_evo.experiment.store import Store as Store
    from gesp_evo.experiment.suite import run_suite as run_suite


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
