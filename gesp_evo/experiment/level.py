"""What the runner needs from a level of an experiment (flat or nested), and nothing more.

The runner (``gesp_evo.experiment.runner``) owns the budget, the progress display, the store and
the executor; a level owns what a candidate is and how it is evaluated. ``FlatLevel``
(``gesp_evo.experiment.flat``) evaluates each candidate by one rollout; ``NestedLevel``
(``gesp_evo.experiment.nested``) by a whole inner run of a body's controller learning.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any, Protocol

from gesp_evo.evaluation import Evaluation
from gesp_evo.evolvers.base import AskTellLearner
from gesp_evo.experiment.problems import Problem
from gesp_evo.experiment.speculative import Speculator
from gesp_evo.experiment.state import RunState
from gesp_evo.stopping import Stopper


class Level(Protocol):
    """A level's parts, as ``gesp_evo.experiment.loop.drive`` and the store take them.

    Attributes:
        problem: the task's problem (re-evaluations and the candidates' JSON).
        learner: proposes the candidates.
        stopper: ends evaluations early (a body stopper at the nested level).
        sync: evaluations between stopper updates (None: a whole generation).
        speculator: evaluates a generation speculatively (flat, ``executor.speculative``).
        keep_curves: the store keeps every evaluation's curve.
        stopped_label: what the progress display calls the stopped candidates.
        bodies: the candidates are bodies, each a long inner run (the display moves as each
            finishes, reported through ``attach``'s ``on_body``).
        audit_steps: steps simulated by the false-stop audit, outside the budget (nested).
        inner_audit_steps: steps simulated by the inner false-stop audit, outside it too.
    """

    problem: Problem
    learner: AskTellLearner
    stopper: Stopper
    sync: int | None
    speculator: Speculator | None
    keep_curves: bool
    stopped_label: str
    bodies: bool
    audit_steps: int
    inner_audit_steps: int

    def restore(self, state: dict[str, Any]) -> None:
        """Take the level's own fields back from a checkpoint (before ``attach``)."""

    def checkpoint_extra(self) -> dict[str, Any]:
        """The level's own fields of a checkpoint."""
        ...

    def attach(self, store: Any, executor: Any, on_body: Callable[[Evaluation], None]) -> None:
        """The run's store and executor exist; ``on_body`` is told of each finished body."""

    def prepare(self, generation: int) -> None:
        """Generation ``generation`` is next (main process): a level may set its stoppers'
        knobs for it here (a risk budget)."""

    def make_task(self, cand: Any, frozen: Stopper, generation: int, index: int) -> Any:
        """The task evaluating ``cand`` (plain data for an executor)."""

    def evaluate(self, tasks: Sequence[Any]) -> Iterable[Evaluation]:
        """The tasks' evaluations, in submission order."""
        ...

    def row(self, i: int, cand: Any, ev: Evaluation, row: dict[str, Any]) -> None:
        """Add the level's fields to the store row of evaluation ``i``."""

    def stored(self, cand: Any, ev: Evaluation) -> Any:
        """The JSON the store keeps for a candidate (a best one)."""

    def finish(self, state: RunState) -> int:
        """The level's last phase after the loop; returns steps simulated beyond the budget's
        count (speculation), else 0."""
        ...
