"""A report that reads right at any budget: an arm whose first generation overshoots the budget
is counted (what ran), flagged in the table and drawn; the attainment figure fits its titles
for any number of panels."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gesp_evo.analysis.figures import attainment_figure
from gesp_evo.analysis.report import write_report
from gesp_evo.analysis.runs import RunData, load_runs
from gesp_evo.analysis.summary import counted_evaluations, group_runs, summarize_panel
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment

ROOT = Path(__file__).resolve().parents[1]
#: nested L-System runs whose Standard first body alone (4 inner evaluations x 200 frames) needs
#: 800 frames, over the 700-frame budget: its first generation of 2 bodies is all it runs
TINY = {"learner.mu": 2, "learner.lambda": 2, "nested.budget.evaluations": 4,
        "nested.learner.popsize": 4, "task.t_max": 200, "reevaluate.final_episodes": 0,
        "budget.steps": 700}


@pytest.fixture(scope="module")
def nested_runs(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("nested")
    for arm, stopper in (("standard", {}), ("gesp", {"stopper.t_grace": 20})):
        cfg, raw = load_experiment(ROOT / "configs" / "nested" / f"lsystem_{arm}.yaml",
                                   {**TINY, **stopper})
        run_experiment(cfg, raw, out / arm, labels={"stopper": arm}, progress=False)
    return out


def test_an_arm_whose_first_generation_overshoots_is_counted_and_flagged(nested_runs, tmp_path):
    runs = load_runs([nested_runs])
    standard = next(r for r in runs if r.labels["stopper"] == "standard")
    assert standard.cum_steps[0] > 700  # the premise: even its first body is over the budget
    assert standard.evaluations_within(700) == 0
    assert counted_evaluations(standard, 700) == 2  # its whole first generation ran
    (variants,) = group_runs(runs).values()
    budget, rows = summarize_panel(variants)
    assert budget == 700
    row = {r.variant: r for r in rows}["standard"]
    assert row.evaluations == [2]
    assert row.overshoot == [(2, int(standard.cum_steps[1]))]
    assert math.isfinite(row.ratio_total) and row.ratio_total == 1.0
    assert math.isfinite(row.final_train[0])
    assert row.final_train[0] == float(np.max(standard.fitness[:2]))
    md = write_report([nested_runs], tmp_path / "report", html=False, gif_frames=5).read_text()
    line = next(x for x in md.splitlines() if x.startswith("| standard"))
    assert line.startswith("| standard (over budget) | 1 | 2 |")
    assert "nan" not in line and "n/a" not in line.split("|")[8]
    assert ("a run whose first generation needs more than 700 steps ends after it, and its row "
            "counts that generation: `standard`, 1 of 1 runs (2 evaluations in") in md
    assert "| n/a (over budget) |" in line


def test_the_figure_draws_the_overshooting_arm(nested_runs):
    runs = load_runs([nested_runs])
    panels = group_runs(runs)
    budgets = {p: summarize_panel(v)[0] for p, v in panels.items()}
    fig = attainment_figure(panels, budgets)
    ax = fig.axes[0]
    labels = [line.get_label() for line in ax.lines]
    assert any(lab.startswith("standard (n=1): first generation,") for lab in labels)
    assert ax.get_xlim()[1] > 700  # widened to show it


def _fake_run(i: int, variant: str) -> RunData:
    steps = np.full(20, 100)
    return RunData(path=Path("."), name=f"r{i}", seed=i, labels={"stopper": variant, "enc": "e"},
                   direction="maximize", t_max=100, budget_steps=None, status="done",
                   cum_steps=np.cumsum(steps), fitness=np.linspace(0, 1, 20) + i, steps=steps,
                   eligible=np.ones(20, bool), outcome=np.array(["completed"] * 20, object),
                   generation=np.repeat(np.arange(5), 4), cum_wall=np.cumsum(np.full(20, 0.1)))


@pytest.mark.parametrize("n_panels", [1, 2, 5])
def test_the_attainment_figure_fits_its_titles_for_any_number_of_panels(n_panels):
    panels = {f"panel {k}": {"standard": [_fake_run(0, "standard"), _fake_run(1, "standard")],
                             "gesp": [_fake_run(2, "gesp"), _fake_run(3, "gesp")]}
              for k in range(n_panels)}
    fig = attainment_figure(panels, {p: 2000.0 for p in panels})
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    texts = [fig._suptitle, *(ax.title for ax in fig.axes if ax.get_title())]
    assert len(texts) == 1 + 2 * n_panels
    for text in texts:
        extent = text.get_window_extent(renderer)
        assert extent.x0 >= box.x0 - 1 and extent.x1 <= box.x1 + 1, text.get_text()
        assert extent.y1 <= box.y1 + 1, text.get_text()
    width, _ = fig.get_size_inches()
    assert width <= 5.8 * 3 + 1e-9  # at most three panels side by side
