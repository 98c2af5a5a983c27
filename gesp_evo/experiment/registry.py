"""Names to objects: stoppers, learners and problems built from validated configs.

What a ``type`` names is registered in ``gesp_evo.experiment.config`` (``register_stopper``,
``register_learner``, ``register_task``), the shipped kinds as a plugin's are; this module only
builds from those tables. A stopper is its class constructed with its config's fields
(``StopperModel.arguments``) plus ``direction`` and ``t_max`` where the constructor takes them;
a learner is its registered builder's, or its class constructed the same way with what the
platform gives (``n_params``, ``rng``, ``direction``, ``genome_factory``, ``x0``).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import numpy as np

from gesp_evo.errors import ConfigError, MissingExtraError
from gesp_evo.experiment import config as C
from gesp_evo.experiment.config.registered import TABLES, Entry
from gesp_evo.stopping import AnyOf, Stopper, StopperError
from gesp_evo.stopping.base import Direction
from gesp_evo.stopping.calibrated import Calibrated


def as_direction(direction: str) -> Direction:
    """``direction`` checked against the two the library knows (a typo must not minimise)."""
    if direction == "maximize":
        return "maximize"
    if direction == "minimize":
        return "minimize"
    raise ConfigError(f"direction must be 'maximize' or 'minimize', got {direction!r}")


def _entry(kind: str, name: str) -> Entry:
    try:
        return TABLES[kind][name]
    except KeyError:
        raise ConfigError(f"{kind}.type: unknown {kind} {name!r} (known: "
                          f"{', '.join(TABLES[kind])})") from None


def _target(entry: Entry, kind: str) -> Any:
    try:
        return entry.resolved()
    except (ImportError, AttributeError) as exc:
        raise MissingExtraError(f"{kind}.type={entry.name} is not available: {exc}") from None


def _parameters(cls: Any) -> dict[str, inspect.Parameter]:
    return dict(inspect.signature(cls).parameters)


def build_body_stopper(cfg: Any, evaluations: int, direction: str = "maximize") -> Stopper:
    """A body stopper from its config (``nested.body_stopper``, or a ``--body-stopper`` replayed
    by ``gesp-evo shadow``); under a risk budget, a ``Calibrated`` one at its ladder's start,
    rebuilt at each new setting (docs/stopping.md, Risk budget).

    Args:
        cfg: a validated stopper config.
        evaluations: the learning curve's ``t_max`` (``nested.budget.evaluations``; 0: none).
        direction: ``"maximize"`` or ``"minimize"``.
    """
    budget = C.risk_budget(cfg)
    if budget is None:
        return build_stopper(cfg, evaluations, direction)
    return Calibrated(lambda v: build_stopper(C.at_setting(cfg, v), evaluations, direction),
                      *budget)


def build_stopper(cfg: Any, t_max: int, direction: str = "maximize") -> Stopper:
    """A stopper from its config (``AnyOf`` for ``type: any_of``).

    Args:
        cfg: a validated stopper config (any registered stopper's model, or ``any_of``).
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
        cls = _target(_entry("stopper", cfg.type), "stopper")
        arguments = cfg.arguments()
        try:
            stopper: Stopper = cls(**arguments, **{
                k: v for k, v in (("direction", direction), ("t_max", t_max))
                if k in _parameters(cls)})
        except TypeError as exc:
            field = "stopper.params" if isinstance(cfg, C.NoMovementConfig) else "stopper"
            raise ConfigError(f"{field}: {exc}") from None
        return stopper
    except StopperError as exc:
        raise ConfigError(f"stopper: {exc}") from None


def stopper_label(cfg: Any) -> str:
    """A short human label: ``standard``, ``gesp``, ``progress_rate`` ..."""
    if isinstance(cfg, C.AnyOfConfig):
        return "+".join(stopper_label(c) for c in cfg.stoppers)
    return "standard" if cfg.type == "never" else str(cfg.type)


def problem_class(task_type: str) -> type:
    """The problem class of a registered task type (imported on first use)."""
    entry = _entry("task", task_type)
    try:
        cls: type = entry.resolved()
    except (ImportError, AttributeError) as exc:
        raise MissingExtraError(f"task.type={task_type!r} is not available: {exc}") from None
    return cls


def _generic_learner(entry: Entry, cfg: Any, n_params: int | None, rng: np.random.Generator,
                     direction: Direction, genome_factory: Any, x0: np.ndarray | None) -> Any:
    """A registered learner without a builder: its class built from the config's fields and
    the platform's values its constructor takes."""
    arguments = {k: getattr(cfg, k) for k in type(cfg).model_fields if k != "type"}
    return construct_learner(_target(entry, "learner"), n_params, rng, direction,
                             genome_factory, x0, arguments=arguments,
                             what=f"learner.type={entry.name}")


def construct_learner(factory: Callable[..., Any], n_params: int | None,
                      rng: np.random.Generator, direction: str, genome_factory: Any = None,
                      x0: np.ndarray | None = None, *, arguments: dict[str, Any] | None = None,
                      what: str = "learner") -> Any:
    """``factory(**arguments, ...)`` given whichever of ``n_params``, ``rng``, ``direction``,
    ``genome_factory`` and ``x0`` it takes (a learner class, or a partial of one).

    Raises:
        ConfigError: it needs what the task does not give, or its constructor refuses.
    """
    params = _parameters(factory)
    if "n_params" in params and n_params is None:
        raise ConfigError(f"{what} needs a task with a parameter vector")
    if "genome_factory" in params and genome_factory is None:
        raise ConfigError(f"{what} needs a task with a genome (e.g. modular2d)")
    platform = {"n_params": n_params, "rng": rng, "direction": as_direction(direction),
                "genome_factory": genome_factory, "x0": x0}
    try:
        return factory(**(arguments or {}), **{k: v for k, v in platform.items() if k in params})
    except TypeError as exc:
        raise ConfigError(f"learner: {exc}") from None


def build_learner(cfg: Any, n_params: int | None, rng: np.random.Generator, direction: str,
                  genome_factory: Any = None, *, x0: np.ndarray | None = None) -> Any:
    """A learner from its config.

    Args:
        cfg: a validated learner config (any registered learner's model).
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
    entry = _entry("learner", getattr(cfg, "type", repr(cfg)))
    builder: Callable[..., Any] | None = entry.builder()
    if builder is None:
        return _generic_learner(entry, cfg, n_params, rng, as_direction(direction),
                                genome_factory, x0)
    return builder(cfg, n_params, rng, as_direction(direction), genome_factory, x0)
