"""Names to objects: stoppers, learners and problems, built from validated config models.

Adding a stopper, learner or task type means adding a config model in ``config.py`` and one
entry here; nothing else in the platform changes.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any, get_args

import numpy as np
from pydantic import BaseModel

from gesp_evo.errors import ConfigError, MissingExtraError
from gesp_evo.experiment import config as C
from gesp_evo.stopping import (
    GESP,
    AnyOf,
    NeverStop,
    NoProgress,
    ProgressRate,
    Stopper,
    StopperError,
    Threshold,
)
from gesp_evo.stopping.base import Direction


def _no_movement(cfg: C.NoMovementConfig, t_max: int, direction: str) -> Stopper:
    try:
        from gesp_evo.stopping.no_movement import NoMovement
    except ImportError:  # pragma: no cover - arrives with the arena
        raise MissingExtraError("stopper.type=no_movement is not available in this build") from None
    try:
        return NoMovement(**{**cfg.params, "direction": direction})  # any_of needs it to match
    except TypeError as exc:
        raise ConfigError(f"stopper.params: {exc}") from None


_LEAVES: dict[type, Callable[[Any, int, Direction], Stopper]] = {
    C.NeverConfig: lambda c, t_max, d: NeverStop(direction=d),
    C.GESPConfig: lambda c, t_max, d: GESP(
        t_max, c.t_grace, grace_fraction=c.grace_fraction, rule=c.rule, direction=d, k=c.k,
        require_eligible=c.require_eligible,
    ),
    C.ProgressRateConfig: lambda c, t_max, d: ProgressRate(c.rate, c.offset, direction=d),
    C.NoProgressConfig: lambda c, t_max, d: NoProgress(c.window, c.min_delta, direction=d),
    C.ThresholdConfig: lambda c, t_max, d: Threshold(c.bound, c.after, direction=d),
    C.NoMovementConfig: _no_movement,
    # body stoppers: the config passes on only what it sets (the defaults are the classes')
    **{m: (lambda c, t_max, d: C.body_stopper_class(c.type)(**c.params(), direction=d))
       for m in (C.NoGainConfig, C.PercentileConfig, C.MedianConfig, C.RungsConfig)},
}


def as_direction(direction: str) -> Direction:
    """``direction`` checked against the two the library knows (a typo must not minimise)."""
    if direction == "maximize":
        return "maximize"
    if direction == "minimize":
        return "minimize"
    raise ConfigError(f"direction must be 'maximize' or 'minimize', got {direction!r}")


def build_stopper(cfg: Any, t_max: int, direction: str = "maximize") -> Stopper:
    """A stopper from its config (``AnyOf`` for ``type: any_of``).

    Args:
        cfg: a validated stopper config (``gesp_evo.experiment.config.StopperConfig``).
        t_max: the longest evaluation the stopper will watch (GESP's reference length).
        direction: ``"maximize"`` or ``"minimize"``.

    Returns:
        A fresh ``gesp_evo.stopping.Stopper`` (an ``AnyOf`` of the leaves for ``any_of``).

    Raises:
        ConfigError: an unknown direction, or parameters the stopper rejects (e.g. a grace
            period longer than ``t_max``), named as ``stopper: ...``.
    """
    direction = as_direction(direction)
    try:
        if isinstance(cfg, C.AnyOfConfig):
            return AnyOf(*(build_stopper(c, t_max, direction) for c in cfg.stoppers))
        return _LEAVES[type(cfg)](cfg, t_max, direction)
    except StopperError as exc:
        raise ConfigError(f"stopper: {exc}") from None


def stopper_label(cfg: Any) -> str:
    """A short human label: ``standard``, ``gesp``, ``progress_rate`` ..."""
    if isinstance(cfg, C.AnyOfConfig):
        return "+".join(stopper_label(c) for c in cfg.stoppers)
    return "standard" if cfg.type == "never" else cfg.type


#: task type -> "module:Class" of its Problem (imported lazily: simulators load on demand)
PROBLEMS: dict[str, str] = {
    "gym": "gesp_evo.experiment.problems:GymProblem",
    "modular2d": "gesp_evo.experiment.problems_modular2d:Modular2DProblem",
    "arena": "gesp_evo.experiment.problems_arena:ArenaProblem",
}


def problem_class(task_type: str) -> type:
    try:
        target = PROBLEMS[task_type]
    except KeyError:
        raise ConfigError(f"task.type: unknown task {task_type!r}") from None
    module, name = target.split(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise MissingExtraError(f"task.type={task_type!r} is not available: {exc}") from None


def _vector_start(x0: np.ndarray | None, n_params: int | None, what: str) -> list[float] | None:
    if x0 is None:
        return None
    if n_params is not None and len(x0) != n_params:
        raise ConfigError(f"{what}: needs {n_params} entries, got {len(x0)}")
    return [float(v) for v in x0]


def _cmaes(cfg: C.CMAESConfig, n_params: int | None, rng: np.random.Generator, direction: str,
           genome_factory: Any, x0: np.ndarray | None) -> Any:
    if n_params is None:
        raise ConfigError("learner.type=cmaes needs a task with a parameter vector")
    from gesp_evo.evolvers.cmaes import CMAES

    return CMAES(n_params, rng, sigma0=cfg.sigma0, popsize=cfg.popsize,
                 x0=_vector_start(x0, n_params, "learner.x0"), censoring=cfg.censoring,
                 direction=direction)


def _nipes(cfg: C.NIPESConfig, n_params: int | None, rng: np.random.Generator, direction: str,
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


def _generational(cfg: C.GenerationalConfig, n_params: int | None, rng: np.random.Generator,
                  direction: Direction, genome_factory: Any, x0: np.ndarray | None) -> Any:
    if genome_factory is None:
        raise ConfigError(f"learner.type={cfg.type} needs a task with a genome (e.g. modular2d)")
    from gesp_evo.evolvers.generational import GenerationalEA

    return GenerationalEA(genome_factory, rng, population=cfg.population,
                          tournament=cfg.tournament, censoring=cfg.censoring, direction=direction,
                          initial_population=_seeded_population(genome_factory, rng, x0,
                                                                cfg.population))


def _mu_lambda(cfg: C.MuLambdaConfig, n_params: int | None, rng: np.random.Generator,
               direction: Direction, genome_factory: Any, x0: np.ndarray | None) -> Any:
    if genome_factory is None:
        raise ConfigError(f"learner.type={cfg.type} needs a task with a genome (e.g. modular2d)")
    from gesp_evo.evolvers.mu_lambda import MuPlusLambda

    return MuPlusLambda(genome_factory, rng, mu=cfg.mu, lambda_=cfg.lambda_,
                        censoring=cfg.censoring, direction=direction,
                        initial_population=_seeded_population(genome_factory, rng, x0, cfg.mu))


def _neat(cfg: Any, n_params: int | None, rng: np.random.Generator, direction: str,
          genome_factory: Any, x0: np.ndarray | None) -> Any:
    if not hasattr(genome_factory, "n_inputs"):
        raise ConfigError("learner.type=neat needs a gym task with policy.type=neat")
    return cfg.build(genome_factory.n_inputs, genome_factory.n_outputs, rng, direction)


#: learner config model -> builder ``(cfg, n_params, rng, direction, genome_factory, x0)``
LEARNERS: dict[type, Callable[..., Any]] = {}
#: learners whose candidates are genomes of any registered encoding (the ones that can evolve
#: bodies in a nested run, or co-evolve 2D bodies and oscillators in a flat one)
GENOME_LEARNERS: tuple[type, ...] = ()


def register_learner(model: type, builder: Callable[..., Any], *, genomes: bool = False) -> None:
    """Make ``learner: {type: ...}`` of ``model`` build with ``builder``; ``genomes`` says its
    candidates are genomes of any registered encoding (it can evolve bodies)."""
    global GENOME_LEARNERS
    LEARNERS[model] = builder
    if genomes:
        GENOME_LEARNERS = (*GENOME_LEARNERS, model)


def genome_learner_types() -> tuple[str, ...]:
    """The ``learner.type`` names of the ``GENOME_LEARNERS`` (for the config's checks)."""
    return tuple(get_args(m.model_fields["type"].annotation)[0]
                 for m in GENOME_LEARNERS if issubclass(m, BaseModel))


register_learner(C.CMAESConfig, _cmaes)
register_learner(C.NIPESConfig, _nipes)
register_learner(C.MuLambdaConfig, _mu_lambda, genomes=True)
register_learner(C.GenerationalConfig, _generational, genomes=True)
register_learner(C.NEATConfig, _neat)


def build_learner(cfg: Any, n_params: int | None, rng: np.random.Generator, direction: str,
                  genome_factory: Any = None, *, x0: np.ndarray | None = None) -> Any:
    """A learner from its config.

    Args:
        cfg: a validated learner config (``gesp_evo.experiment.config.LearnerConfig``).
        n_params: the length of a candidate vector (vector learners: CMA-ES, NIPES), or None
            for a task whose candidates are genomes.
        rng: the learner's generator (``gesp_evo.experiment.seeds``); its only randomness.
        direction: ``"maximize"`` or ``"minimize"``.
        genome_factory: ``rng -> genome`` for the genome learners ((mu+lambda), generational,
            NEAT), from the problem.
        x0: a start vector: a vector learner's mean, or a genome learner's seeded first
            population (the start and its mutants) when it searches vectors (inheritance).

    Returns:
        A learner meeting ``gesp_evo.evolvers.base.AskTellLearner``.

    Raises:
        ConfigError: an unknown learner, or one the task cannot feed (a vector learner without
            ``n_params``, a genome learner without a ``genome_factory``, a wrong-sized ``x0``).
    """
    try:
        builder = LEARNERS[type(cfg)]
    except KeyError:
        raise ConfigError(f"learner.type: unknown learner {cfg!r}") from None
    return builder(cfg, n_params, rng, as_direction(direction), genome_factory, x0)
