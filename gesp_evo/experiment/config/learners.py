"""The shipped learners' configs (CMA-ES, the generational EA, (mu + lambda), NIPES, NEAT).

Each is registered with ``register_learner`` as a plugin's learner is, its builder named by
``"module:function"`` (``gesp_evo.experiment.learner_builders``) so validating a config imports
no learner; ``learner_union()`` is any registered learner's config.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import ConfigDict, Field, model_validator

from gesp_evo.evolvers.base import Censoring
from gesp_evo.experiment.config.register import register_learner
from gesp_evo.experiment.config.registered import union
from gesp_evo.experiment.config.strict import Strict


class CMAESConfig(Strict):
    type: Literal["cmaes"]
    """CMA-ES on pycma."""
    sigma0: float = Field(default=0.5, gt=0)
    """Initial step size."""
    popsize: int | None = Field(default=None, gt=1)
    """Population size (None: pycma's default, 4 + 3 ln n)."""
    censoring: Censoring = "value_at_stop"
    """What a stopped evaluation's partial fitness counts as (docs/learners.md)."""


class GenerationalConfig(Strict):
    type: Literal["generational"]
    """The paper's generational EA with tournament selection."""
    population: int = Field(default=100, gt=1)
    """Individuals per generation."""
    tournament: int = Field(default=4, gt=0)
    """Tournament size."""
    censoring: Censoring = "value_at_stop"
    """What a stopped evaluation's partial fitness counts as (docs/learners.md)."""


class MuLambdaConfig(Strict):
    type: Literal["mu_lambda"]
    """A (mu + lambda) evolution strategy."""
    mu: int = Field(default=10, gt=0)
    """Parents kept each generation."""
    lambda_: int = Field(default=40, gt=0, alias="lambda")
    """Offspring per generation (written ``lambda`` in YAML)."""
    censoring: Censoring = "value_at_stop"
    """What a stopped evaluation's partial fitness counts as (docs/learners.md)."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    @model_validator(mode="after")
    def _enough_offspring(self) -> MuLambdaConfig:
        if self.lambda_ < self.mu:
            raise ValueError(f"the population (lambda={self.lambda_}) is smaller than the parent "
                             f"count (mu={self.mu})")
        return self


class NIPESConfig(Strict):
    """NIPES (``gesp_evo.evolvers.nipes``); defaults are the arena experiment's
    (docs/nipes.md, "Parameters")."""

    type: Literal["nipes"]
    """NIPES: novelty-driven increasing-population CMA-ES (docs/nipes.md)."""
    sigma0: float = Field(default=1.0, gt=0)
    """Initial step size of each CMA-ES restart."""
    popsize: int = Field(default=10, gt=1)
    """Initial population size."""
    x0: list[float] | None = None
    """Initial mean (None: drawn from U[-1, 1]^n)."""
    novelty_ratio: float = Field(default=1.0, ge=0.0, le=1.0)
    """Novelty weight at the start of every phase."""
    novelty_decrement: float = Field(default=0.05, ge=0.0, le=1.0)
    """How much novelty_ratio falls each generation."""
    k: int = Field(default=15, gt=0)
    """Nearest neighbours in the novelty score."""
    novelty_threshold: float = Field(default=0.9, ge=0.0)
    """Novelty above which a descriptor always enters the archive."""
    archive_adding_prob: float = Field(default=0.4, ge=0.0, le=1.0)
    """Probability that any other descriptor enters the archive."""
    stagnation_length: int = Field(default=20, gt=1)
    """Window (generations) of the fitness-stagnation test that triggers a restart."""
    population_stagnation_threshold: float = Field(default=1e-5, ge=0.0)
    """Descriptor standard deviation under which a generation counts as stagnant."""
    incr_pop: int = Field(default=2, ge=1)
    """Lambda multiplier at each restart."""
    elitist_restart: bool = False
    """Restart from the best eligible candidate instead of the original rule."""
    censoring: Censoring = "value_at_stop"
    """What a stopped evaluation's partial fitness counts as (docs/learners.md)."""


# NEAT (``gesp_evo.evolvers.neat``): neat-python's names and Verma's Mario defaults
Activation = Literal["sigmoid", "relu", "tanh", "identity", "sin", "gauss"]


def _default_activation_options() -> list[Activation]:
    return ["sigmoid"]


class NEATMutationConfig(Strict):
    """``MutationSettings`` as a config block (same names, same defaults)."""

    conn_add_prob: float = Field(default=0.988, ge=0.0, le=1.0)
    """Probability that a mutation adds a connection."""
    conn_delete_prob: float = Field(default=0.146, ge=0.0, le=1.0)
    """Probability that a mutation deletes a connection."""
    node_add_prob: float = Field(default=0.25, ge=0.0, le=1.0)
    """Probability that a mutation adds a node (splitting a connection)."""
    node_delete_prob: float = Field(default=0.1, ge=0.0, le=1.0)
    """Probability that a mutation deletes a hidden node."""
    weight_init_stdev: float = Field(default=1.0, ge=0.0)
    """Standard deviation of a new connection's weight."""
    weight_mutate_rate: float = Field(default=0.46, ge=0.0, le=1.0)
    """Probability that a weight is perturbed."""
    weight_mutate_power: float = Field(default=0.825, ge=0.0)
    """Standard deviation of a weight perturbation."""
    weight_replace_rate: float = Field(default=0.0245, ge=0.0, le=1.0)
    """Probability that a weight is drawn anew."""
    weight_limit: float = Field(default=30.0, gt=0.0)
    """Weights are clamped to [-limit, limit]."""
    bias_init_stdev: float = Field(default=1.0, ge=0.0)
    """Standard deviation of a new node's bias."""
    bias_mutate_rate: float = Field(default=0.0509, ge=0.0, le=1.0)
    """Probability that a bias is perturbed."""
    bias_mutate_power: float = Field(default=2.093, ge=0.0)
    """Standard deviation of a bias perturbation."""
    bias_replace_rate: float = Field(default=0.1, ge=0.0, le=1.0)
    """Probability that a bias is drawn anew."""
    bias_limit: float = Field(default=30.0, gt=0.0)
    """Biases are clamped to [-limit, limit]."""
    enabled_mutate_rate: float = Field(default=0.01, ge=0.0, le=1.0)
    """Probability that a connection's enabled flag flips."""
    activation_default: Activation = "relu"
    """The activation function of a new node."""
    activation_options: list[Activation] = Field(default_factory=_default_activation_options)
    """The activations a mutation may switch a node to."""
    activation_mutate_rate: float = Field(default=0.01, ge=0.0, le=1.0)
    """Probability that a node's activation is switched."""


class NEATConfig(Strict):
    """``learner: {type: neat, ...}``; needs a gym task with ``policy: {type: neat}``. Defaults
    are Verma's neat-python config for Mario (population 150, unconnected start, ...)."""

    type: Literal["neat"]
    """NEAT (docs/neat.md)."""
    population: int = Field(default=150, gt=1)
    """Genomes per generation."""
    initial_connection: Literal["unconnected", "full"] = "unconnected"
    """The first genomes: no connections, or every input connected to every output."""
    compatibility_threshold: float = Field(default=3.0, gt=0.0)
    """Compatibility distance beyond which a genome founds a new species."""
    c_disjoint: float = Field(default=2.0, ge=0.0)
    """Weight of disjoint and excess genes in the compatibility distance."""
    c_weight: float = Field(default=0.5, ge=0.0)
    """Weight of matching genes' differences in the compatibility distance."""
    elitism: int = Field(default=2, ge=0)
    """Best genomes of each species kept unchanged."""
    survival_threshold: float = Field(default=0.1, gt=0.0, le=1.0)
    """Share of each species (its best) allowed to breed."""
    min_species_size: int = Field(default=2, ge=1)
    """Offspring a species gets at least."""
    max_stagnation: int = Field(default=15, gt=0)
    """Generations without improvement after which a species is dropped."""
    species_elitism: int = Field(default=2, ge=0)
    """Best species never dropped for stagnation."""
    reset_on_extinction: bool = True
    """Start a fresh population when every species is gone."""
    mutation: NEATMutationConfig = Field(default_factory=NEATMutationConfig)
    """The mutation parameters (neat-python's DefaultGenome)."""
    censoring: Censoring = "value_at_stop"
    """What a stopped evaluation's partial fitness counts as (docs/learners.md)."""

    def build(self, n_inputs: int, n_outputs: int, rng: np.random.Generator,
              direction: str = "maximize") -> Any:
        """The learner this config describes (``gesp_evo.evolvers.neat.NEAT``)."""
        from gesp_evo.evolvers.neat import NEAT, MutationSettings

        kw = self.model_dump(exclude={"type", "mutation"})
        return NEAT(n_inputs, n_outputs, rng, mutation=MutationSettings(**self.mutation.model_dump()),
                    direction=direction, **kw)


_BUILDERS = "gesp_evo.experiment.learner_builders"
register_learner("cmaes", "gesp_evo.evolvers.cmaes:CMAES", model=CMAESConfig,
                 build=f"{_BUILDERS}:cmaes", genomes=False)
register_learner("generational", "gesp_evo.evolvers.generational:GenerationalEA",
                 model=GenerationalConfig, build=f"{_BUILDERS}:generational", genomes=True)
register_learner("mu_lambda", "gesp_evo.evolvers.mu_lambda:MuPlusLambda", model=MuLambdaConfig,
                 build=f"{_BUILDERS}:mu_lambda", genomes=True)
register_learner("nipes", "gesp_evo.evolvers.nipes:NIPES", model=NIPESConfig,
                 build=f"{_BUILDERS}:nipes", genomes=False)
register_learner("neat", "gesp_evo.evolvers.neat:NEAT", model=NEATConfig,
                 build=f"{_BUILDERS}:neat", genomes=False)


def learner_union() -> Any:
    """Any registered learner's config, by its ``type``."""
    return union("learner")
