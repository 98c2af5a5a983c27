"""A (mu + lambda) evolution strategy over genomes: the elitist alternative to the paper's EA.

Each generation draws ``lambda_`` parents uniformly (with replacement) from the ``mu`` survivors,
mutates each once, evaluates the offspring, and keeps the best ``mu`` of parents and offspring
together. So the best solution found is never lost, unlike in ``GenerationalEA``. Survivors keep
their old evaluation (they are not re-evaluated). Ties prefer parents, then earlier offspring,
so a neutral mutation does not displace its parent.

Under ``rank_below_completed`` the pool ranked is parents plus offspring: a stopped
evaluation ranks below every non-stopped one in it. Failed evaluations rank last.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from gesp_evo.evolvers.base import Censoring, Direction, GenomeFactory, LearnerError, Record
from gesp_evo.evolvers.population import PopulationLearner


class MuPlusLambda(PopulationLearner):
    """(mu + lambda) ES with mutation only.

    Args:
        genome_factory: a genome class (its ``random`` is used) or a callable ``rng -> genome``
            for the initial ``mu`` individuals.
        rng: the learner's only source of randomness.
        mu: survivors per generation.
        lambda_: offspring per generation.
        generations: offspring generations before ``done`` (None = unbounded).
        censoring, direction, initial_population: as for ``GenerationalEA``.

    Raises:
        LearnerError: invalid parameters (at construction), ``tell`` given other than the
            batch ``ask`` returned, or a state for another learner (``load_state_dict``).
    """

    name = "mu_plus_lambda"
    members_key = "parents"
    size_fields = ("mu", "lambda_")

    def __init__(
        self,
        genome_factory: GenomeFactory,
        rng: np.random.Generator,
        *,
        mu: int = 10,
        lambda_: int = 40,
        generations: int | None = None,
        censoring: Censoring = "value_at_stop",
        direction: Direction = "maximize",
        initial_population: Sequence[Any] | None = None,
    ) -> None:
        super().__init__(
            genome_factory, rng, generations=generations, censoring=censoring,
            direction=direction, initial_population=initial_population,
        )
        if mu < 1 or lambda_ < 1:
            raise LearnerError("mu and lambda_ must be >= 1")
        self.mu = mu
        self.lambda_ = lambda_

    @property
    def parents(self) -> list[Any]:
        """The ``mu`` survivors, best first."""
        return self.members

    def _initial_batch(self) -> list[Any]:
        return self._fresh(self.mu)

    def _next_batch(self) -> list[Any]:
        picks = self.rng.integers(0, len(self.members), size=self.lambda_)
        return self._offspring([self.members[int(i)] for i in picks])

    def _absorb(self, candidates: list[Any], records: list[Record]) -> None:
        pool = self.members + candidates
        pool_records = self.records + records
        # Python's sort is stable: among equal keys, parents (listed first) stay first.
        order = sorted(range(len(pool)), key=lambda i: self.key(pool_records[i]), reverse=True)
        keep = order[: self.mu]
        self.members = [pool[i] for i in keep]
        self.records = [pool_records[i] for i in keep]
