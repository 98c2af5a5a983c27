"""The shipped learners' builders: a learner from its validated config and what the task gives.

Each is ``(cfg, n_params, rng, direction, genome_factory, x0) -> learner``, registered by name
beside its model (``gesp_evo.experiment.config.learners``) and imported when a run first builds
one, so validating a config imports no learner.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gesp_evo.errors import ConfigError
from gesp_evo.experiment import config as C
from gesp_evo.stopping.base import Direction


def _vector_start(x0: np.ndarray | None, n_params: int | None, what: str) -> list[float] | None:
    if x0 is None:
        return None
    if n_params is not None and len(x0) != n_params:
        raise ConfigError(f"{what}: needs {n_params} entries, got {len(x0)}")
    return [float(v) for v in x0]


def cmaes(cfg: C.CMAESConfig, n_params: int | None, rng: np.random.Generator, direction: str,
           genome_factory: Any, x0: np.ndarray | None) -> Any:
    if n_params is None:
        raise ConfigError("learner.type=cmaes needs a task with a parameter vector")
    from gesp_evo.evolvers.cmaes import CMAES

    return CMAES(n_params, rng, sigma0=cfg.sigma0, popsize=cfg.popsize,
                 x0=_vector_start(x0, n_params, "learner.x0"), censoring=cfg.censoring,
                 direction=direction)


def nipes(cfg: C.NIPESConfig, n_params: int | None, rng: np.random.Generator, direction: str,
           genome_factory: Any, x0: np.ndarray | None) -> Any:
    if n_params is None:
        raise ConfigError("learner.type=nipes needs a task with a parameter vector")
    start = _vector_start(x0, n_params, "learner.x0") if x0 is not None else cfg.x0
    if start is not None and len(start) != n_params:
        raise ConfigError(f"learner.x0: needs {n_params} entries, got {len(start)}")
    from gesp_evo.evolvers.nipes import NIPES

    return NIPES(n_params, rng, sigma0=cfg.sigma0, popsize=cfg.popsize, x0=start,
                 novelty_ratio=cfg.novelty_ratio, novelty_decrement=cfg.novelty_decrement,
                 k=cfg.k, novelty_threshold=cfg.novelty_threshold,
                 archive_adding_prob=cfg.archive_adding_prob,
                 stagnation_length=cfg.stagnation_length,
                 population_stagnation_threshold=cfg.population_stagnation_threshold,
                 incr_pop=cfg.incr_pop, elitist_restart=cfg.elitist_restart,
                 censoring=cfg.censoring, direction=direction)


def _seeded_population(genome_factory: Any, rng: np.random.Generator, x0: np.ndarray | None,
                       n: int) -> list[Any] | None:
    """With a start vector (inheritance): the start itself and ``n - 1`` mutants of it."""
    if x0 is None:
        return None
    first = genome_factory(rng)
    from gesp_evo.encodings.vector import VectorGenome

    if not isinstance(first, VectorGenome):
        raise ConfigError("an inherited start needs a vector search space")
    start = VectorGenome.of(x0, first.sigma)
    return [start] + [start.mutate(rng) for _ in range(n - 1)]


def generational(cfg: C.GenerationalConfig, n_params: int | None, rng: np.random.Generator,
                  direction: Direction, genome_factory: Any, x0: np.ndarray | None) -> Any:
    if genome_factory is None:
        raise ConfigError(f"learner.type={cfg.type} needs a task with a genome (e.g. modular2d)")
    from gesp_evo.evolvers.generational import GenerationalEA

    return GenerationalEA(genome_factory, rng, population=cfg.population,
                          tournament=cfg.tournament, censoring=cfg.censoring, direction=direction,
                          initial_population=_seeded_population(genome_factory, rng, x0,
                                                                cfg.population))


def mu_lambda(cfg: C.MuLambdaConfig, n_params: int | None, rng: np.random.Generator,
               direction: Direction, genome_factory: Any, x0: np.ndarray | None) -> Any:
    if genome_factory is None:
        raise ConfigError(f"learner.type={cfg.type} needs a task with a genome (e.g. modular2d)")
    from gesp_evo.evolvers.mu_lambda import MuPlusLambda

    return MuPlusLambda(genome_factory, rng, mu=cfg.mu, lambda_=cfg.lambda_,
                        censoring=cfg.censoring, direction=direction,
                        initial_population=_seeded_population(genome_factory, rng, x0, cfg.mu))


def neat(cfg: Any, n_params: int | None, rng: np.random.Generator, direction: str,
          genome_factory: Any, x0: np.ndarray | None) -> Any:
    if not hasattr(genome_factory, "n_inputs"):
        raise ConfigError("learner.type=neat needs a gym task with policy.type=neat")
    return cfg.build(genome_factory.n_inputs, genome_factory.n_outputs, rng, direction)
