"""Where a run stands: the counters the budget reads, and the one checkpoint shape.

``RunState`` is what resuming restores and what every checkpoint writes, whatever the level
(flat or nested): generation, evaluations, steps, the best eligible fitness, the streak of
generations in which every evaluation failed, and the wall time of earlier sessions. A level
adds its own fields to a checkpoint (``Level.checkpoint_extra``), the learner and the stopper
their states.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from gesp_evo.evaluation import Evaluation
from gesp_evo.experiment import config as C
from gesp_evo.stopping import FAILED

#: a run ends (cleanly, status ``done``) after this many generations in a row in which every
#: evaluation failed: nothing is being learned, and failures that simulate no step would never
#: spend a step budget
FAILED_GENERATIONS_LIMIT = 3




@dataclass
class RunState:
    """The counters of one run, across sessions (a resumed run continues them)."""

    generation: int = 0
    evaluations: int = 0
    steps: int = 0
    best_fitness: float | None = None
    failed_streak: int = 0
    #: wall time of the sessions before this one
    wall_before: float = 0.0
    _t0: float = field(default_factory=time.perf_counter, repr=False)

    def wall(self) -> float:
        """Wall seconds of the whole run so far."""
        return self.wall_before + time.perf_counter() - self._t0

    def count(self, ev: Evaluation) -> None:
        """One more evaluation in submission order."""
        self.steps += ev.steps
        self.evaluations += 1

    def improves(self, fitness: float, sign: float) -> bool:
        """Whether ``fitness`` beats the run's best so far (in the run's direction)."""
        return self.best_fitness is None or sign * fitness > sign * self.best_fitness

    def note_failures(self, evaluations: list[Evaluation]) -> bool:
        """Count a generation toward the failed streak; True when the streak reaches the limit
        with this generation."""
        if evaluations and all(ev.outcome == FAILED for ev in evaluations):
            self.failed_streak += 1
            return self.failed_streak == FAILED_GENERATIONS_LIMIT
        self.failed_streak = 0
        return False

    @property
    def failing(self) -> bool:
        """Every evaluation failed in the last ``FAILED_GENERATIONS_LIMIT`` generations."""
        return self.failed_streak >= FAILED_GENERATIONS_LIMIT

    def exhausted(self, budget: C.BudgetConfig) -> bool:
        """Whether the run is over: a budget limit reached, or nothing being learned."""
        return (
            (budget.steps is not None and self.steps >= budget.steps)
            or (budget.evaluations is not None and self.evaluations >= budget.evaluations)
            or (budget.generations is not None and self.generation >= budget.generations)
            or (budget.wall_seconds is not None and self.wall() >= budget.wall_seconds)
            or self.failing
        )

    # -- the one checkpoint shape -----------------------------------------------------------
    def checkpoint(self, learner: dict[str, Any], stopper: dict[str, Any],
                   extra: dict[str, Any]) -> dict[str, Any]:
        """The checkpoint of this state (plain data, in the store's key order)."""
        return {
            "learner": learner, "stopper": stopper,
            "evaluations": self.evaluations, "steps": self.steps, "wall_seconds": self.wall(),
            "best_fitness": self.best_fitness, "failed_streak": self.failed_streak, **extra,
        }

    @classmethod
    def from_checkpoint(cls, last_generation: int, state: dict[str, Any]) -> RunState:
        """The state a checkpoint written after ``last_generation`` restores."""
        return cls(generation=last_generation + 1, evaluations=state["evaluations"],
                   steps=state["steps"], best_fitness=state["best_fitness"],
                   failed_streak=int(state.get("failed_streak", 0)),
                   wall_before=state["wall_seconds"])
