"""Pictures of each arm's best solution for the report, rebuilt from the stores alone.

A reader trusts a number more after seeing what it measures: the best creature of an arm moving
(2D worlds, flat or nested: an animated GIF of its whole no-stopping episode, sped up to fit a
fixed number of images), or the path the best arena controller drives over the arena with the
cells it visits. Each picture comes from the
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


#: the frames a world from outside gets to bound its animation (``Problem.picture``) when the
#: report is not given ``gif_frames``
PICTURE_FRAMES = 600
#: a picture of an arm's best and the words the report puts beside it ("" for none)
Picture = tuple[Path, str]


def episode_frames(run: RunData) -> int:
    """The frames of one of the run's episodes: its task's ``t_max``."""
    return int((run.config.get("task") or {}).get("t_max") or run.t_max)


def walk_gif(run: RunData, path: Path, frames: int | None = None) -> Picture:
    """A GIF of the run's best 2D creature walking without stopping: its whole episode
    (``frames`` None) or its first ``frames`` frames, every k-th frame so that at most
    ``GIF_IMAGES`` images hold it (``video.walk_stride``), and the words that say so: "the
    whole 4,800-frame walk at 8x"."""
    from gesp_evo.experiment.replay import replay
    from gesp_evo.experiment.video import GIF_FPS, speedup, walk_stride

    episode = episode_frames(run)
    shown = episode if frames is None else min(frames, episode)
    every = walk_stride(shown)
    gif = replay(run.path, path, frames=shown, fps=GIF_FPS, every=every)[0]
    speed = f"{speedup(every):g}x"
    if shown == episode:
        return gif, f"the whole {episode:,}-frame walk at {speed}"
    return gif, f"its first {shown:,} of {episode:,} frames at {speed}"


def best_picture(runs: list[RunData], path_stem: Path,
                 frames: int | None = None) -> Picture | None:
    """The arm's picture and its words: a GIF for a 2D world (``walk_gif``: the whole episode
    unless ``frames`` says fewer), a PNG for an arena, what its world draws for any other task
    (``task_picture``, given ``frames`` or ``PICTURE_FRAMES``; None when it draws none or the runs
    hold no eligible best). A failure to draw is logged, never fatal: a report without one
    picture beats no report."""
    top = best_run(runs)
    if top is None:
        return None
    try:
        if top.task_type == "modular2d":
            return walk_gif(top, path_stem.with_suffix(".gif"), frames)
        if top.task_type == "arena":
            png = arena_trajectory_png(top, path_stem.with_suffix(".png"))
            return None if png is None else (png, "")
        pic = task_picture(top.path, path_stem, PICTURE_FRAMES if frames is None else frames)
        return None if pic is None else (pic, "")
    except Exception as exc:  # noqa: BLE001 - see the docstring
        log.warning("no picture of the best of %s: %s", top.path, exc)
    return None
