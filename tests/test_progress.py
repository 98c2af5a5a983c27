"""The run's progress display: a nested run's bar counts bodies out of the budget's estimate."""

from __future__ import annotations

from gesp_evo.evaluation import Evaluation
from gesp_evo.experiment.config import BudgetConfig
from gesp_evo.experiment.progress import Progress
from gesp_evo.experiment.state import RunState


def _body(steps: int, inner: int) -> Evaluation:
    return Evaluation(1.0, steps, "completed", extra={"inner_evaluations": inner})


def test_the_bodies_estimate_follows_the_first_limit_that_binds():
    state = RunState()
    p = Progress(False, BudgetConfig(evaluations=10, steps=1000), "x", bodies=True)
    assert p.bodies_estimate(state, 0, 0) == 10
    assert p.bodies_estimate(state, 2, 400) == 5  # the steps run out after 5 bodies
    assert p.bodies_estimate(state, 2, 100) == 10  # the evaluations first
    gens = Progress(False, BudgetConfig(generations=3), "x", bodies=True)
    assert gens.bodies_estimate(state, 0, 0) is None  # no batch size known yet
    gens.generation(state, 4, "")
    assert gens.bodies_estimate(state, 4, 80) == 12
    assert Progress(False, BudgetConfig(steps=100), "x", bodies=True).bodies_estimate(
        state, 3, 500) == 3  # never fewer than the bodies already done


def test_a_nested_bar_moves_with_each_body_and_shows_inner_evaluations_and_steps():
    state = RunState()
    p = Progress(True, BudgetConfig(steps=1000), "run", bodies=True)
    try:
        p.body_done(_body(100, 6), state)
        p.body_done(_body(150, 6), state)
        task = p._bar.tasks[0]
        assert (task.completed, task.total) == (2, 8)  # 250 steps for 2 bodies of 1000
        assert task.fields["status"] == "inner evals 12  steps 250"
        state.count(_body(100, 6))
        state.count(_body(150, 6))
        state.generation = 1
        p.generation(state, 2, "gen 0")
        task = p._bar.tasks[0]
        assert task.completed == 2 and task.fields["status"] == "inner evals 12  steps 250  gen 0"
    finally:
        p.close()


def test_a_flat_bar_counts_the_budget_unit_per_generation():
    state = RunState(generation=2, evaluations=20, steps=700)
    p = Progress(True, BudgetConfig(steps=1000), "run")
    try:
        p.generation(state, 10, "gen 1")
        task = p._bar.tasks[0]
        assert (task.completed, task.total, task.fields["status"]) == (700, 1000, "gen 1")
    finally:
        p.close()
