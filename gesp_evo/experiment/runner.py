"""Run one experiment: a level driven by the generation loop, with a budget, a store and a display.

A generation is cut into batches of ``stopper_sync`` evaluations (default: the whole
generation). Every candidate of a batch is evaluated against the stopper as it stood when the
batch began (a frozen copy, whatever executor runs it), then ``stopper.end`` is applied to each
evaluation in submission order. That is what makes a seed give identical results for any number
of workers; ``stopper_sync: 1`` updates GESP's reference after every evaluation, as the original
sequential experiments did. Seeds: ``gesp_evo.experiment.seeds``.

The loop itself is ``gesp_evo.experiment.loop.drive``; what a candidate is and how it is
evaluated is the level's (``FlatLevel`` in ``flat.py``, ``NestedLevel`` in ``nested.py``, both
``gesp_evo.experiment.level.Level``). This module owns what every level shares and knows
neither level's insides: the budget and the run's counters (``RunState``), the progress display,
the store (rows, bests, references, checkpoints, resume) and the executor.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gesp_evo.errors import ConfigError
from gesp_evo.evaluation import Evaluation
from gesp_evo.experiment import config as C
from gesp_evo.experiment.executors import executor_from_config
from gesp_evo.experiment.flat import SPECULATION_WINDOW, FlatLevel
from gesp_evo.experiment.given import GIVEN, describe, resolve
from gesp_evo.experiment.level import Level
from gesp_evo.experiment.loop import Generation, drive
from gesp_evo.experiment.nested import NestedLevel
from gesp_evo.experiment.progress import Progress
from gesp_evo.experiment.registry import stopper_label
from gesp_evo.experiment.seeds import REEVAL_SEED_BASE, eval_seed, learner_rng
from gesp_evo.experiment.state import FAILED_GENERATIONS_LIMIT, RunState
from gesp_evo.experiment.store import Store
from gesp_evo.stopping import STOPPED, Stopper, StopperError, sign, usable

__all__ = ["FAILED_GENERATIONS_LIMIT", "REEVAL_SEED_BASE", "SPECULATION_WINDOW", "RunSummary",
           "eval_seed", "learner_rng", "make_level", "resume_hint", "run_experiment", "run_label"]

log = logging.getLogger(__name__)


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
    #: nested runs with ``nested.audit``: steps the false-stop audit simulated, outside ``steps``
    audit_steps: int = 0
    #: nested runs with ``nested.inner_audit``: steps the inner audit simulated, outside too
    inner_audit_steps: int = 0


def run_label(cfg: C.ExperimentConfig) -> str:
    """The stopper label of a run: the evaluation stopper's, plus the body stopper's in a
    two-level nested run (``gesp+body_gesp``)."""
    label = stopper_label(cfg.stopper)
    if cfg.nested is not None and cfg.nested.body_stopper is not None:
        label += "+body_" + stopper_label(cfg.nested.body_stopper)
    return label


def make_level(cfg: C.ExperimentConfig, stopper: Stopper | None = None,
               body_stopper: Stopper | None = None,
               learner: Callable[..., Any] | None = None) -> Level:
    """The run's level: nested when the config has a ``nested:`` section, else flat."""
    if cfg.nested is not None:
        return NestedLevel(cfg, stopper, body_stopper, learner)
    if body_stopper is not None:
        raise ConfigError("body_stopper: watches a body's learning curve, so it needs a nested "
                          "run (a nested: section); a flat run has no bodies")
    return FlatLevel(cfg, stopper, learner)


def resume_hint(out: str | Path) -> str:
    """What ``gesp-evo resume`` would do with the run in ``out``, in words (for the messages
    printed when a run is interrupted)."""
    try:
        store = Store.open(out)
    except Exception:
        return f"'gesp-evo resume {out}' restarts it from the start"
    with store:
        ck = store.last_checkpoint()
    if ck is None:
        return (f"it had no checkpoint yet: 'gesp-evo resume {out}' restarts it from the start "
                "in the same directory")
    return f"'gesp-evo resume {out}' continues it after generation {ck[0]} (its last checkpoint)"


def run_experiment(
    cfg: C.ExperimentConfig | None,
    out_dir: str | Path | Mapping[str, Any],
    *legacy_out: str | Path,
    raw: dict[str, Any] | None = None,
    labels: dict[str, str] | None = None,
    progress: bool = True,
    resume: bool = False,
    stopper: Stopper | None = None,
    body_stopper: Stopper | None = None,
    learner: Callable[..., Any] | None = None,
) -> RunSummary:
    """Run (or resume) one experiment into ``out_dir/run.db``.

    Args:
        cfg: the validated experiment (``gesp_evo.experiment.load_experiment``); with
            ``resume``, None takes the one the store recorded.
        out_dir: the run's directory; ``run.db`` is created there (or continued). The older
            form ``run_experiment(cfg, raw, out_dir)`` is still accepted.
        raw: the config as the user wrote it (after overrides), kept in the store (None: the
            model's own dump).
        labels: variant labels for reports (a suite's axes); default ``{"stopper": <label>}``.
        progress: show a rich progress bar.
        resume: continue the run in ``out_dir`` after its last checkpoint (from the start,
            in the same store, when it has none).
        stopper: any ``gesp_evo.stopping.Stopper`` in place of the config's ``stopper`` (the
            library-API way to try a new stopping rule). In a nested run it cuts the inner
            evaluations, each body getting a fresh copy; it must pickle for the process and
            Ray executors.
        body_stopper: any ``Stopper`` in place of the config's ``nested.body_stopper``: it
            watches each body's learning curve (a nested run only).
        learner: a learner class, or a ``functools.partial`` of one, in place of the config's
            ``learner`` (in a nested run: the outer one); it is called with whichever of
            ``n_params``, ``rng`` (the run's), ``direction``, ``genome_factory`` and ``x0`` it
            takes.

    The store records a given ``stopper`` / ``body_stopper`` / ``learner`` as its import path
    and constructor arguments (``gesp_evo.experiment.given``), and a resume rebuilds it from
    there, never the config's in its place.

    Returns:
        The run's summary (counts, best fitness, wall time, why it ended early if it did).

    Raises:
        GespEvoError: a configuration the platform cannot run (e.g. a missing extra, a
            stopper outside its contract) or, with ``resume``, a store that is not a run's or
            a given object it cannot rebuild.
    """
    if isinstance(out_dir, Mapping):  # the older form: (cfg, raw, out_dir)
        raw, out_dir = dict(out_dir), legacy_out[0]
    out = Path(out_dir)
    passed: dict[str, Any] = {"stopper": stopper, "body_stopper": body_stopper,
                              "learner": learner}
    if resume:
        cfg, raw, passed = _resumed(cfg, raw, out, passed)
    elif cfg is None:
        raise ConfigError("run_experiment: cfg is None; a new run needs its config")
    if raw is None:
        raw = cfg.model_dump(mode="json", by_alias=True)
    return _run(cfg, raw, out, labels, progress, resume, passed)


def _resumed(cfg: C.ExperimentConfig | None, raw: dict[str, Any] | None, out: Path,
             passed: dict[str, Any]
             ) -> tuple[C.ExperimentConfig, dict[str, Any], dict[str, Any]]:
    """What a resumed run continues with: its config (the store's, unless given) and the
    objects it was given from Python, rebuilt or checked (nothing is written here)."""
    with Store.open(out) as store:
        meta = store.meta()
    if cfg is None:
        raw = meta.get("raw_config") if raw is None else raw
        cfg = C.validate_experiment(raw or {}, str(out))
    objects = resolve(meta.get("given") or {}, passed, out)
    raw = raw if raw is not None else dict(meta.get("raw_config") or {})
    return cfg, raw, {key: objects.get(key) for key in GIVEN}


def _run(cfg: C.ExperimentConfig, raw: dict[str, Any], out: Path,
         labels: dict[str, str] | None, progress: bool, resume: bool,
         passed: dict[str, Any]) -> RunSummary:
    stopper, body_stopper = passed["stopper"], passed["body_stopper"]
    level = make_level(cfg, stopper, body_stopper, passed["learner"])
    label = "standard" if cfg.output.shadow else run_label(cfg) if stopper is None else stopper.name
    if body_stopper is not None:
        label = label.split("+body_")[0] + "+body_" + body_stopper.name
    given = {key: describe(obj) for key, obj in passed.items() if obj is not None}
    # the executor first: a missing extra or a bad address must fail before anything is written
    executor = executor_from_config(cfg.executor)
    try:
        store, state = _open(cfg, raw, out, level, labels or {"stopper": label}, label,
                             resume, given)
    except BaseException:
        executor.close()
        raise
    run = _Run(cfg, level, store, state, Progress(progress, cfg.budget, cfg.name,
                                                  bodies=level.bodies))
    try:
        level.attach(store, executor, run.body_done)
        level.prepare(state.generation)
        state.generation = drive(level.learner, level.stopper, level.make_task, level.evaluate,
                                 exhausted=lambda: state.exhausted(cfg.budget),
                                 on_generation=run.record, start_generation=state.generation,
                                 sync=level.sync, speculator=level.speculator)
        speculative_steps = run.finish()
    except BaseException:
        store.set_meta(status="interrupted")
        raise
    finally:
        run.bar.close()
        executor.close()
        store.close()
    return RunSummary(out, state.generation, state.evaluations, state.steps,
                      state.best_fitness, state.wall(), run.stop_reason,
                      speculative_steps=speculative_steps, audit_steps=level.audit_steps,
                      inner_audit_steps=level.inner_audit_steps)


def _open(cfg: C.ExperimentConfig, raw: dict[str, Any], out: Path, level: Level,
          labels: dict[str, str], label: str, resume: bool, given: dict[str, Any]
          ) -> tuple[Store, RunState]:
    """The run's store, new or resumed, and the state it continues from."""
    if not resume:
        meta = {
            "config": cfg.model_dump(mode="json", by_alias=True), "raw_config": raw,
            "labels": labels, "stopper_label": label,
            "name": cfg.name, "seed": cfg.seed, "t_max": level.problem.t_max,
            "budget_steps": cfg.budget.steps, "direction": cfg.direction,
            "nested": cfg.nested is not None, "shadow": cfg.output.shadow,
        }
        if given:  # what the run was given from Python, to rebuild it at resume
            meta["given"] = given
        return Store.create(out, meta), RunState()
    store = Store.open(out)
    try:
        store.claim()  # one writer: before reading what to continue from
    except BaseException:
        store.close()
        raise
    ck = store.last_checkpoint()
    if ck is None:  # killed inside the first checkpointed stretch: start over, same store
        store.truncate_after(-1)
        log.info("resuming %s from the start (no checkpoint yet)", out)
        state = RunState()
    else:
        last_gen, saved = ck
        store.truncate_after(last_gen)
        level.learner.load_state_dict(saved["learner"])
        level.stopper.load_state_dict(saved["stopper"])
        level.restore(saved)
        state = RunState.from_checkpoint(last_gen, saved)
        log.info("resuming %s at generation %d", out, state.generation)
    store.set_meta(status="running")
    return store, state


def _reevaluate(problem: Any, cand: Any, seed: int, direction: str) -> Evaluation:
    """A no-stopping re-evaluation that raised is a failed re-evaluation, not a crashed run."""
    try:
        return problem.reevaluate(cand, seed)
    except StopperError:
        raise
    except Exception as exc:
        return Evaluation.failed(f"{type(exc).__name__}: {exc}", direction)


class _Run:
    """One session of a run: what ``drive`` calls back into after every generation."""

    def __init__(self, cfg: C.ExperimentConfig, level: Level, store: Store, state: RunState,
                 bar: Progress) -> None:
        self.cfg, self.level, self.store, self.state, self.bar = cfg, level, store, state, bar
        self.sign = sign(cfg.direction)
        self.stop_reason: str | None = None
        #: re-evaluations done in this session, by (stored genome, seed); see ``reevaluated``
        self.reevals: dict[tuple[str, int], Evaluation] = {}

    def reevaluated(self, genome: Any, seed: int) -> Evaluation:
        """The no-stopping re-evaluation of a stored genome from ``seed``, done once per genome.

        Why: a generation's best is often a genome some earlier generation's best already was
        (an unchanged elite, a mutation that changed nothing), and a re-evaluation is a pure
        function of the genome and its seed (the determinism contract of ``Problem``), so its
        result is reused rather than simulated again (in one measured quickstart run, 45 of
        106 generation bests were distinct). The stored rows are the same either way; a
        failed re-evaluation is not kept, so it is tried again.
        """
        key = (json.dumps(genome, sort_keys=True), seed)
        ev = self.reevals.get(key)
        if ev is None:
            ev = _reevaluate(self.level.problem, self.level.problem.from_json(genome), seed,
                             self.cfg.direction)
            if ev.error is None:
                self.reevals[key] = ev
        return ev

    def body_done(self, ev: Evaluation) -> None:
        self.bar.body_done(ev, self.state)

    def rows(self, gen: Generation) -> tuple[list[dict[str, Any]], list[dict[str, Any]],
                                             list[dict[str, Any]], int | None]:
        """The generation's store rows, its new bests and references, and its best row."""
        state, level = self.state, self.level
        rows, bests, refs = [], [], []
        gen_best: tuple[int, float] | None = None
        for i, (cand, ev) in enumerate(zip(gen.candidates, gen.evaluations, strict=True)):
            state.count(ev)
            row: dict[str, Any] = {"idx": i, "evaluation": ev, "cum_steps": state.steps}
            level.row(i, cand, ev, row)
            ok = usable(ev)
            if ok and (gen_best is None or self.sign * ev.fitness > self.sign * gen_best[1]):
                gen_best = (i, ev.fitness)
            if ok and state.improves(ev.fitness, self.sign):
                state.best_fitness = float(ev.fitness)
                bests.append({"idx": i, "cum_steps": state.steps, "fitness": ev.fitness})
                row["genome"] = level.stored(cand, ev)
            if gen.reference_changed[i]:
                refs.append({"idx": i, "fitness": ev.fitness, "curve": ev.curve})
            rows.append(row)
        if gen_best is not None and "genome" not in rows[gen_best[0]]:
            i = gen_best[0]
            rows[i]["genome"] = level.stored(gen.candidates[i], gen.evaluations[i])
        return rows, bests, refs, None if gen_best is None else gen_best[0]

    def record(self, gen: Generation) -> None:
        """Store one generation (rows, bests, references, re-evaluation, checkpoint)."""
        cfg, state, level = self.cfg, self.state, self.level
        rows, bests, refs, best_i = self.rows(gen)
        reevals = []
        if cfg.reevaluate.each_generation and best_i is not None:
            ev = self.reevaluated(rows[best_i]["genome"], REEVAL_SEED_BASE)
            reevals.append({"idx": best_i, "kind": "generation_best", "episode": 0,
                            "fitness": ev.fitness, "steps": ev.steps, "outcome": ev.outcome})
        if state.note_failures(gen.evaluations):
            errors = {ev.error for ev in gen.evaluations if ev.error}
            log.warning("every evaluation failed in %d generations in a row; ending the run "
                        "(first error: %s)", state.failed_streak, next(iter(sorted(errors)), None))
        checkpoint = None
        if (gen.index + 1) % cfg.output.checkpoint_every == 0:
            checkpoint = state.checkpoint(level.learner.state_dict(), level.stopper.state_dict(),
                                          level.checkpoint_extra())
        self.store.write_generation(gen.index, rows, bests, refs, reevals, checkpoint,
                                    keep_curves=cfg.output.keep_curves or level.keep_curves,
                                    full_curves=cfg.output.shadow)
        state.generation = gen.index + 1
        level.prepare(state.generation)
        stopped = sum(ev.outcome == STOPPED for ev in gen.evaluations)
        self.bar.generation(state, len(gen.evaluations),
                            f"gen {gen.index}  best {state.best_fitness}  "
                            f"{level.stopped_label} {stopped}/{len(gen.evaluations)}")

    def finish(self) -> int:
        """After the loop: the level's last phase, the final re-evaluations, the run's meta."""
        cfg, state, store = self.cfg, self.state, self.store
        speculative_steps = self.level.finish(state)
        final_rows = []
        if cfg.reevaluate.final_episodes and (bg := store.best_genome()) is not None:
            for e in range(cfg.reevaluate.final_episodes):
                ev = self.reevaluated(bg[1], REEVAL_SEED_BASE + e)
                final_rows.append({"kind": "final", "episode": e, "fitness": ev.fitness,
                                   "steps": ev.steps, "outcome": ev.outcome, "genome": bg[1]})
            store.write_generation(state.generation - 1, [], reevaluations=final_rows)
        if state.failing:
            self.stop_reason = (f"every evaluation failed in {state.failed_streak} generations "
                                "in a row")
        store.set_meta(status="done", finished=time.time(), wall_seconds=state.wall(),
                       generations=state.generation, evaluations=state.evaluations,
                       steps=state.steps, stop_reason=self.stop_reason)
        return speculative_steps
