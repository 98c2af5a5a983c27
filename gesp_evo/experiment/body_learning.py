"""One body of a nested run learned: its task (plain data, for any executor) and its inner run.

A ``BodyTask`` is what a worker gets for one body: the body genome, the inner learner's and
stoppers' configs, the seeds and the first controller. ``learn_body`` decodes the body, sizes
its controller space and runs the inner loop (``gesp_evo.experiment.loop.drive``, the flat
experiment's function) while the outer stopper watches the body's learning curve; the body's
record is one ``Evaluation`` whose curve is that learning curve. ``evaluation_to_json`` and
``evaluation_from_json`` carry a finished body's record through the store's staging table.
"""

from __future__ import annotations

import copy
import json
import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gesp_evo.evaluation import Evaluation
from gesp_evo.experiment import config as C
from gesp_evo.experiment import seeds
from gesp_evo.experiment.problems import Problem, get_problem
from gesp_evo.experiment.registry import build_learner, build_stopper
from gesp_evo.stopping import (
    COMPLETED,
    FAILED,
    STOPPED,
    TERMINATED,
    Outcome,
    Stopper,
    StopperError,
    usable,
)
from gesp_evo.stopping import sign as direction_sign

#: what a failed body's record carries (an empty inner run)
_NO_INNER: dict[str, Any] = {"inner": [], "controller": None, "inner_evaluations": 0}


@dataclass
class InnerTask:
    """One inner evaluation of one body (runs inside the body's worker)."""

    candidate: Any
    stopper: Stopper
    seed: int


def audit_phase(key: tuple[int, ...], every: int) -> int:
    """Where a body's inner audit starts counting: its ``j``-th guessed stop (``j`` from 1) is
    audited when ``(j + phase) % every == 0``, with ``phase`` a hash of the body's generation
    and index (``key`` is ``seeds.body_key``): the first word of numpy's
    ``SeedSequence([generation, index])`` state, modulo ``every``.

    Why a hash: counting from 0 in every body would never audit a body with fewer than
    ``every`` stops (an arena body with 20 inner evaluations under ``every: 20``), and a phase
    of ``(generation + index) % every`` audited almost nothing in the first generations when
    ``every`` exceeds a body's stops (at ``every: 40`` in 2D none before a third of the run).
    A hash spreads the phases evenly over the bodies from the first generation on, so 1 in
    ``every`` stops is audited throughout the run, and it is the body's own key, so the choice
    is the same on every executor."""
    return int(np.random.SeedSequence(list(key[1:])).generate_state(1)[0]) % every


@dataclass
class BodyTask:
    """One body's whole inner run: plain data only (an executor can ship it anywhere).

    ``nested`` is the config's validated ``nested`` section, ``stopper`` the inner evaluations'
    stopper (its config, or a ``Stopper`` whose fresh copy each body gets), ``body_stopper`` a
    frozen outer stopper (or None), ``key`` the spawn key of the body's seeds and ``init`` the
    normalised controller to start from (inheritance) or None.
    """

    task: C.GymTask | C.Modular2DTask | C.ArenaTask
    direction: str
    genome: Any
    nested: C.NestedConfig
    stopper: Any
    body_stopper: Stopper | None
    seed: int
    key: tuple[int, ...]
    init: list[float] | None = None
    sync: int | None = None
    #: inner steps this body may simulate at most (``nested.budget.share``; None: no limit)
    step_limit: int | None = None

    def run(self) -> Evaluation:
        try:
            return learn_body(self)
        except StopperError:  # the run's set-up is wrong: not a fault of this body
            raise
        except Exception as exc:  # anything else a body raises makes it a failed body
            return self.failed(f"{type(exc).__name__}: {exc}")

    def failed(self, error: str, wall_seconds: float = 0.0) -> Evaluation:
        """This body's ``failed`` record (it could not be built, or its worker died)."""
        return Evaluation.failed(error, self.direction, curve=np.zeros(0),
                                 wall_seconds=wall_seconds, extra=copy.deepcopy(_NO_INNER))


def learn_body(t: BodyTask) -> Evaluation:
    """Learn a controller for one body and return the body's evaluation record.

    ``fitness`` is the best eligible inner fitness (or its no-stopping re-evaluation when
    ``nested.body_fitness`` is ``reevaluated``), ``steps`` the simulated steps of every inner
    evaluation, ``curve`` the learning curve, ``outcome`` ``completed`` (the inner budget was
    spent), ``stopped`` (the outer stopper halted the learning), ``terminated`` (the learner had
    nothing more to ask) or ``failed`` (the body could not be built or no inner evaluation
    succeeded). ``extra`` holds the inner evaluations, the best controller and the counts.
    """
    t0 = time.perf_counter()
    problem = get_problem(t.task, t.direction)
    try:
        body = problem.decode_body(t.genome)
        space = problem.controller_space(body)
    except Exception as exc:  # a body that cannot be built is a failed body, not a crash
        return t.failed(f"{type(exc).__name__}: {exc}", time.perf_counter() - t0)
    if space.size == 0:  # a one-module body has no joint: one evaluation of it says everything
        return _jointless(t, problem, body, space, t0)
    return _InnerRun(t, problem, body, space).learn(t0)


def _jointless(t: BodyTask, problem: Problem, body: Any, space: Any, t0: float) -> Evaluation:
    sign = direction_sign(t.direction)
    worst = -math.inf * sign
    ev = problem.evaluate_controller(body, space, np.zeros(0), None,
                                     seeds.inner_eval_seed(t.seed, t.key, 0, 0))
    ok = ev.outcome != FAILED and ev.eligible
    return Evaluation(ev.fitness if ok else worst, ev.steps, TERMINATED if ok else FAILED,
                      eligible=ok, curve=np.array([ev.fitness if ok else worst]),
                      wall_seconds=time.perf_counter() - t0,
                      extra={"inner": [_inner_row(0, 0, ev)], "controller": [],
                             "inner_evaluations": 1})


class _InnerRun:
    """One body's controller learning: the inner loop's task maker, evaluator and watcher."""

    def __init__(self, t: BodyTask, problem: Problem, body: Any, space: Any) -> None:
        from gesp_evo.encodings.vector import VectorGenome
        from gesp_evo.experiment.loop import gesps

        self.t, self.problem, self.body, self.space = t, problem, body, space
        self.sign = direction_sign(t.direction)
        self.worst = -math.inf * self.sign
        n_params, sigma = space.size, t.nested.vector_sigma

        def vector_factory(r: np.random.Generator) -> VectorGenome:
            return VectorGenome.random(r, size=n_params, sigma=sigma)

        init = None if t.init is None else np.asarray(t.init, dtype=float)
        self.learner = build_learner(t.nested.learner, n_params,
                                     seeds.body_learner_rng(t.seed, t.key), t.direction,
                                     vector_factory, x0=init)
        self.stopper = (copy.deepcopy(t.stopper) if isinstance(t.stopper, Stopper) else
                        build_stopper(t.stopper, problem.t_max, t.direction))
        self.need_curves = bool(gesps(self.stopper))
        self.evaluations = 0
        self.steps = 0
        self.best: tuple[Any, float] = (None, self.worst)
        self.curve: list[float] = []
        self.rows: list[dict[str, Any]] = []
        self.fired: Stopper | None = None
        #: the inner audit: stopped evaluations so far, what each task's frozen stopper knew
        #: (the best usable fitness when its chunk began), the audited evaluations' rows
        self.stopped = 0
        self.known: dict[tuple[int, int], float | None] = {}
        self.audits: list[dict[str, Any]] = []

    def make_task(self, cand: Any, frozen: Stopper, g: int, i: int) -> InnerTask:
        if self.t.nested.inner_audit is not None:  # a chunk's tasks are made before it runs
            self.known[(g, i)] = None if self.best[0] is None else self.best[1]
        return InnerTask(cand, frozen, seeds.inner_eval_seed(self.t.seed, self.t.key, g, i))

    def evaluate(self, tasks: Sequence[InnerTask]) -> Iterator[Evaluation]:
        from gesp_evo.encodings.vector import as_vector

        for it in tasks:  # lazily: a halt after one evaluation leaves the rest unsimulated
            try:
                yield self.problem.evaluate_controller(self.body, self.space,
                                                       as_vector(it.candidate), it.stopper,
                                                       it.seed, keep_curve=self.need_curves)
            except StopperError:
                raise
            except Exception as exc:  # a controller that cannot run is a failed evaluation
                yield Evaluation.failed(f"{type(exc).__name__}: {exc}", self.t.direction,
                                        curve=np.zeros(0) if self.need_curves else None)

    def audit(self, g: int, i: int, cand: Any, ev: Evaluation) -> None:
        """The inner false-stop audit: every ``inner_audit.every``-th evaluation a predicting
        stopper cut short (stopped and so ineligible, as GESP's stops are; a task's own stopper
        ends the task, it guesses nothing) runs again from its seed without the stopper, to
        ``t_max`` (identical up to the stop: a stopper only ever ends an evaluation). Its steps
        are its own, never the body's; its row goes to the store's ``inner_audits`` only."""
        from gesp_evo.encodings.vector import as_vector
        from gesp_evo.stopping.risk import knob_value

        every = self.t.nested.inner_audit
        if every is None or ev.outcome != STOPPED or ev.eligible:
            return
        self.stopped += 1
        if (self.stopped + audit_phase(self.t.key, every.every)) % every.every:
            return
        seed = seeds.inner_eval_seed(self.t.seed, self.t.key, g, i)
        try:
            full = self.problem.evaluate_controller(self.body, self.space, as_vector(cand), None,
                                                    seed, keep_curve=False)
        except StopperError:
            raise
        except Exception as exc:
            full = Evaluation.failed(f"{type(exc).__name__}: {exc}", self.t.direction)
        leaf = next((s for s in self.stopper.leaves() if s.name == ev.stopped_by), None)
        self.audits.append({
            "evaluation": self.evaluations, "inner_generation": g, "inner_idx": i,
            "stopped_by": ev.stopped_by, "halted_at": int(ev.steps),
            "halted_fitness": float(ev.fitness), "best_known": self.known.get((g, i)),
            "fitness": float(full.fitness), "steps": int(full.steps), "outcome": full.outcome,
            "setting": None if leaf is None else knob_value(leaf)})

    def watch(self, g: int, i: int, cand: Any, ev: Evaluation) -> bool:
        self.evaluations += 1
        self.steps += ev.steps
        self.rows.append(_inner_row(g, i, ev))
        self.audit(g, i, cand, ev)
        if usable(ev) and self.sign * ev.fitness > self.sign * self.best[1]:
            self.best = (cand, float(ev.fitness))
        self.curve.append(self.best[1])
        watcher = self.t.body_stopper
        if watcher is not None and watcher.report(self.evaluations, self.best[1]):
            self.fired = watcher.fired()
            return True
        # a share of the run's steps ends the body right after the evaluation reaching it
        # (evaluations and steps budgets end it between inner generations)
        return self.t.step_limit is not None and self.steps >= self.t.step_limit

    def exhausted(self) -> bool:
        b = self.t.nested.budget
        limit = self.t.step_limit
        return ((b.evaluations is not None and self.evaluations >= b.evaluations)
                or (b.steps is not None and self.steps >= b.steps)
                or (limit is not None and self.steps >= limit))

    def remaining(self) -> int | None:
        b = self.t.nested.budget
        return None if b.evaluations is None else b.evaluations - self.evaluations

    def learn(self, t0: float) -> Evaluation:
        from gesp_evo.experiment.loop import drive

        if self.t.body_stopper is not None:
            self.t.body_stopper.begin()
        drive(self.learner, self.stopper, self.make_task, self.evaluate, exhausted=self.exhausted,
              on_generation=lambda gen: None, sync=self.t.sync, remaining=self.remaining,
              watch=self.watch)
        return self.record(t0)

    def record(self, t0: float) -> Evaluation:
        """The body's evaluation record once its learning is over."""
        from gesp_evo.encodings.vector import as_vector

        controller = None if self.best[0] is None else [float(v) for v in as_vector(self.best[0])]
        fitness = self.best[1]
        outcome: Outcome
        stopped_by, eligible = None, True
        if self.fired is not None:
            outcome, stopped_by = STOPPED, self.fired.name
            eligible = self.fired.eligible_when_stopped
        else:
            outcome = COMPLETED if self.exhausted() else TERMINATED
        if controller is None:
            outcome, eligible = FAILED, False
        elif self.t.nested.body_fitness == "reevaluated":
            ev = self.problem.evaluate_controller(self.body, self.space, np.asarray(controller),
                                                  None, seeds.body_reeval_seed(self.t.seed, self.t.key),
                                                  keep_curve=False)
            self.steps += ev.steps
            fitness = float(ev.fitness)
        extra: dict[str, Any] = {"inner": self.rows, "controller": controller,
                                 "inner_evaluations": self.evaluations}
        if self.t.nested.inner_audit is not None:  # the main process takes them out
            extra["inner_audits"] = self.audits
        return Evaluation(fitness, self.steps, outcome, stopped_by=stopped_by, eligible=eligible,
                          curve=np.asarray(self.curve, dtype=float),
                          wall_seconds=time.perf_counter() - t0, extra=extra)


def _inner_row(generation: int, idx: int, ev: Evaluation) -> dict[str, Any]:
    return {"generation": generation, "idx": idx, "fitness": float(ev.fitness), "steps": int(ev.steps),
            "outcome": ev.outcome, "stopped_by": ev.stopped_by, "eligible": bool(ev.eligible)}


# -- a body evaluation as data (staging of finished bodies, so a killed run loses none) ----------
def evaluation_to_json(ev: Evaluation) -> str:
    """Exact JSON of a body evaluation (floats round-trip; infinities as JSON's extensions)."""
    return json.dumps({
        "fitness": ev.fitness, "steps": ev.steps, "outcome": ev.outcome, "stopped_by": ev.stopped_by,
        "eligible": ev.eligible, "curve": None if ev.curve is None else [float(x) for x in ev.curve],
        "wall_seconds": ev.wall_seconds, "error": ev.error, "extra": ev.extra,
    })


def evaluation_from_json(text: str) -> Evaluation:
    d = json.loads(text)
    curve = None if d["curve"] is None else np.asarray(d["curve"], dtype=float)
    return Evaluation(float(d["fitness"]), int(d["steps"]), d["outcome"], stopped_by=d["stopped_by"],
                      eligible=bool(d["eligible"]), curve=curve, wall_seconds=float(d["wall_seconds"]),
                      error=d["error"], extra=d["extra"])
