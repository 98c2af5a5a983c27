"""Nested morphology evolution: a body's evaluation is a whole inner run of the generation loop.

The outer loop evolves body genomes; for each body a fresh inner learner (CMA-ES, (mu+lambda),
NIPES, ...) learns a controller vector sized by that body, every inner evaluation under its own
stopper (GESP with a fresh reference per body, a task stopper, or none). The inner run is
``gesp_evo.experiment.loop.drive``, the same function the flat experiment runs.

Two-level stopping: the outer stopper watches the body's *learning curve*, ``t`` = inner
evaluation index (1-based) and ``f`` = best eligible inner fitness so far, through the ordinary
stopper contract (``begin``/``report``/``end``). GESP there halts the learning of a body that
falls behind the best body's learning curve; a body so halted is ineligible (Modification 1), so
it is never the best body and never the outer reference.

One body's learning (its task and its inner run) is ``gesp_evo.experiment.body_learning``;
``NestedLevel``, here, is the outer level as the runner sees it (``gesp_evo.experiment.level``): the
task maker (one ``BodyTask`` per body, its first controller inherited or from the archive), the
evaluator (finished bodies staged in the store at once, so a killed run re-runs only the bodies
that had not finished), the per-row hook and the two-phase retraining. Seeds come from
``gesp_evo.experiment.seeds`` (``body_key``): nothing depends on which worker runs a body.

The audits (docs/stopping.md): ``nested.audit`` learns every k-th halted body on in shadow, here
in the main process; ``nested.inner_audit`` runs one in k stopped inner evaluations on, in the
body's worker (``body_learning``), and its rows reach the store from here. A risk budget
(``risk:`` on the inner or the body stopper) sets its knob in ``prepare``, before each outer
generation, from those audits (``gesp_evo.stopping.risk``).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from gesp_evo.evaluation import Evaluation
from gesp_evo.evolvers.base import HasLineage
from gesp_evo.experiment import config as C
from gesp_evo.experiment import seeds
from gesp_evo.experiment.body_learning import (
    BodyTask,
    evaluation_from_json,
    evaluation_to_json,
)
from gesp_evo.experiment.problems import ControlledBody, get_problem
from gesp_evo.experiment.registry import (
    build_body_stopper,
    build_learner,
    construct_learner,
)
from gesp_evo.experiment.speculative import Speculator
from gesp_evo.experiment.state import RunState
from gesp_evo.stopping import (
    STOPPED,
    NeverStop,
    Stopper,
    usable,
)
from gesp_evo.stopping import sign as direction_sign
from gesp_evo.stopping.base import Scored
from gesp_evo.stopping.calibrated import Calibrated
from gesp_evo.stopping.risk import Ladder, false_stop, replay


class NestedLevel:
    """The outer level of a nested run: bodies are the candidates, a body's inner run is its
    evaluation (see the module docstring). The runner calls ``attach`` once the store and the
    executor exist, then drives the loop with this object's parts."""

    #: the store keeps every body's learning curve
    keep_curves = True
    #: what the progress display calls a stopped candidate
    stopped_label = "bodies stopped"
    bodies = True
    #: bodies run where they are sent: nothing to speculate
    speculator: Speculator | None = None

    def __init__(self, cfg: C.ExperimentConfig, custom: Stopper | None = None,
                 custom_body: Stopper | None = None,
                 learner: Callable[..., Any] | None = None) -> None:
        assert cfg.nested is not None
        self.cfg, self.nested = cfg, cfg.nested
        self.sign = direction_sign(cfg.direction)
        self.task = cfg.task
        self.problem = get_problem(self.task, cfg.direction)
        self.learner = (  # the outer learner: the config's, or the caller's factory
            build_learner(cfg.learner, None, seeds.learner_rng(cfg.seed), cfg.direction,
                          self.problem.genome_factory) if learner is None else
            construct_learner(learner, None, seeds.learner_rng(cfg.seed), cfg.direction,
                              self.problem.genome_factory))
        body_stopper = self.nested.body_stopper
        #: a body's inner step limit under ``nested.budget.share`` (None: none)
        self.step_limit = self.nested.share_steps(cfg.budget.steps)
        #: two-level stopping: a body stopper (the config's, or the caller's own object)
        self.two_level = custom_body is not None or body_stopper is not None
        #: the risk budgets (docs/stopping.md): per level, the config whose knob moves, its
        #: risk and ladder; the audits' (generation, false stop) pairs the controller counts
        self.risk: dict[str, tuple[Any, Ladder, float]] = {}
        self.flags: dict[str, list[tuple[int, bool]]] = {"inner": [], "body": []}
        self.pending_risk: dict[int, list[dict[str, Any]]] = {}
        for level, model in (("inner", None if custom else cfg.stopper),
                             ("body", None if custom_body else body_stopper)):
            if model is not None and (budget := C.risk_budget(model)) is not None:
                self.risk[level] = (model, *budget)
        self.stopper: Stopper = (
            custom_body if custom_body is not None else NeverStop(cfg.direction)
            if body_stopper is None else
            build_body_stopper(body_stopper, int(self.nested.budget.evaluations or 0),
                               cfg.direction))
        #: the false-stop audit: bodies halted so far (submission order), the best usable body
        #: fitness of the batches before the current one, the audits' own steps (never counted
        #: in the run's budget)
        self.halted = 0
        self.best_known: float | None = None
        self.audit_steps = 0
        #: the inner false-stop audit's steps (outside the budget too)
        self.inner_audit_steps = 0
        #: the inner evaluations' stopper: the config's, or the caller's own object
        self.inner_stopper: Any = custom if custom is not None else cfg.stopper
        self.sync = self.nested.body_stopper_sync
        #: body key -> (genome, best controller): where a child body's controller starts
        self.controllers: dict[str, tuple[Any, list[float]]] = {}
        #: body type -> (fitness, controller): the best learned controller per body type
        #: (``init: archive``), updated after each outer generation in submission order
        self.archive: dict[Any, tuple[float, list[float]]] = {}

    def restore(self, state: dict[str, Any]) -> None:
        """Nothing of a checkpoint is the nested level's own: it rebuilds from the store."""

    def checkpoint_extra(self) -> dict[str, Any]:
        return {}

    def attach(self, store: Any, executor: Any, on_body: Callable[[Evaluation], None]) -> None:
        """The store (staged bodies, and the controllers learned before a resume) and the
        executor the bodies run on; ``on_body`` sees each body as it finishes."""
        self.store, self.executor, self.on_body = store, executor, on_body
        if self.nested.audit is not None:  # a resumed run continues the audit's counts
            for b in store.bodies():
                self.halted += b.outcome == STOPPED
                self._note_best(b)
            self.audit_steps = sum(a.steps for a in store.audits())
        if self.nested.inner_audit is not None:
            self.inner_audit_steps = sum(a.steps for a in store.inner_audits())
        self._note_flags("inner", store.inner_audits())
        self._note_flags("body", store.audits())
        for row in store.bodies() if self.nested.init != "random" else []:
            genome = self.problem.from_json({"genome": row.genome})
            if self.nested.init == "inherit" and row.controller is not None:
                self.controllers[_body_key(genome)] = (row.genome, row.controller)
            self._to_archive(genome, row, row.controller)

    # -- the risk budget ----------------------------------------------------------------------
    def _note_flags(self, level: str, audits: Sequence[Any]) -> None:
        """Count audits (store rows or their dicts) for the risk controller of ``level``."""
        if level not in self.risk:
            return
        for a in audits:
            flag = false_stop(a["fitness"], a["best_known"], self.cfg.direction)
            if flag is not None:
                self.flags[level].append((int(a["generation"]), flag))

    def prepare(self, generation: int) -> None:
        """Before outer generation ``generation`` (main process, submission order): each risk
        budget's setting, replayed from every audit of the generations before it
        (``gesp_evo.stopping.risk.replay``), frozen for the whole generation."""
        rows = []
        for level, (cfg, ladder, risk) in self.risk.items():
            step = replay(ladder, risk, self.flags[level], generation + 1)[-1]
            value = ladder.setting(step.index)
            if level == "inner":
                self.inner_stopper = C.at_setting(cfg, value)
            else:
                assert isinstance(self.stopper, Calibrated)
                self.stopper.retune(value)
            rows.append({"generation": generation, "level": level, "knob": ladder.knob,
                         "setting": float(value), "audits": step.audits,
                         "false_stops": step.false_stops})
        if rows:
            self.pending_risk = {generation: rows}

    def _to_archive(self, cand: Any, body: Scored, controller: list[float] | None) -> None:
        """Keep ``cand``'s controller as its body type's best, if ``body`` (its evaluation or
        stored row) is usable and beats the one held."""
        if self.nested.init != "archive" or controller is None or not usable(body):
            return
        fitness = body.fitness
        key = self.problem.body_type(self.problem.decode_body(cand))
        held = self.archive.get(key)
        if held is None or self.sign * fitness > self.sign * held[0]:
            self.archive[key] = (float(fitness), list(controller))

    def inherited(self, cand: Any, i: int) -> list[float] | None:
        """The first controller of pending body ``i`` (None: a random one)."""
        problem = self.problem
        if self.nested.init == "archive":
            try:
                held = self.archive.get(problem.body_type(problem.decode_body(cand)))
            except Exception:  # a body that cannot be built fails in its own task
                return None
            return None if held is None else list(held[1])
        if self.nested.init != "inherit" or not isinstance(self.learner, HasLineage):
            return None
        parent = self.learner.parent_of(i)
        found = None if parent is None else self.controllers.get(_body_key(parent))
        if parent is None or found is None:
            return None
        start = problem.inherit_controller(problem.controller_space(problem.decode_body(parent)),
                                           np.asarray(found[1], dtype=float),
                                           problem.controller_space(problem.decode_body(cand)))
        return [float(v) for v in start]

    def make_task(self, cand: Any, frozen: Stopper, g: int, i: int) -> BodyTask:
        return BodyTask(self.task, self.cfg.direction, cand, self.nested, self.inner_stopper,
                        frozen if self.two_level else None, self.cfg.seed, seeds.body_key(g, i),
                        init=self.inherited(cand, i), sync=self.cfg.stopper_sync,
                        step_limit=self.step_limit)

    def evaluate(self, tasks: Sequence[BodyTask]) -> list[Evaluation]:
        """The bodies' records in submission order: staged ones from the store, the others
        run (and staged the moment each finishes)."""
        g = tasks[0].key[1]
        if g in self.pending_risk:  # the generation runs: its settings go to the store
            self.store.write_risk(self.pending_risk.pop(g))
        staged = self.store.staged_bodies(g)
        results: dict[int, Evaluation] = {}
        todo = []
        for k, t in enumerate(tasks):
            if t.key[2] in staged:
                results[k] = evaluation_from_json(staged[t.key[2]])
                self.on_body(results[k])
            else:
                todo.append(k)
        for j, ev in self.executor.completed([tasks[k] for k in todo]):
            k = todo[j]
            text = evaluation_to_json(ev)
            self.store.stage_body(g, tasks[k].key[2], text)
            results[k] = evaluation_from_json(text)  # one path for fresh and staged bodies
            self.on_body(results[k])
        out = [results[k] for k in range(len(tasks))]
        if self.nested.inner_audit is not None:
            self._inner_audits(tasks, out)
        if self.nested.audit is not None:
            self._audit(tasks, out)
        return out

    def _inner_audits(self, tasks: Sequence[BodyTask], evs: Sequence[Evaluation]) -> None:
        """The inner audits each body's run made (``body_learning``), taken out of its record
        (nothing else of the run sees them) and kept in the ``inner_audits`` table."""
        rows = [{"generation": t.key[1], "idx": t.key[2], **a}
                for t, ev in zip(tasks, evs, strict=True)
                for a in ev.extra.pop("inner_audits", [])]
        if rows:
            self.store.write_inner_audits(rows)
            self.inner_audit_steps += sum(int(r["steps"]) for r in rows)
            self._note_flags("inner", rows)

    # -- the false-stop audit ----------------------------------------------------------------
    def _note_best(self, body: Scored) -> None:
        if usable(body) and (self.best_known is None
                             or self.sign * body.fitness > self.sign * self.best_known):
            self.best_known = float(body.fitness)

    def _audit(self, tasks: Sequence[BodyTask], evs: Sequence[Evaluation]) -> None:
        """Every ``audit.every``-th halted body (submission order) learns again from its seeds
        without the body stopper, to the end of its inner budget: identical up to the halt (the
        body stopper only ever ends the learning), then on. Its result goes to the ``audits``
        table only; the best known is that of the batches before this one, which is all the
        frozen body stopper knew when it halted the body."""
        assert self.nested.audit is not None
        every, known = self.nested.audit.every, self.best_known
        chosen = []
        for t, ev in zip(tasks, evs, strict=True):
            if ev.outcome == STOPPED:
                self.halted += 1
                if self.halted % every == 0:
                    chosen.append((t, ev))
            self._note_best(ev)
        if not chosen:
            return
        alone = self.nested.model_copy(update={"inner_audit": None})  # no inner audit in shadow
        shadows = self.executor.map([replace(t, body_stopper=None, nested=alone)
                                     for t, _ in chosen])
        rows = [{"generation": t.key[1], "idx": t.key[2],
                 "halted_at": int(ev.extra.get("inner_evaluations", 0)),
                 "halted_fitness": ev.fitness, "best_known": known, "fitness": a.fitness,
                 "steps": a.steps, "inner_evaluations": int(a.extra.get("inner_evaluations", 0)),
                 "outcome": a.outcome, "learning_curve": a.curve}
                for (t, ev), a in zip(chosen, shadows, strict=True)]
        self.store.write_audits(rows)
        self.audit_steps += sum(int(a.steps) for a in shadows)
        self._note_flags("body", rows)

    def row(self, i: int, cand: Any, ev: Evaluation, row: dict[str, Any]) -> None:
        """A body's row: its genome, and what the next bodies may start from."""
        row["body"] = {"genome": cand.to_dict()}
        controller = ev.extra.get("controller")
        if controller is not None:
            self.controllers[_body_key(cand)] = (cand.to_dict(), controller)
        self._to_archive(cand, ev, controller)

    def stored(self, cand: Any, ev: Evaluation) -> Any:
        """The JSON kept for a body: with its learned controller when it has one."""
        if ev.extra.get("controller") is not None:
            return self.problem.to_json(ControlledBody(cand, tuple(ev.extra["controller"])))
        return self.problem.to_json(cand)

    def finish(self, state: RunState) -> int:
        """The two-phase retraining, once (a resumed run that did it does not repeat it)."""
        if self.nested.retrain is not None and not self.store.retrain():
            self.store.write_retrain(self._retrain())
        if self.nested.audit is not None:
            self.store.set_meta(audits=len(self.store.audits()), audit_steps=self.audit_steps)
        if self.nested.inner_audit is not None:
            self.store.set_meta(inner_audits=len(self.store.inner_audits()),
                                inner_audit_steps=self.inner_audit_steps)
        return 0

    def _retrain(self) -> list[dict[str, Any]]:
        """Two-phase option: learn the best bodies again, longer and with no stopping."""
        from gesp_evo.encodings import genome_from_dict

        retrain = self.nested.retrain
        assert retrain is not None
        bodies = [b for b in self.store.bodies() if usable(b)]
        bodies.sort(key=lambda b: (-self.sign * b.fitness, b.evaluation_id))
        chosen = bodies[: retrain.best]
        phase2 = self.nested.model_copy(update={
            "budget": C.InnerBudgetConfig(evaluations=retrain.evaluations),
            "body_stopper": None, "retrain": None, "inner_audit": None,
        })
        never = C.NeverConfig(type="never")
        tasks = [BodyTask(self.task, self.cfg.direction, genome_from_dict(b.genome), phase2,
                          never, None, self.cfg.seed, seeds.retrain_key(rank),
                          sync=self.cfg.stopper_sync)
                 for rank, b in enumerate(chosen)]
        return [{"rank": rank, "evaluation_id": b.evaluation_id, "first_fitness": b.fitness,
                 "fitness": ev.fitness, "steps": ev.steps,
                 "inner_evaluations": ev.extra.get("inner_evaluations", 0),
                 "controller": ev.extra.get("controller"), "learning_curve": ev.curve}
                for rank, (b, ev) in enumerate(zip(chosen, self.executor.map(tasks), strict=True))]


def _body_key(genome: Any) -> str:
    return json.dumps(genome.to_dict(), sort_keys=True)


