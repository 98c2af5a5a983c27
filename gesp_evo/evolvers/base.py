"""The ask/tell learner contract and what every learner shares (docs/learners.md).

A learner proposes candidates (``ask``), is told how each one scored (``tell``) and keeps the
best *eligible* one seen (``best``). Candidates are genomes: immutable values with ``mutate``,
``decode`` and ``to_dict`` (``gesp_evo.encodings.base.Genome``), so a learner never copies them
defensively and its state is plain JSON (genomes via ``to_dict``, the numpy RNG via
``Generator.bit_generator.state``).

Ranking a generation when some evaluations were cut short follows a named censoring policy:

- ``value_at_stop`` (default, the paper's): a stopped evaluation's partial fitness enters the
  ranking as if it were final;
- ``rank_below_completed``: every stopped evaluation ranks below every evaluation of the same
  ranking pool that was not stopped; stopped ones are ordered among themselves by their partial
  fitness.

A failed evaluation (the simulation broke) always ranks last. ``best`` ignores evaluations that
are not eligible (GESP's stops, Modification 1) and failed ones, whatever the policy.
"""

from __future__ import annotations

import math
import operator
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal, Protocol, get_args, runtime_checkable

import numpy as np

from gesp_evo.encodings import genome_from_dict
from gesp_evo.errors import LearnerError
from gesp_evo.stopping.base import FAILED, STOPPED, Direction, Outcome, sign, usable

Censoring = Literal["value_at_stop", "rank_below_completed"]
#: the policy names, read off the Literal (one list)
CENSORING_POLICIES: tuple[str, ...] = get_args(Censoring)


class Scored(Protocol):
    """What a learner reads from an evaluation (``gesp_evo.evaluation.Evaluation`` fits)."""

    fitness: float
    steps: int
    outcome: Outcome
    eligible: bool


@runtime_checkable
class AskTellLearner(Protocol):
    """The one learner contract: what the generation loop needs (every learner here fits).

    ``ask`` is idempotent until ``tell``; ``tell`` takes exactly the asked batch, in order;
    ``done`` says the learner has nothing more to ask; ``best`` is the best eligible candidate
    and its fitness; the state is plain data.
    """

    @property
    def done(self) -> bool: ...

    @property
    def best(self) -> tuple[Any, float] | None: ...

    def ask(self) -> list[Any]: ...

    def tell(self, candidates: Sequence[Any], evaluations: Sequence[Any]) -> None: ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


@runtime_checkable
class HasLineage(Protocol):
    """A learner that knows where each pending candidate came from (the genome learners):
    what lets a nested run start a child body's controller from its parent's."""

    def parent_of(self, index: int) -> Any | None: ...


class Candidate(Protocol):
    """What a learner needs from a genome."""

    def mutate(self, rng: np.random.Generator) -> Candidate: ...

    def to_dict(self) -> dict[str, Any]: ...


#: A record of one told evaluation, as kept by learners (and stored in their state).
Record = dict[str, Any]


def record_of(ev: Scored) -> Record:
    """The parts of an evaluation a learner keeps: enough to rank and to report."""
    return {
        "fitness": float(ev.fitness),
        "outcome": str(ev.outcome),
        "eligible": bool(ev.eligible),
        "steps": int(ev.steps),
    }


def rank_key(rec: Record, policy: Censoring, sign: float) -> tuple[int, float]:
    """Sort key, larger is better: ``(tier, sign * fitness)``.

    Tier 0: failed (or NaN fitness); tier 1: stopped, under ``rank_below_completed``;
    tier 2: everything else.
    """
    value = sign * rec["fitness"]
    if rec["outcome"] == FAILED or math.isnan(value):
        return (0, -math.inf)
    if rec["outcome"] == STOPPED and policy == "rank_below_completed":
        return (1, value)
    return (2, value)


def ranks(evaluations: Sequence[Scored], policy: Censoring = "value_at_stop",
          sign: float = 1.0) -> list[float]:
    """Rank of each evaluation under ``policy``, 0 for the best; ties share the lower rank.

    For learners that are told ranks rather than fitness values (CMA-ES).
    """
    check_censoring(policy)
    keys = [rank_key(record_of(ev), policy, sign) for ev in evaluations]
    position: dict[tuple[int, float], float] = {}
    for i, key in enumerate(sorted(keys, reverse=True)):
        position.setdefault(key, float(i))
    return [position[k] for k in keys]


def check_censoring(policy: str) -> Censoring:
    if policy not in CENSORING_POLICIES:
        raise LearnerError(f"censoring must be one of {CENSORING_POLICIES}, got {policy!r}")
    return policy  # type: ignore[return-value]


def _enc_float(x: float) -> float | str:
    """JSON has no infinities or NaN; store them as strings so the state stays strict JSON."""
    return x if math.isfinite(x) else repr(x)


def _dec_float(x: float | str) -> float:
    return float(x)


def encode_record(rec: Record) -> Record:
    return {**rec, "fitness": _enc_float(rec["fitness"])}


def decode_record(rec: Mapping[str, Any]) -> Record:
    return {**rec, "fitness": _dec_float(rec["fitness"])}


GenomeFactory = Callable[[np.random.Generator], Any]


def check_tell(name: str, pending: Sequence[Any] | None, candidates: Sequence[Any],
               evaluations: Sequence[Any],
               same: Callable[[Any, Any], bool] = operator.is_) -> None:
    """The ask/tell contract's checks, for every learner: a batch is pending, ``candidates`` are
    that batch in order (``same`` compares two candidates: identity for genomes, equal values
    for vectors), and there is one evaluation per candidate.

    Raises:
        LearnerError: one line, naming the learner.
    """
    if pending is None:
        raise LearnerError(f"{name}: tell() without a pending ask()")
    if len(candidates) != len(pending) or any(
        not same(a, b) for a, b in zip(candidates, pending, strict=False)
    ):
        raise LearnerError(f"{name}: tell() must receive the batch that ask() returned, in order")
    if len(evaluations) != len(candidates):
        raise LearnerError(f"{name}: {len(candidates)} candidates but {len(evaluations)} evaluations")


def same_vector(a: Any, b: Any) -> bool:
    """Two parameter vectors hold the same values (what ``check_tell`` compares for them)."""
    return bool(np.array_equal(np.asarray(a, dtype=float), b))


class BestSoFar:
    """The best usable candidate a learner was told of (``gesp_evo.stopping.usable``: never a
    GESP-stopped or failed evaluation, Modification 1), its fitness and its record; a later
    candidate replaces it only when strictly better."""

    def __init__(self, sign: float, keep: Callable[[Any], Any] = lambda c: c) -> None:
        self.sign = sign
        #: what is kept of a candidate (a copy of a vector; a genome as it is)
        self.keep = keep
        self.candidate: Any = None
        self.fitness: float | None = None
        self.record: Record | None = None

    def consider(self, candidate: Any, evaluation: Scored) -> None:
        if not usable(evaluation):
            return
        if self.fitness is None or self.sign * evaluation.fitness > self.sign * self.fitness:
            self.candidate = self.keep(candidate)
            self.fitness = float(evaluation.fitness)
            self.record = record_of(evaluation)

    def restore(self, candidate: Any, fitness: float | None, record: Record | None = None) -> None:
        """Set from a checkpoint (``candidate`` None: no best yet)."""
        self.candidate = candidate
        self.fitness = None if candidate is None or fitness is None else float(fitness)
        self.record = record

    @property
    def best(self) -> tuple[Any, float] | None:
        """``(candidate, fitness)``, None before any usable evaluation."""
        if self.candidate is None or self.fitness is None:
            return None
        return self.candidate, self.fitness


class VectorBest:
    """The best-so-far face of the vector learners (cmaes, nipes): ``best`` and its parts, read
    from their ``BestSoFar``."""

    _best: BestSoFar

    @property
    def best(self) -> tuple[np.ndarray, float] | None:
        """Best eligible candidate seen and its fitness (None before any): a GESP-stopped or a
        failed evaluation never qualifies (Modification 1)."""
        return self._best.best

    @property
    def best_candidate(self) -> np.ndarray | None:
        """The best usable candidate's vector (None before any)."""
        return self._best.candidate

    @property
    def best_fitness(self) -> float | None:
        """The best usable candidate's fitness (None before any)."""
        return self._best.fitness


class Learner(ABC):
    """Base class: batch bookkeeping, the best-so-far, censoring and checkpoints.

    Subclasses implement ``_initial_batch``, ``_next_batch`` (both given the RNG) and
    ``_absorb(candidates, records)``, and add their own fields to ``state_dict``.

    Driving a learner::

        while not learner.done:
            batch = learner.ask()
            learner.tell(batch, [evaluate(genome) for genome in batch])
        genome, fitness = learner.best

    ``ask`` is idempotent until ``tell``: asking twice returns the same pending batch, so a
    checkpoint taken between the two calls resumes cleanly. ``tell`` must receive exactly the
    pending batch, in order, with one evaluation per candidate.
    """

    name: str = "learner"

    def __init__(
        self,
        genome_factory: GenomeFactory,
        rng: np.random.Generator,
        *,
        generations: int | None = None,
        censoring: Censoring = "value_at_stop",
        direction: Direction = "maximize",
        initial_population: Sequence[Any] | None = None,
    ) -> None:
        if not isinstance(rng, np.random.Generator):
            raise LearnerError("rng must be a numpy.random.Generator (no global random state)")
        if generations is not None and generations < 0:
            raise LearnerError(f"generations must be >= 0 or None, got {generations}")
        if direction not in ("maximize", "minimize"):
            raise LearnerError(f"direction must be 'maximize' or 'minimize', got {direction!r}")
        # A genome class is accepted as well as a factory: its ``random`` classmethod is used.
        self.genome_factory: GenomeFactory = getattr(genome_factory, "random", genome_factory)
        self.rng = rng
        self.generations = generations
        self.censoring = check_censoring(censoring)
        self.direction: Direction = direction
        self.sign = sign(direction)
        self._initial = list(initial_population) if initial_population is not None else None
        #: Batches told so far; batch 0 is the initial population.
        self.generation = 0
        self.evaluations = 0
        self._pending: list[Any] | None = None
        self._best = BestSoFar(self.sign)
        #: the parent of each pending candidate (None for a fresh one), set by ``_next_batch``
        self._lineage: list[Any] | None = None

    # -- the contract ------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        """True once the initial batch and ``generations`` offspring batches have been told."""
        return self.generations is not None and self.generation > self.generations

    @property
    def best(self) -> tuple[Any, float] | None:
        """The best eligible candidate told so far and its fitness (None before any)."""
        return self._best.best

    def parent_of(self, index: int) -> Any | None:
        """The genome the pending candidate ``index`` was mutated from (None for a fresh one):
        what lets a nested run start a child body's controller from its parent's."""
        if self._lineage is None:
            return None
        return self._lineage[index]

    @property
    def best_record(self) -> Record | None:
        """Fitness, outcome, eligibility and steps of ``best``'s evaluation."""
        record = self._best.record
        return None if record is None else dict(record)

    def ask(self) -> list[Any]:
        if self._pending is None:
            if self.done:
                raise LearnerError(f"{self.name}: done; no more batches to ask")
            self._lineage = None
            if self.generation == 0:
                batch = self._initial_batch()
            else:
                batch = self._next_batch()
            self._pending = list(batch)
        return list(self._pending)

    def tell(self, candidates: Sequence[Any], evaluations: Sequence[Scored]) -> None:
        check_tell(self.name, self._pending, candidates, evaluations)
        records = [record_of(ev) for ev in evaluations]
        for cand, ev in zip(candidates, evaluations, strict=True):
            self._best.consider(cand, ev)
        self._absorb(list(candidates), records)
        self._pending = None
        self.generation += 1
        self.evaluations += len(candidates)

    # -- helpers for subclasses --------------------------------------------------------------
    def key(self, rec: Record) -> tuple[int, float]:
        return rank_key(rec, self.censoring, self.sign)

    def _fresh(self, n: int) -> list[Any]:
        if self._initial is not None:
            if len(self._initial) != n:
                raise LearnerError(
                    f"{self.name}: initial_population has {len(self._initial)} genomes, needs {n}"
                )
            return list(self._initial)
        return [self.genome_factory(self.rng) for _ in range(n)]

    @abstractmethod
    def _initial_batch(self) -> list[Any]: ...

    @abstractmethod
    def _next_batch(self) -> list[Any]: ...

    @abstractmethod
    def _absorb(self, candidates: list[Any], records: list[Record]) -> None: ...

    # -- checkpoints -------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """JSON-safe state; with ``load_state_dict`` the run continues identically."""
        return {
            "learner": self.name,
            "rng": self.rng.bit_generator.state,
            "generation": self.generation,
            "evaluations": self.evaluations,
            "censoring": self.censoring,
            "direction": self.direction,
            "generations": self.generations,
            "pending": None if self._pending is None else [g.to_dict() for g in self._pending],
            "best": None
            if self._best.record is None
            else {"genome": self._best.candidate.to_dict(),
                  "record": encode_record(self._best.record)},
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        if state.get("learner") != self.name:
            raise LearnerError(f"state is for {state.get('learner')!r}, not {self.name!r}")
        self.rng.bit_generator.state = state["rng"]
        self.generation = int(state["generation"])
        self.evaluations = int(state["evaluations"])
        self.censoring = check_censoring(state["censoring"])
        self.direction = state["direction"]
        self.sign = sign(self.direction)
        self.generations = state["generations"]
        pending = state.get("pending")
        self._pending = None if pending is None else [genome_from_dict(g) for g in pending]
        best = state.get("best")
        self._best = BestSoFar(self.sign)
        if best is not None:
            record = decode_record(best["record"])
            self._best.restore(genome_from_dict(best["genome"]), record["fitness"], record)


def tournament(
    keys: Sequence[tuple[int, float]], rng: np.random.Generator, n: int, size: int
) -> list[int]:
    """``n`` tournament winners (indices) as DEAP's ``selTournament``: each tournament draws
    ``size`` aspirants uniformly *with replacement*; the best key wins and a tie goes to the
    aspirant drawn first (``max`` keeps the first maximal element)."""
    winners = []
    for _ in range(n):
        aspirants = rng.integers(0, len(keys), size=size)
        best = int(aspirants[0])
        for a in aspirants[1:]:
            if keys[int(a)] > keys[best]:
                best = int(a)
        winners.append(best)
    return winners
