"""The run controls: when a run ends (budget), where evaluations run, what the store keeps, and
the re-evaluations without any stopper."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from gesp_evo.experiment.config.strict import Strict


class BudgetConfig(Strict):
    """When a run ends: whichever limit is reached first (checked between generations)."""

    steps: int | None = Field(default=None, gt=0)
    """Simulated control steps, summed over every evaluation."""
    evaluations: int | None = Field(default=None, gt=0)
    """Evaluations (in a nested run: bodies' inner evaluations)."""
    wall_seconds: float | None = Field(default=None, gt=0)
    """Wall-clock seconds."""
    generations: int | None = Field(default=None, gt=0)
    """Generations of the (outer) learner."""

    @model_validator(mode="after")
    def _some_limit(self) -> BudgetConfig:
        if all(v is None for v in (self.steps, self.evaluations, self.wall_seconds, self.generations)):
            raise ValueError("set at least one of steps, evaluations, wall_seconds, generations")
        return self


class ExecutorConfig(Strict):
    type: Literal["serial", "process", "ray"] = "serial"
    """Where evaluations run: this process, a local process pool, or Ray."""
    workers: int = Field(default=1, gt=0)
    """Worker processes (process and ray executors)."""
    address: str | None = None
    """The Ray cluster's address (``auto``: an existing one; None: start a local one)."""
    speculative: bool = False
    """Sequential (``stopper_sync: 1``) GESP on parallel workers: evaluate speculatively, replay in
    order (``gesp_evo.experiment.speculative``); the store equals a serial run's."""
    window: int | None = Field(default=None, gt=0)
    """Speculative: evaluations dispatched and not yet replayed, at most (None: 8 per worker; a free
    worker always gets the next one, this bounds how stale its stopper may be)."""


class OutputConfig(Strict):
    keep_curves: bool = False
    """Store every evaluation's objective curve in the store (float32)."""
    checkpoint_every: int = Field(default=1, gt=0)
    """Generations between checkpoints (for gesp-evo resume)."""
    shadow: bool = False
    """A shadow run never stops (whatever ``stopper`` says) and keeps every evaluation's whole curve
    losslessly, so ``gesp-evo shadow`` can replay any stopper on it offline."""


class ReevaluationConfig(Strict):
    """Re-evaluate without any stopper: each generation's best and/or the final best."""

    each_generation: bool = False
    """Re-evaluate each generation's best."""
    final_episodes: int = Field(default=0, ge=0)
    """Episodes of the final best's re-evaluation (0: none)."""
