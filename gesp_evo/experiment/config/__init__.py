"""Experiment and suite configuration: YAML files validated by pydantic models, one concern a file.

- ``strict``: the base model (unknown fields refused); ``registered``: the tables of stopper,
  learner and task types a config can name, and the unions read off them; ``register``: the
  public ``register_*`` calls; ``derive``: a model from a constructor's parameters.
- ``stopper_base``, ``stoppers``, ``learners``, ``tasks``: the shipped kinds, registered as a
  plugin's are; ``run``: budget, executor, output, re-evaluation; ``nested``: the nested
  section; ``experiment`` and ``suite``: the file models; ``messages``: one-line errors;
  ``loading``: reading, overriding and validating files.

``load_experiment(path, overrides)`` and ``load_suite(path)`` are the entry points; both raise
``ConfigError`` with a one-line message. ``StopperConfig``, ``LeafStopperConfig``,
``LearnerConfig`` and ``TaskConfig`` are the unions of what is registered when they are read.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from gesp_evo.experiment.config.experiment import ExperimentConfig
from gesp_evo.experiment.config.learners import (
    Activation,
    CMAESConfig,
    GenerationalConfig,
    MuLambdaConfig,
    NEATConfig,
    NEATMutationConfig,
    NIPESConfig,
    learner_union,
)
from gesp_evo.experiment.config.loading import (
    anchor_paths,
    apply_overrides,
    expand_suite,
    load_experiment,
    load_suite,
    parse_override,
    validate_experiment,
)
from gesp_evo.experiment.config.messages import _tags, format_error
from gesp_evo.experiment.config.nested import (
    AuditConfig,
    InnerAuditConfig,
    InnerBudgetConfig,
    NestedConfig,
    RetrainConfig,
)
from gesp_evo.experiment.config.register import (
    register_genome,
    register_learner,
    register_stopper,
    register_task,
)
from gesp_evo.experiment.config.registered import nested_tasks
from gesp_evo.experiment.config.run import (
    BudgetConfig,
    ExecutorConfig,
    OutputConfig,
    ReevaluationConfig,
)
from gesp_evo.experiment.config.stopper_base import StopperModel
from gesp_evo.experiment.config.stoppers import (
    AnyOfConfig,
    GESPConfig,
    MedianConfig,
    NeverConfig,
    NoGainConfig,
    NoMovementConfig,
    NoProgressConfig,
    PercentileConfig,
    ProgressRateConfig,
    RungsConfig,
    ThresholdConfig,
    at_setting,
    leaf_union,
    risk_budget,
    risk_leaves,
    stopper_union,
)
from gesp_evo.experiment.config.strict import Strict
from gesp_evo.experiment.config.suite import SuiteConfig
from gesp_evo.experiment.config.tasks import (
    ArenaTask,
    GenomeConfig,
    GymTask,
    Modular2DTask,
    PolicyConfig,
    task_union,
)

__all__ = [
    "Activation", "AnyOfConfig", "ArenaTask", "AuditConfig", "BudgetConfig", "CMAESConfig",
    "ExecutorConfig", "ExperimentConfig", "GESPConfig", "GenerationalConfig", "GenomeConfig",
    "GymTask", "InnerAuditConfig", "InnerBudgetConfig", "MedianConfig", "Modular2DTask", "MuLambdaConfig",
    "NEATConfig", "NEATMutationConfig", "NIPESConfig", "NestedConfig", "NeverConfig",
    "NoGainConfig", "NoMovementConfig", "NoProgressConfig", "OutputConfig", "PercentileConfig",
    "PolicyConfig", "ProgressRateConfig", "ReevaluationConfig", "RetrainConfig", "RungsConfig",
    "StopperModel", "Strict", "SuiteConfig", "ThresholdConfig", "_tags", "anchor_paths",
    "apply_overrides", "at_setting", "expand_suite", "format_error", "learner_union", "leaf_union",
    "load_experiment", "load_suite", "nested_tasks", "parse_override", "register_genome",
    "register_learner", "register_stopper", "register_task", "risk_budget", "risk_leaves",
    "stopper_union", "task_union", "validate_experiment",
]

#: the unions read off the registry when asked for (a plugin's kinds included)
_UNIONS = {"StopperConfig": stopper_union, "LeafStopperConfig": leaf_union,
           "LearnerConfig": learner_union, "TaskConfig": task_union}

if TYPE_CHECKING:
    StopperConfig = StopperModel
    LeafStopperConfig = StopperModel
    LearnerConfig = Any
    TaskConfig = Any


def __getattr__(name: str) -> Any:
    if name in _UNIONS:
        return _UNIONS[name]()
    if name == "NESTED_TASKS":
        return nested_tasks()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
