"""The nested section: bodies evolved outside, each body's controller learned inside (its inner
learner and budget, the body stopper, the controller's start, the audit and the retraining)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from gesp_evo.experiment.config.learners import learner_union
from gesp_evo.experiment.config.registered import depends
from gesp_evo.experiment.config.stopper_base import StopperModel
from gesp_evo.experiment.config.stoppers import GESPConfig, check_risk, stopper_union
from gesp_evo.experiment.config.strict import Strict
from gesp_evo.stopping import StopperError, resolve_grace


class InnerBudgetConfig(Strict):
    """A body's inner learning budget: exactly one of ``evaluations`` and ``steps``, or
    ``share`` (a body may simulate at most ``share * budget.steps`` steps of the run's budget)
    alone or with either of them: whichever limit comes first ends the body's learning."""

    evaluations: int | None = Field(default=None, gt=0)
    """Inner evaluations per body."""
    steps: int | None = Field(default=None, gt=0)
    """Simulated steps per body."""
    share: float | None = Field(default=None, gt=0.0, le=1.0)
    """At most ``round(share * budget.steps)`` simulated steps per body (needs budget.steps)."""

    @model_validator(mode="after")
    def _one_limit(self) -> InnerBudgetConfig:
        if self.evaluations is not None and self.steps is not None:
            raise ValueError("give exactly one of evaluations and steps")
        if self.evaluations is None and self.steps is None and self.share is None:
            raise ValueError("give exactly one of evaluations and steps (or share)")
        return self


class AuditConfig(Strict):
    """The false-stop audit: every ``every``-th body a body stopper halted (in submission
    order) learns on, in shadow, to the end of its inner budget (docs/nested.md)."""

    every: int = Field(gt=0)
    """Audit every ``every``-th halted body."""


class InnerAuditConfig(Strict):
    """The inner false-stop audit: one in ``every`` of the inner evaluations the stopper cut
    short by a guess (stopped and ineligible, as GESP's stops; which ones:
    ``body_learning.audit_phase``) is run again from its seed without the stopper to
    ``t_max``, outside the budget and outside evolution (docs/stopping.md)."""

    every: int = Field(gt=0)
    """Audit one in ``every`` stopped, ineligible inner evaluations."""


class RetrainConfig(Strict):
    """Two-phase option: after the outer loop, learn the best ``best`` bodies again with
    ``evaluations`` inner evaluations and no stopping at either level."""

    best: int = Field(default=3, gt=0)
    """How many of the best bodies to learn again."""
    evaluations: int = Field(gt=0)
    """Inner evaluations of each retraining."""


class NestedConfig(Strict):
    """Bodies evolved by ``learner``; each body's controller learned by ``nested.learner``.

    ``stopper`` (top level) cuts every inner evaluation; ``body_stopper`` watches each body's
    learning curve (t = inner evaluation, f = best eligible inner fitness so far) and halts the
    learning of a hopeless body (two-level stopping, off by default)."""

    learner: Any  # any registered learner (depends, below)
    """The inner learner, fresh for every body: cmaes, mu_lambda, generational or nipes."""
    budget: InnerBudgetConfig
    """Each body's inner learning budget."""
    body_stopper: StopperModel | None = None
    """Two-level stopping: a stopper fed each body's learning curve (None: off)."""
    body_stopper_sync: int | None = Field(default=None, gt=0)
    """Bodies between outer-stopper updates (None = a whole outer generation)."""
    init: Literal["random", "inherit", "archive"] = "random"
    """A body's first controller: random; ``inherit`` its parent's best (mapped onto its own
    controller space); ``archive`` the best controller learned so far for a body of its type (same
    controller shape, e.g. wheels and sensors), frozen per outer generation."""
    body_fitness: Literal["best", "reevaluated"] = "best"
    """A body's fitness: its best eligible inner fitness, or that controller re-evaluated without
    stopping."""
    vector_sigma: float = Field(default=0.1, gt=0)
    """Mutation step of vector genomes (inner ``mu_lambda`` / ``generational``), normalised
    units."""
    retrain: RetrainConfig | None = None
    """A second phase after the outer loop (None: off)."""
    audit: AuditConfig | None = None
    """The false-stop audit of halted bodies (needs a body_stopper; None: off)."""
    inner_audit: InnerAuditConfig | None = None
    """The false-stop audit of stopped inner evaluations (None: off)."""

    @model_validator(mode="after")
    def _two_level_needs_evaluations(self) -> NestedConfig:
        if self.audit is not None and self.body_stopper is None:
            raise ValueError("audit: audits bodies a body stopper halted, so it needs a "
                             "body_stopper")
        if self.body_stopper is None:
            return self
        check_risk(self.body_stopper, "body_stopper", "nested.audit", self.audit is not None)
        for s in self.body_stopper.leaves():
            # GESP pads its reference to the curve's t_max; the body stoppers need none (a
            # share or a step budget has no fixed count: inner evaluations a stopper cuts short
            # leave room for more of them)
            if isinstance(s, GESPConfig):
                if self.budget.evaluations is None:
                    raise ValueError("body_stopper: two-level stopping needs budget.evaluations "
                                     "for gesp (the learning curve's t_max); no_gain, "
                                     "percentile, median and rungs need none")
                try:
                    if s.risk is None:
                        resolve_grace(self.budget.evaluations, s.t_grace, s.grace_fraction)
                except StopperError as exc:
                    raise ValueError(f"body_stopper: {exc}") from None
        return self

    def share_steps(self, run_steps: int | None) -> int | None:
        """The inner steps a body may simulate under ``budget.share`` (None: no such limit):
        ``share * run_steps`` rounded to the nearest step (0.0003 * 10**7 is 2999.9999... in
        floating point and means 3000), at least 1."""
        if self.budget.share is None or run_steps is None:
            return None
        return max(1, round(self.budget.share * run_steps))


depends(NestedConfig, "learner", learner_union)
depends(NestedConfig, "body_stopper", lambda: stopper_union() | None)

