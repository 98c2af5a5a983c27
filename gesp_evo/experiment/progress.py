"""The run's progress display: one rich bar for flat and nested runs alike (silent when off).

A flat run's bar counts its budget's unit (steps, evaluations, generations or seconds) and moves
once per generation. A nested run's bar counts *bodies*, moving as each body finishes, out of the
number the budget allows by its estimate (exact for a budget in evaluations or generations,
extrapolated from the bodies so far for one in steps or seconds); beside it the inner
evaluations and steps so far, elapsed and remaining time.
"""

from __future__ import annotations

from typing import Any

from gesp_evo.evaluation import Evaluation
from gesp_evo.experiment import config as C
from gesp_evo.experiment.state import RunState


def budget_unit(budget: C.BudgetConfig) -> tuple[float, str]:
    """The limit a flat run's bar shows and its unit (the first limit set)."""
    if budget.steps is not None:
        return float(budget.steps), "steps"
    if budget.evaluations is not None:
        return float(budget.evaluations), "evals"
    if budget.generations is not None:
        return float(budget.generations), "gens"
    return float(budget.wall_seconds or 0.0), "s"  # the config guarantees one limit is set


class Progress:
    """A rich progress bar over a run's budget."""

    def __init__(self, enabled: bool, budget: C.BudgetConfig, description: str, *,
                 bodies: bool = False) -> None:
        self.budget = budget
        self.bodies = bodies
        self.total, self.unit = budget_unit(budget)
        if bodies:
            self.unit = "bodies"
        self._bar: Any = None
        self._live = {"bodies": 0, "inner": 0, "steps": 0}
        self._batch: int | None = None
        if enabled:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
            from rich.progress import Progress as Bar

            self._bar = Bar(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                            TextColumn(self.unit), TimeElapsedColumn(), TimeRemainingColumn(),
                            TextColumn("{task.fields[status]}"), transient=False)
            self._bar.start()
            self._task = self._bar.add_task(description, total=None if bodies else self.total,
                                            status="")

    def body_done(self, ev: Evaluation, state: RunState) -> None:
        """A body finished (nested runs): move the bar at once."""
        live = self._live
        live["bodies"] += 1
        live["inner"] += int(ev.extra.get("inner_evaluations", 0))
        live["steps"] += ev.steps
        self._show_bodies(state, state.evaluations + live["bodies"], state.steps + live["steps"])

    def generation(self, state: RunState, batch: int, status: str) -> None:
        """A generation of ``batch`` candidates was stored; ``state`` counts it."""
        self._batch = batch
        if self.bodies:
            self._live["bodies"] = self._live["steps"] = 0
            self._show_bodies(state, state.evaluations, state.steps, status)
            return
        done = {"steps": state.steps, "evals": state.evaluations,
                "gens": state.generation}.get(self.unit, state.wall())
        self.update(min(done, self.total), status)

    def _show_bodies(self, state: RunState, bodies: int, steps: int, status: str = "") -> None:
        if self._bar is None:
            return
        total = self.bodies_estimate(state, bodies, steps)
        text = f"inner evals {self._live['inner']}  steps {steps}"
        self._bar.update(self._task, completed=bodies, total=total,
                         status=f"{text}  {status}" if status else text)

    def bodies_estimate(self, state: RunState, bodies: int, steps: int) -> float | None:
        """How many bodies the budget allows, by the first limit that will bind (None before
        anything is known)."""
        b = self.budget
        guesses: list[float] = []
        if b.evaluations is not None:
            guesses.append(b.evaluations)
        if b.generations is not None and self._batch is not None:
            guesses.append(b.generations * self._batch)
        if b.steps is not None and steps > 0:
            guesses.append(bodies * b.steps / steps)
        if b.wall_seconds is not None and bodies > 0:
            guesses.append(bodies * b.wall_seconds / max(state.wall(), 1e-9))
        return max(min(guesses), bodies) if guesses else None

    def update(self, completed: float, status: str) -> None:
        if self._bar is not None:
            self._bar.update(self._task, completed=completed, status=status)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
