"""The experiment loop: ask a generation, evaluate it under a frozen stopper, tell the results.

A generation is cut into batches of ``stopper_sync`` evaluations (default: the whole
generation). Every candidate of a batch is evaluated against the stopper as it stood when the
batch began (a frozen copy, whatever executor runs it), then ``stopper.end`` is applied to each
evaluation in submission order. That is what makes a seed give identical results for any number
of workers; ``stopper_sync: 1`` updates GESP's reference after every evaluation, as the original
sequential experiments did. Seeds: ``SeedSequence(seed, spawn_key=(0,))`` drives the learner and
``SeedSequence(seed, spawn_key=(1, generation, index))`` each evaluation's environment.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.experiment import config as C
from gesp_evo.experiment.errors import UserError
from gesp_evo.experiment.executors import make_executor
from gesp_evo.experiment.problems import EvalTask, get_problem
from gesp_evo.experiment.registry import build_learner, build_stopper, stopper_label
from gesp_evo.experiment.store import Store
from gesp_evo.stopping import GESP, AnyOf, Stopper

log = logging.getLogger(__name__)

#: seeds of the fixed start states used for the final no-stopping re-evaluation
REEVAL_SEED_BASE = 1_000_003


def eval_seed(seed: int, generation: int, index: int) -> int:
    """The environment seed of one evaluation (independent of workers and order)."""
    ss = np.random.SeedSequence(seed, spawn_key=(1, generation, index))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def learner_rng(seed: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(0,))))


def _gesps(stopper: Stopper) -> list[GESP]:
    if isinstance(stopper, GESP):
        return [stopper]
    if isinstance(stopper, AnyOf):
        return [g for s in stopper.stoppers for g in _gesps(s)]
    return []


@dataclass
class RunSummary:
    out_dir: Path
    generations: int
    evaluations: int
    steps: int
    best_fitness: float | None
    wall_seconds: float


class _Progress:
    """A rich progress bar over the budget (silent when disabled)."""

    def __init__(self, enabled: bool, total: float | None, unit: str, description: str) -> None:
        self._bar = None
        if enabled:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
            )

            self._bar = Progress(TextColumn("{task.description}"), BarColumn(),
                                 MofNCompleteColumn(), TextColumn(unit), TimeElapsedColumn(),
                                 TextColumn("{task.fields[status]}"), transient=False)
            self._bar.start()
            self._task = self._bar.add_task(description, total=total, status="")

    def update(self, completed: float, status: str) -> None:
        if self._bar is not None:
            self._bar.update(self._task, completed=completed, status=status)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()


def run_experiment(
    cfg: C.ExperimentConfig,
    raw: dict[str, Any],
    out_dir: str | Path,
    *,
    labels: dict[str, str] | None = None,
    progress: bool = True,
    resume: bool = False,
) -> RunSummary:
    """Run (or resume) one experiment into ``out_dir/run.db``."""
    out = Path(out_dir)
    direction = cfg.direction
    task = cfg.task.model_dump(by_alias=True)
    problem = get_problem(task, direction)
    sign = 1.0 if direction == "maximize" else -1.0
    rng = learner_rng(cfg.seed)
    learner = build_learner(cfg.learner, problem.n_params, rng, direction, problem.genome_factory)
    stopper = build_stopper(cfg.stopper, problem.t_max, direction)
    label = stopper_label(cfg.stopper)

    # the executor first: a missing extra or a bad address must fail before anything is written
    executor = make_executor(cfg.executor.type, cfg.executor.workers, cfg.executor.address)
    generation = 0
    n_evals = 0
    used_steps = 0
    wall_before = 0.0
    best_fitness: float | None = None
    try:
        if resume:
            store = Store.open(out)
            ck = store.last_checkpoint()
            if ck is None:
                raise UserError(f"{store.path}: no checkpoint to resume from")
            last_gen, state = ck
            store.truncate_after(last_gen)
            learner.load_state_dict(state["learner"])
            stopper.load_state_dict(state["stopper"])
            generation, n_evals, used_steps = last_gen + 1, state["evaluations"], state["steps"]
            wall_before, best_fitness = state["wall_seconds"], state["best_fitness"]
            store.set_meta(status="running")
            log.info("resuming %s at generation %d", out, generation)
        else:
            store = Store.create(out, {
                "config": cfg.model_dump(mode="json", by_alias=True), "raw_config": raw,
                "labels": labels or {"stopper": label}, "stopper_label": label,
                "name": cfg.name, "seed": cfg.seed, "t_max": problem.t_max,
                "budget_steps": cfg.budget.steps, "direction": direction,
            })
    except BaseException:
        executor.close()
        raise

    b = cfg.budget
    if b.steps is not None:
        total, unit = b.steps, "steps"
    elif b.evaluations is not None:
        total, unit = b.evaluations, "evals"
    elif b.generations is not None:
        total, unit = b.generations, "gens"
    else:
        total, unit = b.wall_seconds, "s"
    bar = _Progress(progress, total, unit, cfg.name)
    t0 = time.perf_counter()

    def wall() -> float:
        return wall_before + time.perf_counter() - t0

    def exhausted() -> bool:
        return (
            (b.steps is not None and used_steps >= b.steps)
            or (b.evaluations is not None and n_evals >= b.evaluations)
            or (b.generations is not None and generation >= b.generations)
            or (b.wall_seconds is not None and wall() >= b.wall_seconds)
        )

    keep_curves = cfg.output.keep_curves
    need_curves = bool(_gesps(stopper))
    try:
        while not exhausted() and not getattr(learner, "done", False):
            candidates = learner.ask()
            seeds = [eval_seed(cfg.seed, generation, i) for i in range(len(candidates))]
            sync = cfg.stopper_sync or len(candidates)
            evaluations = []
            updates = []  # (index, reference changed) in submission order
            for lo in range(0, len(candidates), sync):
                frozen = stopper.frozen()
                chunk = [EvalTask(task, direction, candidates[i], frozen, seeds[i],
                                  keep_curve=need_curves or keep_curves)
                         for i in range(lo, min(lo + sync, len(candidates)))]
                for ev in executor.map(chunk):
                    before = [g.reference_final for g in _gesps(stopper)]
                    stopper.end(ev)
                    updates.append(before != [g.reference_final for g in _gesps(stopper)])
                    evaluations.append(ev)
            rows, bests, refs = [], [], []
            gen_best: tuple[int, float] | None = None
            for i, (cand, ev) in enumerate(zip(candidates, evaluations, strict=True)):
                used_steps += ev.steps
                n_evals += 1
                row: dict[str, Any] = {"idx": i, "evaluation": ev, "cum_steps": used_steps}
                ok = ev.eligible and ev.outcome != "failed" and math.isfinite(ev.fitness)
                if ok and (gen_best is None or sign * ev.fitness > sign * gen_best[1]):
                    gen_best = (i, ev.fitness)
                if ok and (best_fitness is None or sign * ev.fitness > sign * best_fitness):
                    best_fitness = float(ev.fitness)
                    bests.append({"idx": i, "cum_steps": used_steps, "fitness": ev.fitness})
                    row["genome"] = problem.to_json(cand)
                if updates[i]:
                    refs.append({"idx": i, "fitness": ev.fitness, "curve": ev.curve})
                rows.append(row)
            if gen_best is not None and "genome" not in rows[gen_best[0]]:
                rows[gen_best[0]]["genome"] = problem.to_json(candidates[gen_best[0]])
            learner.tell(candidates, evaluations)
            reevals = []
            if cfg.reevaluate.each_generation and gen_best is not None:
                ev = problem.reevaluate(candidates[gen_best[0]], REEVAL_SEED_BASE)
                reevals.append({"idx": gen_best[0], "kind": "generation_best", "episode": 0,
                                "fitness": ev.fitness, "steps": ev.steps, "outcome": ev.outcome})
            checkpoint = None
            if (generation + 1) % cfg.output.checkpoint_every == 0:
                checkpoint = {
                    "learner": learner.state_dict(), "stopper": stopper.state_dict(),
                    "evaluations": n_evals, "steps": used_steps, "wall_seconds": wall(),
                    "best_fitness": best_fitness,
                }
            store.write_generation(generation, rows, bests, refs, reevals, checkpoint,
                                   keep_curves=keep_curves)
            stopped = sum(ev.outcome == "stopped" for ev in evaluations)
            done_amount = {"steps": used_steps, "evals": n_evals, "gens": generation + 1}.get(
                unit, wall())
            bar.update(min(done_amount, total), f"gen {generation}  best {best_fitness}  "
                       f"stopped {stopped}/{len(evaluations)}")
            generation += 1
        final_rows = []
        if cfg.reevaluate.final_episodes and (bg := store.best_genome()) is not None:
            cand = problem.from_json(bg[1])
            for e in range(cfg.reevaluate.final_episodes):
                ev = problem.reevaluate(cand, REEVAL_SEED_BASE + e)
                final_rows.append({"kind": "final", "episode": e, "fitness": ev.fitness,
                                   "steps": ev.steps, "outcome": ev.outcome, "genome": bg[1]})
            store.write_generation(generation - 1, [], reevaluations=final_rows)
        store.set_meta(status="done", finished=time.time(), wall_seconds=wall(),
                       generations=generation, evaluations=n_evals, steps=used_steps)
    except BaseException:
        store.set_meta(status="interrupted")
        raise
    finally:
        bar.close()
        executor.close()
        store.close()
    return RunSummary(out, generation, n_evals, used_steps, best_fitness, wall())
