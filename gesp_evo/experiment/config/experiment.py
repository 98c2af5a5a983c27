"""The experiment model: a task, a learner, a stopper and a budget (and optionally a nested
section), with the checks that need more than one section."""

from __future__ import annotations

from typing import Any

from pydantic import Field, model_validator

from gesp_evo.experiment.config.learners import learner_union
from gesp_evo.experiment.config.nested import NestedConfig
from gesp_evo.experiment.config.registered import (
    body_stopper_types,
    depends,
    genome_learner_types,
    nested_tasks,
)
from gesp_evo.experiment.config.run import (
    BudgetConfig,
    ExecutorConfig,
    OutputConfig,
    ReevaluationConfig,
)
from gesp_evo.experiment.config.stopper_base import StopperModel
from gesp_evo.experiment.config.stoppers import (
    GESPConfig,
    NeverConfig,
    check_risk,
    risk_leaves,
    stopper_union,
)
from gesp_evo.experiment.config.strict import Strict
from gesp_evo.experiment.config.tasks import task_union
from gesp_evo.stopping import StopperError, resolve_grace
from gesp_evo.stopping.base import Direction


class ExperimentConfig(Strict):
    name: str = "experiment"
    """The run's name (its default directory is runs/<name>)."""
    seed: int = Field(default=0, ge=0)
    """The root of every random stream of the run (numpy SeedSequence)."""
    direction: Direction = "maximize"
    """Whether the objective is maximised or minimised."""
    task: Any  # any registered task (depends, below)
    """What is evaluated: a gym task, the 2D world or an arena."""
    learner: Any  # any registered learner (depends, below)
    """The learner (in a nested run: the outer one, over body genomes)."""
    stopper: StopperModel = Field(default_factory=lambda: NeverConfig(type="never"))
    """Cuts evaluations short (in a nested run: every inner evaluation)."""
    budget: BudgetConfig
    """When the run ends."""
    executor: ExecutorConfig = Field(default_factory=ExecutorConfig)
    """Where evaluations run."""
    output: OutputConfig = Field(default_factory=OutputConfig)
    """What the store keeps."""
    reevaluate: ReevaluationConfig = Field(default_factory=ReevaluationConfig)
    """Re-evaluations without any stopper."""
    stopper_sync: int | None = Field(default=None, gt=0)
    """Evaluations between stopper updates: None = once per generation (most parallel); 1 = after
    every evaluation, as the original sequential experiments did. Results depend on this number,
    never on the executor or its number of workers."""
    nested: NestedConfig | None = None
    """Nested morphology evolution (bodies outside, controllers learned inside); None = flat."""
    plugins: list[str] = Field(default_factory=list)
    """Modules imported before the config is validated, each registering its own stoppers,
    learners, tasks or genomes (as ``--plugin``; installed packages' ``gesp_evo.plugins`` entry
    points are imported too)."""

    @model_validator(mode="after")
    def _speculation_fits(self) -> ExperimentConfig:
        if self.executor.speculative and self.stopper_sync != 1:
            raise ValueError("executor.speculative: replays the sequential run, so it needs "
                             f"stopper_sync: 1 (got {self.stopper_sync})")
        if self.executor.speculative and self.nested is not None:
            raise ValueError("executor.speculative: nested runs parallelise over bodies (each "
                             "body's inner evaluations run where the body runs)")
        return self

    @model_validator(mode="after")
    def _nested_fits(self) -> ExperimentConfig:
        if self.nested is None:
            if (self.task.type == "arena" and getattr(self.task, "genome", None) is not None
                    and self.learner.type in genome_learner_types()):
                raise ValueError("learner: a flat arena run learns controller vectors (cmaes, "
                                 "nipes); evolving its bodies needs a nested: section")
            return self
        if self.output.shadow:
            raise ValueError("output.shadow: shadow runs replay flat evaluations; a nested run's "
                             "inner curves are not kept whole")
        if self.task.type not in nested_tasks():
            raise ValueError(f"nested: task.type={self.task.type!r} has no body to evolve "
                             f"(nested runs: {', '.join(nested_tasks())})")
        if self.task.type == "arena" and getattr(self.task, "genome", None) is None:
            raise ValueError("nested: task.genome: evolving arena bodies needs a body encoding "
                             "(task.genome: {type: wheeled})")
        if self.nested.init == "archive" and self.task.type != "arena":
            raise ValueError("nested.init: archive keys controllers by body type, which only "
                             "arena bodies have (use inherit)")
        if self.learner.type not in genome_learner_types():
            raise ValueError(f"learner: a nested run evolves body genomes with "
                             f"{' or '.join(genome_learner_types())}, not {self.learner.type}")
        return self

    @model_validator(mode="after")
    def _body_stopping_fits(self) -> ExperimentConfig:
        for s in self.stopper.leaves():
            if s.type in body_stopper_types():
                raise ValueError(f"stopper: {s.type} is a body stopper: it watches a body's "
                                 "learning curve (nested.body_stopper), not an evaluation")
        nested = self.nested
        if nested is None:
            return self
        if nested.budget.share is not None and self.budget.steps is None:
            raise ValueError("nested.budget.share: a share of the run's step budget needs "
                             "budget.steps")
        return self

    @model_validator(mode="after")
    def _risk_fits(self) -> ExperimentConfig:
        if self.nested is None and len(risk_leaves(self.stopper)) == 1:
            raise ValueError("stopper: risk: a risk budget needs audits, and only a nested run "
                             "audits its evaluations (nested.inner_audit)")
        check_risk(self.stopper, "stopper", "nested.inner_audit",
                   self.nested is not None and self.nested.inner_audit is not None)
        return self

    @model_validator(mode="after")
    def _grace_fits(self) -> ExperimentConfig:
        for s in self.stopper.leaves():
            if isinstance(s, GESPConfig) and s.risk is None:
                try:
                    resolve_grace(self.task.t_max, s.t_grace, s.grace_fraction)
                except StopperError as exc:
                    raise ValueError(f"stopper: {exc}") from None
        return self


depends(ExperimentConfig, "task", task_union)
depends(ExperimentConfig, "learner", learner_union)
depends(ExperimentConfig, "stopper", stopper_union)

