"""The paper's evolutionary algorithm (docs/learners.md): generational, tournament, no elitism.

It is not a (mu+lambda)-ES. Each generation, from the population just evaluated:

1. select ``population`` parents by tournaments of ``tournament`` aspirants drawn
   uniformly with replacement (the best wins, ties go to the first drawn; DEAP's
   ``selTournament``);
2. copy and mutate every winner (genomes are immutable, so ``mutate`` is both); no crossover;
3. evaluate the offspring, which *replace* the population (no elitism: the best may be lost).

The initial population is ``population`` fresh genomes (or the one given). The paper ran 101
offspring generations (``generations=101``), at most 100 + 101 * 100 evaluations.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from gesp_evo.evolvers.base import (
    Censoring,
    Direction,
    GenomeFactory,
    LearnerError,
    Record,
    tournament,
)
from gesp_evo.evolvers.population import PopulationLearner


class GenerationalEA(PopulationLearner):
    """Generational EA with tournament selection and no elitism (docs/learners.md).

    Args:
        genome_factory: a genome class (its ``random`` is used) or a callable
            ``rng -> genome`` (e.g. ``functools.partial(LSystemGenome.random,
            original_quirks=True)``) for the initial population.
        rng: the learner's only source of randomness.
        population: individuals per generation (paper: 100).
        tournament: aspirants per tournament (paper: 4).
        generations: offspring generations before ``done``; None (default) leaves the budget
            to the caller. The paper ran 101 (at most 100 + 101 * 100 evaluations).
        censoring: ``value_at_stop`` (paper) or ``rank_below_completed``.
        direction: ``maximize`` (default) or ``minimize``.
        initial_population: genomes to start from instead of drawing them (e.g. the reference
            population of ``gesp_evo.encodings.reference``).

    Raises:
        LearnerError: invalid parameters (at construction), ``tell`` given other than the
            batch ``ask`` returned, or a state for another learner (``load_state_dict``).
    """

    name = "generational"
    members_key = "population"
    size_fields = ("population_size", "tournament_size")

    def __init__(
        self,
        genome_factory: GenomeFactory,
        rng: np.random.Generator,
        *,
        population: int = 100,
        tournament: int = 4,
        generations: int | None = None,
        censoring: Censoring = "value_at_stop",
        direction: Direction = "maximize",
        initial_population: Sequence[Any] | None = None,
    ) -> None:
        super().__init__(
            genome_factory, rng, generations=generations, censoring=censoring,
            direction=direction, initial_population=initial_population,
        )
        if population < 1 or tournament < 1:
            raise LearnerError("population and tournament must be >= 1")
        self.population_size = population
        self.tournament_size = tournament

    @property
    def population(self) -> list[Any]:
        """The generation last evaluated."""
        return self.members

    def _initial_batch(self) -> list[Any]:
        return self._fresh(self.population_size)

    def select(self) -> list[int]:
        """Indices of the tournament winners in the current population, in order."""
        keys = [self.key(r) for r in self.records]
        return tournament(keys, self.rng, self.population_size, self.tournament_size)

    def _next_batch(self) -> list[Any]:
        return self._offspring([self.members[i] for i in self.select()])

    def _absorb(self, candidates: list[Any], records: list[Record]) -> None:
        self.members = candidates
        self.records = records
