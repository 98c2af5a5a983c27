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

Seeds: a body's inner learner draws from ``SeedSequence(seed, spawn_key=(2, g, i, 0))`` and its
inner evaluation ``(h, j)`` from ``spawn_key=(2, g, i, 1, h, j)``, where ``g, i`` are the outer
generation and body index: nothing depends on which worker runs the body.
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
from gesp_evo.stopping import COMPLETED, FAILED, STOPPED, TERMINATED, Outcome, Stopper, StopperError

#: spawn-key roots: (0,) outer learner, (1, ...) flat evaluations, (2, ...) inner runs,
#: (3, ...) the two-phase retraining
INNER_ROOT = 2
RETRAIN_ROOT = 3


def spawn_seed(seed: int, *key: int) -> int:
    """One 32-bit seed from the run seed and a spawn key."""
    ss = np.random.SeedSequence(seed, spawn_key=tuple(key))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def spawn_rng(seed: int, *key: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=tuple(key))))


@dataclass
class InnerTask:
    """One inner evaluation of one body (runs inside the body's worker)."""

    candidate: Any
    stopper: Stopper
    seed: int


@dataclass
class BodyTask:
    """One body's whole inner run: plain data only (an executor can ship it anywhere).

    ``nested`` is the ``nested`` section of the config as a dict, ``stopper`` the inner
    evaluations' stopper (its config as a dict, or a ``Stopper`` whose fresh copy each body
    gets), ``body_stopper`` a frozen outer stopper (or None), ``key`` the
    spawn key of the body's seeds and ``init`` the normalised controller to start from
    (inheritance) or None.
    """

    task: dict[str, Any]
    direction: str
    genome: Any
    nested: dict[str, Any]
    stopper: dict[str, Any] | Stopper
    body_stopper: Stopper | None
    seed: int
    key: tuple[int, ...]
    init: list[float] | None = None
    sync: int | None = None

    def run(self) -> Evaluation:
        from gesp_evo.experiment.problems import failed_evaluation

        try:
            return learn_body(self)
        except StopperError:  # the run's set-up is wrong: not a fault of this body
            raise
        except Exception as exc:  # anything else a body raises makes it a failed body
            return failed_evaluation(self, f"{type(exc).__name__}: {exc}")


def learn_body(t: BodyTask) -> Evaluation:
    """Learn a controller for one body and return the body's evaluation record.

    ``fitness`` is the best eligible inner fitness (or its no-stopping re-evaluation when
    ``nested.body_fitness`` is ``reevaluated``), ``steps`` the simulated steps of every inner
    evaluation, ``curve`` the learning curve, ``outcome`` ``completed`` (the inner budget was
    spent), ``stopped`` (the outer stopper halted the learning), ``terminated`` (the learner had
    nothing more to ask) or ``failed`` (the body could not be built or no inner evaluation
    succeeded). ``extra`` holds the inner evaluations, the best controller and the counts.
    """
    from gesp_evo.encodings.vector import VectorGenome, as_vector
    from gesp_evo.experiment import config as C
    from gesp_evo.experiment.loop import drive
    from gesp_evo.experiment.problems import get_problem
    from gesp_evo.experiment.registry import build_learner, build_stopper

    t0 = time.perf_counter()
    sign = 1.0 if t.direction == "maximize" else -1.0
    worst = -math.inf * sign
    problem = get_problem(t.task, t.direction)
    try:
        body = problem.decode_body(t.genome)
        space = problem.controller_space(body)
    except Exception as exc:  # a body that cannot be built is a failed body, not a crash
        return Evaluation(worst, 0, FAILED, eligible=False, curve=np.zeros(0),
                          wall_seconds=time.perf_counter() - t0, error=f"{type(exc).__name__}: {exc}",
                          extra={"inner": [], "controller": None, "inner_evaluations": 0})
    nested = C.NestedConfig.model_validate(t.nested)
    inner_budget = nested.budget
    n_params = space.size
    rng = spawn_rng(t.seed, *t.key, 0)
    sigma = nested.vector_sigma

    def vector_factory(r: np.random.Generator) -> VectorGenome:
        return VectorGenome.random(r, size=n_params, sigma=sigma)

    if n_params == 0:  # a one-module body has no joint: one evaluation of it says everything
        ev = problem.evaluate_controller(body, space, np.zeros(0), None, spawn_seed(t.seed, *t.key, 1, 0, 0))
        inner = [_inner_row(0, 0, ev)]
        ok = ev.outcome != FAILED and ev.eligible
        return Evaluation(ev.fitness if ok else worst, ev.steps, TERMINATED if ok else FAILED,
                          eligible=ok, curve=np.array([ev.fitness if ok else worst]),
                          wall_seconds=time.perf_counter() - t0,
                          extra={"inner": inner, "controller": [], "inner_evaluations": 1})
    init = None if t.init is None else np.asarray(t.init, dtype=float)
    learner = build_learner(nested.learner, n_params, rng, t.direction, vector_factory, x0=init)
    inner_stopper = (copy.deepcopy(t.stopper) if isinstance(t.stopper, Stopper) else
                     build_stopper(_stopper_model(t.stopper), problem.t_max, t.direction))
    need_curves = bool(_has_gesp(inner_stopper))
    watcher = t.body_stopper
    if watcher is not None:
        watcher.begin()

    counts = {"evaluations": 0, "steps": 0}
    best: list[Any] = [None, worst]  # candidate, fitness
    curve: list[float] = []
    inner_rows: list[dict[str, Any]] = []
    fired: list[Stopper] = []

    def make_task(cand: Any, frozen: Stopper, g: int, i: int) -> InnerTask:
        return InnerTask(cand, frozen, spawn_seed(t.seed, *t.key, 1, g, i))

    def evaluate(tasks: Sequence[InnerTask]) -> Iterator[Evaluation]:
        for it in tasks:  # lazily: a halt after one evaluation leaves the rest unsimulated
            try:
                yield problem.evaluate_controller(body, space, as_vector(it.candidate),
                                                  it.stopper, it.seed, keep_curve=need_curves)
            except StopperError:
                raise
            except Exception as exc:  # a controller that cannot run is a failed evaluation
                yield Evaluation(worst, 0, FAILED, eligible=False,
                                 curve=np.zeros(0) if need_curves else None,
                                 error=f"{type(exc).__name__}: {exc}")

    def watch(g: int, i: int, cand: Any, ev: Evaluation) -> bool:
        counts["evaluations"] += 1
        counts["steps"] += ev.steps
        inner_rows.append(_inner_row(g, i, ev))
        if ev.eligible and ev.outcome != FAILED and math.isfinite(ev.fitness):
            if sign * ev.fitness > sign * best[1]:
                best[0], best[1] = cand, float(ev.fitness)
        curve.append(best[1])
        if watcher is not None and watcher.report(counts["evaluations"], best[1]):
            fired.append(watcher.fired())
            return True
        return False

    def exhausted() -> bool:
        return (
            (inner_budget.evaluations is not None and counts["evaluations"] >= inner_budget.evaluations)
            or (inner_budget.steps is not None and counts["steps"] >= inner_budget.steps)
        )

    def remaining() -> int | None:
        if inner_budget.evaluations is None:
            return None
        return inner_budget.evaluations - counts["evaluations"]

    drive(learner, inner_stopper, make_task, evaluate, exhausted=exhausted,
          on_generation=lambda gen: None, sync=t.sync, remaining=remaining, watch=watch)

    controller = None if best[0] is None else [float(v) for v in as_vector(best[0])]
    fitness = best[1]
    outcome: Outcome
    if fired:
        outcome, stopped_by, eligible = STOPPED, fired[0].name, fired[0].eligible_when_stopped
    elif exhausted():
        outcome, stopped_by, eligible = COMPLETED, None, True
    else:
        outcome, stopped_by, eligible = TERMINATED, None, True
    if controller is None:
        outcome, eligible = FAILED, False
    elif nested.body_fitness == "reevaluated":
        ev = problem.evaluate_controller(body, space, np.asarray(controller), None,
                                         spawn_seed(t.seed, *t.key, 2), keep_curve=False)
        counts["steps"] += ev.steps
        fitness = float(ev.fitness)
    return Evaluation(fitness, counts["steps"], outcome, stopped_by=stopped_by, eligible=eligible,
                      curve=np.asarray(curve, dtype=float), wall_seconds=time.perf_counter() - t0,
                      extra={"inner": inner_rows, "controller": controller,
                             "inner_evaluations": counts["evaluations"]})


def _has_gesp(stopper: Stopper) -> bool:
    from gesp_evo.experiment.loop import gesps

    return bool(gesps(stopper))


def _stopper_model(data: dict[str, Any]) -> Any:
    from pydantic import TypeAdapter

    from gesp_evo.experiment import config as C

    return TypeAdapter(C.StopperConfig).validate_python(data)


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
