"""The experiment loop: ask a generation, evaluate it under a frozen stopper, tell the results.

A generation is cut into batches of ``stopper_sync`` evaluations (default: the whole
generation). Every candidate of a batch is evaluated against the stopper as it stood when the
batch began (a frozen copy, whatever executor runs it), then ``stopper.end`` is applied to each
evaluation in submission order. That is what makes a seed give identical results for any number
of workers; ``stopper_sync: 1`` updates GESP's reference after every evaluation, as the original
sequential experiments did. Seeds: ``SeedSequence(seed, spawn_key=(0,))`` drives the learner and
``SeedSequence(seed, spawn_key=(1, generation, index))`` each evaluation's environment.

The loop itself is ``gesp_evo.experiment.loop.drive``; this module adds the store, the budget,
progress and resume around it. A nested run (``nested:`` in the config) drives the same loop over
body genomes, each "evaluation" being a body's whole inner run (``gesp_evo.experiment.nested``);
finished bodies are staged in the store at once, so a run killed mid-generation re-runs only the
bodies that had not finished.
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
from gesp_evo.experiment.executors import make_executor
from gesp_evo.experiment.loop import Generation, drive, gesps
from gesp_evo.experiment.nested import (
    INNER_ROOT,
    RETRAIN_ROOT,
    BodyTask,
    evaluation_from_json,
    evaluation_to_json,
)
from gesp_evo.experiment.problems import EvalTask, get_problem
from gesp_evo.experiment.registry import build_learner, build_stopper, stopper_label
from gesp_evo.experiment.speculative import Speculator, check_replayable
from gesp_evo.experiment.store import Store
from gesp_evo.stopping import NeverStop, Stopper

log = logging.getLogger(__name__)

#: seeds of the fixed start states used for the final no-stopping re-evaluation
REEVAL_SEED_BASE = 1_000_003

#: a run ends (cleanly, status ``done``) after this many generations in a row in which every
#: evaluation failed: nothing is being learned, and failures that simulate no step would never
#: evaluations dispatched and not yet replayed per worker, by default (executor.window)
SPECULATION_WINDOW = 8
#: spend a step budget
FAILED_GENERATIONS_LIMIT = 3


def eval_seed(seed: int, generation: int, index: int) -> int:
    """The environment seed of one evaluation (independent of workers and order)."""
    ss = np.random.SeedSequence(seed, spawn_key=(1, generation, index))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def learner_rng(seed: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(0,))))


@dataclass
class RunSummary:
    out_dir: Path
    generations: int
    evaluations: int
    steps: int
    best_fitness: float | None
    wall_seconds: float
    #: why the run ended before its budget, if it did (e.g. every evaluation failing)
    stop_reason: str | None = None
    #: speculative parallel runs: steps simulated beyond ``steps`` (cut tails, re-runs)
    speculative_steps: int = 0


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


def run_label(cfg: C.ExperimentConfig) -> str:
    """The stopper label of a run: the evaluation stopper's, plus the body stopper's in a
    two-level nested run (``gesp+body_gesp``)."""
    label = stopper_label(cfg.stopper)
    if cfg.nested is not None and cfg.nested.body_stopper is not None:
        label += "+body_" + stopper_label(cfg.nested.body_stopper)
    return label


def _reevaluate(problem: Any, cand: Any, seed: int, direction: str) -> Any:
    """A no-stopping re-evaluation that raised is a failed re-evaluation, not a crashed run."""
    from gesp_evo.experiment.problems import failed_evaluation
    from gesp_evo.stopping import StopperError

    try:
        return problem.reevaluate(cand, seed)
    except StopperError:
        raise
    except Exception as exc:
        return failed_evaluation(EvalTask({}, direction, cand, None, seed, keep_curve=False),
                                 f"{type(exc).__name__}: {exc}")


def resume_hint(out: str | Path) -> str:
    """What ``gesp-evo resume`` would do with the run in ``out``, in words (for the messages
    printed when a run is interrupted)."""
    try:
        store = Store.open(out)
    except Exception:
        return f"'gesp-evo resume {out}' restarts it from the start"
    try:
        ck = store.last_checkpoint()
    finally:
        store.close()
    if ck is None:
        return (f"it had no checkpoint yet: 'gesp-evo resume {out}' restarts it from the start "
                "in the same directory")
    return f"'gesp-evo resume {out}' continues it after generation {ck[0]} (its last checkpoint)"


def _body_key(genome: Any) -> str:
    import json

    return json.dumps(genome.to_dict(), sort_keys=True)


def run_experiment(
    cfg: C.ExperimentConfig,
    raw: dict[str, Any],
    out_dir: str | Path,
    *,
    labels: dict[str, str] | None = None,
    progress: bool = True,
    resume: bool = False,
    stopper: Stopper | None = None,
) -> RunSummary:
    """Run (or resume) one experiment into ``out_dir/run.db``.

    ``stopper`` replaces the config's ``stopper`` with an object of your own (any
    ``gesp_evo.stopping.Stopper``): the library-API way to try a new stopping rule. In a nested
    run it cuts the inner evaluations, each body getting a fresh copy; it must pickle for the
    process and Ray executors.
    """
    custom = stopper
    out = Path(out_dir)
    direction = cfg.direction
    task = cfg.task.model_dump(by_alias=True)
    problem = get_problem(task, direction)
    sign = 1.0 if direction == "maximize" else -1.0
    rng = learner_rng(cfg.seed)
    nested = cfg.nested
    if nested is None:
        learner = build_learner(cfg.learner, problem.n_params, rng, direction,
                                problem.genome_factory)
        stopper = custom if custom is not None else build_stopper(cfg.stopper, problem.t_max,
                                                                  direction)
        if cfg.output.shadow:  # never stop; the configured stopper is replayed offline
            stopper = NeverStop(direction)
    else:
        learner = build_learner(cfg.learner, None, rng, direction, problem.genome_factory)
        stopper = (NeverStop(direction) if nested.body_stopper is None else
                   build_stopper(nested.body_stopper, int(nested.budget.evaluations or 0),
                                 direction))
    label = run_label(cfg) if custom is None else custom.name
    if cfg.output.shadow:
        label = "standard"  # what it ran: every evaluation to the end

    # the executor first: a missing extra or a bad address must fail before anything is written
    executor = make_executor(cfg.executor.type, cfg.executor.workers, cfg.executor.address)
    generation = 0
    n_evals = 0
    used_steps = 0
    wall_before = 0.0
    best_fitness: float | None = None
    spec_before: dict[str, Any] = {}
    failed_streak = 0
    try:
        if resume:
            store = Store.open(out)
            ck = store.last_checkpoint()
            if ck is None:  # killed inside the first checkpointed stretch: start over, same store
                store.truncate_after(-1)
                log.info("resuming %s from the start (no checkpoint yet)", out)
            else:
                last_gen, state = ck
                store.truncate_after(last_gen)
                learner.load_state_dict(state["learner"])
                stopper.load_state_dict(state["stopper"])
                generation, n_evals, used_steps = last_gen + 1, state["evaluations"], state["steps"]
                wall_before, best_fitness = state["wall_seconds"], state["best_fitness"]
                spec_before = state.get("speculation") or {}
                failed_streak = int(state.get("failed_streak", 0))
                log.info("resuming %s at generation %d", out, generation)
            store.set_meta(status="running")
        else:
            store = Store.create(out, {
                "config": cfg.model_dump(mode="json", by_alias=True), "raw_config": raw,
                "labels": labels or {"stopper": label}, "stopper_label": label,
                "name": cfg.name, "seed": cfg.seed, "t_max": problem.t_max,
                "budget_steps": cfg.budget.steps, "direction": direction,
                "nested": nested is not None, "shadow": cfg.output.shadow,
            })
    except BaseException:
        executor.close()
        raise

    b = cfg.budget
    total: float
    if b.steps is not None:
        total, unit = b.steps, "steps"
    elif b.evaluations is not None:
        total, unit = b.evaluations, "evals"
    elif b.generations is not None:
        total, unit = b.generations, "gens"
    else:  # the config guarantees one limit is set
        total, unit = float(b.wall_seconds or 0.0), "s"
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
            or failed_streak >= FAILED_GENERATIONS_LIMIT
        )

    keep_curves = cfg.output.keep_curves
    sync: int | None
    speculator: Speculator | None = None
    speculative_steps = 0  # beyond the sequential run's steps (speculative runs)
    if nested is None:
        need_curves = bool(gesps(stopper)) or keep_curves or cfg.output.shadow

        # one worker (a serial executor) already runs the sequential order: nothing to speculate
        speculative = cfg.executor.speculative and executor.workers > 1
        if speculative:
            check_replayable(stopper)
            need_curves = True
            speculator = Speculator(executor.submit,
                                    cfg.executor.window or SPECULATION_WINDOW * cfg.executor.workers,
                                    cfg.executor.workers)
            speculator.stats.simulated_steps = int(spec_before.get("simulated_steps", 0))
            speculator.stats.cuts = int(spec_before.get("cuts", 0))
            speculator.stats.reruns = int(spec_before.get("reruns", 0))

        def make_task(cand: Any, frozen: Stopper, g: int, i: int) -> Any:
            return EvalTask(task, direction, cand, frozen, eval_seed(cfg.seed, g, i),
                            keep_curve=need_curves, trace=speculative)

        evaluate: Any = executor.map
        sync = cfg.stopper_sync
    else:
        nested_data = nested.model_dump(mode="json", by_alias=True)
        stopper_data: Any = (custom if custom is not None else
                             cfg.stopper.model_dump(mode="json", by_alias=True))
        two_level = nested.body_stopper is not None
        #: body key -> (joint paths, best controller): where a child body's controller starts
        controllers: dict[str, tuple[Any, list[float]]] = {}
        if nested.init == "inherit":
            for row in store.bodies():
                if row["controller"] is not None:
                    g = problem.from_json({"genome": row["genome"]})
                    controllers[_body_key(g)] = (row["genome"], row["controller"])

        #: body type -> (fitness, controller): the best learned controller per body type
        #: (``init: archive``), updated after each outer generation in submission order
        archive: dict[Any, tuple[float, list[float]]] = {}

        def to_archive(cand: Any, fitness: float, eligible: bool, outcome: str,
                       controller: list[float] | None) -> None:
            if (nested.init != "archive" or controller is None or not eligible
                    or outcome == "failed" or not math.isfinite(fitness)):
                return
            key = problem.body_type(problem.decode_body(cand))
            held = archive.get(key)
            if held is None or sign * fitness > sign * held[0]:
                archive[key] = (float(fitness), list(controller))

        if nested.init == "archive":
            for row in store.bodies():
                to_archive(problem.from_json({"genome": row["genome"]}), row["fitness"],
                           row["eligible"], row["outcome"], row["controller"])

        def inherited(cand: Any, i: int) -> list[float] | None:
            if nested.init == "archive":
                try:
                    held = archive.get(problem.body_type(problem.decode_body(cand)))
                except Exception:  # a body that cannot be built fails in its own task
                    return None
                return None if held is None else list(held[1])
            if nested.init != "inherit":
                return None
            parent = learner.parent_of(i)
            if parent is None:
                return None
            found = controllers.get(_body_key(parent))
            if found is None:
                return None
            parent_space = problem.controller_space(problem.decode_body(parent))
            child_space = problem.controller_space(problem.decode_body(cand))
            start = problem.inherit_controller(parent_space, np.asarray(found[1], dtype=float),
                                               child_space)
            return [float(v) for v in start]

        def make_task(cand: Any, frozen: Stopper, g: int, i: int) -> Any:
            return BodyTask(task, direction, cand, nested_data, stopper_data,
                            frozen if two_level else None, cfg.seed, (INNER_ROOT, g, i),
                            init=inherited(cand, i), sync=cfg.stopper_sync)

        def evaluate(tasks: list[BodyTask]) -> list[Any]:
            g = tasks[0].key[1]
            staged = store.staged_bodies(g)
            results: dict[int, Any] = {}
            todo = []
            for k, t in enumerate(tasks):
                if t.key[2] in staged:
                    results[k] = evaluation_from_json(staged[t.key[2]])
                else:
                    todo.append(k)
            for j, ev in executor.completed([tasks[k] for k in todo]):
                k = todo[j]
                text = evaluation_to_json(ev)
                store.stage_body(g, tasks[k].key[2], text)
                results[k] = evaluation_from_json(text)  # one path for fresh and staged bodies
            return [results[k] for k in range(len(tasks))]

        sync = nested.body_stopper_sync

    def stored(cand: Any, ev: Any) -> Any:
        """The JSON kept for a candidate: a nested body carries its learned controller."""
        if nested is not None and ev.extra.get("controller") is not None:
            from gesp_evo.experiment.problems_modular2d import ControlledBody

            return problem.to_json(ControlledBody(cand, tuple(ev.extra["controller"])))
        return problem.to_json(cand)

    def on_generation(gen: Generation) -> None:
        nonlocal used_steps, n_evals, best_fitness, generation, failed_streak
        rows, bests, refs = [], [], []
        gen_best: tuple[int, float] | None = None
        for i, (cand, ev) in enumerate(zip(gen.candidates, gen.evaluations, strict=True)):
            used_steps += ev.steps
            n_evals += 1
            row: dict[str, Any] = {"idx": i, "evaluation": ev, "cum_steps": used_steps}
            if nested is not None:
                row["body"] = {"genome": cand.to_dict()}
                if ev.extra.get("controller") is not None:
                    controllers[_body_key(cand)] = (cand.to_dict(), ev.extra["controller"])
                to_archive(cand, ev.fitness, ev.eligible, ev.outcome, ev.extra.get("controller"))
            ok = ev.eligible and ev.outcome != "failed" and math.isfinite(ev.fitness)
            if ok and (gen_best is None or sign * ev.fitness > sign * gen_best[1]):
                gen_best = (i, ev.fitness)
            if ok and (best_fitness is None or sign * ev.fitness > sign * best_fitness):
                best_fitness = float(ev.fitness)
                bests.append({"idx": i, "cum_steps": used_steps, "fitness": ev.fitness})
                row["genome"] = stored(cand, ev)
            if gen.reference_changed[i]:
                refs.append({"idx": i, "fitness": ev.fitness, "curve": ev.curve})
            rows.append(row)
        if gen_best is not None and "genome" not in rows[gen_best[0]]:
            i = gen_best[0]
            rows[i]["genome"] = stored(gen.candidates[i], gen.evaluations[i])
        reevals = []
        if cfg.reevaluate.each_generation and gen_best is not None:
            i = gen_best[0]
            cand = problem.from_json(rows[i]["genome"])
            ev = _reevaluate(problem, cand, REEVAL_SEED_BASE, direction)
            reevals.append({"idx": i, "kind": "generation_best", "episode": 0,
                            "fitness": ev.fitness, "steps": ev.steps, "outcome": ev.outcome})
        if gen.evaluations and all(ev.outcome == "failed" for ev in gen.evaluations):
            failed_streak += 1
            if failed_streak == FAILED_GENERATIONS_LIMIT:
                errors = {ev.error for ev in gen.evaluations if ev.error}
                log.warning("every evaluation failed in %d generations in a row; ending the run "
                            "(first error: %s)", failed_streak, next(iter(sorted(errors)), None))
        else:
            failed_streak = 0
        checkpoint = None
        if (gen.index + 1) % cfg.output.checkpoint_every == 0:
            checkpoint = {
                "learner": learner.state_dict(), "stopper": stopper.state_dict(),
                "evaluations": n_evals, "steps": used_steps, "wall_seconds": wall(),
                "best_fitness": best_fitness, "failed_streak": failed_streak,
            }
            if speculator is not None:
                checkpoint["speculation"] = vars(speculator.stats).copy()
        store.write_generation(gen.index, rows, bests, refs, reevals, checkpoint,
                               keep_curves=keep_curves or nested is not None,
                               full_curves=cfg.output.shadow)
        stopped = sum(ev.outcome == "stopped" for ev in gen.evaluations)
        generation = gen.index + 1
        done_amount = {"steps": used_steps, "evals": n_evals, "gens": generation}.get(unit, wall())
        what = "bodies stopped" if nested is not None else "stopped"
        bar.update(min(done_amount, total), f"gen {gen.index}  best {best_fitness}  "
                   f"{what} {stopped}/{len(gen.evaluations)}")

    try:
        generation = drive(learner, stopper, make_task, evaluate, exhausted=exhausted,
                           on_generation=on_generation, start_generation=generation, sync=sync,
                           speculator=speculator)
        if speculator is not None:
            st = speculator.stats
            speculative_steps = st.simulated_steps - used_steps
            store.set_meta(speculation={"simulated_steps": st.simulated_steps, "cuts": st.cuts,
                                        "reruns": st.reruns,
                                        "speculative_steps": speculative_steps})
        if nested is not None and nested.retrain is not None and not store.retrain():
            store.write_retrain(_retrain(cfg, task, store, executor, sign))
        final_rows = []
        if cfg.reevaluate.final_episodes and (bg := store.best_genome()) is not None:
            cand = problem.from_json(bg[1])
            for e in range(cfg.reevaluate.final_episodes):
                ev = _reevaluate(problem, cand, REEVAL_SEED_BASE + e, direction)
                final_rows.append({"kind": "final", "episode": e, "fitness": ev.fitness,
                                   "steps": ev.steps, "outcome": ev.outcome, "genome": bg[1]})
            store.write_generation(generation - 1, [], reevaluations=final_rows)
        stop_reason = (f"every evaluation failed in {failed_streak} generations in a row"
                       if failed_streak >= FAILED_GENERATIONS_LIMIT else None)
        store.set_meta(status="done", finished=time.time(), wall_seconds=wall(),
                       generations=generation, evaluations=n_evals, steps=used_steps,
                       stop_reason=stop_reason)
    except BaseException:
        store.set_meta(status="interrupted")
        raise
    finally:
        bar.close()
        executor.close()
        store.close()
    return RunSummary(out, generation, n_evals, used_steps, best_fitness, wall(), stop_reason,
                      speculative_steps=speculative_steps)


def _retrain(cfg: C.ExperimentConfig, task: dict[str, Any], store: Store, executor: Any,
             sign: float) -> list[dict[str, Any]]:
    """Two-phase option: learn the best bodies again, longer and with no stopping."""
    from gesp_evo.encodings import genome_from_dict

    nested = cfg.nested
    assert nested is not None and nested.retrain is not None
    bodies = [b for b in store.bodies()
              if b["eligible"] and b["outcome"] != "failed" and math.isfinite(b["fitness"])]
    bodies.sort(key=lambda b: (-sign * b["fitness"], b["evaluation_id"]))
    chosen = bodies[: nested.retrain.best]
    phase2 = nested.model_copy(update={
        "budget": C.InnerBudgetConfig(evaluations=nested.retrain.evaluations),
        "body_stopper": None, "retrain": None,
    }).model_dump(mode="json", by_alias=True)
    never = {"type": "never"}
    tasks = [BodyTask(task, cfg.direction, genome_from_dict(b["genome"]), phase2, never, None,
                      cfg.seed, (RETRAIN_ROOT, rank), sync=cfg.stopper_sync)
             for rank, b in enumerate(chosen)]
    rows = []
    for rank, (b, ev) in enumerate(zip(chosen, executor.map(tasks), strict=True)):
        rows.append({"rank": rank, "evaluation_id": b["evaluation_id"], "first_fitness": b["fitness"],
                     "fitness": ev.fitness, "steps": ev.steps,
                     "inner_evaluations": ev.extra.get("inner_evaluations", 0),
                     "controller": ev.extra.get("controller"), "learning_curve": ev.curve})
    return rows
