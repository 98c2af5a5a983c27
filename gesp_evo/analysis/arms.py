"""Pictures of each arm's best solution for the report, rebuilt from the stores alone.

A reader trusts a number more after seeing what it measures: the best creature of an arm moving
(2D worlds, flat or nested: an animated GIF of its no-stopping rollout), or the path the best
arena controller drives over the arena with the cells it visits. Each picture comes from the
best genome the store kept, re-simulated without any stopper.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.analysis.runs import RunData
from gesp_evo.experiment.store import Store

log = logging.getLogger(__name__)


def best_run(runs: list[RunData]) -> RunData | None:
    """The run whose best eligible fitness is the best of the arm (None if none has one)."""
    def best(r: RunData) -> float:
        ok = r.usable
        return float(r.sign * r.fitness[ok].max()) if ok.any() else -np.inf

    candidates = [r for r in runs if np.isfinite(best(r))]
    return max(candidates, key=best) if candidates else None


def arena_trajectory_png(run: RunData, path: Path) -> Path | None:
    """The best controller of an arena run driven for the task's ``t_max`` steps without
    stopping; its path and visited cells drawn over the arena."""
    from gesp_evo.environments.arena.render import render_arena_png
    from gesp_evo.experiment.problems import get_problem
    from gesp_evo.experiment.seeds import REEVAL_SEED_BASE

    with Store.open(run.path) as store:
        meta = store.run_meta()
        best = store.best_genome()
    if best is None:
        return None
    task: dict[str, Any] = meta.config["task"]
    problem: Any = get_problem(task, meta.direction)
    points, info = problem.drive(problem.from_json(best[1]), REEVAL_SEED_BASE)
    title = (f"{run.name}: best controller, f = {info['objective']:.3f} "
             f"({len(points) - 1} steps, no stopping)")
    return render_arena_png(task["arena"], path, points,
                            visited=np.asarray(info["descriptor"]), title=title, dpi=90)


def task_picture(run: Path, stem: Path, frames: int) -> Path | None:
    """The picture the run's own world draws of its best solution (``Problem.picture``: what a
    world registered from outside shows in the report), None when it draws none."""
    from gesp_evo.experiment.problems import get_problem

    with Store.open(run) as store:
        meta = store.run_meta()
        best = store.best_genome()
    if best is None:
        return None
    problem: Any = get_problem(meta.config["task"], meta.direction)
    return problem.picture(best[1], stem, frames)


def best_picture(runs: list[RunData], path_stem: Path, frames: int = 600) -> Path | None:
    """The arm's picture: a GIF for a 2D world, a PNG for an arena, what its world draws for
    any other task (``task_picture``; None when it draws none or the runs hold no eligible
    best). A failure to draw is logged, never fatal: a report
    without one picture beats no report."""
    top = best_run(runs)
    if top is None:
        return None
    try:
        if top.task_type == "modular2d":
            from gesp_evo.experiment.replay import replay

            return replay(top.path, path_stem.with_suffix(".gif"), frames=frames)[0]
        if top.task_type == "arena":
            return arena_trajectory_png(top, path_stem.with_suffix(".png"))
        return task_picture(top.path, path_stem, frames)
    except Exception as exc:  # noqa: BLE001 - see the docstring
        log.warning("no picture of the best of %s: %s", top.path, exc)
    return None
