"""The one generation loop: ask, evaluate under a frozen stopper, ``end`` in order, tell.

Every level of an experiment runs through here: the flat run over controllers or co-evolved
genomes, each body's inner controller learning, and the outer loop over bodies (whose
"evaluations" are whole inner runs). Only what a task is and how a batch of tasks is evaluated
differ between them, and those come in as two functions.

A generation is cut into chunks of ``sync`` evaluations (default: the whole generation). Every
task of a chunk gets the stopper as it stood when the chunk began (``stopper.frozen()``), and
``stopper.end`` is applied to the results in submission order. Results therefore depend on
``sync``, never on which executor ran the tasks or in what order they finished.

``watch`` sees each evaluation as it arrives, in submission order, and may halt the loop: the
nested loop uses it to feed a body's learning curve to the outer (two-level) stopper. A halted
or budget-truncated generation is not told to the learner (its learning ends there).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from gesp_evo.evaluation import Evaluation
from gesp_evo.evolvers.base import AskTellLearner
from gesp_evo.stopping import GESP, Stopper

__all__ = ["AskTellLearner", "Generation", "drive", "gesps", "run_generation"]

MakeTask = Callable[[Any, Stopper, int, int], Any]
"""``(candidate, frozen stopper, generation, index) -> task`` (plain data for an executor)."""
Evaluate = Callable[[Sequence[Any]], Iterable[Evaluation]]
"""Tasks to evaluations in submission order; may be lazy (a generator is consumed one by one)."""
Watch = Callable[[int, int, Any, Evaluation], bool]
"""``(generation, index, candidate, evaluation)``, called on every evaluation in submission
order; True halts the loop after it."""


def gesps(stopper: Stopper) -> list[GESP]:
    """The GESP instances among ``stopper``'s leaves (the references a generation can move)."""
    return [s for s in stopper.leaves() if isinstance(s, GESP)]


@dataclass
class Generation:
    """One generation as it happened.

    Attributes:
        index: the generation number.
        candidates: the candidates evaluated (the asked batch, or its first part when the
            generation was halted or truncated).
        evaluations: their evaluations, in submission order.
        reference_changed: per evaluation, whether its ``end`` changed a GESP reference.
        complete: every asked candidate was evaluated and the batch was told.
        halted: ``watch`` asked to stop.
    """

    index: int
    candidates: list[Any]
    evaluations: list[Evaluation] = field(default_factory=list)
    reference_changed: list[bool] = field(default_factory=list)
    complete: bool = False
    halted: bool = False


def run_generation(
    learner: AskTellLearner,
    stopper: Stopper,
    make_task: MakeTask,
    evaluate: Evaluate,
    *,
    generation: int,
    sync: int | None = None,
    limit: int | None = None,
    watch: Watch | None = None,
    speculator: Any = None,
) -> Generation:
    """Ask one batch, evaluate it chunk by chunk under frozen stoppers, end, tell.

    ``limit`` evaluates only the first ``limit`` candidates (an exact evaluation budget); the
    batch is then not told. A ``speculator`` (``gesp_evo.experiment.speculative``) evaluates
    with ``sync = 1`` semantics on parallel workers instead of chunk by chunk.
    """
    candidates = learner.ask()
    n = len(candidates) if limit is None else max(0, min(limit, len(candidates)))
    step = sync or max(n, 1)
    out = Generation(generation, [])
    refs = gesps(stopper)
    if speculator is not None:
        def on_result(i: int, ev: Evaluation) -> None:
            before = [g.reference_final for g in refs]
            stopper.end(ev)
            out.reference_changed.append(before != [g.reference_final for g in refs])
            out.evaluations.append(ev)

        speculator.run(n, lambda i, frozen: make_task(candidates[i], frozen, generation, i),
                       stopper, on_result)
        step = n + 1  # nothing left for the chunked path below
    for lo in range(0, n if speculator is None else 0, step):
        frozen = stopper.frozen()
        tasks = [make_task(candidates[i], frozen, generation, i) for i in range(lo, min(lo + step, n))]
        chunk: list[Evaluation] = []
        for ev in evaluate(tasks):
            chunk.append(ev)
            i = lo + len(chunk) - 1
            if watch is not None and watch(generation, i, candidates[i], ev):
                out.halted = True
                break
        for ev in chunk:
            before = [g.reference_final for g in refs]
            stopper.end(ev)
            out.reference_changed.append(before != [g.reference_final for g in refs])
            out.evaluations.append(ev)
        if out.halted:
            break
    out.candidates = candidates[: len(out.evaluations)]
    if len(out.evaluations) == len(candidates):
        learner.tell(candidates, out.evaluations)
        out.complete = True
    return out


def drive(
    learner: AskTellLearner,
    stopper: Stopper,
    make_task: MakeTask,
    evaluate: Evaluate,
    *,
    exhausted: Callable[[], bool],
    on_generation: Callable[[Generation], None],
    start_generation: int = 0,
    sync: int | None = None,
    remaining: Callable[[], int | None] | None = None,
    watch: Watch | None = None,
    speculator: Any = None,
) -> int:
    """Run generations until the budget is ``exhausted()``, the learner is ``done``, or a
    generation is halted or truncated. Returns the next generation number."""
    generation = start_generation
    while not exhausted() and not learner.done:
        gen = run_generation(learner, stopper, make_task, evaluate, generation=generation,
                             sync=sync, limit=remaining() if remaining else None, watch=watch,
                             speculator=speculator)
        generation += 1
        on_generation(gen)
        if gen.halted or not gen.complete:  # a halt on a batch's last candidate still halts
            break
    return generation
