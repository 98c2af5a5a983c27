"""The stopper contract shared by every stopping criterion.

A stopper watches one evaluation at a time through three calls (pull style, like Optuna's
pruners)::

    stopper.begin()                 # a new evaluation starts
    stopper.report(t, f) -> bool    # after control step t (1-based); True means "stop now"
    stopper.end(evaluation)         # the evaluation is over; learning stoppers update here

``report`` must be cheap (it runs once per simulated control step) and must never change what the
stopper has learned across evaluations; only ``end`` does. That split lets a parallel run hand
frozen copies to workers (which call only ``begin``/``report``) while the main process calls
``end`` in submission order, so results do not depend on the number of workers.

This module imports nothing of the rest of the project but its error tree (``gesp_evo.errors``):
stoppers are environment-agnostic.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterator, Mapping
from typing import Any, Final, Literal, Protocol, Self, get_args, runtime_checkable

from gesp_evo.errors import StopperError

Direction = Literal["maximize", "minimize"]

#: The outcome of an evaluation (the one list of them; the names below are its members).
Outcome = Literal["completed", "terminated", "stopped", "failed"]
COMPLETED: Final = "completed"  # reached t_max
TERMINATED: Final = "terminated"  # the task (environment) ended it
STOPPED: Final = "stopped"  # a stopper ended it
FAILED: Final = "failed"  # the simulation broke (NaN, exception)
OUTCOMES: tuple[Outcome, ...] = get_args(Outcome)


def as_outcome(value: str) -> Outcome:
    """``value`` (e.g. read back from a store) checked to be one of the ``OUTCOMES``."""
    for outcome in OUTCOMES:
        if value == outcome:
            return outcome
    raise ValueError(f"outcome must be one of {OUTCOMES}, got {value!r}")


@runtime_checkable
class FinishedEvaluation(Protocol):
    """What ``Stopper.end`` needs to know about a finished evaluation.

    ``gesp_evo.evaluation.Evaluation`` satisfies it; so does any object with these attributes,
    which keeps this package free of project imports.
    """

    fitness: float
    steps: int
    outcome: Outcome
    eligible: bool
    curve: Any  # sequence of f[1..steps], or None


def sign(direction: str) -> float:
    """``1.0`` for ``"maximize"``, ``-1.0`` for ``"minimize"``: ``sign * f`` is larger for the
    better of two fitness values whichever the direction (the one place that says so).

    Raises:
        StopperError: for any other direction (a typo must not minimise).
    """
    if direction == "maximize":
        return 1.0
    if direction == "minimize":
        return -1.0
    raise StopperError(f"direction must be 'maximize' or 'minimize', got {direction!r}")


class Scored(Protocol):
    """What :func:`usable` reads of an evaluation (an ``Evaluation``, a learner's or a store's
    record)."""

    @property
    def fitness(self) -> float: ...

    @property
    def outcome(self) -> str: ...

    @property
    def eligible(self) -> bool: ...


def usable(evaluation: Scored) -> bool:
    """Whether an evaluation may be the best of a run, a learner or an archive: eligible (no
    GESP stop, Modification 1), not failed, and with a finite fitness."""
    return (evaluation.eligible and evaluation.outcome != FAILED
            and math.isfinite(evaluation.fitness))


class Stopper:
    """Base class: never stops, learns nothing.

    Attributes:
        name: how the stopper is recorded in ``Evaluation.stopped_by``.
        eligible_when_stopped: whether a solution this stopper cut short may still be reported
            as the best. A problem-specific stopper *defines* the task, so its stops are eligible;
            GESP only guesses, so its stops are not (the paper's Modification 1).
        direction: ``"maximize"`` (default) or ``"minimize"``.
    """

    name: str = "never"
    eligible_when_stopped: bool = True
    _constructor_args: tuple[tuple[Any, ...], dict[str, Any]]

    def __new__(cls, *args: Any, **kwargs: Any) -> Self:
        # what the stopper was built from, captured once (a subclass's ``super().__init__``
        # does not pass here): a run records it to rebuild the stopper when it resumes
        self = super().__new__(cls)
        self._constructor_args = (args, dict(kwargs))
        return self

    def constructor_args(self) -> tuple[tuple[Any, ...], dict[str, Any]]:
        """The positional and keyword arguments this stopper was constructed with (what
        ``type(self)(*args, **kwargs)`` rebuilds it from)."""
        return self._constructor_args

    def __init__(self, direction: Direction = "maximize") -> None:
        self.direction = direction
        self._s = sign(direction)

    def begin(self) -> None:
        """A new evaluation starts."""

    def report(self, t: int, f: float, info: Mapping[str, Any] | None = None) -> bool:
        """Observe ``f[t]`` after control step ``t`` (1-based); return True to stop now.

        ``info`` is the environment's step info for stoppers that need more than the objective
        (e.g. a no-movement rule); generic stoppers ignore it.
        """
        return False

    def end(self, evaluation: FinishedEvaluation) -> None:
        """The evaluation is over (whatever its outcome)."""

    def fired(self) -> Stopper:
        """The stopper whose ``report`` returned True last (itself, for a leaf)."""
        return self

    def leaves(self) -> Iterator[Stopper]:
        """The leaf stoppers inside this one, in the order they are asked (itself, for a leaf;
        a composite yields its children's leaves)."""
        yield self

    def frozen(self) -> Stopper:
        """A copy for a worker: it can ``begin``/``report`` but its ``end`` changes nothing."""
        return copy.deepcopy(self)

    def state_dict(self) -> dict[str, Any]:
        """What must be saved to resume this stopper (JSON-safe)."""
        return {}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore what ``state_dict`` saved."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(direction={self.direction!r})"


class NeverStop(Stopper):
    """The "Standard" baseline: every evaluation runs to ``t_max`` (or until the task ends it)."""

    name = "never"
